"""Public fit functions: data in (Dataset or file), result Dataset out."""

from __future__ import annotations

import os

from ..curves import curves_from_dataset, read_curves
from . import start as _start
from .evaluate import Evaluator
from .noise import resolve as resolve_noise
from .parameters import KIND_PARAMS, resolve
from .problems import CreepProblem, FlowCurveProblem, StartupProblem
from .result import build
from .solve import Fitter

def _load(data, kind):
    if isinstance(data, (str, os.PathLike)):
        return read_curves(data, kind=kind)
    if data.attrs.get("kind", kind) != kind:
        raise ValueError(f"data are {data.attrs['kind']!r} curves, not {kind!r}")
    return curves_from_dataset(data, kind)


def _observables(data, kind, observable):
    obs = (observable,) if isinstance(observable, str) else tuple(observable)
    allowed = ("gdot", "gamma") if kind == "creep" else ("sigma",)
    if not obs:
        raise ValueError("observable: give at least one")
    for o in obs:
        if o not in allowed:
            raise ValueError(f"observable {o!r} is not one of {', '.join(allowed)} for a "
                             f"{kind.replace('_', ' ')} fit")
        if o not in data:
            raise ValueError(f"observable {o!r}: the data have no column {o!r} "
                             f"(have: {', '.join(map(str, data.data_vars))})")
    return obs


def _check_points(problem, free):
    for o, n in problem.n_points.items():
        if n == 0:
            raise ValueError(f"column {o!r} has no finite points")
    total = problem.Y.size
    if total <= len(free):
        cols = " + ".join(f"{o!r}" for o in problem.n_points)
        raise ValueError(f"column {cols} has {total} points, not more than the {len(free)} free "
                         f"parameters ({', '.join(free)}); fix some parameters or add data")


def _fit(kind, data, *, free, fixed, x0, observable, tol, noise, n_starts, max_nfev,
         noise_model=None, compare=False, profile=False, **kw):
    import time

    t0 = time.perf_counter()
    data = _load(data, kind)
    obs = _observables(data, kind, observable)
    free, fixed, x0 = resolve(kind, free, fixed, x0)
    specs = resolve_noise(kind, obs, noise_model, noise)
    log_space = {o: sp.log_space for o, sp in specs.items()}
    if tol is not None:
        tol = float(tol)
        if not 1e-10 <= tol <= 1e-2:
            raise ValueError(f"tol must lie in [1e-10, 1e-2], got {tol!r}")
    ev = Evaluator()
    if kind == "creep":
        pb = CreepProblem(data, obs, free, fixed, elastic_step=kw.get("elastic_step", True), evaluator=ev,
                          log_space=log_space)
        cands = _start.creep_candidates
    elif kind == "startup":
        pb = StartupProblem(data, obs, free, fixed, evaluator=ev, log_space=log_space)
        cands = _start.startup_candidates
    else:
        pb = FlowCurveProblem(data, obs, free, fixed, evaluator=ev, log_space=log_space)
        cands = _start.flow_curve_candidates
    _check_points(pb, free)
    starts = cands(pb, fixed, x0, ev, n_best=n_starts)
    if x0 and len(x0) == len(free):
        # a complete x0 is the first start; the read-off candidates are the restarts
        starts = [dict(fixed) | dict(x0)] + starts
    unique = []
    for p in starts:
        if not any(all(abs(p[n] - q[n]) <= 1e-12 * abs(q[n]) for n in free) for q in unique):
            unique.append(p)
    starts = unique[:max(n_starts, 1)]
    if not starts:
        raise ValueError("no starting values could be read off the data; give x0=")
    # the bounds of the scales: four decades either side of the first start
    scales = {n: starts[0][n] for n in free if n != "alpha"}
    fitter = Fitter(pb, noise=specs, tol=tol, scales=scales, max_nfev=max_nfev)
    fitter.run(starts)
    fitter.wall_time = time.perf_counter() - t0
    stats = fitter.statistics()
    extra = {"elastic_step": int(kw.get("elastic_step", True))} if kind == "creep" else {}
    if kind == "creep" and "gamma" in obs:
        extra["gamma_definition"] = (
            "strain since the stress step: int_0^t gdot dt" + (
                " + sigma_ext/G0 (the elastic step)" if kw.get("elastic_step", True) else ""))
    ds = build(fitter, kind, data, obs, stats, starts, extra)
    if profile:
        from .profile import attach_profiles

        attach_profiles(ds, fitter, stats, None if profile is True else profile)
    if compare:
        from .compare import attach_comparison

        attach_comparison(ds, [(kind, data)], fitter, stats, "sigma" if kind == "flow_curve" else None)
    ds.attrs["wall_time"] = float(time.perf_counter() - t0)
    return ds


