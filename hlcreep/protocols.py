"""Rheological protocols: creep (imposed stress), start-up (imposed rate) and the
first-activation split, each returning an annotated xarray Dataset.

The public functions validate their input, choose the mesh, run the compiled
solver (:mod:`hlcreep.solver`, or the paper's explicit scheme with
``scheme="paper"``) and convert the dimensionless kernel output to user units.
"""

import math
import warnings

import numpy as np
import xarray as xr

from . import solver as _solver
from .initial import cell_averages, gaussian, gaussian_tails
from .kernels import fv
from .model import HLModel, check_finite
from .results import annotate

_SCHEMES = ("fv", "paper")
_MESH_KEYS = ("L", "h_min", "ratio", "h_in", "h_out", "h_zero", "near", "h_far")
_FV_KEYS = ("atol", "h0", "max_steps", "steady_tol", "steady_slope", "steady_hold", "gamma_floor",
            "wall_tol", "upwind_pe", "limiter", "gamma_atol", "pos_tol")
_PAPER_KEYS = ("N", "dt", "L", "xi1", "xi2")


# ----------------------------------------------------------------------------- validation
def _check_times(times, t_end):
    if times is None:
        return None
    t = np.asarray(times, dtype=np.float64).ravel()
    if t.size == 0:
        raise ValueError("times must not be empty")
    if not np.all(np.isfinite(t)):
        raise ValueError("times must be finite (NaN or inf given)")
    if np.any(t < 0) or np.any(t > t_end * (1 + 1e-12)):
        raise ValueError(f"times must lie in [0, t_end = {t_end:g}]")
    return np.unique(np.minimum(t, t_end))


def _split_options(options, scheme):
    allowed = set(_MESH_KEYS + _FV_KEYS) if scheme == "fv" else set(_PAPER_KEYS)
    unknown = set(options) - allowed
    if unknown:
        raise ValueError(f"unknown option(s) for scheme={scheme!r}: {sorted(unknown)}; "
                         f"allowed: {sorted(allowed)}")
    mesh = {k: options[k] for k in _MESH_KEYS if k in options}
    rest = {k: options[k] for k in options if k not in _MESH_KEYS}
    return mesh, rest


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


def _initial_density(s_d, P0):
    if P0 is None:
        if s_d is None:
            raise ValueError("s_d is required unless an initial density P0 is given")
        return gaussian(check_finite("s_d", s_d, positive=True)), float(s_d)
    if s_d is not None:
        check_finite("s_d", s_d, positive=True)
    return P0, (float(s_d) if s_d is not None else math.nan)


def _initial_rates(density, shift, s_scale, sigma_c=1.0):
    """(g0, Gamma0) of the initial state, dimensionless, by quadrature of the density.

    Used only to size the domain (the largest rate and diffusion to expect)."""
    if not callable(density):
        return 0.0, 1.0
    if hasattr(density, "s_d") and hasattr(density, "center"):  # the default Gaussian
        return gaussian_tails(shift + density.center / sigma_c, density.s_d / sigma_c)
    lo, hi = min(-1.0, shift) - 14 * s_scale - 1.0, max(1.0, shift) + 14 * s_scale + 1.0
    s = np.linspace(lo, hi, 8001)
    p = np.asarray(density((s - shift) * sigma_c), dtype=np.float64)
    p = np.where(np.isfinite(p), p, 0.0)
    out = np.abs(s) > 1.0
    mass = np.trapezoid(p, s)
    if not mass > 0:
        return 0.0, 1.0
    return (float(np.trapezoid(np.where(out, s * p, 0.0), s) / mass),
            float(np.trapezoid(np.where(out, p, 0.0), s) / mass))


def _domain_hints(model, density, shift, s_scale, g_steady, Gamma_steady):
    """g_max and D_max (dimensionless) for :func:`hlcreep.solver.default_grid`."""
    g0, G0_ = _initial_rates(density, shift, s_scale, model.sigma_c)
    return dict(g_max=max(abs(g0), abs(g_steady)), D_max=model.alpha_reduced * max(G0_, Gamma_steady))


