"""Starting values read off the data, and the candidate starts of the restarts.

Creep (rate gdot and/or strain gamma at stresses sigma_i):

* G0 from the elastic step: at times short against tau the strain is the step
  sigma_ext/G0, so G0 ~ median_i sigma_i / gamma_i(first time) (when the data hold
  gamma with the step);
* the late plateau: a curve whose log-slope over its last fifth (in ln t) is
  below 0.1 has fluidised, and its geometric mean there is the steady rate
  P_i = sigma_c/(G0 tau) gdot_nd(sigma_i/sigma_c; alpha) of the exact flow curve;
* sigma_c from the stress range: with two or more plateaus, the sigma_c that makes
  ln P_i - ln gdot_nd(sigma_i/sigma_c) constant (that constant is the rate scale
  sigma_c/(G0 tau), fitted again with tau below); otherwise sigma_c = max sigma_i / (sigma_y(alpha)/sigma_c + 0.1 or
  0.3), the stresses at which creep curves fluidise within a few decades of time;
* tau and the rate scale from the shift of the curve: ln gdot_data(t) =
  ln(sigma_c/(G0 tau)) + ln f(t/tau) is a shift in log-log of the scale-free curve
  f, fitted by a scan over ln tau with the rate scale profiled (it enters linearly).

These are tried for alpha in {0.2, 0.3, 0.4} and s_d/sigma_c in {0.15, 0.3}
(fixed values and ``x0`` replace the grid); every candidate costs one coarse run
per curve, and the best few (by the sum of squared log residuals) start the
restarts.  Start-up and flow curves: see :func:`startup_candidates`,
:func:`flow_curve_candidates`.
"""

from __future__ import annotations

import math

import numpy as np

from .evaluate import ModelError
from .parameters import ALPHA_BOUNDS, S_D_REL_BOUNDS

ALPHA_GRID = (0.2, 0.3, 0.4)
S_D_REL_GRID = (0.15, 0.3)
#: coarse tolerance of the candidate runs
TOL_CANDIDATES = 1.0e-3
#: scale-free time grid of the candidate runs (interpolated in ln t)
_T_ND = np.geomspace(1.0e-4, 1.0e6, 201)


def _plateau(t, y):
    """Geometric mean of y over the last fifth of ln t if flat there (|slope| < 0.1)."""
    t, y = np.asarray(t, float), np.asarray(y, float)
    ok = (t > 0) & (y > 0)
    t, y = t[ok], y[ok]
    if t.size < 5:
        return None
    lt = np.log(t)
    tail = lt >= lt[-1] - 0.2 * (lt[-1] - lt[0])
    if tail.sum() < 3:
        tail = np.arange(t.size) >= t.size - 3
    slope = np.polyfit(lt[tail], np.log(y[tail]), 1)[0]
    return float(np.exp(np.mean(np.log(y[tail])))) if abs(slope) < 0.1 else None


