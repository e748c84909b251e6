"""Rheological protocols: presets of loading programs over :func:`hlcreep.run`.

* :func:`creep` — a step stress on the quenched Gaussian (the paper's creep test);
* :func:`startup` — a constant rate from the quenched Gaussian (the paper's Fig. S2);
* :func:`first_activation` — creep beside its never-activated population (paper Eqs. 4-5);
* :func:`relaxation` — start-up to a strain, then rest at fixed strain;
* :func:`recovery` — creep for a loading time, then the stress removed;
* :func:`aged_creep` — steady pre-shear, rest for a waiting time, then creep;
* :func:`oscillatory` — strain- or stress-controlled oscillation, with G' and G''
  per cycle.

Each returns the Dataset of :func:`hlcreep.run` with the protocol's own
parameters in its attributes.
"""

import math
import time as _time

import numpy as np
import xarray as xr

from . import runner as _run
from .initial import Density, Gaussian
from .model import HLModel, check_finite
from .program import OscillatoryStrain, OscillatoryStress, Rate, Rest, Stress

_SCHEMES = ("fv", "paper")


# ----------------------------------------------------------------------------- validation
#: default duration of a creep run, in units of tau
T_END_TAU = 1.0e4


def _check_times(times, t_end):
    """Requested output times: strictly increasing, finite, in [0, t_end] (refused, not
    sorted or merged, otherwise)."""
    from .program import check_times

    if times is None:
        return None
    t = check_times("times", times, 0.0, t_end)
    if t.size == 0:
        raise ValueError("times must not be empty (None gives the default grid)")
    return t


def _t_end(t_end, model, name="t_end"):
    """``t_end`` validated; None is the default 1e4 tau (in the user's unit of time)."""
    return T_END_TAU * model.tau if t_end is None else check_finite(name, t_end, positive=True)


def _check_scheme(scheme, allowed=_SCHEMES, what=None):
    if scheme not in allowed:
        if what is not None and scheme in _SCHEMES:
            raise ValueError(f"scheme={scheme!r}: {what}")
        raise ValueError(f"scheme must be one of {allowed}, got {scheme!r}")


def _resolve_stress(model, dsigma, sigma_ext):
    """Exactly one of dsigma (= sigma_ext - sigma_y(alpha)) or sigma_ext."""
    if (dsigma is None) == (sigma_ext is None):
        raise ValueError("give exactly one of sigma_ext and dsigma (dsigma = sigma_ext - sigma_y)")
    from .stationary import yield_stress

    if dsigma is not None:
        dsigma = check_finite("dsigma", dsigma)
        model.require_yield_stress()
        sigma_y = yield_stress(model.alpha, sigma_c=model.sigma_c)
        return sigma_y + dsigma, dsigma, sigma_y
    sigma_ext = check_finite("sigma_ext", sigma_ext)
    sigma_y = yield_stress(model.alpha, sigma_c=model.sigma_c) if model.alpha_reduced < 0.5 else math.nan
    return sigma_ext, sigma_ext - sigma_y, sigma_y


def _quenched(s_d, P0, center):
    """The quenched initial state centred at ``center``: the Gaussian of width s_d, or
    the user density P0 shifted there (its discrete mean set exactly to ``center``),
    whose mesh then resolves the width ``s_d`` if given (default 0.3 sigma_c)."""
    if P0 is None:
        if s_d is None:
            raise ValueError("s_d is required unless an initial density P0 is given")
        s_d = check_finite("s_d", s_d, positive=True)
        return Gaussian(s_d, center), s_d
    if s_d is not None:
        s_d = check_finite("s_d", s_d, positive=True)
    if not callable(P0):
        raise ValueError("P0 must be a callable P0(s) (cell averages on a solver mesh go to "
                         "hlcreep.run with an explicit program)")
    return Density(P0, shift=center, mean=center, width=s_d), \
        (s_d if s_d is not None else math.nan)