def _creep_initial(grid, density, sigma_ext, sigma_c=1.0):
    """Cell averages of P0_int(s - sigma_ext) whose discrete mean is exactly sigma_ext.

    Midpoint moments of cell averages differ from the exact mean by O(h^2); the
    imposed stress must be exact, so the shift is corrected by a secant iteration.
    Arrays of cell averages are used as given (their mean defines sigma_ext).
    ``density`` and ``sigma_ext`` are in user units; the grid is in units of sigma_c.
    Returns (P, discrete mean in user units).
    """
    x, h = grid.x, grid.h
    if not callable(density):
        P = cell_averages(grid, density)
        return P, float(np.sum(h * x * P)) * sigma_c
    target = sigma_ext / sigma_c

    def mean_for(shift):
        P = cell_averages(grid, density, shift=shift, sigma_c=sigma_c)
        return P, float(np.sum(h * x * P))

    s0 = sigma_ext
    P0, m0 = mean_for(s0)
    if abs(m0 - target) < 1e-15:
        return P0, m0 * sigma_c
    s1 = s0 + (target - m0) * sigma_c
    P, m1 = mean_for(s1)
    for _ in range(6):
        if abs(m1 - target) < 1e-15 or m1 == m0:
            break
        # The mean is linear in P: the secant step taken on the cell averages
        # themselves, P + (target - m1) (P - P0) / (m1 - m0), has the target mean
        # exactly and unit mass; it is accepted when it keeps P >= 0 (it moves P
        # by ~1e-8 relative), else the shift is updated and P re-evaluated.
        P2 = P + ((target - m1) / (m1 - m0)) * (P - P0)
        if np.all(P2 >= 0.0):
            P = P2
            break
        s0, s1, m0, P0 = s1, s1 + (target - m1) * (s1 - s0) / (m1 - m0), m1, P
        P, m1 = mean_for(s1)
    mean = float(np.sum(h * x * P))
    if abs(mean - target) > 1e-9 * max(1.0, abs(target)):
        i = int(np.argmax(P))
        raise ValueError(
            f"the initial density cannot carry the mean stress {sigma_ext:g} on this mesh "
            f"(best {mean * sigma_c:.6g}): it is narrower than the cells where it sits "
            f"(h = {h[i] * sigma_c:.3g} at s = {x[i] * sigma_c:.3g}); pass a wider s_d or "
            "smaller h_in / h_out")
    return P, mean * sigma_c


# ----------------------------------------------------------------------------- datasets
_DIAG_VARS = {
    "gdot": fv.DIAG_GDOT,
    "gamma": fv.DIAG_GAMMA_STRAIN,
    "Gamma": fv.DIAG_GAMMA,
    "mass": fv.DIAG_MASS,
    "sigma": fv.DIAG_MEAN,
    "s2": fv.DIAG_S2,
    "K": fv.DIAG_K,
    "p_min": fv.DIAG_PMIN,
    "dlngdot_dlnt": fv.DIAG_DLNG,
}


#: relative negativity min(P)/max(P) beyond which a run warns (under-resolved fronts);
#: the stress test asks P >= -1e-12, so anything it would count as negative is reported
NEGATIVITY_WARN = 1.0e-12
#: advective-face limiter of start-up runs (imposed rate; creep keeps its central faces)
STARTUP_LIMITER = "vanleer"


