"""The optimisation: restarts, the tolerance ladder, noise, covariance, identifiability.

Definitions implemented
-----------------------
* Objective: ``sum_k r_k^2`` with the normalised residuals r_k of each point's
  noise model (:mod:`hlcreep.fitting.noise`): ``ln(y_data/y_model)/s_rel``
  (relative), ``(y_data - y_model)/s_abs`` (absolute) or
  ``(y_data - y_model)/sqrt(s_rel^2 y_model^2 + s_abs^2)`` (mixed).  Minimised by
  ``scipy.optimize.least_squares`` (trust region reflective, box bounds on alpha
  and on the logarithms of the scales).
* Restarts: the best few candidate starts (:mod:`hlcreep.fitting.start`) are each
  optimised at a coarse tolerance; the best result is polished at the fit
  tolerance.
* Numerical accuracy (``tol=None``): after polishing at tolerance ``tol`` the
  model is re-evaluated at ``tol/10``; the difference (in noise units) is the
  numerical error e of the predictions, and its effect on the parameters is the
  linearised shift ``delta = (J^T J)^-1 J^T e``.  If any ``|delta_k|`` exceeds 0.1
  standard errors, the fit is polished again at ``tol/10`` (down to 1e-8).  The
  Jacobian's finite-difference step follows the tolerance
  (:func:`hlcreep.fitting.evaluate.fd_step`).
* Noise: each group of points (one observable of one data set) has its noise
  model and levels, given or estimated from the residuals
  (:func:`hlcreep.fitting.noise.estimate`).  When the weights depend on the fit
  (a mixed model, or several groups of which one is estimated) the fit is
  reweighted and polished again, up to :data:`REWEIGHT_ROUNDS` times, until no
  weight changes by more than 1 %.
* Reduced chi^2 = ``sum_k r_k^2 / (N - p)`` with the final weights: a test of the
  model when every level is given, close to 1 by construction when levels are
  estimated.  With estimated levels the covariance is scaled by chi2_red (the
  usual unknown-variance least-squares covariance); with given levels it is not.
* Covariance of theta: ``(J^T J)^-1`` of the whitened Jacobian at the optimum (by
  SVD; directions with singular values below 1e-10 of the largest get infinite
  variance).  Standard errors of the user parameters by the delta method
  (``value * se(ln value)`` for the scales).
* Identifiable: a free parameter is flagged not identifiable when its standard
  error exceeds its value, or when its correlation with another free parameter
  exceeds 0.99 in magnitude in the model's scale-free variables (alpha, s_d/sigma_c,
  sigma_c, G0, tau): s_d and sigma_c enter the physics as their ratio, so in the
  user variables they are correlated near +1 whenever the ratio is better known
  than sigma_c, even when both are known to a fraction of a per cent.  A
  parameter that ends on a bound of the search (within 0.1 % of its range:
  alpha in [0.02, 1], the scales within a factor 1e4 of their starting values) is
  not identifiable either: the data push it out of the model's range and its
  linearised error means nothing.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.optimize import least_squares

from .evaluate import ModelError
from .parameters import ALPHA_BOUNDS, SCALE_RANGE, is_log

#: coarse tolerance of the restarts, first polishing tolerance, and the finest
TOL_COARSE = 1.0e-4
TOL_POLISH = 1.0e-5
TOL_FINEST = 1.0e-8
#: the numerical error may shift a parameter by at most this many standard errors
BIAS_LIMIT = 0.1
#: identifiability thresholds
CORR_LIMIT = 0.99
#: reweighting rounds when the weights depend on the fit (mixed noise, estimated groups)
REWEIGHT_ROUNDS = 3
#: residual of a failed model evaluation (per point, in noise units): a rejected step
_FAIL = 1.0e3


class Fitter:
    """Runs one fit of a :class:`hlcreep.fitting.problems.Problem`."""

    def __init__(self, problem, *, noise=None, tol=None, scales=None, max_nfev=None):
        """``noise``: {group name: :class:`hlcreep.fitting.noise.NoiseSpec`} (see
        ``problem.group_names``); None: every group relative or absolute as its fit
        space says, level estimated."""
        from .noise import NoiseSpec

        self.pb = problem
        self.tol_fixed = tol
        if noise is None:
            noise = {g: NoiseSpec("relative" if problem.log[g] else "absolute")
                     for g in problem.group_names}
        self.specs = {g: noise[g] for g in problem.group_names}
        self.noise_given = all(sp.given for sp in self.specs.values())
        self.scales = scales or {}
        self.max_nfev = max_nfev
        self.n_iter = 0
        self.n_nfev = 0
        self.n_njev = 0
        self.levels = {g: None for g in problem.group_names}  # estimated (s_rel, s_abs)
        self.reweights = 0
        self.weights = None

    # ------------------------------------------------------------------ weights
    def _set_weights(self, theta, tol):
        """1/sd per point from the noise specs, the estimated levels and (mixed) the model at theta."""
        from .noise import sd_of

        need_model = any(sp.model == "mixed" for sp in self.specs.values())
        m = self.pb.model_values(theta, tol) if need_model else np.ones(self.pb.Y.size)
        w = np.empty(self.pb.Y.size)
        for i, g in enumerate(self.pb.group_names):
            sel = self.pb.group == i
            w[sel] = 1.0 / sd_of(self.specs[g], m[sel], self.levels[g])
        old, self.weights = self.weights, w
        return math.inf if old is None else float(np.max(np.abs(w / old - 1.0)))

    def _needs_reweighting(self):
        """Whether the weights depend on the fit: mixed noise, or groups of unknown relative
        scale (several groups with at least one level estimated)."""
        specs = list(self.specs.values())
        if any(sp.model == "mixed" for sp in specs):
            return True
        return len(specs) > 1 and not all(sp.given for sp in specs)

    # ------------------------------------------------------------------ bounds
    def bounds(self):
        lo, hi = [], []
        for n in self.pb.free:
            if n == "alpha":
                lo.append(ALPHA_BOUNDS[0])
                hi.append(ALPHA_BOUNDS[1])
            else:
                s = math.log(self.scales[n])
                lo.append(s - math.log(SCALE_RANGE))
                hi.append(s + math.log(SCALE_RANGE))
        return np.array(lo), np.array(hi)

    def x_scale(self):
        return np.array([0.1 if n == "alpha" else 1.0 for n in self.pb.free])

    # ------------------------------------------------------------------ residuals
    def residuals(self, theta, tol):
        try:
            return self.weights * (self.pb.Y - self.pb.predictions(theta, tol))
        except ModelError:
            return np.full(self.pb.Y.size, _FAIL)

    def jacobian(self, theta, tol):
        try:
            return -self.weights[:, None] * self.pb.jacobian(theta, tol)
        except ModelError:
            # the point itself evaluated (the optimiser only asks for J at accepted
            # points); a failure here is a perturbation beyond the solver's range
            J = np.zeros((self.pb.Y.size, len(self.pb.free)))
            return J

    def optimise(self, theta0, tol, max_nfev):
        lo, hi = self.bounds()
        theta0 = np.clip(theta0, lo + 1e-9, hi - 1e-9)
        n = self.pb.Y.size
        sol = least_squares(
            lambda th: self.residuals(th, tol), theta0, jac=lambda th: self.jacobian(th, tol),
            bounds=(lo, hi), x_scale=self.x_scale(), method="trf",
            # the sum of squares needs to settle to ~1e-3 (0.03 standard errors in the
            # best-determined direction), not to machine precision
            ftol=max(1e-12, 1e-3 / max(n, 1)), xtol=1e-8, gtol=1e-10, max_nfev=max_nfev)
        self.n_iter += int(sol.nfev)
        self.n_nfev += int(sol.nfev)
        self.n_njev += int(sol.njev or 0)
        return sol

    # ------------------------------------------------------------------ driver
    def run(self, starts):
        """Fit from the candidate ``starts`` (dicts of parameter values)."""
        t0 = time.perf_counter()
        exact = self.pb.exact
        tol_coarse = TOL_COARSE if self.tol_fixed is None else max(self.tol_fixed, TOL_COARSE)
        tol = self.tol_fixed if self.tol_fixed is not None else TOL_POLISH
        if exact:
            tol_coarse = tol = 0.0
        self.restarts = []
        best = None
        for p in starts:
            th0 = self.pb.theta(p)
            if self.weights is None or any(sp.model == "mixed" for sp in self.specs.values()):
                try:
                    self._set_weights(th0, tol_coarse)
                except ModelError:
                    continue
            sol = self.optimise(th0, tol_coarse, max_nfev=self.max_nfev or 60)
            self.restarts.append(dict(start={k: float(v) for k, v in p.items()},
                                      cost=float(sol.cost), status=int(sol.status)))
            if best is None or sol.cost < best.cost:
                best, best_w = sol, self.weights
        if best is None:
            raise ValueError("no starting point could be evaluated")
        sol = best
        self.weights = best_w
        if not exact:
            sol = self.optimise(sol.x, tol, max_nfev=self.max_nfev or 100)
        if self._needs_reweighting():
            for _ in range(REWEIGHT_ROUNDS):
                self._update_levels(sol, tol)
                try:
                    change = self._set_weights(sol.x, tol)
                except ModelError:
                    break
                if change <= 0.01:
                    break
                self.reweights += 1
                sol = self.optimise(sol.x, tol, max_nfev=self.max_nfev or 100)
        self.ladder = []
        while not exact:
            check = self._bias_check(sol, tol)
            self.ladder.append(dict(tol=tol, bias_max=check))
            if self.tol_fixed is not None or check <= BIAS_LIMIT or tol / 10 < TOL_FINEST:
                break
            tol = float(f"{tol / 10.0:.1e}")
            sol = self.optimise(sol.x, tol, max_nfev=self.max_nfev or 100)
        self.tol = tol
        self.sol = sol
        self.wall_time = time.perf_counter() - t0
        return sol

    def _update_levels(self, sol, tol):
        """Estimate the levels not given of every group from the residuals at ``sol``."""
        from .noise import estimate

        r = sol.fun / self.weights  # unweighted residuals in fit space
        need_model = any(sp.model == "mixed" for sp in self.specs.values())
        m = self.pb.model_values(sol.x, tol) if need_model else np.ones(r.size)
        N, p = r.size, len(self.pb.free)
        for i, g in enumerate(self.pb.group_names):
            sp = self.specs[g]
            if sp.given:
                continue
            sel = self.pb.group == i
            n = int(sel.sum())
            dof = max(n - p * n / N, 1e-300)
            self.levels[g] = estimate(sp, r[sel], m[sel], n / dof)

    def noise_levels(self):
        """{group: (s_rel, s_abs)} as used by the final weights (given or estimated;
        None for a component the model does not have)."""
        out = {}
        for g, sp in self.specs.items():
            lv = self.levels[g] or (None, None)
            rel = sp.rel if sp.rel is not None else lv[0]
            ab = sp.abs if sp.abs is not None else lv[1]
            out[g] = (rel if sp.model != "absolute" else None, ab if sp.model != "relative" else None)
        return out

    def _bias_check(self, sol, tol):
        """max_k |delta_k| / se_k of the parameter shift due to the numerical error at ``tol``."""
        try:
            fine = self.weights * (self.pb.Y - self.pb.predictions(sol.x, tol / 10.0))
        except ModelError:
            return math.inf
        e = fine - sol.fun  # residual change = -(weighted prediction change)
        J = sol.jac
        scale = math.sqrt(max(2 * sol.cost / max(J.shape[0] - J.shape[1], 1), 1e-300)) \
            if not self.noise_given else 1.0
        cov = _covariance(J)
        se = np.sqrt(np.diag(cov)) * scale
        delta = np.linalg.lstsq(J, -e, rcond=None)[0]
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = np.abs(delta) / se
        ratio = ratio[np.isfinite(ratio)]
        self.bias = dict(tol=tol, delta=delta, se=se)
        return float(ratio.max()) if ratio.size else 0.0

    # ------------------------------------------------------------------ statistics
    def statistics(self):
        """Noise, chi^2, covariance of theta, standard errors, correlations, flags."""
        sol = self.sol
        N, p = sol.fun.size, len(self.pb.free)
        dof = N - p
        mixed = any(sp.model == "mixed" for sp in self.specs.values())
        if not self.noise_given or mixed:
            # levels estimated from the final residuals, and mixed standard deviations at the
            # final model (the optimiser's were those of the previous round); with estimated
            # levels the covariance is scaled by chi2_red (for one group of one-component
            # noise with weights 1 this is the usual s^2 (J^T J)^-1)
            if not self.noise_given:
                self._update_levels(sol, self.tol)
            self._set_weights(sol.x, self.tol)
            r = self.weights * (self.pb.Y - self.pb.predictions(sol.x, self.tol))
            J = -self.weights[:, None] * self.pb.jacobian(sol.x, self.tol)
        else:
            J = sol.jac
            r = sol.fun
        chi2_red = float(np.sum(r**2) / dof) if dof > 0 else math.nan
        scale = 1.0 if self.noise_given else (math.sqrt(chi2_red) if dof > 0 else math.nan)
        self.final_residuals = r
        noise = self.noise_levels()
        self._cov_theta_unscaled = _covariance(J)
        cov = self._cov_theta_unscaled * scale**2
        values = self.pb.params(sol.x)
        se_theta = np.sqrt(np.diag(cov))
        se = {}
        for n, s in zip(self.pb.free, se_theta):
            se[n] = float(values[n] * s) if is_log(n) else float(s)
        corr = _correlation(cov)
        corr_s = _correlation(self._scaled(cov))
        lo, hi = self.bounds()
        span = hi - lo
        at_bound = [n for k, n in enumerate(self.pb.free)
                    if min(sol.x[k] - lo[k], hi[k] - sol.x[k]) <= 1e-3 * span[k]]
        ident = {}
        for k, n in enumerate(self.pb.free):
            others = [abs(corr_s[k, j]) for j in range(p) if j != k]
            ok = math.isfinite(se[n]) and se[n] <= abs(values[n])
            ok = ok and all(math.isfinite(c) and c <= CORR_LIMIT for c in others)
            ident[n] = bool(ok) and n not in at_bound
        return dict(values=values, se=se, cov_theta=cov, corr=corr, corr_scaled=corr_s,
                    identifiable=ident, at_bound=at_bound, chi2_red=chi2_red, noise=noise, dof=dof, n_points=N,
                    noise_estimated=not self.noise_given, scale=scale,
                    noise_estimated_groups=[g for g, sp in self.specs.items() if not sp.given])

    def _scaled(self, cov):
        """Covariance in the scale-free variables: ln s_d -> ln(s_d/sigma_c) when both are free."""
        free = list(self.pb.free)
        widths = [n for n in free if n == "s_d" or n.startswith("s_d_")]
        if not widths or "sigma_c" not in free:
            return cov
        A = np.eye(len(free))
        for n in widths:
            A[free.index(n), free.index("sigma_c")] = -1.0
        return A @ cov @ A.T

    def s_d_rel(self, stats, name="s_d"):
        """s_d / sigma_c and its standard error (delta method in logs)."""
        v = stats["values"]
        if name not in v:
            return math.nan, math.nan
        free = list(self.pb.free)
        var = 0.0
        cov = stats["cov_theta"]
        for n in (name, "sigma_c"):
            if n in free:
                i = free.index(n)
                var += cov[i, i]
        if name in free and "sigma_c" in free:
            var -= 2 * cov[free.index(name), free.index("sigma_c")]
        rel = v[name] / v["sigma_c"]
        return rel, rel * math.sqrt(var) if var >= 0 else math.nan


def _covariance(J):
    """(J^T J)^-1 by SVD; directions with singular values < 1e-10 s_max get infinite variance."""
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    if s.size == 0 or not s[0] > 0:
        return np.full((J.shape[1], J.shape[1]), np.inf)
    inv = np.where(s > 1e-10 * s[0], 1.0 / np.where(s > 0, s, 1.0) ** 2, np.inf)
    with np.errstate(invalid="ignore"):
        cov = (Vt.T * inv) @ Vt
    if np.isinf(inv).any():
        null = np.abs(Vt[np.isinf(inv)]).max(axis=0) > 1e-12
        cov[null, :] = np.inf
        cov[:, null] = np.inf
        cov[np.ix_(~null, ~null)] = ((Vt.T * np.where(np.isinf(inv), 0.0, inv)) @ Vt)[np.ix_(~null, ~null)]
    return cov


def _correlation(cov):
    d = np.sqrt(np.diag(cov))
    with np.errstate(invalid="ignore", divide="ignore"):
        c = cov / np.outer(d, d)
    c[~np.isfinite(c)] = np.nan
    np.fill_diagonal(c, 1.0)
    return c