def _flags(**flags):
    from .runner import check_flag

    for name, value in flags.items():
        check_flag(name, value)


def _until(stop_on_steady, stop_on_arrest):
    return tuple(e for e, on in (("steady", stop_on_steady), ("arrest", stop_on_arrest)) if on) \
        or None


# ----------------------------------------------------------------------------- paper presets
def creep(alpha, s_d=None, *, dsigma=None, sigma_ext=None, t_end=None, tol=None, rtol=None,
          times=None,
          scheme="fv", snapshots=(), P0=None, sigma_c=1.0, G0=1.0, tau=1.0,
          stop_on_steady=True, stop_on_arrest=True, per_decade=50, estimate_error=True,
          mesh_scale=None, **options):
    """Creep: a constant stress applied at t = 0 to the quenched state (paper Eqs. 1, 3).

    The initial state is the quenched distribution shifted by the applied stress,
    P0(s) = P0_int(s - sigma_ext), with P0_int a zero-mean Gaussian of width
    ``s_d`` unless ``P0`` is given. ``gamma`` is the strain since the step,
    int_0^t gdot dt: the elastic jump sigma_ext / G0 of the step itself is not
    counted, as in the paper.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared; ``alpha / sigma_c**2``
        is the dimensionless coupling, a yield stress exists below 1/2).
    s_d : float
        The width of the quenched Gaussian (units of ``sigma_c``). With ``P0`` it
        is optional and only sizes the mesh (cells at most ``s_d / 6`` around it;
        default 0.3 sigma_c).
    dsigma : float
        The applied stress above the dynamic yield stress,
        ``sigma_ext - sigma_y(alpha)``. Give exactly one of ``dsigma`` and
        ``sigma_ext``.
    sigma_ext : float
        The applied stress.
    t_end : float, optional
        The horizon (default 1e4 tau).
    tol : float, optional
        The relative accuracy wanted on the outputs (default 1e-3): the run chooses
        its step tolerance and mesh, estimates its error and refines until the
        estimate is below ``tol`` (``attrs["tol_met"]``, ``err_est_total``).
    rtol : float, optional
        The expert's step tolerance instead of ``tol``: no global control, the
        estimate is still reported.
    times : array_like, optional
        Output times, strictly increasing in [0, t_end]; default ``per_decade``
        log-spaced points per decade from 1e-2 tau to ``t_end``.
    scheme : {"fv", "paper"}, default "fv"
        ``"paper"`` runs the paper's explicit Euler scheme instead (options ``N``,
        ``dt``, ``L``, ``xi1``, ``xi2``), for comparison.
    snapshots : sequence of float, optional
        Times at which the density P(s, t) is stored (variable ``P``).
    P0 : callable, optional
        The quenched density P0_int(s) (zero mean) instead of the Gaussian.
    sigma_c, G0, tau : float, default 1
        The model's units: stresses in units of ``sigma_c``, times of ``tau``;
        ``alpha`` is then in units of stress squared.
    stop_on_steady, stop_on_arrest : bool, default True
        Stop at steady flow (gdot within 1e-2 of the exact stationary rate and
        flat, held for a factor 3 in time) or at arrest (the activity dies out);
        ``attrs["stop_reason"]`` says which.
    per_decade : int, default 50
        Default output times per decade.
    estimate_error : bool, default True
        Repeat the run on a coarser mesh (the companion run, about a third of the
        cost) and report the estimated error of the response.
    mesh_scale : float, optional
        All cell widths (and the grading ratio - 1) as a multiple of those of the
        default mesh, apart from the time tolerance (with ``rtol``).
    **options
        Further options of :func:`hlcreep.run`: mesh keys, kernel keys and the
        cost budget (``max_cells``, ``max_steps``, ``max_wall``, ``threads``).

    Returns
    -------
    xarray.Dataset
        Over ``t``: ``gdot``, ``gamma``, ``Gamma``, ``D``, ``dlngdot_dlnt``,
        ``sigma``, ``mass``, ``s2``, ``K``, ``p_min``, the error estimates
        ``gdot_err_est`` and ``gamma_err_est``, the final state ``P_final`` on the
        faces ``s_face``, and ``P`` over ``(t_snap, cell)`` at ``snapshots``. A run
        that stops at steady flow or arrest has no rows after the stop
        (``attrs["n_outputs_skipped"]`` counts them). The attributes and their
        units are listed on the page *What a run returns*.

    Raises
    ------
    ValueError
        Bad input, naming the parameter, before any work.
    hlcreep.solver.BudgetError
        A run predicted or found to exceed its budget of cells, steps or time.

    See Also
    --------
    features : tau_m, tau_f, gdot_min and the other observables of a creep run.
    run : any loading program.

    Examples
    --------
    >>> import hlcreep
    >>> ds = hlcreep.creep(0.3, 0.28, dsigma=0.2)
    >>> ds.attrs["stop_reason"], ds.attrs["tol_met"]
    ('steady', 1)
    >>> ds.attrs["err_est_total"] < 1e-3
    True
    >>> round(float(hlcreep.features(ds)["tau_f"]), 2)
    8.64
    """
    wall0 = _time.perf_counter()
    _check_scheme(scheme)
    _flags(stop_on_steady=stop_on_steady, stop_on_arrest=stop_on_arrest,
           estimate_error=estimate_error)
    model = HLModel(alpha, sigma_c=sigma_c, G0=G0, tau=tau)
    t_end = _t_end(t_end, model)
    sigma_ext, dsigma, sigma_y = _resolve_stress(model, dsigma, sigma_ext)
    times = _check_times(times, t_end)
    from .stationary import gdot_of_sigma

    sig = sigma_ext / model.sigma_c
    g_steady = math.copysign(gdot_of_sigma(model.alpha_reduced, abs(sig)), sig) if sig != 0 else 0.0
    attrs = dict(sigma_ext=sigma_ext, dsigma=dsigma, sigma_y=sigma_y,
                 gdot_steady=g_steady * model.rate_unit,
                 initial_condition="gaussian" if P0 is None else "user")
    if scheme == "paper":
        if mesh_scale is not None:
            raise ValueError("mesh_scale applies to scheme='fv' only (the paper scheme takes N, dt)")
        density, s_d_ = _quenched(s_d, P0, 0.0)
        func = density.func if isinstance(density, Density) else density.density
        if times is None:
            from .solver import output_times

            times = output_times(t_end / model.tau, per_decade) * model.tau
        return _paper_preset(model, func, "creep", t_end, times, attrs | {"s_d": s_d_},
                             options | {"tol": tol}, wall0, rtol=rtol, shift=sigma_ext)
    initial, s_d = _quenched(s_d, P0, sigma_ext)
    attrs["s_d"] = s_d
    stage = Stress(sigma_ext, t_end, until=_until(stop_on_steady, stop_on_arrest))
    plan = _run.prepare(alpha, initial, [stage], tol=tol, rtol=rtol, times=times,
                        snapshots=snapshots, sigma_c=sigma_c, G0=G0, tau=tau,
                        mesh_scale=mesh_scale, per_decade=per_decade, **options)
    return _run.finish(plan, estimate_error=estimate_error, wall0=wall0, attrs=attrs,
                       protocol="creep", drop=("stage",))