def _dataset(raw, model, protocol, attrs, wall_time, extra=None):
    """Dimensionless kernel output -> Dataset in user units.

    ``extra``: ``(data_vars, attrs)`` to add (the error estimate); the Dataset
    is built in one go, since every later ``ds[name] = ...`` re-aligns it.
    """
    m = model
    p_min, p_max = _density_extremes(raw)
    negativity = min(0.0, p_min) / p_max
    if _negativity(raw) < -NEGATIVITY_WARN:  # relative, and at most 1e-12 absolute
        warnings.warn(
            f"{protocol} run: the density went negative (min P / max P = {negativity:.2e}); "
            "a front is under-resolved; refine the mesh (smaller rtol or h_in/h_min)",
            RuntimeWarning, stacklevel=3)
    t = raw.t * m.tau
    data = {name: ("t", raw.diag[:, col] * _diag_unit(m, name)) for name, col in _DIAG_VARS.items()}
    data["D"] = ("t", raw.diag[:, fv.DIAG_GAMMA] * m.alpha_reduced * m.sigma_c**2 / m.tau)
    if protocol != "creep":
        del data["dlngdot_dlnt"]
    coords = {"t": t}
    if raw.snaps.shape[0]:
        coords.update(t_snap=raw.snap_times * m.tau, s=raw.grid.x * m.sigma_c)
        data["P"] = (("t_snap", "s"), raw.snaps / m.sigma_c)
    extra_attrs = {}
    if extra is not None:
        data.update(extra[0])
        extra_attrs = extra[1]
    ds = xr.Dataset(data, coords=coords)
    g = raw.grid
    ds.attrs.update(model.attrs())
    ds.attrs.update(attrs)
    ds.attrs.update(
        protocol=protocol, scheme="fv", solver_version=_solver.SOLVER_VERSION,
        method="finite volumes (graded mesh, volume-weighted faces, exact theta and delta) + "
               "Rosenbrock23 (ode23s) with exact tridiagonal+rank-2 Jacobian, PI step control"
               + (f"; start-up: {attrs['limiter']}-limited advective faces where the cell Peclet "
                  "number exceeds ~1, frozen-weight Jacobian" if attrs.get("limiter", "none") != "none"
                  else ""),
        rtol=raw.rtol, atol=raw.atol, n_cells=g.n_cells, L=g.L * m.sigma_c,
        h_min=float(g.h.min()) * m.sigma_c, grid_ratio=g.ratio, h_in=g.h_in * m.sigma_c,
        h_out=g.h_out * m.sigma_c, stop_reason=raw.stop_reason, t_stop=raw.t_stop * m.tau,
        n_steps=raw.n_steps, n_rejected=raw.n_rejected,
        err_est=raw.err_est, err_est_description=(
            "max over accepted steps of the local error estimate in units of the tolerance "
            "(<= 1 by construction)"),
        wall_time=wall_time, kernel_time=raw.wall_time,
        negativity=negativity,
        mesh_refinements=getattr(raw, "refinements", 0), ell_min=getattr(raw, "ell_min", math.nan),
        ell_min_description=("thinnest absorbing layer beyond sigma_c met during the run, "
                             "(sqrt(gdot^2 + 4 D) + gdot)/2; the mesh keeps >= 4 cells of "
                             "width h_min across it"),
    )
    ds.attrs.update(extra_attrs)
    return annotate(ds)


def _diag_unit(m, name):
    """User unit of a kernel diagnostic (the kernel works in sigma_c = G0 = tau = 1)."""
    return {
        "gdot": m.rate_unit, "gamma": m.strain_unit, "Gamma": 1.0 / m.tau, "mass": 1.0,
        "sigma": m.sigma_c, "s2": m.sigma_c**2, "K": m.sigma_c**2, "p_min": 1.0 / m.sigma_c,
        "dlngdot_dlnt": 1.0,
    }[name]


#: between the run and its companion at 10x rtol the error falls by ~10 (error ~ rtol:
#: h^2 ~ rtol and the time error ~ rtol); dividing the difference by 3 assumes only a
#: factor 4, so the estimate errs on the safe side (it may overstate up to ~3x).
_COMPANION_FACTOR = 10.0
_COMPANION_DIVISOR = 3.0


def _companion(rtol, scale):
    """(rtol, snapshots, mesh scale, coarsening) of the error-estimate companion run:
    10x the tolerance and the main run's mesh (``scale``) with every width and
    ratio - 1 multiplied by sqrt(10) (:func:`hlcreep.solver.default_grid`,
    ``coarsen``), also the widths capped to resolve the initial Gaussian, so that
    all of the mesh error shows in the difference."""
    return min(0.1, _COMPANION_FACTOR * rtol), (), scale, math.sqrt(_COMPANION_FACTOR)


def _error_estimate(raw, raw_c, model, var, col):
    """Global error estimate from a companion run at ``_COMPANION_FACTOR`` x rtol.

    The step controller's ``err_est`` bounds the local time error only; the mesh
    error (the larger part) is invisible to it.  The companion run uses the mesh
    and time tolerance of ``rtol * 10``; ``|X - X_companion| / 3`` estimates the
    error of X (conservatively, see ``_COMPANION_DIVISOR``).
    Returns ``(data_vars, attrs)`` for :func:`_dataset`.
    """
    from .results import VARIABLES

    unit = _diag_unit(model, var)
    units = VARIABLES[var][0]
    t = raw.t
    tc = raw_c.t
    value = raw.diag[:, col] * unit
    comp = np.full(t.size, np.nan)
    idx = np.searchsorted(tc, t)
    ok = (idx < tc.size) & (np.abs(tc[np.minimum(idx, tc.size - 1)] - t) <= 1e-12 * np.maximum(t, 1))
    row = np.minimum(idx, tc.size - 1)
    comp[ok] = raw_c.diag[row[ok], col] * unit
    err = np.abs(value - comp) / _COMPANION_DIVISOR
    data = {
        f"{var}_companion": ("t", comp, dict(
            units=units,
            long_name=f"{var} of the companion run at {_COMPANION_FACTOR:g} x rtol (error estimate)")),
        f"{var}_err_est": ("t", err, dict(
            units=units,
            long_name=f"estimated absolute error of {var}: |{var} - {var}_companion| / "
                      f"{_COMPANION_DIVISOR:g}")),
    }
    if var == "gdot":
        data["dlngdot_dlnt_companion"] = ("t", np.where(ok, raw_c.diag[row, fv.DIAG_DLNG], np.nan), dict(
            units="1", long_name="d ln gdot / d ln t of the companion run (error estimate)"))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = err / np.abs(value)
    rel = rel[np.isfinite(rel)]
    attrs = {
        f"err_est_{var}": float(rel.max()) if rel.size else math.nan,
        f"err_est_{var}_description": (
            f"max over t of the estimated relative error of {var} (companion run at "
            f"{_COMPANION_FACTOR:g} x rtol, difference / {_COMPANION_DIVISOR:g}): mesh and time error"),
        "companion_rtol": raw_c.rtol,
        "companion_n_cells": raw_c.grid.n_cells,
        "companion_stop_reason": raw_c.stop_reason,
    }
    return data, attrs


