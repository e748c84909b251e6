"""The static yield stress measured directly: a bracketing search on the imposed stress.

Definition (Liu, Martens & Barrat, PRL 120, 028004, 2018, main text after
Eq. 5: "the minimum stress needed to fluidize a system at rest"): for a creep
run from P0(s) = P0_int(s - sigma_ext) (paper Eqs. 1-3, a Gaussian P0_int of
width s_d unless ``P0`` is given),

    sigma_y^S(alpha, s_d) = inf { sigma_ext : the run reaches steady flow }.

Every stress below it arrests, every stress above it fluidises, so sigma_y^S is
found by bisection on sigma_ext between a run that arrests and one that
fluidises; no fit and no power law enter.  Each run's outcome is
:func:`hlcreep.features`'s: ``fluidised`` when the run reaches the exact
stationary rate, ``arrested`` when Gamma falls below the floor or the
converging-tail rule holds (nu = -d ln gdot/d ln t > 1 over a decade, Gamma
falling, remaining strain < 1e-4), ``undecided`` otherwise.  An undecided run
whose rate has re-accelerated through its inflection (tau_f found, gdot rising
at the end, up by more than a factor e from its minimum) is on its way to the
plateau and counts as fluidising; any other undecided run lies in the narrow
band of stresses around sigma_y^S whose runs stay on the critical trajectory
beyond ``t_max`` and is not used for the bracket.

The search (:func:`static_yield_stress`):

1. **Companion level**: mesh ``sqrt(10)`` x coarser and ``10 x rtol`` (the
   solver's error-estimate companion, :func:`hlcreep.creep`).  The ends
   sigma_y + tol/2 and sigma_c are run first (the lower must arrest, the upper
   fluidise; otherwise the search says so and returns what it measured), then
   bisection to a bracket of width <= tol.
2. **Main level** (the requested tolerance): starting at the companion's
   midpoint, steps of 2 tol, doubling, outward until the outcomes bracket, then
   bisection to width <= tol.
3. ``sigma_y_s`` is the midpoint of the main bracket, ``sigma_y_s_lo`` its
   largest arrested stress, ``sigma_y_s_hi`` its smallest fluidised one.  The
   numerical error is estimated like the solver's: ``(|sigma_y_s -
   sigma_y_s_companion| + (w + w_c)/2) / 3`` with w, w_c the two bracket
   widths (the error falls ~10x between the two levels: second order in h and
   h^2 ~ 10; dividing by 3 is conservative, and the half-widths bound what the
   bisection leaves unknown of the difference).

Default settings for a tolerance (measured, ``docs/static_yield.md``): the
error of sigma_y^S is almost all mesh error (rtol 1e-3 ... 1e-6 at one mesh move
it by < 2e-5), ~1.6e-4 mesh_scale^2, so the main level uses rtol = 1e-4 and
``mesh_scale = 0.3 sqrt(tol / 1e-4)``.  Units: sigma_c = G0 = tau = 1.
"""

from __future__ import annotations

import math
import time

import numpy as np
import xarray as xr

from .analysis._cube import flag_attrs, m
from .model import check_finite

__all__ = ["static_yield_stress", "STATUS", "RUN_OUTCOME", "STAGE"]

STATUS = (
    "ok",                        # bracket <= tol and numerical error estimate <= tol
    "numerical_error_above_tol",  # bracket <= tol, but |main - companion| / 3 > tol
    "undecided_band",            # runs around sigma_y^S undecided by t_max: bracket > tol
    "fluidised_at_lower_end",    # sigma_y + tol/2 fluidised: sigma_y^S = sigma_y within tol
    "arrested_at_upper_end",     # sigma_c arrested
    "undecided_end",             # an end run was undecided by t_max
    "max_runs",                  # run budget exhausted before the bracket reached tol
)
RUN_OUTCOME = ("fluidised", "arrested", "undecided", "fluidising")
STAGE = ("companion", "main")
STOP = ("t_end", "steady", "arrested", "other")