def fit_creep(data, *, free=KIND_PARAMS["creep"], fixed=None, x0=None, observable="gdot",
              tol=None, noise=None, noise_model=None, elastic_step=True, n_starts=3, max_nfev=None,
              profile=False):
    """Fit HL creep curves: gdot(t) and/or gamma(t) measured at imposed stresses.

    Parameters
    ----------
    data : Dataset from :func:`hlcreep.read_curves` (kind ``"creep"``) or a file path
        ``gdot`` / ``gamma`` over ``(sigma_ext, t)``, in physical units; ``sigma_ext``
        is the absolute imposed stress (creep below the static yield stress
        arrests: such curves are fitted like any other).
    free : names among alpha, s_d, sigma_c, G0, tau (default: all five)
    fixed : {name: value} for every parameter that is not free (user units)
    x0 : {name: value} starting values (the rest are read off the data)
    observable : ``"gdot"``, ``"gamma"`` or both, e.g. ``("gdot", "gamma")``
    tol : requested relative accuracy of the model runs; None (default) picks it
        so that the numerical error shifts no parameter by more than 0.1
        standard errors (:mod:`hlcreep.fitting.solve`)
    noise_model : ``"relative"`` (default), ``"absolute"``, ``"mixed"`` or
        {obs: model} (:mod:`hlcreep.fitting.noise` gives the residual of each)
    noise : noise level(s): a number (s_rel for a relative model, s_abs in data
        units for an absolute one), ``(s_rel, s_abs)`` for a mixed one, or
        {obs: level}; None: estimated from the residuals and the covariance
        scaled to them
    elastic_step : whether measured gamma includes the elastic step sigma_ext/G0
        at t = 0+ (the model's shift of P0 by sigma_ext)
    n_starts : number of restarts (best candidate starts)
    profile : False (default), True or a tuple of names: profile-likelihood
        intervals ``<name>_lo``, ``<name>_hi`` (:mod:`hlcreep.fitting.profile`;
        True: the parameters that are strongly correlated or not identifiable).
        Every profile point is a refit, i.e. tens of fits.

    Returns
    -------
    xarray.Dataset with the parameters (``alpha`` dimensionless = alpha/sigma_c^2,
    ``s_d``, ``sigma_c``, ``G0`` in stress units, ``tau`` in time units), their
    standard errors ``<name>_err``, ``s_d_rel`` = s_d/sigma_c, ``identifiable``,
    ``correlation`` and ``correlation_scaled`` over ``param``, the data, fitted
    curves and residuals (``gdot_fit``, ``gdot_residual`` = ln(data/fit)),
    ``chi2_red``, ``noise_gdot``, and attrs ``success``, ``message``,
    ``n_evaluations`` (solver runs), ``wall_time``, ``solver_tolerance``, ...
    """
    return _fit("creep", data, free=free, fixed=fixed, x0=x0, observable=observable, tol=tol,
                noise=noise, noise_model=noise_model, n_starts=n_starts, max_nfev=max_nfev,
                elastic_step=elastic_step, profile=profile)


def fit_startup(data, *, free=KIND_PARAMS["startup"], fixed=None, x0=None, observable="sigma",
                tol=None, noise=None, noise_model=None, n_starts=3, max_nfev=None, profile=False):
    """Fit HL start-up curves: sigma(t) measured at imposed shear rates.

    Same conventions as :func:`fit_creep`.  The default noise model of the stress
    is ``"mixed"`` (a relative part and an absolute floor, both estimated unless
    ``noise=(s_rel, s_abs)``): a start-up's stress rises from zero, where a
    purely relative model would weigh the first points without limit.  The model
    starts from the Gaussian of width s_d centred at zero stress (no pre-stress).

    Parameters
    ----------
    data : xarray.Dataset or str
        Start-up curves from :func:`hlcreep.read_curves` (``kind="startup"``):
        ``sigma`` over ``t`` at each imposed ``gdot``, physical units.
    free, fixed, x0, observable, tol, noise, noise_model, n_starts, max_nfev, profile
        As for :func:`fit_creep`; ``observable`` is ``"sigma"``.

    Returns
    -------
    xarray.Dataset
        The fit: each parameter with ``_err``, their correlation, ``identifiable``,
        the fitted curves and residuals per curve, ``chi2_red`` and the noise model
        in the attributes.

    Raises
    ------
    ValueError
        Data without the variables of a start-up, or bad options (named).
    """
    return _fit("startup", data, free=free, fixed=fixed, x0=x0, observable=observable, tol=tol,
                noise=noise, noise_model=noise_model, n_starts=n_starts, max_nfev=max_nfev,
                profile=profile)