def startup(alpha, s_d=None, gdot=None, *, strain_end=None, t_end=None, tol=None, rtol=None,
            times=None,
            scheme="fv", snapshots=(), P0=None, sigma_c=1.0, G0=1.0, tau=1.0, n_out=1000,
            estimate_error=True, mesh_scale=None, **options):
    """Start-up: a constant strain rate imposed on the quenched state; the stress is the output.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    s_d : float
        The width of the quenched Gaussian, centred at 0 (units of ``sigma_c``).
    gdot : float
        The imposed strain rate (units of ``1/tau``).
    strain_end : float, optional
        The strain to shear to (default 5); or give ``t_end``.
    t_end : float, optional
        The duration instead of ``strain_end``.
    tol, rtol
        As in :func:`creep`: the relative accuracy wanted (default 1e-3), or the
        expert's step tolerance instead.
    times : array_like, optional
        Output times; default ``n_out`` times uniform in strain.
    scheme, snapshots, P0
        As in :func:`creep`.
    sigma_c, G0, tau : float, default 1
        The model's units, as in :func:`creep`.
    n_out : int, default 1000
        The number of default output times.
    estimate_error : bool, default True
        As in :func:`creep`: the companion run and its error estimate.
    mesh_scale : float, optional
        As in :func:`creep`.
    **options
        Further options of :func:`hlcreep.run`: mesh keys, kernel keys and the
        cost budget (``max_cells``, ``max_steps``, ``max_wall``, ``threads``).

    Returns
    -------
    xarray.Dataset
        Over ``t``: ``sigma``, ``gamma`` (= gdot t), ``Gamma``, ``D``, ``mass``,
        ``s2``, ``K``, ``p_min``, and ``sigma_err_est`` with ``estimate_error``.

    Raises
    ------
    ValueError
        Bad input, naming the parameter, before any work.
    hlcreep.solver.BudgetError
        A run predicted or found to exceed its budget of cells, steps or time.

    See Also
    --------
    overshoot : the stress maximum and its strain.

    Examples
    --------
    >>> import hlcreep
    >>> su = hlcreep.startup(0.2, 0.26, 1e-2)
    >>> round(float(su.gamma[-1]), 6)
    5.0
    >>> round(float(hlcreep.overshoot(su)["sigma_o"]), 3)
    0.459
    """
    wall0 = _time.perf_counter()
    _check_scheme(scheme)
    _flags(estimate_error=estimate_error)
    gdot = check_finite("gdot", gdot, positive=True)
    if strain_end is not None and t_end is not None:
        raise ValueError("give at most one of strain_end and t_end")
    if t_end is None:
        strain_end = check_finite("strain_end", 5.0 if strain_end is None else strain_end,
                                  positive=True)
        t_end = strain_end / gdot
    model = HLModel(alpha, sigma_c=sigma_c, G0=G0, tau=tau)
    t_end = check_finite("t_end", t_end, positive=True)
    times = _check_times(times, t_end)
    attrs = dict(gdot=gdot, initial_condition="gaussian" if P0 is None else "user")
    if model.alpha_reduced < 0.5:
        from .stationary import stationary_state, yield_stress

        attrs["sigma_y"] = yield_stress(model.alpha, sigma_c=model.sigma_c)
        attrs["sigma_steady"] = stationary_state(model.alpha_reduced,
                                                 gdot / model.rate_unit)["sigma"] * model.sigma_c
    initial, s_d = _quenched(s_d, P0, 0.0)
    attrs["s_d"] = s_d
    if scheme == "paper":
        if mesh_scale is not None:
            raise ValueError("mesh_scale applies to scheme='fv' only (the paper scheme takes N, dt)")
        if times is None:
            times = np.linspace(0.0, t_end, n_out + 1)[1:]
        func = initial.func if isinstance(initial, Density) else initial.density
        return _paper_preset(model, func, "startup", t_end, times, attrs, options | {"tol": tol},
                             wall0, rtol=rtol, gdot=gdot / model.rate_unit)
    if isinstance(initial, Density):
        # start-up takes P0 as given (no shift of its mean)
        initial = Density(initial.func, width=initial.width)
    attrs["limiter"] = str(options.get("limiter", _run.RATE_LIMITER))
    plan = _run.prepare(alpha, initial, [Rate(gdot, t=t_end)], tol=tol, rtol=rtol, times=times,
                        snapshots=snapshots, sigma_c=sigma_c, G0=G0, tau=tau,
                        mesh_scale=mesh_scale, n_out=n_out, **options)
    return _run.finish(plan, estimate_error=estimate_error, wall0=wall0, attrs=attrs,
                       protocol="startup", drop=("dlngdot_dlnt", "stage"))