#: the converging-tail rule needs a decade of nu > 1 after the transient (nu
#: crosses 1 near t = 5-10 tau at the stresses of interest)
T_MAX_MIN = 100.0
#: below this the band of stresses whose runs stay undecided up to t = 1e8 (measured
#: ~1e-6 - 1e-5 wide at alpha 0.4, s_d 0.26) and the mesh round-off decide, not the search
TOL_MIN = 1.0e-6
#: measured error of sigma_y^S from the mesh: about C_MESH * mesh_scale**2
#: (alpha 0.4, s_d 0.26: the companion level at mesh_scale 1.58 lies 3.9e-4 below the
#: main level at 0.5, which lies ~4e-5 below the converged value)
C_MESH = 1.6e-4
DEFAULT_RTOL = 1.0e-4
COMPANION_FACTOR = 10.0
MAX_RUNS = 80


def _settings_for(tol, rtol, mesh_scale):
    """(rtol, mesh_scale) of the main level."""
    from .solver import mesh_scale as mesh_scale_of

    if rtol is None:
        r = DEFAULT_RTOL
        ms = mesh_scale if mesh_scale is not None else min(3.0, max(0.05, 0.3 * math.sqrt(tol / 1e-4)))
    else:
        r = rtol
        ms = mesh_scale if mesh_scale is not None else mesh_scale_of(rtol)
    return r, ms


def _validate(alpha, s_d, tol, t_max, rtol, mesh_scale, P0):
    alpha = check_finite("alpha", alpha, positive=True)
    if not alpha < 0.5:
        raise ValueError(f"alpha = {alpha!r} must be < 1/2: for alpha >= 1/2 the HL model has no "
                         "yield stress and no run arrests, so there is no static yield stress")
    if P0 is None or s_d is not None:
        s_d = check_finite("s_d", s_d, positive=True)
    tol = check_finite("tol", tol, positive=True)
    if tol < TOL_MIN:
        raise ValueError(f"tol = {tol:g} is below what the solver can resolve ({TOL_MIN:g}): "
                         "runs that close to sigma_y^S stay on the critical trajectory beyond "
                         "t = 1e8, and the mesh moves sigma_y^S by more")
    t_max = check_finite("t_max", t_max, positive=True)
    if t_max < T_MAX_MIN:
        raise ValueError(f"t_max = {t_max:g} is too short to decide any run near sigma_y^S "
                         f"(>= {T_MAX_MIN:g} tau: arrest needs a decade of nu > 1 after the "
                         "transient; 1e8 is the default)")
    if rtol is not None:
        rtol = check_finite("rtol", rtol, positive=True)
        if not 1e-9 <= rtol <= 1e-2:
            raise ValueError(f"rtol must be in [1e-9, 1e-2] for the search, got {rtol!r}")
    if mesh_scale is not None:
        mesh_scale = check_finite("mesh_scale", mesh_scale, positive=True)
    r, ms = _settings_for(tol, rtol, mesh_scale)
    if not 0.01 <= ms <= 10.0 / math.sqrt(COMPANION_FACTOR):
        raise ValueError(f"mesh_scale = {ms:g} must be in [0.01, {10 / math.sqrt(COMPANION_FACTOR):.3g}] "
                         "(the companion level runs sqrt(10) x coarser)")
    predicted = C_MESH * ms * ms
    if predicted > 10 * tol:
        what = "rtol" if rtol is not None and mesh_scale is None else "mesh_scale"
        raise ValueError(f"tol = {tol:g} is below what the solver can resolve at {what} = "
                         f"{rtol if what == 'rtol' else ms:g}: its mesh moves sigma_y^S by about "
                         f"{predicted:.1g}; pass a smaller {what} (or leave rtol=None)")
    return alpha, s_d, tol, t_max, r, ms