# ----------------------------------------------------------------------------- protocols
def _common(alpha, sigma_c, G0, tau, t_end, rtol, scheme):
    model = HLModel(alpha, sigma_c=sigma_c, G0=G0, tau=tau)
    t_end = check_finite("t_end", t_end, positive=True)
    rtol = _solver.check_rtol(rtol)
    if scheme not in _SCHEMES:
        raise ValueError(f"scheme must be one of {_SCHEMES}, got {scheme!r}")
    return model, t_end, rtol


def _check_mesh_scale(mesh_scale, rtol, scheme="fv"):
    """The main run's mesh scale: ``mesh_scale`` if given, else the tolerance's."""
    if mesh_scale is not None and scheme != "fv":
        raise ValueError("mesh_scale applies to scheme='fv' only (the paper scheme takes N, dt)")
    if mesh_scale is None:
        return _solver.mesh_scale(rtol)
    v = check_finite("mesh_scale", mesh_scale, positive=True)
    if not 0.01 <= v <= 10.0:
        raise ValueError(f"mesh_scale must be in [0.01, 10], got {mesh_scale!r}")
    return v


#: the layer outside |s| = sigma_c must be resolved by this many cells of width h_min
_CELLS_PER_LAYER = 4.0
#: layers thinner than this (Gamma has collapsed: arrest) are not chased by refinement
_ELL_FLOOR = 1.0e-6
_MAX_REFINEMENTS = 3


#: creep runs that went negative are repeated on meshes halved this many times at most
_MAX_NEGATIVE_REFINEMENTS = 2


def _density_extremes(raw):
    """(min P over the outputs, max |P| of the final state) of a run."""
    p_min = float(np.nanmin(raw.diag[:, fv.DIAG_PMIN])) if raw.diag.shape[0] else 0.0
    p_max = float(np.nanmax(np.abs(raw.P_final))) if raw.P_final is not None else 1.0
    return p_min, p_max


def _negativity(raw):
    """min P / min(1, max P) over a run (0 if never negative): relative, and at most
    1e-12 absolute for max P < 1 -- what the negativity warning and the creep
    refinement compare with -NEGATIVITY_WARN."""
    p_min, p_max = _density_extremes(raw)
    return min(0.0, p_min) / min(1.0, p_max) if p_max > 0 else 0.0


def _thinnest_layer(raw, alpha, g_imposed):
    """Smallest width of the absorbing layer beyond |s| = 1 over the relevant part of a run.

    The layer decays like exp(mu (s - 1)), width 1/|mu| = (sqrt(g^2 + 4D) + g)/2
    with D = alpha Gamma (DESIGN §2); once a run arrests, its layer collapses and
    no longer matters, so widths below ``_ELL_FLOOR`` are ignored.
    """
    Gam = raw.diag[:, fv.DIAG_GAMMA]
    g = raw.diag[:, fv.DIAG_GDOT] if g_imposed == 0.0 else np.full(Gam.shape, g_imposed)
    ell = 0.5 * (np.sqrt(g * g + 4.0 * alpha * np.maximum(Gam, 0.0)) + np.abs(g))
    ell = ell[np.isfinite(ell) & (ell > _ELL_FLOOR)]
    return float(ell.min()) if ell.size else math.inf