def first_activation(alpha, s_d=None, *, dsigma=None, sigma_ext=None, t_end=None, tol=None,
                     rtol=None, times=None, P0=None, sigma_c=1.0, G0=1.0, tau=1.0, per_decade=50,
                     mesh_scale=None, scheme="fv", **options):
    """Creep with the first-activation split (paper Eqs. 4–5) beside the full solution.

    P = P_q + P_a: P_q, the sites never activated, obeys Eq. 4 (advection with
    gdot_q and diffusion with D_q, both from P_q alone, and the sink, but no
    re-injection); P_a, the sites activated once, receives Gamma_q delta and never
    yields again, so it does not feed back.

    Parameters
    ----------
    alpha, s_d, dsigma, sigma_ext, t_end, tol, rtol, times, P0, per_decade, mesh_scale, scheme
        As in :func:`creep`.
    sigma_c, G0, tau : float, default 1
        The model's units, as in :func:`creep`.
    **options
        Further options of :func:`hlcreep.run`: mesh keys, kernel keys and the
        cost budget (``max_cells``, ``max_steps``, ``max_wall``, ``threads``).

    Returns
    -------
    xarray.Dataset
        Over ``t``: ``gdot`` (the full model), ``gdot_q``, ``Gamma``, ``Gamma_q``
        and ``mass_q`` (the fraction of sites never activated).

    See Also
    --------
    first_activation_features : when gdot_q stops tracking gdot.

    Examples
    --------
    >>> import hlcreep
    >>> fa = hlcreep.first_activation(0.3, 0.28, dsigma=0.2)
    >>> bool(abs(float(fa.gdot_q[0]) / float(fa.gdot[0]) - 1) < 1e-3)   # at first, all sites are unactivated
    True
    """
    wall0 = _time.perf_counter()
    _check_scheme(scheme, ("fv",), "first_activation is implemented for scheme='fv' only: the "
                  "paper's explicit scheme has no split into never-activated and activated sites "
                  "(P_q, P_a); run it with scheme='fv'")
    full = creep(alpha, s_d, dsigma=dsigma, sigma_ext=sigma_ext, t_end=t_end, tol=tol, rtol=rtol,
                 times=times, P0=P0, sigma_c=sigma_c, G0=G0, tau=tau, per_decade=per_decade,
                 stop_on_steady=False, estimate_error=False, mesh_scale=mesh_scale, **options)
    sig = full.attrs["sigma_ext"]
    initial, _ = _quenched(s_d, P0, sig)
    # P_q always dies out (gdot_q -> 0); the run stops once its activity is negligible
    # P_q on the full run's numerics (its mesh scale and step tolerance)
    plan = _run.prepare(alpha, initial, [Stress(sig, full.attrs["t_final"], until="arrest")],
                        rtol=full.attrs["rtol"], times=full.t.values, sigma_c=sigma_c, G0=G0,
                        tau=tau, mesh_scale=full.attrs["mesh_scale"], reinject=False, **options)
    q = _run.finish(plan, estimate_error=False, wall0=wall0, protocol="first_activation_q")
    out = xr.Dataset({
        "gdot": full.gdot, "Gamma": full.Gamma,
        "gdot_q": q.gdot.reindex(t=full.t), "Gamma_q": q.Gamma.reindex(t=full.t),
        "mass_q": q.mass.reindex(t=full.t),
    })
    out.attrs.update(full.attrs)
    out.attrs.update(protocol="first_activation", stop_reason_q=q.attrs["stop_reason"],
                     n_steps_q=q.attrs["n_steps"], wall_time=_time.perf_counter() - wall0)
    from .results import annotate

    for name in ("gdot_q", "Gamma_q", "mass_q"):
        out[name].attrs = {}
    return annotate(out)