class _Search:
    """Runs at one level (rtol, mesh_scale), each classified once and recorded."""

    def __init__(self, alpha, s_d, t_max, P0, options, record):
        self.alpha, self.s_d, self.t_max, self.P0 = alpha, s_d, t_max, P0
        self.options = options
        self.record = record

    def outcome(self, sigma, stage, rtol, ms):
        from . import protocols
        from .analysis import decode_flag, features

        w0 = time.perf_counter()
        ds = protocols.creep(self.alpha, self.s_d, sigma_ext=float(sigma), t_end=self.t_max,
                             rtol=rtol, mesh_scale=ms, P0=self.P0, estimate_error=False,
                             **self.options)
        f = features(ds)
        oc = decode_flag(f.outcome).item()
        if oc == "undecided":
            oc = "fluidising" if _fluidising(ds, f) else "undecided"
        elif oc == "no_data":
            oc = "undecided"
        sr = str(ds.attrs.get("stop_reason", "other"))
        self.record.append(dict(
            sigma_ext=float(sigma), stage=STAGE.index(stage), outcome=RUN_OUTCOME.index(oc),
            tau_f=float(f.tau_f), t_stop=float(ds.attrs.get("t_stop", np.nan)),
            nu_end=float(f.nu_end), gamma_inf=float(f.gamma_inf),
            t_arrest_rule=float(f.t_arrest_rule),
            stop_reason=STOP.index(sr) if sr in STOP else STOP.index("other"),
            n_steps=int(ds.attrs.get("n_steps", -1)), n_cells=int(ds.attrs.get("n_cells", -1)),
            wall_time=time.perf_counter() - w0))
        return oc


def _fluidising(ds, f):
    """Undecided at t_max but through its inflection (tau_f found), accelerating at the
    end and up by more than a factor e from its minimum: bound for the plateau."""
    if not np.isfinite(float(f.tau_f)) or "dlngdot_dlnt" not in ds:
        return False
    t, g, m_ = ds.t.values, ds.gdot.values, ds.dlngdot_dlnt.values
    ok = np.isfinite(g) & (g > 0) & np.isfinite(m_) & (t >= ds.attrs.get("tau", 1.0))
    if ok.sum() < 3:
        return False
    g, m_ = g[ok], m_[ok]
    return bool(m_[-1] > 0 and np.log(g[-1] / g.min()) > 1.0)


def _bisect(run, lo, hi, tol, budget, undecided):
    """Bisection of (lo, hi] (lo arrested, hi fluidised) to width <= tol.

    Undecided runs are kept aside: the next trial is the midpoint of the larger
    gap between the bracket ends and the undecided stresses; when both gaps are
    below tol/4 the band of undecided runs is the answer's limit.
    Returns (lo, hi, status) with status None, "undecided_band" or "max_runs".
    """
    while hi - lo > tol:
        if budget() <= 0:
            return lo, hi, "max_runs"
        inside = [u for u in undecided if lo < u < hi]
        if inside:
            gaps = [(min(inside) - lo, 0.5 * (lo + min(inside))),
                    (hi - max(inside), 0.5 * (max(inside) + hi))]
            width, mid = max(gaps)
            if width <= tol / 4:
                return lo, hi, "undecided_band"
        else:
            mid = 0.5 * (lo + hi)
        oc = run(mid)
        if oc in ("fluidised", "fluidising"):
            hi = mid
        elif oc == "arrested":
            lo = mid
        else:
            undecided.append(mid)
    return lo, hi, None


def _expand(run, start, step, lo_limit, hi_limit, budget, undecided):
    """From ``start`` outward in steps (step, 2 step, 4 step, ...) until an arrested and a
    fluidised run bracket; returns (lo, hi) or (None, None)."""
    lo = hi = None
    oc = run(start)
    if oc in ("fluidised", "fluidising"):
        hi = start
    elif oc == "arrested":
        lo = start
    else:
        undecided.append(start)
    h = step
    s_up = s_dn = start
    while lo is None or hi is None:
        if budget() <= 0:
            return lo, hi
        if hi is None:  # go up
            s_up = min(s_up + h, hi_limit)
            oc = run(s_up)
            if oc in ("fluidised", "fluidising"):
                hi = s_up
            elif oc == "arrested":
                lo = s_up
            else:
                undecided.append(s_up)
            if s_up >= hi_limit and hi is None:
                return lo, hi
        else:  # go down
            s_dn = max(s_dn - h, lo_limit)
            oc = run(s_dn)
            if oc == "arrested":
                lo = s_dn
            elif oc in ("fluidised", "fluidising"):
                hi = s_dn
            else:
                undecided.append(s_dn)
            if s_dn <= lo_limit and lo is None:
                return lo, hi
        h *= 2
    return lo, hi