def fit_flow_curve(data, *, free=KIND_PARAMS["flow_curve"], fixed=None, x0=None,
                   observable="sigma", tol=None, noise=None, noise_model=None, n_starts=3,
                   max_nfev=None, compare=True, profile=True):
    """Fit the exact HL flow curve sigma(gdot) to steady stresses.

    The default noise model of the stress is ``"relative"`` (residual
    ln(sigma_data/sigma_fit)): over decades of rate a rheometer's stress errors
    are a fraction of the stress, and absolute residuals let the high stresses
    decide the fit (the yield stress, at the low rates, then comes out low).
    By default the result carries profile-likelihood intervals for the strongly
    correlated parameters (``profile=True``, cheap here: the flow curve is exact)
    and the Herschel–Bulkley comparison (``compare=True``).

    Parameters
    ----------
    data : xarray.Dataset or str
        A flow curve from :func:`hlcreep.read_curves` (``kind="flow_curve"``):
        ``sigma`` over ``gdot``, physical units.
    free, fixed, x0, observable, tol, noise, noise_model, n_starts, max_nfev
        As for :func:`fit_creep`; ``observable`` is ``"sigma"``.
    compare : bool
        Fit Herschel–Bulkley to the same points in the same noise model and report
        both fits' information criteria (``aic``, ``bic``, ``delta_aic``).
    profile : bool
        Profile-likelihood intervals (``<name>_lo``, ``<name>_hi``) where the
        covariance misleads (strong correlation, poor identifiability).

    Returns
    -------
    xarray.Dataset
        The fit as :func:`fit_creep`'s, with the derived ``sigma_y`` and ``G0_tau``.

    Raises
    ------
    ValueError
        Data without ``sigma`` over ``gdot``, negative stresses, or bad options.

    Examples
    --------
    >>> import numpy as np, hlcreep
    >>> from hlcreep.fitting.synthetic import synthetic_flow_curve
    >>> data = synthetic_flow_curve(dict(alpha=0.3, sigma_c=100.0, G0_tau=50.0),
    ...                             np.geomspace(1e-3, 1e2, 26), noise=0.03, relative=True, seed=1)
    >>> fit = hlcreep.fit_flow_curve(data)                        # relative noise
    >>> truth = 100.0 * hlcreep.yield_stress(0.3)                 # 22.04 Pa
    >>> bool(abs(float(fit.sigma_y) - truth) < 2 * float(fit.sigma_y_err))
    True
    >>> bool(float(fit.alpha_lo) < 0.3 < float(fit.alpha_hi))     # profile interval
    True
    >>> bool(float(fit.delta_aic) < -2)                           # HL beats Herschel-Bulkley
    True
    >>> mixed = hlcreep.fit_flow_curve(data, noise_model="mixed", noise=(0.03, 0.5))
    >>> mixed.attrs["noise_model"].split(":")[1].split("(")[0].strip()
    'mixed'

    A flow curve determines alpha, sigma_c and the product ``G0_tau`` only: the
    steady state does not depend on s_d, and G0 and tau enter only as G0 tau
    gdot / sigma_c.  Fix G0 (or tau) to have the other reported from G0_tau.
    ``tol`` is accepted for symmetry and unused (the stationary solution is exact)."""
    return _fit("flow_curve", data, free=free, fixed=fixed, x0=x0, observable=observable,
                tol=tol, noise=noise, noise_model=noise_model, n_starts=n_starts, max_nfev=max_nfev,
                compare=compare, profile=profile)