# ----------------------------------------------------------------------------- histories
def relaxation(alpha, s_d, gdot, strain, t_relax, *, tol=None, rtol=None, sigma_c=1.0, G0=1.0, tau=1.0,
               estimate_error=True, **kwargs):
    """Stress relaxation: start-up to a strain, then rest at fixed strain.

    For alpha < 1/2 the stress relaxes to a residual plateau while the plastic
    activity dies out; for alpha > 1/2 it relaxes to zero.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    s_d : float
        The width of the quenched Gaussian (units of ``sigma_c``).
    gdot : float
        The rate of the start-up (units of ``1/tau``).
    strain : float
        The strain of the start-up.
    t_relax : float
        The duration of the rest (units of ``tau``).
    tol, rtol
        As in :func:`creep`: the relative accuracy wanted (default 1e-3), or the
        expert's step tolerance instead.
    sigma_c, G0, tau : float, default 1
        The model's units, as in :func:`creep`.
    estimate_error : bool, default True
        As in :func:`creep`: the companion run and its error estimate.
    **kwargs
        Further options of :func:`hlcreep.run`.

    Returns
    -------
    xarray.Dataset
        The run over ``t`` (``stage`` 0: the start-up, 1: the rest), with the
        attributes ``sigma_start`` (the stress at the start of the rest) and
        ``sigma_residual`` (at its end).

    Examples
    --------
    >>> import hlcreep
    >>> r = hlcreep.relaxation(0.3, 0.26, 0.1, 2.0, 1e3)
    >>> round(r.attrs["sigma_start"], 3), round(r.attrs["sigma_residual"], 3)
    (0.387, 0.148)
    """
    ds = _run.run(alpha, Gaussian(s_d), [Rate(gdot, strain=strain), Rest(t_relax)], tol=tol, rtol=rtol,
                  sigma_c=sigma_c, G0=G0, tau=tau, estimate_error=estimate_error, **kwargs)
    rest = ds.stage == 1
    ds.attrs.update(protocol="relaxation", s_d=float(s_d), gdot=float(gdot),
                    strain=float(strain), t_relax=float(t_relax),
                    sigma_start=float(ds.sigma.where(rest, drop=True)[0]) if rest.any() else math.nan,
                    sigma_residual=float(ds.sigma[-1]))
    return ds