def static_yield_stress(alpha, s_d, *, tol=1e-4, t_max=1e8, rtol=None, P0=None,
                        mesh_scale=None, max_runs=MAX_RUNS, **options) -> xr.Dataset:
    """Static yield stress sigma_y^S(alpha, s_d) by bisection on the imposed stress.

    Parameters
    ----------
    alpha : float
        Mechanical coupling, 0 < alpha < 1/2.
    s_d : float
        Width of the initial Gaussian P0_int (> 0); with ``P0`` it only sizes the mesh
        (may then be None).
    tol : float
        Width of the final bracket (sigma_c); also the target of the numerical error.
    t_max : float
        Horizon of every run (tau); runs stop earlier when steady or arrested.
    rtol, mesh_scale : float, optional
        Settings of the main level; default ``rtol = 1e-4`` and
        ``mesh_scale = 0.3 sqrt(tol/1e-4)`` (the error is mesh error, measured).
        With only ``rtol`` the mesh follows it as in :func:`hlcreep.creep`.
    P0 : callable, optional
        Initial density P0_int(s) (zero mean), as in :func:`hlcreep.creep`.
    max_runs : int
        Budget of solver runs over both levels.
    **options
        Passed to :func:`hlcreep.creep` (mesh and kernel keys).

    Returns
    -------
    xarray.Dataset with scalars ``sigma_y_s`` (absolute stress), ``sigma_y_s_lo``,
    ``sigma_y_s_hi``, ``sigma_y_s_err_num``, the companion bracket, ``sigma_y``,
    ``sigma_y_s_minus_sigma_y``, ``status`` (flag) and, over dim ``run``, every run
    made (stress, level, outcome, tau_f, stop time, nu_end, gamma_inf, cost).

    Raises
    ------
    ValueError
        alpha >= 1/2 or <= 0, s_d <= 0, tol <= 0 or below what the solver resolves,
        t_max too short, rtol or mesh_scale out of range.

    Examples
    --------
    A loose bracket (1e-2) keeps the example short; the default is 1e-4.

    >>> import hlcreep
    >>> sy = hlcreep.static_yield_stress(0.3, 0.28, tol=1e-2)
    >>> lo, hi = float(sy["sigma_y_s_lo"]), float(sy["sigma_y_s_hi"])
    >>> hi - lo <= 1e-2, lo < float(sy["sigma_y_s"]) < hi
    (True, True)
    >>> str(hlcreep.analysis.decode_flag(sy["status"]).values)
    'ok'
    """
    from .stationary import yield_stress

    w0 = time.perf_counter()
    alpha, s_d, tol, t_max, r_main, ms_main = _validate(alpha, s_d, tol, t_max, rtol, mesh_scale, P0)
    max_runs = int(max_runs)
    if max_runs < 4:
        raise ValueError(f"max_runs must be >= 4 (two ends and two bisections), got {max_runs}")
    r_comp = min(0.1, COMPANION_FACTOR * r_main)
    ms_comp = ms_main * math.sqrt(COMPANION_FACTOR)
    sigma_y = float(yield_stress(alpha))
    record: list[dict] = []
    search = _Search(alpha, s_d, t_max, P0, options, record)

    def budget():
        return max_runs - len(record)

    status = None
    # ---- companion level: ends, then bisection
    run_c = lambda s: search.outcome(s, "companion", r_comp, ms_comp)  # noqa: E731
    lo_end, hi_end = sigma_y + 0.5 * tol, 1.0
    und_c: list[float] = []
    oc_lo, oc_hi = run_c(lo_end), run_c(hi_end)
    lo_c = hi_c = lo = hi = np.nan
    if oc_lo in ("fluidised", "fluidising"):
        status, hi_c = "fluidised_at_lower_end", lo_end
    elif oc_hi == "arrested":
        status, lo_c = "arrested_at_upper_end", hi_end
    elif oc_lo != "arrested" or oc_hi not in ("fluidised", "fluidising"):
        status = "undecided_end"
        lo_c = lo_end if oc_lo == "arrested" else np.nan
        hi_c = hi_end if oc_hi in ("fluidised", "fluidising") else np.nan
    else:
        lo_c, hi_c, status = _bisect(run_c, lo_end, hi_end, tol, budget, und_c)

    # ---- main level: expand from the companion's midpoint, then bisection
    und: list[float] = []
    if status is None or status == "undecided_band":
        run_m = lambda s: search.outcome(s, "main", r_main, ms_main)  # noqa: E731
        a, b = _expand(run_m, 0.5 * (lo_c + hi_c), 2 * tol, lo_end, hi_end, budget, und)
        if a is not None and b is not None and a < b:
            lo, hi, st = _bisect(run_m, a, b, tol, budget, und)
            status = st if st is not None else status
        else:
            lo = a if a is not None else np.nan
            hi = b if b is not None else np.nan
            status = "max_runs" if budget() <= 0 else (status or "undecided_end")
    S = 0.5 * (lo + hi)
    S_c = 0.5 * (lo_c + hi_c)
    # the two thresholds are known to within their half-brackets: bound their distance
    err_num = (abs(S - S_c) + 0.5 * ((hi - lo) + (hi_c - lo_c))) / 3.0
    if status is None:
        status = "ok" if err_num <= tol else "numerical_error_above_tol"
    return _dataset(alpha, s_d, tol, t_max, r_main, ms_main, r_comp, ms_comp, sigma_y, S, lo, hi,
                    S_c, lo_c, hi_c, err_num, status, record, P0, time.perf_counter() - w0)


