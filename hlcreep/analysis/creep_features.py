"""Per-run creep observables: tau_m, gdot_min, tau_f, mu, gdot_inf, outcome.

Definitions (DESIGN §3, refined here where the paper is loose)
---------------------------------------------------------------
Let ``x = ln t``, ``y = ln gdot`` and ``m = dy/dx = d ln gdot / d ln t``.

* ``m`` is the solver's ``dlngdot_dlnt`` (computed from the ODE right-hand
  side) when present, otherwise the derivative of the 7-point interpolating
  polynomial of ``y`` in ``x`` at each sample (6th order in the spacing).
* ``tau_m`` is the first minimum of gdot at ``t >= t_min`` (= 1): the first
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
  DESIGN wording: when there is no minimum after ``t_min`` and the largest
  slope after ``t_min`` is on its left edge (the run was already
  accelerating at ``t = 1``, large s_d or dsigma), the search is extended back
  to the last minimum of gdot before ``t_min`` (or the first sample), and
  ``tau_f_flag`` says ``inflection_before_t1``.
* ``outcome``: ``fluidised`` if ``stop_reason == "steady"``, or if the last
  gdot is within ``steady_rtol`` (1e-3) of ``gdot_steady``; ``arrested`` if
  ``stop_reason == "arrested"``, or if at the end of the run ``m`` is below
  ``-arrest_slope`` (default -5; a power-law creep has ``m`` of order -1) and
  has decreased over each of the last ``n_tail`` samples (ln gdot concave down
  in ln t, falling faster than any power law: an exponential has
  ``m = -t/t_decay``); ``undecided`` otherwise; ``no_data`` when fewer than 5
  valid samples exist.  For arrested runs ``tau_f = +inf`` (not missing).  For
  undecided runs ``tau_f`` is reported if an interior maximum of ``m`` was
  found (the inflection is then already behind; ``tau_f_flag`` tells),
  otherwise NaN.
* ``mu``: least-squares slope of ``-ln gdot`` against ``ln t`` over the samples
  in ``[t_min, tau_m]``, only when ``tau_m >= mu_min_tau_m`` (10, one decade);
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

_META = {
    "tau_m": m("tau", "time of the first minimum of the strain rate",
               "first minimum of gdot(t) for t >= t_min (=1), the zero crossing of "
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
            "reported only when tau_m >= 10 (one decade of creep)"),
    "mu_err": m("1", "standard error of the creep exponent",
                "OLS standard error of mu from the fit residuals"),
    "mu_reason": m("1", "why mu is or is not reported", "reason code for mu",
                   **flag_attrs(MU_REASON)),
    "tau_f_flag": m("1", "how tau_f was obtained", "flag for tau_f", **flag_attrs(TAU_F_FLAG)),
    "gdot_inf": m("1/tau", "steady strain rate",
                  "gdot at the last valid sample for fluidised runs, 0 for arrested runs, "
                  "NaN for undecided runs"),
    "outcome": m("1", "outcome of the creep run",
                 "fluidised: reached steady flow (stop_reason steady, or final gdot within "
                 "steady_rtol of gdot_steady); arrested: stop_reason arrested or gdot decays "
                 "faster than any power law at the end; undecided otherwise",
                 **flag_attrs(OUTCOME)),
    "t_last": m("tau", "last valid output time", "largest t with a finite positive gdot"),
}
NAMES = tuple(_META)
_DTYPES = tuple(np.int32 if n in ("mu_reason", "tau_f_flag", "outcome") else float for n in NAMES)


def _creep_kernel(gdot, slope, gamma, stop_reason, gdot_steady, *, t, has_slope, has_gamma,
                  t_min, mu_min_tau_m, steady_rtol, arrest_slope, n_tail, min_rise):
    nan = np.nan
    out = dict.fromkeys(NAMES, nan)
    series = [gdot, slope] if has_slope else [gdot]
    idx = valid_prefix(t, *series, positive=[True, False][: len(series)])
    if idx.size < MIN_POINTS:
        out.update(mu_reason=MU_REASON.index("no_data"), tau_f_flag=TAU_F_FLAG.index("no_data"),
                   outcome=OUTCOME.index("no_data"))
        return tuple(out[k] for k in NAMES)
    tt = np.asarray(t, float)[idx]
    x = np.log(tt)
    y = np.log(np.asarray(gdot, float)[idx])
    mm = np.asarray(slope, float)[idx] if has_slope else local_derivative(x, y, 7)
    n = x.size
    out["t_last"] = tt[-1]

    # ---- outcome
    sr = str(stop_reason).strip().lower()
    gs = float(gdot_steady) if gdot_steady is not None else nan
    nt = int(min(n_tail, n - 1))
    tail = mm[-(nt + 1):]
    arrest_shape = mm[-1] < -arrest_slope and np.all(np.diff(tail) < 0)
    if sr == "steady":
        outcome = 0
    elif sr == "arrested":
        outcome = 1
    elif np.isfinite(gs) and gs > 0 and abs(np.exp(y[-1]) / gs - 1) <= steady_rtol:
        outcome = 0
    elif arrest_shape:
        outcome = 1
    else:
        outcome = 2
    out["outcome"] = outcome

    # ---- tau_m: first minimum after t_min
    xmin = np.log(t_min)
    k0 = int(np.searchsorted(x, xmin))
    kstart = max(k0 - 1, 0)
    cross = np.flatnonzero((mm[kstart:-1] < 0) & (mm[kstart + 1:] >= 0)) + kstart
    kmin = None
    for c in cross:
        if y[c:].max() - min(y[c], y[c + 1]) <= min_rise:
            continue
        xr_ = local_root(x, mm, c)
        if xr_ < xmin:
            continue
        kmin = c
        out["tau_m"] = np.exp(xr_)
        out["gdot_min"] = np.exp(local_value(x, y, xr_))
        break

    # ---- mu
    if kmin is None:
        out["mu_reason"] = MU_REASON.index("no_minimum_after_t_min")
    elif out["tau_m"] < mu_min_tau_m:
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
        if 0 < kmax < n - 1 and mm[kmax] > 0 and rise >= min_rise:
            xf, mf = local_extremum(x, mm, kmax, "max")
            out["tau_f"] = np.exp(xf)
            out["slope_f"] = mf
            out["gdot_f"] = np.exp(local_value(x, y, xf))
            if has_gamma:
                g = np.asarray(gamma, float)[idx]
                out["gamma_f"] = local_value(x, g, xf) if np.all(np.isfinite(g)) else nan
            else:
                from scipy.integrate import cumulative_simpson

                # before the first sample, extrapolate gdot ~ t^m0 (m0 = its log-slope there)
                gd = np.exp(y)
                head = gd[0] * tt[0] / (1 + mm[0]) if mm[0] > -1 else nan
                g = head + cumulative_simpson(gd, x=tt, initial=0.0)
                out["gamma_f"] = local_value(x, g, xf)
            out["tau_f_flag"] = flag
        else:
            out["tau_f_flag"] = TAU_F_FLAG.index("no_rising_inflection")

    # ---- steady rate
    out["gdot_inf"] = np.exp(y[-1]) if outcome == 0 else (0.0 if outcome == 1 else nan)
    return tuple(out[k] for k in NAMES)


def features(ds, *, t_min=1.0, mu_min_tau_m=10.0, steady_rtol=1e-3, arrest_slope=5.0,
             n_tail=5, min_rise=1e-3, use_exact_slope=True) -> xr.Dataset:
    """Creep observables of one run (dim ``t``) or of a cube (extra parameter dims).

    Parameters
    ----------
    ds : xarray.Dataset
        A creep result following the contract: ``gdot`` over ``t`` (plus any
        parameter dims), optionally ``dlngdot_dlnt`` and ``gamma``; per-run
        ``stop_reason`` and ``gdot_steady`` as attributes (single run) or as
        variables over the parameter dims (cube).  NaN-padded tails are cut.
    t_min : float
        Start of the creep regime (tau = 1).
    mu_min_tau_m : float
        mu is reported only when tau_m >= this (one decade after t_min).
    steady_rtol : float
        Relative tolerance on gdot(t_end) vs gdot_steady for "fluidised".
    arrest_slope, n_tail : float, int
        Data-based arrest test: final log-slope below -arrest_slope and
        decreasing over the last n_tail samples.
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
    """
    if isinstance(ds, xr.DataArray):
        ds = ds.to_dataset(name=ds.name or "gdot")
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"features() needs an xarray.Dataset, got {type(ds).__name__}")
    require_time(ds, what="creep dataset")
    require_vars(ds, ["gdot"], what="creep dataset")
    if T_DIM not in ds["gdot"].dims:
        raise ValueError(f"variable 'gdot' does not depend on {T_DIM!r}")
    t = time_values(ds)
    has_slope = bool(use_exact_slope and "dlngdot_dlnt" in ds.variables)
    has_gamma = "gamma" in ds.variables
    gdot = ds["gdot"]
    slope = ds["dlngdot_dlnt"] if has_slope else gdot
    gamma = ds["gamma"] if has_gamma else gdot
    sr = per_run(ds, "stop_reason", "", str)
    gs = per_run(ds, "gdot_steady", np.nan)
    kwargs = dict(t=t, has_slope=has_slope, has_gamma=has_gamma, t_min=float(t_min),
                  mu_min_tau_m=float(mu_min_tau_m), steady_rtol=float(steady_rtol),
                  arrest_slope=float(arrest_slope), n_tail=int(n_tail), min_rise=float(min_rise))
    res = lift(_creep_kernel, [gdot, slope, gamma, sr, gs],
               [[T_DIM], [T_DIM], [T_DIM], [], []], len(NAMES), _DTYPES, kwargs)
    attrs = {
        "analysis": "hlcreep.analysis.features",
        "slope_source": ("solver dlngdot_dlnt" if has_slope
                         else "7-point local polynomial derivative of ln gdot in ln t"),
        "gamma_source": "gamma variable" if has_gamma else "cumulative Simpson integral of gdot (power-law head before t[0])",
        "t_min": float(t_min), "mu_min_tau_m": float(mu_min_tau_m),
        "steady_rtol": float(steady_rtol), "arrest_slope": float(arrest_slope),
        "n_tail": int(n_tail), "min_rise": float(min_rise),
    }
    for k in ("alpha", "s_d", "dsigma", "sigma_ext", "sigma_y", "protocol", "scheme",
              "hlcreep_version"):
        if k in ds.attrs:
            attrs[f"source_{k}"] = ds.attrs[k]
    out = assemble(NAMES, res, _META, attrs)
    if "gdot_companion" in ds.variables:
        out = _companion_errors(out, ds, t_min=t_min, mu_min_tau_m=mu_min_tau_m,
                                steady_rtol=steady_rtol, arrest_slope=arrest_slope, n_tail=n_tail,
                                min_rise=min_rise, use_exact_slope=use_exact_slope)
    return out


def _companion_errors(out, ds, **kw):
    """tau_m / tau_f error estimates from the solver's companion run (10 x rtol).

    Same estimate as the solver's ``gdot_err_est``: |X - X_companion| / 3.
    """
    comp = ds.drop_vars(["gdot", "dlngdot_dlnt", "gdot_err_est"], errors="ignore")
    comp = comp.rename({"gdot_companion": "gdot"})
    if "dlngdot_dlnt_companion" in comp.variables:
        comp = comp.rename({"dlngdot_dlnt_companion": "dlngdot_dlnt"})
    fc = features(comp, **kw)
    for name in ("tau_m", "tau_f"):
        with np.errstate(invalid="ignore"):
            err = np.abs(out[name] - fc[name]) / 3.0
        out[f"{name}_err_est"] = err.where(np.isfinite(out[name]) & np.isfinite(fc[name]))
        out[f"{name}_err_est"].attrs.update(
            units=out[name].attrs.get("units", "tau"),
            long_name=f"estimated error of {name}",
            description=(f"|{name} - {name} of the solver's companion run at 10 x rtol| / 3 "
                         "(mesh and time error; conservative)"))
    return out