def recovery(alpha, s_d, sigma, t_load, t_recover, *, tol=None, rtol=None, sigma_c=1.0, G0=1.0, tau=1.0,
             estimate_error=True, **kwargs):
    """Creep recovery: a stress applied to the quenched state for a time, then removed.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    s_d : float
        The width of the quenched Gaussian, centred at 0 (units of ``sigma_c``).
    sigma : float
        The applied stress (units of ``sigma_c``).
    t_load : float
        The loading time (units of ``tau``).
    t_recover : float
        The time after the release (units of ``tau``).
    tol, rtol
        As in :func:`creep`: the relative accuracy wanted (default 1e-3), or the
        expert's step tolerance instead.
    sigma_c, G0, tau : float, default 1
        The model's units, as in :func:`creep`.
    estimate_error : bool, default True
        As in :func:`creep`: the companion run and its error estimate.
    **kwargs
        Further options of :func:`hlcreep.run`.

    Returns
    -------
    xarray.Dataset
        The run over ``t``; ``gamma`` is the total strain, elastic jumps included
        (+sigma/G0 at the load, -sigma/G0 at the release). Attributes
        ``gamma_load`` (the strain at the end of the loading), ``gamma_final`` and
        ``gamma_recovered = gamma_load - gamma_final``.

    Examples
    --------
    >>> import hlcreep
    >>> rc = hlcreep.recovery(0.3, 0.28, 0.4, 50.0, 200.0)
    >>> round(rc.attrs["gamma_load"], 2), round(rc.attrs["gamma_recovered"], 2)
    (4.56, 0.39)
    """
    ds = _run.run(alpha, Gaussian(s_d), [Stress(sigma, t_load), Stress(0.0, t_recover)],
                  tol=tol, rtol=rtol, sigma_c=sigma_c, G0=G0, tau=tau, estimate_error=estimate_error,
                  **kwargs)
    load = ds.gamma.where(ds.stage == 0, drop=True)
    g_load = float(load[-1]) if load.size else math.nan
    ds.attrs.update(protocol="recovery", s_d=float(s_d), sigma=float(sigma),
                    t_load=float(t_load), t_recover=float(t_recover), gamma_load=g_load,
                    gamma_recovered=g_load - float(ds.attrs["gamma_final"]))
    return ds