def _dataset(alpha, s_d, tol, t_max, r_main, ms_main, r_comp, ms_comp, sigma_y, S, lo, hi, S_c,
             lo_c, hi_c, err_num, status, record, P0, wall):
    from . import __version__

    sc = {
        "sigma_y_s": (S, m("sigma_c", "static yield stress (direct)",
                           "midpoint of (sigma_y_s_lo, sigma_y_s_hi]: the smallest imposed stress "
                           "whose creep run reaches steady flow, bracketed by bisection")),
        "sigma_y_s_lo": (lo, m("sigma_c", "largest imposed stress that arrested",
                               "lower end of the main-level bracket of sigma_y^S")),
        "sigma_y_s_hi": (hi, m("sigma_c", "smallest imposed stress that fluidised",
                               "upper end of the main-level bracket of sigma_y^S")),
        "sigma_y_s_bracket": (hi - lo, m("sigma_c", "width of the bracket of sigma_y^S",
                                         "sigma_y_s_hi - sigma_y_s_lo (<= tol when status ok)")),
        "sigma_y_s_err_num": (err_num, m("sigma_c", "estimated numerical error of sigma_y^S",
                                         "(|sigma_y_s - sigma_y_s_companion| + half the sum of the "
                                         "two bracket widths) / 3: the mesh and time error of the "
                                         "main level (companion at 10 x rtol on a sqrt(10) x "
                                         "coarser mesh); the half-widths bound the bisection's "
                                         "part of the difference")),
        "sigma_y_s_companion": (S_c, m("sigma_c", "static yield stress at the companion level",
                                       "midpoint of the companion-level bracket")),
        "sigma_y_s_companion_lo": (lo_c, m("sigma_c", "companion level: largest arrested stress",
                                           "lower end of the companion-level bracket")),
        "sigma_y_s_companion_hi": (hi_c, m("sigma_c", "companion level: smallest fluidised stress",
                                           "upper end of the companion-level bracket")),
        "sigma_y": (sigma_y, m("sigma_c", "dynamic yield stress", "sigma_y(alpha), exact "
                               "(hlcreep.yield_stress)")),
        "sigma_y_s_minus_sigma_y": (S - sigma_y, m("sigma_c", "static minus dynamic yield stress",
                                                   "sigma_y_s - sigma_y(alpha)")),
        "status": (np.int32(STATUS.index(status)), m("1", "outcome of the search",
                                                     "ok: bracket <= tol and numerical error "
                                                     "estimate <= tol; otherwise why not",
                                                     **flag_attrs(STATUS))),
        "n_runs": (np.int32(len(record)), m("1", "number of solver runs", "both levels")),
        "search_time": (wall, m("s", "wall time of the search", "all runs and their analysis")),
    }
    data = {k: ((), np.asarray(v)) for k, (v, _) in sc.items()}
    per = {
        "run_sigma_ext": ("sigma_ext", "f8", m("sigma_c", "imposed stress of the run", "sigma_ext")),
        "run_stage": ("stage", "i4", m("1", "search level of the run", "companion or main",
                                       **flag_attrs(STAGE))),
        "run_outcome": ("outcome", "i4", m("1", "outcome of the run",
                                           "hlcreep.features outcome; fluidising: undecided at "
                                           "t_max but re-accelerated through tau_f",
                                           **flag_attrs(RUN_OUTCOME))),
        "run_tau_f": ("tau_f", "f8", m("tau", "fluidisation time of the run", "+inf if arrested")),
        "run_t_stop": ("t_stop", "f8", m("tau", "time at which the run stopped",
                                         "steady, arrested (Gamma floor) or t_max")),
        "run_stop_reason": ("stop_reason", "i4", m("1", "solver stop reason", "solver stop reason",
                                                   **flag_attrs(STOP))),
        "run_nu_end": ("nu_end", "f8", m("1", "final local decay exponent",
                                         "-d ln gdot/d ln t at the last sample")),
        "run_gamma_inf": ("gamma_inf", "f8", m("1", "extrapolated final strain",
                                               "arrested runs only (hlcreep.features)")),
        "run_t_arrest_rule": ("t_arrest_rule", "f8", m("tau", "first time an arrest rule held",
                                                       "hlcreep.features t_arrest_rule")),
        "run_n_steps": ("n_steps", "i4", m("1", "time steps of the run", "accepted steps")),
        "run_n_cells": ("n_cells", "i4", m("1", "cells of the run's mesh", "finite volumes")),
        "run_wall_time": ("wall_time", "f8", m("s", "wall time of the run", "solver and analysis")),
    }
    for name, (key, dt, _) in per.items():
        data[name] = ("run", np.array([r[key] for r in record], dtype=dt))
    ds = xr.Dataset(data, coords={"run": np.arange(len(record), dtype=np.int32)})
    for k, (_, meta) in sc.items():
        ds[k].attrs.update(meta)
    for name, (_, _, meta) in per.items():
        ds[name].attrs.update(meta)
    ds["run"].attrs.update(units="1", long_name="run number, in the order made")
    ds.attrs.update(
        alpha=alpha, s_d=s_d if s_d is not None else math.nan, tol=tol, t_max=t_max,
        rtol=r_main, mesh_scale=ms_main, companion_rtol=r_comp, companion_mesh_scale=ms_comp,
        initial_condition="gaussian" if P0 is None else "user",
        method=("bisection on sigma_ext between an arrested and a fluidised creep run "
                "(hlcreep.features outcomes), first at the companion level, then at the main "
                "level from the companion's midpoint; no fit"),
        units_note="sigma_c = G0 = tau = 1", hlcreep_version=__version__, Conventions="CF-1.10",
        analysis="hlcreep.static_yield_stress")
    return ds