def _run_fv(model, make_grid, P_of_grid, *, creep, g_imposed, reinject, t_end, times, snapshots,
            rtol, run_opts, mesh_opts, steady_g=0.0, gamma_floor=None, refine=True,
            keep_negative=False):
    """Run the kernel; refine the mesh near |s| = 1 until the thinnest layer is resolved.

    The layer width is only known after the run (it follows Gamma(t)), so a run
    whose layer got thinner than ``_CELLS_PER_LAYER`` cells of width h_min is
    repeated once more on a mesh with a smaller h_min (at most a few times).
    A creep run that went negative is repeated with every width halved (at most
    twice), then fails naming the cause unless ``keep_negative`` (the error-estimate
    companion, whose own positivity nobody sees).
    Returns (raw, grid, refinements).
    """
    opts = dict(run_opts)
    if gamma_floor is not None:
        opts.setdefault("gamma_floor", gamma_floor)
    mesh = dict(mesh_opts)
    refinements = 0
    negative_refinements = 0
    while True:
        grid = make_grid(mesh)
        raw = _solver.integrate(
            P_of_grid(grid), grid, model.alpha_reduced, creep=creep, g_imposed=g_imposed,
            reinject=reinject, t_end=t_end / model.tau, times=times / model.tau,
            snapshot_times=np.asarray(snapshots, dtype=np.float64) / model.tau, rtol=rtol,
            steady_g=steady_g, **opts)
        ell = _thinnest_layer(raw, model.alpha_reduced, g_imposed)
        h_min = float(grid.h.min())
        if (not refine or "h_min" in mesh_opts or h_min <= ell / _CELLS_PER_LAYER
                or refinements >= _MAX_REFINEMENTS):
            negativity = _negativity(raw)
            if creep and negativity < -NEGATIVITY_WARN:
                # Creep keeps central (stress-conserving) faces; a fast front on a
                # coarse interior makes them oscillate.  Halving every width removes it
                # (measured: alpha 0.05, s_d 0.02, dsigma 1.5: -7.9e-3 -> 0, faster).
                if negative_refinements >= _MAX_NEGATIVE_REFINEMENTS and not keep_negative:
                    raise RuntimeError(
                        f"negative density in creep (min P / max P = {negativity:.2e}) after "
                        f"{negative_refinements} mesh refinements: a front is under-resolved; "
                        "pass a smaller mesh_scale (or h_in / h_out)")
                if negative_refinements < _MAX_NEGATIVE_REFINEMENTS:
                    mesh["refine"] = 0.5 * mesh.get("refine", 1.0)
                    negative_refinements += 1
                    continue
            raw.ell_min = ell
            raw.refinements = refinements + negative_refinements
            return raw, grid, refinements + negative_refinements
        mesh["h_min"] = ell / (1.5 * _CELLS_PER_LAYER)
        refinements += 1