def aged_creep(alpha, sigma, *, gdot_pre, t_pre=None, t_w, s_d=None, t_creep=None,
               tol=None, rtol=None, sigma_c=1.0, G0=1.0, tau=1.0, until=("steady", "arrest"),
               estimate_error=True, **kwargs):
    """Creep after aging: steady pre-shear, rest for a waiting time, then a constant stress.

    The paper's ``s_d`` is a stand-in for such a history.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    sigma : float
        The creep stress (units of ``sigma_c``).
    gdot_pre : float
        The pre-shear rate: the run starts from the exact stationary state at
        this rate.
    t_pre : float, optional
        If given, the pre-shear is instead a start-up of this length from the
        Gaussian of width ``s_d``.
    t_w : float
        The waiting time at rest, at fixed strain (units of ``tau``).
    s_d : float, optional
        The Gaussian's width, with ``t_pre``.
    t_creep : float, optional
        The longest creep (default 1e4 tau).
    tol, rtol
        As in :func:`creep`: the relative accuracy wanted (default 1e-3), or the
        expert's step tolerance instead.
    sigma_c, G0, tau : float, default 1
        The model's units, as in :func:`creep`.
    until : sequence of str, default ("steady", "arrest")
        The events that end the creep stage.
    estimate_error : bool, default True
        As in :func:`creep`: the companion run and its error estimate.
    **kwargs
        Further options of :func:`hlcreep.run`.

    Returns
    -------
    xarray.Dataset
        The run over ``t``, its last ``stage`` the creep; attributes
        ``sigma_residual`` (the stress left after the rest) and
        ``t_creep_start``.

    Examples
    --------
    >>> import hlcreep
    >>> ac = hlcreep.aged_creep(0.3, 0.35, gdot_pre=0.1, t_w=10.0)
    >>> round(ac.attrs["sigma_residual"], 3), ac.attrs["stage_ends"]
    (0.168, '["t_end", "steady"]')
    """
    from .initial import Stationary

    if t_creep is None:
        t_creep = T_END_TAU * check_finite("tau", tau, positive=True)
    if t_pre is None:
        initial, stages = Stationary(gdot_pre), []
    else:
        if s_d is None:
            raise ValueError("s_d is required with t_pre (the pre-shear starts from a Gaussian)")
        initial, stages = Gaussian(s_d), [Rate(gdot_pre, t=t_pre)]
    stages += [Rest(t_w), Stress(sigma, t_creep, until=until)]
    ds = _run.run(alpha, initial, stages, tol=tol, rtol=rtol, sigma_c=sigma_c, G0=G0, tau=tau,
                  estimate_error=estimate_error, **kwargs)
    k_rest = len(stages) - 2
    rest = ds.sigma.where(ds.stage == k_rest, drop=True)
    ds.attrs.update(protocol="aged_creep", sigma_ext=float(sigma), gdot_pre=float(gdot_pre),
                    t_pre=math.nan if t_pre is None else float(t_pre), t_w=float(t_w),
                    s_d=math.nan if s_d is None else float(s_d),
                    sigma_residual=float(rest[-1]) if rest.size else math.nan,
                    t_creep_start=float(ds.attrs["stage_start_times"][-1]))
    return ds


