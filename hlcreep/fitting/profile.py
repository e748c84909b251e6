"""Profile-likelihood intervals, for parameters whose linearised errors mislead.

The standard errors of a fit come from the covariance (J^T J)^-1 at the optimum:
exact for a model linear in its parameters, and misleading when the chi^2
valley is curved, as it is along a strong correlation (on a flow curve alpha and
sigma_c are correlated at 0.97: over 50 noise draws with 3 % noise the truth
lay within two standard errors of alpha in 86 % of the fits, not 95 %).

The profile of parameter j is ``chi2_p(v) = min over the others of chi2`` with
theta_j held at v (weights, i.e. noise levels, held at the fit's); the interval
is where ``chi2_p(v) - chi2_min <= DELTA_CHI2 * chi2_red_scale`` (chi2_red_scale
= 1 when the noise levels are given, chi2_red when they were estimated).
``DELTA_CHI2 = 4``: for a linear model this is exactly value +- 2 standard errors
(95.4 %), the interval the coverage criteria use.  Each side is bracketed by
steps of the linearised error and located by Brent's method; every profile point
is a least-squares fit of the other parameters from the previous one.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq, least_squares

from .evaluate import ModelError
from .parameters import is_log

#: chi^2 rise that bounds the interval (4: the analogue of +-2 standard errors)
DELTA_CHI2 = 4.0
#: correlation (scale-free variables) above which a parameter is called strongly correlated
STRONG_CORRELATION = 0.9
#: a side not bracketed within this many linearised errors is left open
MAX_STEPS = 8.0


def reason(name, stats, free):
    """Why the linearised error of ``name`` may mislead ('' when it should not)."""
    k = free.index(name)
    cs = stats["corr_scaled"]
    worst = max(((abs(cs[k, j]), free[j]) for j in range(len(free)) if j != k and np.isfinite(cs[k, j])),
                default=(0.0, ""))
    out = []
    if not stats["identifiable"][name]:
        out.append("not identifiable")
    if worst[0] > STRONG_CORRELATION:
        out.append(f"strongly correlated (|r| = {worst[0]:.3f} with {worst[1]})")
    return "; ".join(out)


def profile_interval(fitter, name, target=DELTA_CHI2):
    """(lo, hi) in user units of the profile-likelihood interval of ``name`` (NaN: open side)."""
    pb, sol = fitter.pb, fitter.sol
    free = list(pb.free)
    j = free.index(name)
    others = [i for i in range(len(free)) if i != j]
    tol = fitter.tol
    w = fitter.weights
    lo_b, hi_b = fitter.bounds()
    theta_hat = sol.x.copy()
    r0 = w * (pb.Y - pb.predictions(theta_hat, tol))
    chi2_min = float(r0 @ r0)
    dof = max(r0.size - len(free), 1)
    scale = 1.0 if fitter.noise_given else chi2_min / dof
    se = float(np.sqrt(max(fitter._cov_theta_unscaled[j, j], 0.0))) * math.sqrt(scale)
    if not (np.isfinite(se) and se > 0):
        return math.nan, math.nan, 0
    state = {"x": theta_hat[others].copy(), "n": 0}

    def full(v, x):
        th = theta_hat.copy()
        th[j] = v
        th[others] = x
        return th

    def rise(v):
        def res(x):
            try:
                return w * (pb.Y - pb.predictions(full(v, x), tol))
            except ModelError:
                return np.full(pb.Y.size, 1e3)

        def jac(x):
            try:
                return (-w[:, None] * pb.jacobian(full(v, x), tol))[:, others]
            except ModelError:
                return np.zeros((pb.Y.size, len(others)))

        state["n"] += 1
        if others:
            x0 = np.clip(state["x"], lo_b[others] + 1e-9, hi_b[others] - 1e-9)
            s = least_squares(res, x0, jac=jac, bounds=(lo_b[others], hi_b[others]), method="trf",
                              x_scale=fitter.x_scale()[others], ftol=1e-10, xtol=1e-10, gtol=1e-12,
                              max_nfev=200)
            state["x"] = s.x
            r = s.fun
        else:
            r = res(np.array([]))
        return float(r @ r - chi2_min) / scale - target

    ends = []
    for sgn in (-1.0, 1.0):
        state["x"] = theta_hat[others].copy()
        a, fa = theta_hat[j], -target
        t = 1.0
        found = None
        while t <= MAX_STEPS:
            v = theta_hat[j] + sgn * t * se * math.sqrt(target)
            v = min(max(v, lo_b[j] + 1e-9), hi_b[j] - 1e-9)
            fv = rise(v)
            if fv >= 0:
                found = (a, v, fa, fv)
                break
            if v in (lo_b[j] + 1e-9, hi_b[j] - 1e-9):
                break
            a, fa = v, fv
            t *= 1.6
        if found is None:
            ends.append(math.nan)
            continue
        a, b, _, _ = found
        try:
            ends.append(brentq(rise, a, b, xtol=1e-4 * se, rtol=1e-10, maxiter=30))
        except ValueError:
            ends.append(b)
    conv = math.exp if is_log(name) else float
    lo, hi = (conv(e) if np.isfinite(e) else math.nan for e in ends)
    return lo, hi, state["n"]


def attach_profiles(ds, fitter, stats, names=None):
    """Add ``<name>_lo`` / ``<name>_hi`` (profile-likelihood interval) for ``names``.

    ``names``: None: every free parameter whose linearised error may mislead
    (:func:`reason`: not identifiable, or scale-free correlation above
    :data:`STRONG_CORRELATION`); or a tuple of names."""
    import time

    free = list(fitter.pb.free)
    if names is None:
        names = [n for n in free if reason(n, stats, free)]
    else:
        names = list(names)
        for n in names:
            if n not in free:
                raise ValueError(f"profile: {n!r} is not a free parameter (free: {', '.join(free)})")
    t0 = time.perf_counter()
    n_fits = 0
    for n in names:
        lo, hi, k = profile_interval(fitter, n)
        n_fits += k
        units = ds[n].attrs.get("units", "")
        why = reason(n, stats, free) or "requested"
        for side, v in (("lo", lo), ("hi", hi)):
            ds[f"{n}_{side}"] = ((), float(v), dict(
                units=units, long_name=f"{'lower' if side == 'lo' else 'upper'} end of the profile-likelihood "
                f"interval of {n} (chi2 rise {DELTA_CHI2:g}: the analogue of +-2 standard errors; NaN: open)",
                interval_method="profile likelihood", reason=why))
    ds.attrs["profile_parameters"] = names
    ds.attrs["profile_description"] = (
        f"profile-likelihood intervals (chi2_p - chi2_min <= {DELTA_CHI2:g} chi2 scale) for the parameters "
        "whose linearised errors may mislead (strongly correlated or not identifiable)")
    ds.attrs["profile_time"] = float(time.perf_counter() - t0)
    ds.attrs["profile_fits"] = int(n_fits)
    return ds