def creep(alpha, s_d=None, *, dsigma=None, sigma_ext=None, t_end=1.0e4, rtol=None, times=None,
          scheme="fv", snapshots=(), P0=None, sigma_c=1.0, G0=1.0, tau=1.0,
          stop_on_steady=True, stop_on_arrest=True, per_decade=50, estimate_error=True,
          mesh_scale=None, **options):
    """Creep: a step stress sigma_ext applied at t = 0 to P0_int shifted by sigma_ext.

    Solves paper Eq. (1) with the stress-control closure Eq. (3), which keeps
    <s> = sigma_ext.  The initial state is P0(s) = P0_int(s - sigma_ext) with
    P0_int a zero-mean Gaussian of width ``s_d`` unless ``P0`` (a callable of s,
    or cell averages on the solver mesh) is given.  Give exactly one of
    ``sigma_ext`` and ``dsigma = sigma_ext - sigma_y(alpha)``.

    Stopping rules: ``t_end``; steady flow (gdot within ``steady_tol`` of the
    exact stationary rate for sigma_ext and d ln gdot / d ln t as small, held
    for a factor ``steady_hold`` in time); arrest (Gamma below ``gamma_floor``
    and decreasing).  The reason is in ``attrs["stop_reason"]``.

    Returns a Dataset over ``t`` (default: ``per_decade`` log-spaced points per
    decade from 1e-2 tau to t_end) with gdot, gamma, Gamma, D, dlngdot_dlnt,
    sigma, mass, s2, K, p_min, and ``P`` over (t_snap, s) at ``snapshots``.

    ``estimate_error`` (default) repeats the run at 10 x rtol (a coarser mesh and
    looser steps, ~1/3 of the cost) and stores ``gdot_err_est`` and
    ``attrs["err_est_gdot"]``: an estimate of the total (mesh + time) error,
    which the step controller's ``err_est`` does not see.

    ``mesh_scale`` sets the mesh apart from the time tolerance: all cell widths
    (and the grading ratio - 1) are this multiple of those at the default rtol.
    By default it follows rtol, ``sqrt(rtol / 1e-5)`` clipped to [0.05, 3]
    (:func:`hlcreep.solver.mesh_scale`).  The mesh error usually dominates, so a
    fine mesh with a loose rtol is often the cheapest way to a given accuracy;
    the error estimate covers both.
    """
    import time as _time

    wall0 = _time.perf_counter()
    model, t_end, rtol = _common(alpha, sigma_c, G0, tau, t_end, rtol, scheme)
    scale = _check_mesh_scale(mesh_scale, rtol, scheme)
    sigma_ext, dsigma, sigma_y = _resolve_stress(model, dsigma, sigma_ext)
    density, s_d = _initial_density(s_d, P0)
    times = _check_times(times, t_end)
    if times is None:
        times = _solver.output_times(t_end / model.tau, per_decade) * model.tau
    mesh_opts, run_opts = _split_options(options, scheme)
    sig = sigma_ext / model.sigma_c
    a = model.alpha_reduced
    from .stationary import gdot_of_sigma, stationary_state

    # dimensionless; the flow curve is odd, so a negative stress flows backward
    g_steady = math.copysign(gdot_of_sigma(a, abs(sig)), sig) if sig != 0 else 0.0
    attrs = dict(s_d=s_d, sigma_ext=sigma_ext, dsigma=dsigma, sigma_y=sigma_y,
                 gdot_steady=g_steady * model.rate_unit,
                 initial_condition="gaussian" if P0 is None else "user")
    if scheme == "paper":
        return _paper(model, density, "creep", 0.0, t_end, times, sig, attrs, run_opts | mesh_opts,
                      wall0)
    s_scale = (s_d if P0 is None else 0.3) / model.sigma_c
    Gamma_steady = stationary_state(a, abs(g_steady))["Gamma"] if g_steady != 0 else 0.0
    hints = _domain_hints(model, density, sig, s_scale, g_steady, Gamma_steady)
    discrete_mean = {}

    def P_of_grid(grid):
        P, discrete_mean["sigma"] = _creep_initial(grid, density, sigma_ext, model.sigma_c)
        return P

    def solve(r, snaps, scale, coarsen=1.0):
        return _run_fv(
            model, lambda mesh: _solver.default_grid(a, r, s_d=s_scale, center=sig, scale=scale,
                                                     coarsen=coarsen, **hints, **mesh),
            P_of_grid, creep=True, g_imposed=0.0, reinject=True, t_end=t_end, times=times,
            snapshots=snaps, rtol=r, run_opts=run_opts, mesh_opts=mesh_opts,
            steady_g=g_steady if stop_on_steady else 0.0,
            gamma_floor=None if stop_on_arrest else 0.0, refine=callable(density),
            keep_negative=coarsen != 1.0)[0]

    raw = solve(rtol, snapshots, scale)
    if not callable(density):
        attrs["sigma_ext"] = discrete_mean["sigma"]
    attrs["mesh_scale"] = scale
    if estimate_error:
        raw_c = solve(*_companion(rtol, scale))
    extra = _error_estimate(raw, raw_c, model, "gdot", fv.DIAG_GDOT) if estimate_error else None
    ds = _dataset(raw, model, "creep", attrs, math.nan, extra)
    ds.attrs["wall_time"] = _time.perf_counter() - wall0
    return ds