def tau_f_above(search, *, n=12, x_lo=1e-3, x_hi=1e-1, estimate_error=True, **options) -> xr.Dataset:
    """tau_f at ``n`` stresses geometrically above the direct sigma_y^S of ``search``.

    ``search`` is the Dataset of :func:`static_yield_stress`; the stresses are
    :func:`hlcreep.analysis.power_law_stresses` (``sigma_ext - sigma_y^S`` from
    ``max(x_lo, 10 bracket)`` to ``x_hi``) and every run uses the search's main
    settings (rtol, mesh_scale, t_max), so tau_f and sigma_y^S share their mesh.
    Returns ``dsigma_s, sigma_ext, tau_f, tau_f_err_est, outcome`` over ``k``.
    """
    from . import protocols
    from .analysis import features, power_law_stresses

    a = search.attrs
    S = float(search["sigma_y_s"])
    pts = power_law_stresses(S, float(search["sigma_y_s_bracket"]), n=n, x_lo=x_lo, x_hi=x_hi)
    tau = np.full(pts.sizes["k"], np.nan)
    err = np.full_like(tau, np.nan)
    oc = np.full(tau.size, -1, dtype=np.int32)
    wall = np.full_like(tau, np.nan)
    s_d = a["s_d"] if np.isfinite(a["s_d"]) else None
    for k, sig in enumerate(pts["sigma_ext"].values):
        if not np.isfinite(sig):
            continue
        w0 = time.perf_counter()
        ds = protocols.creep(a["alpha"], s_d, sigma_ext=float(sig), t_end=a["t_max"],
                             rtol=a["rtol"], mesh_scale=a["mesh_scale"],
                             estimate_error=estimate_error, **options)
        f = features(ds)
        tau[k] = float(f.tau_f)
        if "tau_f_err_est" in f:
            err[k] = float(f.tau_f_err_est)
        oc[k] = int(f.outcome)
        wall[k] = time.perf_counter() - w0
    from .analysis.creep_features import OUTCOME

    out = pts.copy()
    out["tau_f"] = ("k", tau, m("tau", "fluidisation time above sigma_y^S",
                                "hlcreep.features tau_f of the run at sigma_ext"))
    out["tau_f_err_est"] = ("k", err, m("tau", "estimated error of tau_f",
                                        "from the solver's companion run (hlcreep.features)"))
    out["outcome_k"] = ("k", oc, m("1", "outcome of the run above sigma_y^S",
                                   "hlcreep.features outcome (-1: not run)",
                                   **flag_attrs(OUTCOME)))
    out["run_time_k"] = ("k", wall, m("s", "wall time of the run above sigma_y^S",
                                      "solver, error estimate and analysis"))
    return out