def _late_rate(t, gamma):
    """Rate from the strain's late linear rise (for data without gdot)."""
    t, g = np.asarray(t, float), np.asarray(gamma, float)
    if t.size < 5:
        return None
    k = max(3, t.size // 10)
    slope = np.polyfit(t[-k:], g[-k:], 1)[0]
    # linear flow: gamma grows like t at the end (d ln gamma / d ln t near 1)
    lslope = np.polyfit(np.log(t[-k:]), np.log(g[-k:]), 1)[0]
    return float(slope) if slope > 0 and lslope > 0.7 else None


def _alphas(fixed, x0):
    if "alpha" in fixed:
        return [fixed["alpha"]]
    if "alpha" in x0:
        return [x0["alpha"]]
    return list(ALPHA_GRID)


def _sigma_c_from_plateaus(a, levels, rates):
    """sigma_c making ln P_i - ln gdot_nd(sigma_i/sigma_c; a) constant; returns (sigma_c, rate scale)."""
    from ..stationary import gdot_of_sigma, yield_stress

    levels, rates = np.asarray(levels), np.asarray(rates)
    sy = yield_stress(a) if a < 0.5 else 0.0
    hi = levels.min() / (sy * 1.0001) if sy > 0 else levels.max() * 100
    lo = levels.max() / 5.0
    if not hi > lo:
        return None
    best = None
    for sc in np.geomspace(lo, hi, 40):
        g = np.array([gdot_of_sigma(a, s / sc) for s in levels])
        if not np.all(g > 0):
            continue
        off = np.log(rates) - np.log(g)
        v = float(np.var(off))
        if best is None or v < best[0]:
            best = (v, sc, float(np.exp(off.mean())))
    return None if best is None else best[1:]


def _score(cands, problem, p, *tol):
    """Append (sum of squared residuals, p) to ``cands``; a start the model cannot run
    (ModelError) is dropped."""
    try:
        ssr = float(np.sum((problem.Y - problem.predictions(problem.theta(p), *tol)) ** 2))
    except ModelError:
        return
    cands.append((ssr, p))


def _best(cands, n_best, x0):
    """The ``n_best`` candidates of least residual, the user's starting values over them."""
    out = [c[1] for c in sorted(cands, key=lambda c: c[0])[:n_best]]
    for p in out:
        p.update(x0)
    return out


def creep_candidates(problem, fixed, x0, ev, n_best=3):
    """Candidate starts (dicts of all five parameters), best first, for a creep fit."""
    from ..stationary import yield_stress

    levels = np.array([c.level for c in problem.curves])
    plateaus, g0s = [], []
    data = problem.data
    for c in problem.curves:
        P = None
        if "gdot" in c.obs:
            P = _plateau(c.t[c.obs["gdot"][0]], c.obs["gdot"][1])
        elif "gamma" in c.obs:
            P = _late_rate(c.t[c.obs["gamma"][0]], c.obs["gamma"][1])
        plateaus.append(P)
        # the elastic step, from the measured strain even when only the rate is fitted
        if "gamma" in data and problem.elastic:
            g = data["gamma"].sel(sigma_ext=c.level).values
            ok = np.isfinite(g) & (g > 0)
            if ok.any():
                g0s.append(c.level / g[ok][0])
    G0_read = float(np.median(g0s)) if g0s else None
    have = [i for i, P in enumerate(plateaus) if P is not None]
    cands = []
    for a in _alphas(fixed, x0):
        sy = yield_stress(a) if a < 0.5 else 0.0
        if "sigma_c" in fixed or "sigma_c" in x0:
            scs = [fixed.get("sigma_c", x0.get("sigma_c"))]
        elif len(have) >= 2:
            got = _sigma_c_from_plateaus(a, levels[have], [plateaus[i] for i in have])
            scs = [got[0]] if got else [levels.max() / (sy + 0.2)]
        else:
            scs = [levels.max() / (sy + 0.1), levels.max() / (sy + 0.3)]
        for sc in scs:
            if "s_d" in fixed or "s_d" in x0:
                rs = [fixed.get("s_d", x0.get("s_d")) / sc]
            else:
                rs = list(S_D_REL_GRID)
            for r in rs:
                if not S_D_REL_BOUNDS[0] <= r <= S_D_REL_BOUNDS[1]:
                    continue
                c = _shift_fit(problem, ev, a, r, sc, fixed, x0, G0_read)
                if c is not None:
                    cands.append(c)
    return _best(cands, n_best, x0)


def _shift_fit(problem, ev, a, r, sc, fixed, x0, G0_read):
    """Best (ln tau, rate scale) for the shape (a, r, sigma_c): returns (ssr, params) or None.

    For each ln tau of the scan the rate scale ln(sigma_c/(G0 tau)) is the mean offset
    of the data from the shifted scale-free curve (it enters linearly), unless G0 is
    known (fixed, or read off the elastic step): then it follows from tau."""
    curves = []
    try:
        for c in problem.curves:
            x = c.level / sc
            o = ev.creep(a, r, x, _T_ND, TOL_CANDIDATES)
            curves.append((c, x, np.log(o["gdot"]), np.log(o["gamma"] + problem.elastic * x)))
    except ModelError:
        return None
    lT = np.log(_T_ND)
    G0_fixed = fixed.get("G0", x0.get("G0"))
    tau_fixed = fixed.get("tau", x0.get("tau"))
    t_lo = min(c.t[c.t > 0].min() for c in problem.curves)
    t_hi = max(c.t.max() for c in problem.curves)
    if tau_fixed is not None:
        ltaus = [math.log(tau_fixed)]
    else:
        # tau such that the data span lies inside the scale-free grid, 0.05 steps in ln
        ltaus = np.arange(math.log(t_hi) - lT[-1] + 0.1, math.log(t_lo) - lT[0] - 0.1, 0.05)
    best = None
    for ltau in ltaus:
        # model (without the scale) and data in fit space; offset = ln(sigma_c/(G0 tau)) for gdot
        # and ln(sigma_c/G0) = offset + ln tau for gamma
        m_all, y_all = [], []
        for c, x, lg, lgam in curves:
            for obs, (idx, y) in c.obs.items():
                if obs not in problem.observables:
                    continue
                lt = np.log(np.maximum(c.t[idx], 1e-300)) - ltau
                base = lg if obs == "gdot" else lgam
                m = np.interp(lt, lT, base) + (0.0 if obs == "gdot" else ltau)
                m_all.append(m)
                y_all.append(np.log(y))
        m_all, y_all = np.concatenate(m_all), np.concatenate(y_all)
        G0 = G0_fixed if G0_fixed is not None else G0_read
        if G0 is not None:
            off = math.log(sc / (G0 * math.exp(ltau)))
        else:
            off = float(np.mean(y_all - m_all))
        ssr = float(np.sum((y_all - m_all - off) ** 2))
        if best is None or ssr < best[0]:
            tau = math.exp(ltau)
            best = (ssr, dict(alpha=a, s_d=r * sc, sigma_c=sc, tau=tau,
                              G0=G0 if G0 is not None else sc / (tau * math.exp(off))))
    if best is None:
        return None
    p = best[1]
    for k, v in fixed.items():
        p[k] = v
    return best


def startup_candidates(problem, fixed, x0, ev, n_best=3):
    """Candidate starts for a start-up fit.

    G0 from the initial elastic slope (sigma ~ G0 gdot t while t << tau); the
    late stresses S_i (last fifth of each curve) lie on the flow curve
    sigma_c Sigma(G0 tau gdot_i / sigma_c; alpha), from which sigma_c and tau follow
    for each alpha of the grid (a small exact least-squares fit); s_d/sigma_c
    from the grid."""
    from scipy.optimize import least_squares

    from ..stationary import yield_stress

    g0s, late, rates = [], [], []
    for c in problem.curves:
        idx, y = c.obs["sigma"]
        t = c.t[idx]
        k = max(1, t.size // 50)
        ok = (t[:k] > 0) & (y[:k] > 0)
        if ok.any():
            g0s.append(float(np.median(y[:k][ok] / (c.level * t[:k][ok]))))
        lt = np.log(np.maximum(t, 1e-300))
        tail = lt >= lt[-1] - 0.2 * (lt[-1] - lt[0])
        late.append(float(np.mean(y[tail])))
        rates.append(c.level)
    G0 = fixed.get("G0", x0.get("G0", float(np.median(g0s)) if g0s else None))
    late, rates = np.array(late), np.array(rates)
    cands = []
    for a in _alphas(fixed, x0):
        sy = yield_stress(a) if a < 0.5 else 0.05
        sc0 = fixed.get("sigma_c", x0.get("sigma_c", late.min() / (sy + 0.05)))
        tau0 = fixed.get("tau", x0.get("tau"))
        if G0 is None:
            G0 = 10.0 * sc0 / max(problem.curves[0].t.max() * problem.curves[0].level, 1e-300)
        if tau0 is None:
            tau0 = 0.01 * sc0 / (G0 * rates.min())  # start from slow flow
        free = [n for n in ("sigma_c", "tau") if n not in fixed and n not in x0]

        def res(th, a=a, sc0=sc0, tau0=tau0):
            v = dict(sigma_c=sc0, tau=tau0)
            v.update({n: math.exp(x) for n, x in zip(free, th)})
            try:
                S = ev.flow_curve(a, G0 * v["tau"] * rates / v["sigma_c"])["sigma"]
            except ModelError:
                return np.full(late.size, 1e3)
            return (v["sigma_c"] * S - late) / max(late.max(), 1e-300)

        v = dict(sigma_c=sc0, tau=tau0)
        if free and late.size >= 1:
            sol = least_squares(res, [math.log(v[n]) for n in free], max_nfev=200)
            v.update({n: math.exp(x) for n, x in zip(free, sol.x)})
        rs = [fixed.get("s_d", x0.get("s_d")) / v["sigma_c"]] if ("s_d" in fixed or "s_d" in x0) \
            else [0.1, 0.3]
        for r in rs:
            p = dict(alpha=a, s_d=r * v["sigma_c"], sigma_c=v["sigma_c"], G0=G0, tau=v["tau"])
            p.update(fixed)
            _score(cands, problem, p, TOL_CANDIDATES)
    return _best(cands, n_best, x0)


def flow_curve_candidates(problem, fixed, x0, ev, n_best=3):
    """Candidate starts for a flow-curve fit.

    For alpha on a grid: sigma_c from the lowest stress (close to the dynamic
    yield stress sigma_y(alpha) sigma_c at slow flow), G0 tau from the fastest point
    (the scale-free rate whose exact stress is sigma_max / sigma_c)."""
    from ..stationary import gdot_of_sigma, yield_stress

    c = problem.curves[0]
    gd, s = c.t, c.obs["sigma"][1]
    lo, hi = int(np.argmin(gd)), int(np.argmax(gd))
    cands = []
    grid = _alphas(fixed, x0) if ("alpha" in fixed or "alpha" in x0) else [0.1, 0.2, 0.3, 0.4]
    for a in grid:
        sy = yield_stress(a) if a < 0.5 else 0.0
        sc = fixed.get("sigma_c", x0.get("sigma_c", s[lo] / (sy + 0.02) if sy > 0 else s.max()))
        if "G0_tau" in fixed or "G0_tau" in x0:
            gt = fixed.get("G0_tau", x0.get("G0_tau"))
        else:
            g = gdot_of_sigma(a, s[hi] / sc) if s[hi] / sc > sy else 1.0
            gt = max(g, 1e-8) * sc / gd[hi]
        p = dict(alpha=a, sigma_c=sc, G0_tau=gt)
        p.update(fixed)
        _score(cands, problem, p)
    out = _best(cands, n_best, x0)
    for p in out:
        p["alpha"] = min(max(p["alpha"], ALPHA_BOUNDS[0]), ALPHA_BOUNDS[1])
    return out