def startup(alpha, s_d=None, gdot=None, *, strain_end=None, t_end=None, rtol=None, times=None,
            scheme="fv", snapshots=(), P0=None, sigma_c=1.0, G0=1.0, tau=1.0, n_out=1000,
            estimate_error=True, mesh_scale=None, **options):
    """Start-up: constant strain rate ``gdot`` from P0_int (centred at 0); output sigma(t).

    Solves paper Eq. (1) at imposed gdot.  Runs to ``strain_end`` (default 5)
    or ``t_end``; default output: ``n_out`` times uniform in strain.  The
    Dataset holds sigma, gamma (= gdot t), Gamma, D, mass, s2, K, p_min over t;
    with ``estimate_error`` also ``sigma_err_est``; ``mesh_scale`` as in :func:`creep`.
    """
    import time as _time

    wall0 = _time.perf_counter()
    gdot = check_finite("gdot", gdot, positive=True)
    if strain_end is not None and t_end is not None:
        raise ValueError("give at most one of strain_end and t_end")
    if t_end is None:
        strain_end = check_finite("strain_end", 5.0 if strain_end is None else strain_end,
                                  positive=True)
        t_end = strain_end / gdot
    model, t_end, rtol = _common(alpha, sigma_c, G0, tau, t_end, rtol, scheme)
    scale = _check_mesh_scale(mesh_scale, rtol, scheme)
    density, s_d = _initial_density(s_d, P0)
    times = _check_times(times, t_end)
    if times is None:
        times = np.linspace(0.0, t_end, n_out + 1)[1:]
    mesh_opts, run_opts = _split_options(options, scheme)
    a = model.alpha_reduced
    g = gdot / model.rate_unit
    attrs = dict(s_d=s_d, gdot=gdot, initial_condition="gaussian" if P0 is None else "user")
    if model.alpha_reduced < 0.5:
        from .stationary import stationary_state, yield_stress

        attrs["sigma_y"] = yield_stress(model.alpha, sigma_c=model.sigma_c)
        attrs["sigma_steady"] = stationary_state(a, g)["sigma"] * model.sigma_c
    if scheme == "paper":
        return _paper(model, density, "startup", g, t_end, times, 0.0, attrs,
                      run_opts | mesh_opts, wall0)
    s_scale = (s_d if P0 is None else 0.3) / model.sigma_c
    from .stationary import stationary_state

    hints = _domain_hints(model, density, 0.0, s_scale, g, stationary_state(a, g)["Gamma"])
    limiter = str(run_opts.get("limiter", "none" if "upwind_pe" in run_opts else STARTUP_LIMITER))
    _solver.limiter_code(limiter)  # validate
    attrs["limiter"] = limiter
    # Start-up carries sharp fronts (the initial Gaussian, the trailing edge leaving
    # s = -1, the jump Gamma/gdot at the re-injection s = 0) while D = alpha Gamma is
    # tiny: cell Péclet numbers >> 2, where central faces oscillate and P goes negative.
    # Those faces are van Leer limited (positive, second order where smooth), steps
    # that still dip below zero are rejected, and Gamma is error-controlled down to an
    # absolute level atol (the mass it stands for) instead of relatively at any size.
    # The finer, gently graded interior (h_in 0.005) stays for accuracy.
    user_mesh = mesh_opts
    user_run = {"limiter": limiter} | run_opts

    def solve(r, snaps, scale, coarsen=1.0):
        mesh = {"h_in": 0.005 * scale, "ratio": 1.0 + min(0.3, 0.05 * scale)} | user_mesh
        atol = user_run.get("atol") or _solver.ATOL_FACTOR * r
        run = {"pos_tol": NEGATIVITY_WARN, "gamma_atol": atol} | user_run
        return _run_fv(
            model, lambda m: _solver.default_grid(a, r, s_d=s_scale, center=0.0, scale=scale,
                                                  coarsen=coarsen,
                                                  **hints, **m),
            lambda grid: cell_averages(grid, density, sigma_c=model.sigma_c), creep=False,
            g_imposed=g, reinject=True, t_end=t_end, times=times, snapshots=snaps, rtol=r,
            run_opts=run, mesh_opts=mesh, gamma_floor=0.0, refine=callable(density))[0]

    raw = solve(rtol, snapshots, scale)
    attrs["mesh_scale"] = scale
    extra = ({}, {})
    if estimate_error:
        extra = _error_estimate(raw, solve(*_companion(rtol, scale)), model, "sigma", fv.DIAG_MEAN)
    extra[0]["gdot"] = ("t", np.full(raw.t.size, gdot))
    ds = _dataset(raw, model, "startup", attrs, math.nan, extra)
    ds.attrs["wall_time"] = _time.perf_counter() - wall0
    return annotate(ds)