def static_yield_point(alpha, s_d, *, tol=1e-4, t_max=1e8, rtol=None, P0=None, mesh_scale=None,
                       n_power=12, x_lo=1e-3, x_hi=1e-1, include_runs=False, **options) -> xr.Dataset:
    """One (alpha, s_d) point of a static-yield sweep: the direct search, tau_f above it and the power law.

    Parameters
    ----------
    alpha, s_d, tol, t_max, rtol, P0, mesh_scale
        As in :func:`static_yield_stress`.
    n_power : int, default 12
        The number of stresses above sigma_y^S at which tau_f is measured
        (:func:`hlcreep.power_law_stresses`); 0 skips the power law (the search
        alone).
    x_lo, x_hi : float, default 1e-3, 1e-1
        Their range of distances above sigma_y^S.
    include_runs : bool, default False
        Keep the per-run table of the search (dimension ``run``).
    **options
        Passed to :func:`hlcreep.creep`.

    Returns
    -------
    xarray.Dataset
        Over ``(alpha, s_d, k)``, alpha and s_d of length 1 so that the files of a
        sweep combine with :func:`xarray.combine_by_coords`: the search's scalars
        (:func:`static_yield_stress`), ``tau_f`` at the stresses above it and
        :func:`hlcreep.fit_power_law` of them (``beta_local``, ``beta_s_direct``
        with errors).

    Examples
    --------
    >>> import hlcreep
    >>> sp = hlcreep.static_yield_point(0.3, 0.28, tol=1e-2, n_power=0)
    >>> dict(sp.sizes)["alpha"], dict(sp.sizes)["s_d"]
    (1, 1)
    """
    from .analysis import fit_power_law

    search = static_yield_stress(alpha, s_d, tol=tol, t_max=t_max, rtol=rtol, P0=P0,
                                 mesh_scale=mesh_scale, **options)
    keep = [v for v in search.data_vars if include_runs or "run" not in search[v].dims]
    out = search[keep]
    if not include_runs:
        out = out.drop_vars("run", errors="ignore")
    if n_power and np.isfinite(float(search["sigma_y_s"])):
        pl = tau_f_above(search, n=n_power, x_lo=x_lo, x_hi=x_hi, **options)
        delta = 0.5 * float(search["sigma_y_s_bracket"]) + float(search["sigma_y_s_err_num"])
        fit = fit_power_law(pl["tau_f"], pl["dsigma_s"], delta)
        out = xr.merge([out, pl, fit.drop_vars("dsigma_s")], combine_attrs="override")
    out = out.expand_dims(alpha=[float(search.attrs["alpha"])],
                          s_d=[float(search.attrs["s_d"])])
    out["alpha"].attrs.update(units="sigma_c^2", long_name="mechanical coupling alpha")
    out["s_d"].attrs.update(units="sigma_c", long_name="width of the initial stress distribution")
    out.attrs.update(search.attrs)
    out.attrs["analysis"] = "hlcreep.static_yield_point"
    return out