def oscillatory(alpha, initial, *, gamma0=None, sigma0=None, omega, cycles, mean=0.0,
                tol=None, rtol=None, sigma_c=1.0, G0=1.0, tau=1.0, points_per_cycle=None,
                estimate_error=True, **kwargs):
    """Oscillatory shear from an initial state, under strain or stress control.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    initial : initial state
        As in :func:`hlcreep.run`, e.g. ``hlcreep.Gaussian(0.26)`` or
        ``hlcreep.Stationary(0.0)``.
    gamma0 : float
        Strain control: gamma = gamma0 sin(omega t).
    sigma0 : float
        Stress control instead: sigma = mean + sigma0 sin(omega t).
    omega : float
        The angular frequency (units of ``1/tau``).
    cycles : float
        The number of cycles.
    mean : float, default 0
        The mean stress under stress control.
    tol, rtol
        As in :func:`creep`: the relative accuracy wanted (default 1e-3), or the
        expert's step tolerance instead.
    sigma_c, G0, tau : float, default 1
        The model's units, as in :func:`creep`.
    points_per_cycle : int, optional
        Outputs per cycle (default 64).
    estimate_error : bool, default True
        As in :func:`creep`: the companion run and its error estimate.
    **kwargs
        Further options of :func:`hlcreep.run`.

    Returns
    -------
    xarray.Dataset
        The run over ``t`` and, over a ``cycle`` dimension, the first-harmonic
        moduli ``G_storage`` (G') and ``G_loss`` (G'') of each cycle and the
        third-harmonic ratio ``I3_I1`` (:func:`cycle_moduli`).

    Examples
    --------
    >>> import hlcreep
    >>> osc = hlcreep.oscillatory(0.3, hlcreep.Gaussian(0.26), gamma0=1.0, omega=1.0, cycles=4)
    >>> osc.G_storage.values.round(3), osc.G_loss.values.round(3)
    (array([0.846, 0.708, 0.707, 0.707]), array([0.392, 0.519, 0.52 , 0.52 ]))
    """
    from .analysis.oscillation import cycle_moduli

    if (gamma0 is None) == (sigma0 is None):
        raise ValueError("give exactly one of gamma0 (strain control) and sigma0 (stress control)")
    stage = (OscillatoryStrain(gamma0, omega, cycles) if gamma0 is not None
             else OscillatoryStress(sigma0, omega, cycles, mean))
    ds = _run.run(alpha, initial, [stage], tol=tol, rtol=rtol, sigma_c=sigma_c, G0=G0, tau=tau,
                  points_per_cycle=points_per_cycle, estimate_error=estimate_error, **kwargs)
    moduli = cycle_moduli(ds, control="strain" if gamma0 is not None else "stress", omega=omega)
    out = xr.merge([ds, moduli], combine_attrs="override")
    out.attrs.update(moduli.attrs)
    out.attrs.update(protocol="oscillatory", omega=float(omega), cycles=float(cycles),
                     control="strain" if gamma0 is not None else "stress",
                     amplitude=float(gamma0 if gamma0 is not None else sigma0))
    return out


# ----------------------------------------------------------------------------- helpers
def _paper_preset(model, func, protocol, t_end, times, attrs, options, wall0, *, rtol, gdot=None,
                  shift=0.0):
    from .paper_scheme import paper_dataset
    from .solver import check_rtol

    if options.pop("tol", None) is not None:
        raise ValueError("tol applies to scheme='fv' only (the paper scheme takes N, dt)")

    check_rtol(rtol)  # validated like the default solver's, unused by the explicit scheme
    return paper_dataset(model, func, protocol, gdot=gdot, shift=shift, t_end=t_end, times=times,
                         attrs=attrs, options=options, wall0=wall0)