def first_activation(alpha, s_d=None, *, dsigma=None, sigma_ext=None, t_end=1.0e4, rtol=None,
                     times=None, P0=None, sigma_c=1.0, G0=1.0, tau=1.0, per_decade=50,
                     mesh_scale=None, **options):
    """First-activation split (paper Eqs. 4-5) beside the full creep solution.

    P_q (sites never activated) obeys Eq. (4): advection with gdot_q and
    diffusion with D_q, both from P_q alone, and the sink, but no re-injection;
    P_a (activated once) receives Gamma_q delta and never yields again, so it does
    not feed back: gdot_q needs P_q only, and mass_q = int P_q is the fraction of
    sites never activated (1 - mass_q is the mass of P_a).
    Returns gdot (full model), gdot_q, Gamma, Gamma_q, mass_q over t.
    """
    import time as _time

    wall0 = _time.perf_counter()
    full = creep(alpha, s_d, dsigma=dsigma, sigma_ext=sigma_ext, t_end=t_end, rtol=rtol,
                 times=times, P0=P0, sigma_c=sigma_c, G0=G0, tau=tau, per_decade=per_decade,
                 stop_on_steady=False, estimate_error=False, mesh_scale=mesh_scale, **options)
    model, t_end, rtol = _common(alpha, sigma_c, G0, tau, t_end, rtol, "fv")
    scale = full.attrs["mesh_scale"]
    sig = full.attrs["sigma_ext"] / model.sigma_c
    mesh_opts, run_opts = _split_options(options, "fv")
    density, s_d_ = _initial_density(s_d, P0)
    s_scale = (s_d_ if P0 is None else 0.3) / model.sigma_c
    a = model.alpha_reduced
    g_steady = full.attrs["gdot_steady"] / model.rate_unit
    from .stationary import stationary_state

    Gamma_steady = stationary_state(a, abs(g_steady))["Gamma"] if g_steady != 0 else 0.0
    hints = _domain_hints(model, density, sig, s_scale, g_steady, Gamma_steady)
    # P_q always dies out (gdot_q -> 0); the run stops once its activity is negligible
    raw_q, _, _ = _run_fv(
        model, lambda mesh: _solver.default_grid(a, rtol, s_d=s_scale, center=sig, scale=scale,
                                                 **hints, **mesh),
        lambda grid: _creep_initial(grid, density, full.attrs["sigma_ext"], model.sigma_c)[0], creep=True,
        g_imposed=0.0, reinject=False, t_end=t_end, times=full.t.values, snapshots=(), rtol=rtol,
        run_opts=run_opts, mesh_opts=mesh_opts, refine=callable(density))
    q = _dataset(raw_q, model, "creep", {}, 0.0)
    out = xr.Dataset({
        "gdot": full.gdot, "Gamma": full.Gamma,
        "gdot_q": q.gdot.reindex(t=full.t), "Gamma_q": q.Gamma.reindex(t=full.t),
        "mass_q": q.mass.reindex(t=full.t),
    })
    out.attrs.update(full.attrs)
    out.attrs.update(protocol="first_activation", stop_reason_q=raw_q.stop_reason,
                     n_steps_q=raw_q.n_steps, wall_time=_time.perf_counter() - wall0)
    for name in ("gdot_q", "Gamma_q", "mass_q"):
        out[name].attrs = {}
    return annotate(out)


def _paper(model, density, protocol, g, t_end, times, sig, attrs, opts, wall0):
    """Run the paper's explicit scheme and wrap it like the default solver's output."""
    import time as _time

    from .paper_scheme import run_paper_scheme

    def P0(s):  # dimensionless stress -> density in the same units
        return density(s * model.sigma_c - (sig * model.sigma_c if protocol == "creep" else 0.0)) \
            * model.sigma_c

    r = run_paper_scheme(model.alpha_reduced, P0, protocol=protocol,
                         gdot=g if protocol == "startup" else None, t_end=t_end / model.tau,
                         times=times / model.tau, **opts)
    m = model
    ds = xr.Dataset(
        {"gdot": ("t", np.asarray(r["gdot"]) * m.rate_unit),
         "gamma": ("t", np.asarray(r["gamma"]) * m.strain_unit),
         "Gamma": ("t", np.asarray(r["Gamma"]) / m.tau),
         "D": ("t", np.asarray(r["D"]) * m.sigma_c**2 / m.tau),
         "sigma": ("t", np.asarray(r["sigma"]) * m.sigma_c),
         "mass": ("t", np.asarray(r["mass"]))},
        coords={"t": np.asarray(r["t"]) * m.tau})
    ds.attrs.update(model.attrs())
    ds.attrs.update(attrs)
    ds.attrs.update(
        protocol=protocol, scheme="paper",
        method="explicit Euler, uniform periodic grid, central differences, tanh theta, "
               "normalised Gaussian delta (paper supplement)",
        N=int(r["N"]), dt=float(r["dt"]) * m.tau, L=float(r["L"]) * m.sigma_c,
        xi1=float(r["xi1"]) * m.sigma_c, xi2=float(r["xi2"]) / m.sigma_c,
        n_steps=int(r["n_steps"]), stop_reason="t_end", t_stop=t_end,
        kernel_time=float(r["wall_time"]), wall_time=_time.perf_counter() - wall0)
    return annotate(ds)