def fit(data, *, free=None, fixed=None, x0=None, per_dataset=(), observable=None, tol=None,
        noise=None, noise_model=None, elastic_step=True, n_starts=3, max_nfev=None, compare=True,
        profile=False):
    """Fit several data sets of one sample together: creep, start-up and flow curves.

    alpha, sigma_c, G0 and tau are shared by all data sets; s_d (the initial
    width, i.e. the preparation's age) is shared or, with ``per_dataset=("s_d",)``,
    one per creep or start-up data set (``s_d_<i>``, i its place in ``data``).

    Parameters
    ----------
    data : list of Datasets (from :func:`hlcreep.read_curves` or built by hand in
        its layout) or file paths; a single Dataset or path is a list of one.
        The kind is ``attrs["kind"]`` where given, else read off the variables and
        dims (creep: gdot and/or gamma over (sigma_ext, t); start-up: sigma over
        (gdot, t); flow curve: sigma over (gdot,)).  Files are read as
        :func:`hlcreep.read_curves` does, the kind guessed from their columns.
        All data sets must share their stress and time units.
    free : names among the global parameters (default: all): alpha, s_d (or
        s_d_0, s_d_1, ...), sigma_c, G0, tau; only flow curves: alpha, sigma_c, G0_tau
    fixed, x0 : {name: value} in user units
    per_dataset : ``()`` or ``("s_d",)``
    observable : creep observables (``"gdot"``, ``"gamma"`` or both); default
        gdot where measured, else gamma
    tol : model-run accuracy (None: automatic, :mod:`hlcreep.fitting.solve`)
    noise_model : None (per kind defaults: creep relative, flow curve relative,
        start-up mixed), a model for every observable, ``{observable: model}``, or
        a list with one such entry per data set
    noise : levels as in :func:`fit_creep` (a number, a tuple ``(s_rel, s_abs)``
        for mixed, a dict per observable) or a *list* with one entry per data set;
        None: estimated
    elastic_step : creep strains include the elastic step sigma_ext/G0
    n_starts : restarts
    compare : add the Herschel–Bulkley comparison of the steady data
        (:func:`hlcreep.fitting.compare.compare_steady`) when there are at least
        five steady points
    profile : False (default), True (profile-likelihood intervals ``<name>_lo``,
        ``<name>_hi`` for the parameters whose linearised errors may mislead:
        strongly correlated or not identifiable; :mod:`hlcreep.fitting.profile`),
        or a tuple of names.  Each profile point is a refit: costly for creep.

    Returns
    -------
    xarray.Dataset
        The layout of :func:`fit_creep` for the parameters (``<name>``,
        ``<name>_err``, ``identifiable``, ``correlation``, ``correlation_scaled``
        over ``param``; ``s_d_rel`` per width; the derived ``sigma_y`` and
        ``G0_tau``), ``chi2_red``, and per data set i, with the prefix ``d<i>_`` on
        its variables and dims: the data, ``_fit``, ``_residual``,
        ``_residual_normalised`` and noise levels.  ``attrs["datasets"]`` lists the
        data sets (kind, source, prefix); ``attrs["noise_model"]`` gives each
        group's model and residual definition.  With ``compare``: the ``steady_*``
        variables and the information criteria (``aic_hl``, ``aic_hb``, ...).

    Raises
    ------
    ValueError
        naming the data set (and the parameter or observable) for data of an
        unknown kind or layout, mismatched units, unknown parameters, noise
        entries that do not fit, or too few points.

    Examples
    --------
    >>> import numpy as np, hlcreep
    >>> from hlcreep.fitting.synthetic import synthetic_creep, synthetic_flow_curve
    >>> truth = dict(alpha=0.3, s_d=33.6, sigma_c=120.0, G0=1500.0, tau=0.8)
    >>> creep = synthetic_creep(truth, [44, 50, 56], np.geomspace(8e-3, 400, 60), noise=0.03, seed=1)
    >>> flow = synthetic_flow_curve(truth, np.geomspace(1e-3, 1e2, 26), noise=0.02, seed=2,
    ...                             relative=True)
    >>> res = hlcreep.fit([creep[["gdot"]], flow])          # about 5 s
    >>> print(hlcreep.fitting.summary(res))  # doctest: +ELLIPSIS
    alpha    = 0.30... +- 0.0015
    ...
    >>> all(abs(float(res[k]) - v) < 3 * float(res[k + "_err"]) for k, v in truth.items())
    True
    >>> bool(float(res.delta_aic) < -2)  # AIC(HL) - AIC(Herschel-Bulkley), steady points
    True

    Two preparations of one sample, each its own s_d, from files::

        hlcreep.fit(["young.csv", "aged.csv", "flow.txt"], per_dataset=("s_d",))
    """
    from .joint import run_joint

    return run_joint(data, free=free, fixed=fixed, x0=x0, per_dataset=per_dataset,
                     observable=observable, tol=tol, noise=noise, noise_model=noise_model,
                     elastic_step=elastic_step, n_starts=n_starts, max_nfev=max_nfev,
                     compare=compare, profile=profile)


__all__ = ["fit", "fit_creep", "fit_startup", "fit_flow_curve"]
