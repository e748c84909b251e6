"""Per-run creep observables: tau_m, gdot_min, tau_f, mu, gdot_inf, outcome.

Definitions (where the paper is loose, the ones used here)
---------------------------------------------------------------
Let ``x = ln t``, ``y = ln gdot`` and ``m = dy/dx = d ln gdot / d ln t``.

* ``m`` is the solver's ``dlngdot_dlnt`` (computed from the ODE right-hand
  side) when present, otherwise the derivative of the 7-point interpolating
  polynomial of ``y`` in ``x`` at each sample (6th order in the spacing).
* ``tau_m`` is the first minimum of gdot at ``t >= t_min`` (= 1 tau): the first
  downward-to-upward zero crossing of ``m`` after ``t_min`` that is followed by
  a rise of ``ln gdot`` of at least ``min_rise`` (so that round-off wiggles of
  ``m`` around 0 on a steady plateau are not taken for a minimum).  The
  crossing is located by the root of the quintic interpolating ``m`` at the 6
  samples around it; ``gdot_min`` is the local polynomial of
  ``ln gdot`` evaluated there.
* ``tau_f`` is the time of the maximum of ``m`` after ``tau_m`` (after
  ``t_min`` when there is no minimum), i.e. the inflection of gdot on log-log
  axes.  The discrete maximum is refined by the maximum of the sextic
  interpolating ``m`` at the 7 samples around it (the 3-point parabola misses
  the 1e-4 grid-refinement budget at 50 points per decade by 10x on real
  runs, whose slope peak is sharp and asymmetric; see ``_numerics``).  The
  maximum (sample ``k_f``, search window starting at sample ``k_lo``) must be
  interior (not the last sample: the run was still accelerating), positive
  (gdot rising), and gdot must really rise through it::

      max_{k >= k_f} ln gdot_k  -  min_{k_lo <= k <= k_f} ln gdot_k  >=  min_rise

  (the same ``min_rise`` as for tau_m).  Without the last condition a run that
  relaxes monotonically onto its steady plateau gets a "tau_f" from round-off
  wiggles of ``m`` (|m| ~ 1e-7) on the plateau: measured on
  ``creep(0.445, 0.484, sigma_ext=0.1347)`` (gdot falls from 0.035 to its
  steady 2.06e-3 and never rises), which gave tau_f = 1222 from a slope
  maximum of 1.1e-7; such runs now give NaN with ``no_rising_inflection``.
  Refinement beyond the
  basic definition: when there is no minimum after ``t_min`` and the largest
  slope after ``t_min`` is on its left edge (the run was already
  accelerating at ``t = 1``, large s_d or dsigma), the search is extended back
  to the last minimum of gdot before ``t_min`` (or the first sample), and
  ``tau_f_flag`` says ``inflection_before_t1``.
* **Located on the solver's steps.**  A run of the default solver carries
  ``<name>_steps`` for tau_m, gdot_min, tau_f, slope_f, gdot_f and gamma_f: the
  same rules applied to its step trace (the solution at every step end, with
  the exact slope; :func:`step_extrema`).  Where that locates the same
  extremum as the samples (its time within the samples around the sampled
  one), its values replace the sampled ones: the output grid need not resolve
  the slope peak.  Near sigma_y^S the peak is a few samples wide (alpha 0.4,
  s_d 0.26, dsigma 0.2: slope_f = 90, tau_f = 382.2, 390.4 and 390.74 from 50,
  200 and 1000 samples per decade; 390.74 from the steps at any of them).
* ``outcome`` (the solver's ``stop_reason`` "steady" or "arrested" first, then):

  - ``fluidised`` if ``stop_reason == "steady"``, or the last gdot is within
    ``steady_rtol`` (1e-3) of ``gdot_steady``, or gdot stayed within
    ``reach_rtol`` (1e-2, the solver's own steady tolerance) of ``gdot_steady``
    over a factor ``steady_hold`` (3) in time: the run reached the stationary
    state even if it drifted from it later;
  - ``arrested`` if ``stop_reason == "arrested"`` (the solver's Gamma floor), or
    the last sample has ``Gamma tau < gamma_floor`` (1e-12) with Gamma falling,
    or the **converging-tail rule** holds at the last sample ``t_e``:

        nu(t) = -d ln gdot / d ln t > 1           for every sample t in [t_e / 10, t_e],
        Gamma non-increasing                      over the same samples,
        r(t_e) = gdot(t_e) t_e / (nu(t_e) - 1) < strain_tol * sigma_c / G0,

    i.e. gdot has decayed faster than 1/t for at least a decade (the strain
    converges), the yield rate is falling, and the strain still to come if the
    power-law tail ``gdot ~ t^-nu(t_e)`` continued is below ``strain_tol``
    (1e-4, in units of sigma_c/G0).  Below sigma_y^S the sharp model ages like
    gdot ~ t^-2 (nu -> 2; D ~ t^-2 in the aging of HL for alpha < 1/2:
    Sollich, Olivier & Bresch, J. Phys. A 50, 165002, 2017), so the rule fires
    about one and a half decades before Gamma reaches 1e-12.  Why 1e-4: a run
    just *above* sigma_y^S follows the critical trajectory (nu ~ 1.25 at
    alpha 0.4, s_d 0.26) for decades before it fluidises, with r falling only
    like t^-0.27 from ~7e-3 at t = 100 (1e-3 at t = 1e5, 1e-4 extrapolated near
    t = 1e9), so 1e-3 would call such runs arrested and 1e-4 does not within
    t <= 1e8 (measured, ``docs/static_yield.md``);
  - ``undecided`` otherwise; ``no_data`` when fewer than 5 valid samples exist.

  For arrested runs ``tau_f = +inf`` (not missing).  For undecided runs
  ``tau_f`` is reported if an interior maximum of ``m`` was found (the
  inflection is then already behind; ``tau_f_flag`` tells), otherwise NaN.
  ``t_arrest_rule`` is the first sample at which the Gamma-floor or the
  converging-tail test holds on the samples up to it: the time at which a
  solver event applying the same test would have stopped the run (NaN if it
  never holds; finite for a fluidised run only if the rule would have been
  wrong there).
* ``nu_end``: ``-m`` at the last valid sample.
* ``gamma_inf`` (arrested runs): ``gamma(t_e) + r(t_e)`` when ``nu(t_e) > 1``
  (the power-law tail integrated to infinity), else ``gamma(t_e)``;
  ``gamma_inf_err = |r computed with the smallest nu of the last decade - r(t_e)|``,
  the sensitivity of the extrapolation to the drift of the exponent (nu still
  rising towards 2 makes the true remainder smaller than r: gamma_inf is then an
  upper estimate within that error).
* All times in the thresholds are multiples of ``tau`` (read from the
  Dataset's ``tau`` attribute or variable; 1 if absent): ``t_min`` and
  ``mu_min_tau_m`` are in units of tau, the Gamma floor applies to
  ``Gamma tau``, and the strain tolerance to ``gamma G0 / sigma_c``, so the
  observables in units of tau and sigma_c do not depend on the user's units.
* ``mu``: least-squares slope of ``-ln gdot`` against ``ln t`` over the samples
  in ``[t_min, tau_m]``, only when ``tau_m >= mu_min_tau_m`` (10 tau, one decade);
  ``mu_err`` is the ordinary-least-squares standard error of that slope
  (a measure of how far the creep regime is from a pure power law, since the
  residuals are systematic, not noise).  Otherwise NaN and ``mu_reason`` says
  why.
* ``gdot_inf``: gdot at the last valid sample for fluidised runs, 0 for
  arrested runs, NaN for undecided ones.
* ``gamma_f``: gamma at tau_f (local polynomial of the ``gamma`` variable in
  ln t; if ``gamma`` is absent, the cumulative Simpson integral of gdot from
  the first sample plus ``gdot[0] t[0] / (1 + m[0])`` (gdot extrapolated as a
  power law to t = 0) -- an approximation, stated in attrs).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._cube import (
    T_DIM,
    assemble,
    flag_attrs,
    lift,
    m,
    per_run,
    require_time,
    require_vars,
    time_values,
)
from ._numerics import local_derivative, local_extremum, local_root, local_value, valid_prefix

OUTCOME = ("fluidised", "arrested", "undecided", "no_data")
ARREST_RULE = ("not_arrested", "solver_gamma_floor", "gamma_floor", "converging_tail")
MU_REASON = (
    "ok",
    "no_minimum_after_t_min",
    "creep_regime_shorter_than_one_decade",
    "too_few_points",
    "no_data",
)
TAU_F_FLAG = (
    "inflection_after_minimum",
    "inflection_after_t_min",
    "inflection_before_t_min",
    "arrested_infinite",
    "no_rising_inflection",
    "no_data",
)
MIN_POINTS = 5
#: the converging-tail rule looks back over this factor in time (one decade)
TAIL_SPAN = 10.0

_META = {
    "tau_m": m("tau", "time of the first minimum of the strain rate",
               "first minimum of gdot(t) for t >= t_min (=1 tau), the zero crossing of "
               "d ln gdot/d ln t refined between samples by a local interpolating polynomial; NaN if none"),
    "gdot_min": m("1/tau", "minimum strain rate", "gdot at tau_m"),
    "tau_f": m("tau", "fluidisation time",
               "inflection of gdot(t) on log-log axes before the steady plateau: time of "
               "the maximum of d ln gdot/d ln t after tau_m (after t_min if no minimum), "
               "refined by a local sextic; only if ln gdot rises by >= min_rise through it; "
               "+inf for arrested runs; NaN if not found"),
    "gdot_f": m("1/tau", "strain rate at the fluidisation time", "gdot at tau_f"),
    "gamma_f": m("1", "strain at the fluidisation time", "gamma(tau_f) = int_0^tau_f gdot dt"),
    "slope_f": m("1", "maximum log-slope of the strain rate",
                 "d ln gdot/d ln t at tau_f (its maximum after tau_m)"),
    "mu": m("1", "creep exponent",
            "least-squares slope of -ln gdot against ln t over [t_min, tau_m], "
            "reported only when tau_m >= mu_min_tau_m (10 tau: one decade of creep)"),
    "mu_err": m("1", "standard error of the creep exponent",
                "OLS standard error of mu from the fit residuals"),
    "mu_reason": m("1", "why mu is or is not reported", "reason code for mu",
                   **flag_attrs(MU_REASON)),
    "tau_f_flag": m("1", "how tau_f was obtained", "flag for tau_f", **flag_attrs(TAU_F_FLAG)),
    "gdot_inf": m("1/tau", "steady strain rate",
                  "gdot at the last valid sample for fluidised runs, 0 for arrested runs, "
                  "NaN for undecided runs"),
    "outcome": m("1", "outcome of the creep run",
                 "fluidised: stop_reason steady, final gdot within steady_rtol of gdot_steady, "
                 "or gdot within reach_rtol of it over a factor steady_hold in time; arrested: "
                 "stop_reason arrested, Gamma tau below gamma_floor and falling at the end, or "
                 "the converging-tail rule (nu > 1 over the last decade, Gamma falling, "
                 "remaining strain of the power-law tail below strain_tol); undecided otherwise",
                 **flag_attrs(OUTCOME)),
    "arrest_rule": m("1", "which rule decided arrest",
                     "solver_gamma_floor: stop_reason arrested; gamma_floor: Gamma tau < "
                     "gamma_floor and falling at the last sample; converging_tail: the "
                     "asymptotic rule at the last sample", **flag_attrs(ARREST_RULE)),
    "t_arrest_rule": m("tau", "first time at which an arrest rule holds",
                       "first sample t at which the Gamma-floor or the converging-tail test "
                       "holds on the samples up to t (what a solver event applying it would "
                       "stop at); NaN if never"),
    "nu_end": m("1", "final local decay exponent of the strain rate",
                "nu = -d ln gdot/d ln t at the last valid sample"),
    "gamma_inf": m("sigma_c/G0", "extrapolated final strain of an arrested run",
                   "gamma(t_e) + gdot(t_e) t_e/(nu_end - 1) (power-law tail integrated to "
                   "infinity; gamma(t_e) if nu_end <= 1); NaN unless arrested"),
    "gamma_inf_err": m("sigma_c/G0", "error of the extrapolated final strain",
                       "|remainder with the smallest nu of the last decade - remainder with "
                       "nu_end|: sensitivity of the tail extrapolation to the exponent"),
    "t_last": m("tau", "last valid output time", "largest t with a finite positive gdot"),
}
NAMES = tuple(_META)
_INT = ("mu_reason", "tau_f_flag", "outcome", "arrest_rule")
_DTYPES = tuple(np.int32 if n in _INT else float for n in NAMES)


def arrest_rule_mask(t, gdot, nu, Gamma=None, *, tau=1.0, strain_unit=1.0, gamma_floor=1e-12,
                     strain_tol=1e-4, span=TAIL_SPAN):
    """Per-sample arrest tests on the samples up to each time (pure numpy).

    Returns ``(floor, tail, remainder)``: boolean arrays, ``floor[k]`` if
    ``Gamma[k] tau < gamma_floor`` and ``Gamma[k] < Gamma[k-1]``; ``tail[k]`` if
    over every sample j with ``t[k]/span <= t[j] <= t[k]`` (a window that must
    lie inside the data) ``nu[j] > 1`` and Gamma is non-increasing
    (``Gamma[j] <= Gamma[j-1]``; gdot when Gamma is not given), and the
    remaining strain of the power-law tail
    ``remainder[k] = gdot[k] t[k] / (nu[k] - 1)`` (inf where nu <= 1) is below
    ``strain_tol * strain_unit``.  This is the test a solver event would apply
    at each accepted step: see ``docs/static_yield.md``.
    """
    t = np.asarray(t, float)
    g = np.asarray(gdot, float)
    nu = np.asarray(nu, float)
    G = g if Gamma is None else np.asarray(Gamma, float)
    n = t.size
    with np.errstate(divide="ignore", invalid="ignore"):
        rem = np.where(nu > 1, g * t / (nu - 1), np.inf)
    rising = np.zeros(n, bool)
    rising[1:] = ~(G[1:] <= G[:-1])
    floor = np.zeros(n, bool)
    if Gamma is not None:
        # an activity of exactly 0 cannot rise again: P is frozen
        floor[1:] = (G[1:] * tau < gamma_floor) & ((G[1:] < G[:-1]) | (G[1:] == 0.0))
    bad = ~(nu > 1) | rising
    last_bad = np.maximum.accumulate(np.where(bad, np.arange(n), -1))
    w = np.searchsorted(t, t / span, side="left")  # first sample inside the window
    covered = t / span >= t[0]
    tail = covered & (last_bad < w) & (rem < strain_tol * strain_unit)
    return floor, tail, rem


def _reached_steady(g, tt, gs, rtol, hold):
    """gdot within rtol of gs at consecutive samples spanning a factor >= hold in t."""
    if not (np.isfinite(gs) and gs > 0):
        return False
    ok = np.abs(g / gs - 1) <= rtol
    if not ok.any():
        return False
    edges = np.diff(np.concatenate([[0], ok.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    return bool(np.any(tt[stops] >= hold * tt[starts]))


#: observables located on the solver's step trace (``<name>_steps`` per run)
STEP_LOCATED = ("tau_m", "gdot_min", "tau_f", "slope_f", "gdot_f", "gamma_f")
#: ... of which the companion's are kept too (``<name>_steps_companion``): those with
#: an error estimate
STEP_ESTIMATED = ("tau_m", "gdot_min", "tau_f", "gamma_f")


def _first_minimum(x, y, mm, xmin, k0, min_rise, near=None):
    """(k, tau_m, gdot_min) of the first minimum of gdot after x = ln t = xmin (sample
    k0 the first at or after it): the first downward-to-upward zero crossing of m
    (between samples k and k + 1) followed by a rise of ln gdot of at least
    ``min_rise``, refined by the local quintic root; (None, NaN, NaN) if there is none.
    ``near``: the tau_m another run of the same program found (NaN: none), whose
    minimum is wanted: the crossing closest to it, whatever its rise (a shallow
    minimum whose rise is at the threshold is found on some meshes only)."""
    kstart = max(k0 - 1, 0)
    cross = np.flatnonzero((mm[kstart:-1] < 0) & (mm[kstart + 1:] >= 0)) + kstart
    if near is not None:
        roots = [(local_root(x, mm, c), c) for c in cross] \
            if np.isfinite(near) and near > 0 else []
        roots = [(xr_, c) for xr_, c in roots if np.isfinite(xr_)]
        if not roots:
            return None, np.nan, np.nan
        xr_, c = min(roots, key=lambda rc: abs(rc[0] - np.log(near)))
        return int(c), float(np.exp(xr_)), float(np.exp(local_value(x, y, xr_)))
    for c in cross:
        if y[c:].max() - min(y[c], y[c + 1]) <= min_rise:
            continue
        xr_ = local_root(x, mm, c)
        if xr_ < xmin:
            continue
        return int(c), float(np.exp(xr_)), float(np.exp(local_value(x, y, xr_)))
    return None, np.nan, np.nan


def _inflection(x, y, mm, gam, kmin, k0, min_rise):
    """(k, flag, (tau_f, slope_f, gdot_f, gamma_f) or None): the maximum of m after the
    minimum (sample kmin; after sample k0 = t_min without one), refined by the local
    sextic, if interior, positive and with a genuine rise of gdot through it (of
    ``min_rise``; 0 accepts any rise)."""
    n = x.size
    start = kmin + 1 if kmin is not None else min(k0, n - 1)
    kmax = start + int(np.argmax(mm[start:]))
    flag = TAU_F_FLAG.index("inflection_after_minimum" if kmin is not None
                            else "inflection_after_t_min")
    lo = start
    if kmin is None and kmax == start and start > 0 and mm[start] > 0:
        # already accelerating at t_min: look back to the last minimum before it
        prev = np.flatnonzero((mm[: start - 1] < 0) & (mm[1:start] >= 0)) if start > 1 else []
        back = int(prev[-1]) + 1 if len(prev) else 0
        kmax = back + int(np.argmax(mm[back:]))
        lo = back
        flag = TAU_F_FLAG.index("inflection_before_t_min")
    # a genuine rise of gdot through the maximum, not round-off wiggles of m on a plateau
    rise = y[kmax:].max() - y[lo:kmax + 1].min()
    if not (0 < kmax < n - 1 and mm[kmax] > 0 and rise >= min_rise):
        return kmax, TAU_F_FLAG.index("no_rising_inflection"), None
    xf, mf = local_extremum(x, mm, kmax, "max")
    gf = local_value(x, gam, xf) if gam is not None and np.all(np.isfinite(gam)) else np.nan
    return kmax, flag, (float(np.exp(xf)), float(mf), float(np.exp(local_value(x, y, xf))),
                        float(gf))


def _on_steps(sampled, on_steps, x, k_lo, k_hi):
    """The step-trace values of an extremum instead of the sampled ones when they locate
    the same extremum: its time (the first value) between samples k_lo and k_hi; a value
    the trace lacks (NaN) stays sampled."""
    t_steps = on_steps[0]
    lo, hi = x[max(k_lo, 0)], x[min(k_hi, x.size - 1)]
    if np.isfinite(t_steps) and t_steps > 0 and lo <= np.log(t_steps) <= hi:
        return tuple(b if np.isfinite(b) else a for a, b in zip(sampled, on_steps))
    return tuple(sampled)


#: the step trace is read up to where gdot is this close to its steady value: on the
#: plateau a deviation of relative size d from the steady state has log-slope ~ t d / tau,
#: so the solver's jitter of 1e-9 reads as slopes of order one at t = 1e9 (a flowing
#: creep to t = 1e9 got a "tau_f" of 6.4e8 on its steps, measured).  Not looser: a
#: shallow minimum lies 1.4e-3 below the plateau (alpha 0.2, s_d 0.22, dsigma 0.4)
PLATEAU_RTOL = 1e-6


def step_extrema(t, gdot, slope, gamma, *, tau=1.0, t_min=1.0, min_rise=1e-3, gdot_steady=None,
                 near=None):
    """tau_m, gdot_min, tau_f, slope_f, gdot_f and gamma_f of a creep run located on the
    solver's step trace (its solution at every step end: ``t``, ``gdot``, the exact
    ``slope`` d ln gdot / d ln t and ``gamma``), by the rules of :func:`features`
    (first minimum after t_min with a rise of ``min_rise``; the log-slope maximum after
    it), the trace read up to where gdot is within ``PLATEAU_RTOL`` of its last value
    when that is the steady plateau (within 1e-2 of ``gdot_steady``).
    A dict over ``STEP_LOCATED``, NaN where there is none.  ``near``: the dict another
    run of the same program gave (a finer mesh of an extrapolation, the run of a
    companion): the extrema closest to its own are taken whatever their rise, and
    none where it has none, so that all runs locate the same ones."""
    out = dict.fromkeys(STEP_LOCATED, np.nan)
    t, g, m, gam = (np.asarray(a, dtype=float) for a in (t, gdot, slope, gamma))
    ok = (t > 0) & (g > 0) & np.isfinite(m) & np.isfinite(t)
    if gdot_steady is not None and np.isfinite(gdot_steady) and gdot_steady > 0 and ok.any():
        # the discrete plateau (the mesh moves it by ~tol from the exact gdot_steady): the
        # last rate, if the run ended on it
        g_end = g[np.flatnonzero(ok)[-1]]
        if abs(g_end / gdot_steady - 1.0) <= 1e-2:
            # from the start of the final plateau: where the rate enters the band for good
            # (a rate falling through the plateau value on its way to a shallow minimum
            # below it can touch the band before the minimum: the trace was cut there on
            # some meshes, and their minimum lost, measured)
            off = np.flatnonzero(ok & (np.abs(g / g_end - 1.0) > PLATEAU_RTOL))
            start = off[-1] + 1 if off.size else np.flatnonzero(ok)[0]
            ok[start + 1:] = False
    t, g, m, gam = t[ok], g[ok], m[ok], gam[ok]
    if t.size < MIN_POINTS or np.any(np.diff(t) <= 0):
        return out
    x, y = np.log(t), np.log(g)
    xmin = np.log(t_min * tau)
    # a polynomial through steps of a rate falling by decades may overshoot at a far end
    # (inf, then not used: features keeps its samples there)
    with np.errstate(over="ignore"):
        k0 = int(np.searchsorted(x, xmin))
        kmin, out["tau_m"], out["gdot_min"] = _first_minimum(
            x, y, m, xmin, k0, min_rise, near=None if near is None else near["tau_m"])
        if near is not None and not np.isfinite(near["tau_f"]):
            found = None
        else:
            _, _, found = _inflection(x, y, m, gam, kmin, k0,
                                      min_rise if near is None else 0.0)
    if found is not None:
        out.update(zip(("tau_f", "slope_f", "gdot_f", "gamma_f"), found))
    return out


def _creep_kernel(gdot, slope, gamma, Gamma, stop_reason, gdot_steady, tau, strain_unit,
                  *step_values, t, has_slope, has_gamma, has_Gamma, t_min, mu_min_tau_m,
                  steady_rtol, reach_rtol, steady_hold, gamma_floor, strain_tol, min_rise):
    nan = np.nan
    steps = dict(zip(STEP_LOCATED, (float(v) for v in step_values))) if step_values \
        else dict.fromkeys(STEP_LOCATED, nan)
    out = dict.fromkeys(NAMES, nan)
    out["arrest_rule"] = 0
    series = [gdot, slope] if has_slope else [gdot]
    idx = valid_prefix(t, *series, positive=[True, False][: len(series)])
    if idx.size < MIN_POINTS:
        out.update(mu_reason=MU_REASON.index("no_data"), tau_f_flag=TAU_F_FLAG.index("no_data"),
                   outcome=OUTCOME.index("no_data"))
        if str(stop_reason).strip().lower() == "arrested":
            # no positive rate to read (a sample frozen from the start: gdot == 0),
            # but the solver's verdict stands
            out.update(outcome=OUTCOME.index("arrested"),
                       arrest_rule=ARREST_RULE.index("solver_gamma_floor"))
        return tuple(out[k] for k in NAMES)
    tau = float(tau) if np.isfinite(tau) and tau > 0 else 1.0
    strain_unit = float(strain_unit) if np.isfinite(strain_unit) and strain_unit > 0 else 1.0
    tt = np.asarray(t, float)[idx]
    x = np.log(tt)
    y = np.log(np.asarray(gdot, float)[idx])
    mm = np.asarray(slope, float)[idx] if has_slope else local_derivative(x, y, 7)
    n = x.size
    out["t_last"] = tt[-1]
    out["nu_end"] = -mm[-1]
    G = None
    if has_Gamma:
        G = np.asarray(Gamma, float)[idx]
        if not np.all(np.isfinite(G)):
            G = None

    # ---- strain along the run (for gamma_f and gamma_inf)
    if has_gamma and np.all(np.isfinite(np.asarray(gamma, float)[idx])):
        gam = np.asarray(gamma, float)[idx]
    else:
        from scipy.integrate import cumulative_simpson

        # before the first sample, extrapolate gdot ~ t^m0 (m0 = its log-slope there)
        gd = np.exp(y)
        head = gd[0] * tt[0] / (1 + mm[0]) if mm[0] > -1 else nan
        gam = head + cumulative_simpson(gd, x=tt, initial=0.0)

    # ---- outcome
    sr = str(stop_reason).strip().lower()
    gs = float(gdot_steady) if gdot_steady is not None else nan
    g_lin = np.exp(y)
    floor, tail, rem = arrest_rule_mask(tt, g_lin, -mm, G, tau=tau, strain_unit=strain_unit,
                                        gamma_floor=gamma_floor, strain_tol=strain_tol)
    fired = np.flatnonzero(floor | tail)
    out["t_arrest_rule"] = tt[fired[0]] if fired.size else nan
    if sr == "steady":  # the solver's verdicts first
        outcome = 0
    elif sr == "arrested":
        outcome, out["arrest_rule"] = 1, ARREST_RULE.index("solver_gamma_floor")
    elif np.isfinite(gs) and gs > 0 and abs(g_lin[-1] / gs - 1) <= steady_rtol:
        outcome = 0
    elif _reached_steady(g_lin, tt, gs, reach_rtol, steady_hold):
        outcome = 0
    elif floor[-1]:
        outcome, out["arrest_rule"] = 1, ARREST_RULE.index("gamma_floor")
    elif tail[-1]:
        outcome, out["arrest_rule"] = 1, ARREST_RULE.index("converging_tail")
    else:
        outcome = 2
    out["outcome"] = outcome
    if outcome == 1:
        nu_e = -mm[-1]
        win = tt >= tt[-1] / TAIL_SPAN
        nu_lo = float(np.min(-mm[win]))
        if nu_e > 1:
            r_e = g_lin[-1] * tt[-1] / (nu_e - 1)
            r_lo = g_lin[-1] * tt[-1] / (nu_lo - 1) if nu_lo > 1 else np.inf
            out["gamma_inf"] = gam[-1] + r_e
            out["gamma_inf_err"] = abs(r_lo - r_e)
        else:
            out["gamma_inf"] = gam[-1]
            out["gamma_inf_err"] = np.inf

    # ---- tau_m: first minimum after t_min (a multiple of tau)
    xmin = np.log(t_min * tau)
    k0 = int(np.searchsorted(x, xmin))
    kmin, tau_m, gdot_min = _first_minimum(x, y, mm, xmin, k0, min_rise)
    if kmin is not None:
        out["tau_m"], out["gdot_min"] = _on_steps(
            (tau_m, gdot_min), (steps["tau_m"], steps["gdot_min"]), x, kmin - 1, kmin + 2)

    # ---- mu
    if kmin is None:
        out["mu_reason"] = MU_REASON.index("no_minimum_after_t_min")
    elif out["tau_m"] < mu_min_tau_m * tau:
        out["mu_reason"] = MU_REASON.index("creep_regime_shorter_than_one_decade")
    else:
        sel = (x >= xmin) & (x <= np.log(out["tau_m"]))
        if sel.sum() < 3:
            out["mu_reason"] = MU_REASON.index("too_few_points")
        else:
            xs, ys = x[sel], -y[sel]
            xm = xs.mean()
            sxx = np.sum((xs - xm) ** 2)
            mu = np.sum((xs - xm) * (ys - ys.mean())) / sxx
            resid = ys - ys.mean() - mu * (xs - xm)
            dof = xs.size - 2
            out["mu"] = mu
            out["mu_err"] = np.sqrt(np.sum(resid ** 2) / dof / sxx) if dof > 0 else nan
            out["mu_reason"] = MU_REASON.index("ok")

    # ---- tau_f
    if outcome == 1:
        out["tau_f"] = np.inf
        out["tau_f_flag"] = TAU_F_FLAG.index("arrested_infinite")
    else:
        kmax, flag, found = _inflection(x, y, mm, gam, kmin, k0, min_rise)
        out["tau_f_flag"] = flag
        if found is not None:
            names = ("tau_f", "slope_f", "gdot_f", "gamma_f")
            vals = _on_steps(found, tuple(steps[k] for k in names), x, kmax - 1, kmax + 1)
            out.update(zip(names, vals))

    # ---- steady rate
    out["gdot_inf"] = np.exp(y[-1]) if outcome == 0 else (0.0 if outcome == 1 else nan)
    return tuple(out[k] for k in NAMES)


def features(ds, *, t_min=1.0, mu_min_tau_m=10.0, steady_rtol=1e-3, reach_rtol=1e-2,
             steady_hold=3.0, gamma_floor=1e-12, strain_tol=1e-4, min_rise=1e-3,
             use_exact_slope=True) -> xr.Dataset:
    """Creep observables of one run (dim ``t``) or of a cube (extra parameter dims).

    Parameters
    ----------
    ds : xarray.Dataset
        A creep result following the contract: ``gdot`` over ``t`` (plus any
        parameter dims), optionally ``dlngdot_dlnt``, ``gamma`` and ``Gamma``;
        per-run ``stop_reason``, ``gdot_steady`` and the units ``tau``,
        ``sigma_c``, ``G0`` as attributes (single run) or as variables over the
        parameter dims (cube).  NaN-padded tails are cut.
    t_min : float
        Start of the creep regime, in units of tau (default 1).
    mu_min_tau_m : float
        mu is reported only when tau_m >= this many tau (default 10: one decade
        after t_min).
    steady_rtol : float
        Relative tolerance on gdot(t_end) vs gdot_steady for "fluidised".
    reach_rtol, steady_hold : float
        "fluidised" also when gdot stayed within ``reach_rtol`` of gdot_steady
        over a factor ``steady_hold`` in time (the solver's steady test without
        its slope part).
    gamma_floor : float
        Arrest when ``Gamma tau`` is below this and falling at the last sample
        (the solver's default floor).
    strain_tol : float
        Converging-tail arrest rule: the remaining strain of the power-law tail
        must be below this (in units of sigma_c/G0); see the module docstring.
    min_rise : float
        Minimum rise of ln gdot after a candidate minimum (tau_m) and through the
        slope maximum (tau_f); see the module docstring.
    use_exact_slope : bool
        Use the solver's ``dlngdot_dlnt`` when present (default).

    Returns
    -------
    xarray.Dataset with the variables listed in ``hlcreep.analysis.creep_features.NAMES``
    over the parameter dims; each carries units, long_name and description; codes
    carry CF ``flag_values``/``flag_meanings`` (decode with
    :func:`hlcreep.analysis.decode_flag`).  See the module docstring for the
    definitions.

    Examples
    --------
    >>> import hlcreep
    >>> f = hlcreep.features(hlcreep.creep(0.3, 0.28, dsigma=0.2))
    >>> round(float(f["tau_m"]), 2), round(float(f["tau_f"]), 2)
    (2.01, 8.64)
    >>> float(f["tau_f_err_est"]) < 1e-3 * float(f["tau_f"])
    True
    >>> str(hlcreep.analysis.decode_flag(f["outcome"]).values)
    'fluidised'
    """
    if isinstance(ds, xr.DataArray):
        ds = ds.to_dataset(name=ds.name or "gdot")
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"features() needs an xarray.Dataset, got {type(ds).__name__}")
    require_time(ds, what="creep dataset")
    require_vars(ds, ["gdot"], what="creep dataset")
    if T_DIM not in ds["gdot"].dims:
        raise ValueError(f"variable 'gdot' does not depend on {T_DIM!r}")
    for name, v in (("t_min", t_min), ("mu_min_tau_m", mu_min_tau_m), ("steady_hold", steady_hold),
                    ("strain_tol", strain_tol)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"features(): {name} must be finite and > 0, got {v!r}")
    t = time_values(ds)
    has_slope = bool(use_exact_slope and "dlngdot_dlnt" in ds.variables)
    has_gamma = "gamma" in ds.variables
    has_Gamma = "Gamma" in ds.variables and T_DIM in ds["Gamma"].dims
    gdot = ds["gdot"]
    slope = ds["dlngdot_dlnt"] if has_slope else gdot
    gamma = ds["gamma"] if has_gamma else gdot
    Gamma = ds["Gamma"] if has_Gamma else gdot
    sr = per_run(ds, "stop_reason", "", str)
    gs = per_run(ds, "gdot_steady", np.nan)
    tau = per_run(ds, "tau", 1.0)
    strain_unit = per_run(ds, "sigma_c", 1.0) / per_run(ds, "G0", 1.0)
    kwargs = dict(t=t, has_slope=has_slope, has_gamma=has_gamma, has_Gamma=has_Gamma,
                  t_min=float(t_min), mu_min_tau_m=float(mu_min_tau_m),
                  steady_rtol=float(steady_rtol), reach_rtol=float(reach_rtol),
                  steady_hold=float(steady_hold), gamma_floor=float(gamma_floor),
                  strain_tol=float(strain_tol), min_rise=float(min_rise))
    inputs = [gdot, slope, gamma, Gamma, sr, gs, tau, strain_unit]
    # per-run values: attributes of one run, variables of a cube (a cube concatenated from
    # runs carries the first run's attributes: they would be applied to every run)
    single = ds["gdot"].dims == (T_DIM,)
    has_steps = bool(use_exact_slope and all(
        f"{k}_steps" in ds.variables or (single and f"{k}_steps" in ds.attrs)
        for k in STEP_LOCATED))
    if has_steps:
        inputs += [ds[f"{k}_steps"] if f"{k}_steps" in ds.variables
                   else float(ds.attrs[f"{k}_steps"]) for k in STEP_LOCATED]
    res = lift(_creep_kernel, inputs, [[T_DIM]] * 4 + [[]] * (len(inputs) - 4), len(NAMES),
               _DTYPES, kwargs)
    attrs = {
        "analysis": "hlcreep.analysis.features",
        "slope_source": ("solver dlngdot_dlnt" if has_slope
                         else "7-point local polynomial derivative of ln gdot in ln t"),
        "extrema_source": ("the solver's step trace (<name>_steps) where it locates the same "
                           "extremum as the samples, else the samples" if has_steps
                           else "the samples"),
        "gamma_source": "gamma variable" if has_gamma else "cumulative Simpson integral of gdot (power-law head before t[0])",
        "t_min": float(t_min), "t_min_units": "tau",
        "mu_min_tau_m": float(mu_min_tau_m), "mu_min_tau_m_units": "tau",
        "steady_rtol": float(steady_rtol), "reach_rtol": float(reach_rtol),
        "steady_hold": float(steady_hold), "gamma_floor": float(gamma_floor),
        "gamma_floor_units": "1/tau", "strain_tol": float(strain_tol),
        "strain_tol_units": "sigma_c/G0", "tail_span": TAIL_SPAN, "min_rise": float(min_rise),
    }
    for k in ("alpha", "s_d", "dsigma", "sigma_ext", "sigma_y", "protocol", "scheme",
              "hlcreep_version", "tau"):
        if k in ds.attrs:
            attrs[f"source_{k}"] = ds.attrs[k]
    out = assemble(NAMES, res, _META, attrs)
    if "gdot_companion" in ds.variables:
        out = _companion_errors(out, ds, t_min=t_min, mu_min_tau_m=mu_min_tau_m,
                                steady_rtol=steady_rtol, reach_rtol=reach_rtol,
                                steady_hold=steady_hold, gamma_floor=gamma_floor,
                                strain_tol=strain_tol, min_rise=min_rise,
                                use_exact_slope=use_exact_slope)
    return out


#: observables that get an error estimate from the solver's companion run
ESTIMATED = ("tau_m", "tau_f", "gdot_min", "gdot_inf", "mu", "gamma_f")


def _has(ds, name):
    """A per-run value: a variable (a cube) or an attribute (one run)."""
    return name in ds.variables or name in ds.attrs


def _companion_dataset(ds):
    """The companion run's series and step-located values under the run's names (the
    companion keeps only those with an estimate: the others fall back to its samples)."""
    comp = ds.drop_vars(["gdot", "dlngdot_dlnt", "gdot_err_est", "Gamma", "gamma",
                         "gamma_err_est"] + [f"{k}_steps" for k in STEP_LOCATED],
                        errors="ignore")
    comp = comp.rename({"gdot_companion": "gdot"})
    for name in ("dlngdot_dlnt", "gamma"):
        if f"{name}_companion" in comp.variables:
            comp = comp.rename({f"{name}_companion": name})
    attrs = {k: v for k, v in comp.attrs.items()
             if k not in {f"{n}_steps" for n in STEP_LOCATED}}
    if all(_has(comp, f"{k}_steps_companion") for k in STEP_ESTIMATED):
        for k in STEP_LOCATED:
            src = f"{k}_steps_companion"
            if src in comp.variables:
                comp = comp.rename({src: f"{k}_steps"})
            elif src in attrs:
                attrs[f"{k}_steps"] = attrs.pop(src)
            else:  # no estimate kept: its samples
                attrs[f"{k}_steps"] = np.nan
    comp.attrs = attrs
    return comp


def _companion_errors(out, ds, **kw):
    """Error estimates of the observables from the solver's companion run (10 x rtol,
    a coarser mesh): ``<name>_err_est`` = |X - X_companion| / COMPANION_DIVISOR, the
    same estimate as the solver's ``gdot_err_est`` (:mod:`hlcreep.error_estimate`).
    The companion's outcome uses its own gdot and strain (it has no Gamma)."""
    from ..error_estimate import COMPANION_DIVISOR

    fc = features(_companion_dataset(ds), **kw)
    for name in ESTIMATED:
        if name not in out or name not in fc:
            continue
        with np.errstate(invalid="ignore"):
            err = np.abs(out[name] - fc[name]) / COMPANION_DIVISOR
        # +inf (arrested) in both: no error; finite in one only: unknown (NaN)
        both_inf = np.isinf(out[name]) & np.isinf(fc[name]) & (out[name] == fc[name])
        err = err.where(np.isfinite(out[name]) & np.isfinite(fc[name]))
        err = err.where(~both_inf, 0.0)
        out[f"{name}_err_est"] = err
        out[f"{name}_err_est"].attrs.update(
            units=out[name].attrs.get("units", "1"),
            long_name=f"estimated numerical error of {name}",
            description=(f"|{name} - {name} of the solver's companion run at 10 x rtol on a "
                         f"sqrt(10) x coarser mesh| / {COMPANION_DIVISOR:g} (mesh and time error)"))
    return out
