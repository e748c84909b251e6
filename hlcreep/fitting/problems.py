"""What is fitted: data vectors, model predictions and their Jacobians, per kind.

Each problem maps the internal parameters theta (alpha, and the logarithms of
the positive scales; :mod:`hlcreep.fitting.parameters`) to predictions ``Y`` of
the data in *fit space*: ``ln y`` for observables whose noise model is relative,
``y`` itself for absolute and mixed noise (:mod:`hlcreep.fitting.noise`).  The
residual of point k is ``(Y_data_k - Y_model_k) / sd_k``.  Each problem computes
its predictions and Jacobian in its *native* space (creep: ln y, from the
scaling; start-up and flow curve: y) and converts (d y = y d ln y).

Jacobians use the model's scaling.  With the scale-free solution f (units
sigma_c = G0 = tau = 1):

* creep:   gdot  = sigma_c/(G0 tau) f(t/tau; alpha, s_d/sigma_c, sigma_ext/sigma_c)
           gamma = sigma_c/G0 [F(t/tau; ...) + e sigma_ext/sigma_c]   (F = int f dt; e = 1
           when the data include the elastic step sigma_ext/G0 of the stress step)
* start-up: sigma = sigma_c S(t/tau; alpha, s_d/sigma_c, G0 gdot tau/sigma_c)
* flow curve: sigma = sigma_c Sigma(alpha, G0 tau gdot / sigma_c)

so the derivatives in ln G0 and ln tau (creep) are exact (-1, and -1 - d ln f/d ln t
from the solver's right-hand side), and only the derivatives in the scale-free
inputs (alpha, ln s_d/sigma_c, ln sigma_ext/sigma_c or ln g, ln t for start-up)
need forward differences (:func:`hlcreep.fitting.evaluate.fd_step`): 3 runs per
creep curve for a five-parameter Jacobian instead of 5.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .evaluate import Evaluator, ModelError, fd_step
from .parameters import KIND_PARAMS, from_theta, to_theta

#: observables whose predictions are computed in ln y (creep: the scaling is multiplicative)
RELATIVE = ("gdot", "gamma")


@dataclass
class Curve:
    """One measured curve: the imposed level and the finite points of each observable."""

    level: float
    t: np.ndarray  # times at which any observable of this curve was measured (union)
    obs: dict = field(default_factory=dict)  # name -> (index into t, values)


class Problem:
    """Common part: parameter vectors, data vectors, residual groups."""

    kind = None

    def __init__(self, data, observables, free, fixed, evaluator=None, log_space=None):
        self.names = KIND_PARAMS[self.kind]
        self.free = tuple(free)
        self.fixed = dict(fixed)
        self.observables = tuple(observables)
        self.ev = evaluator or Evaluator()
        self.data = data
        self.curves = self._curves(data)
        # fit space per observable: ln y (relative noise) or y; default: the native space
        log_space = dict(log_space or {})
        self.log = {o: bool(log_space.get(o, o in RELATIVE)) for o in self.observables}
        Y, groups = [], []
        for c in self.curves:
            for obs in self.observables:
                if obs in c.obs:
                    y = c.obs[obs][1]
                    if self.log[obs] and not np.all(y > 0):
                        k = int(np.nonzero(~(y > 0))[0][0])
                        where = (f" of the curve at {self.imposed} = {c.level:g}"
                                 if np.isfinite(c.level) else "")
                        raise ValueError(
                            f"{obs} = {y[k]:g} <= 0 (point {k + 1}{where}): a relative noise model needs "
                            f"positive data; use noise_model='mixed' or 'absolute' for {obs}")
                    Y.append(y)
                    groups.append(np.full(y.size, self.observables.index(obs)))
        self.y = np.concatenate(Y)
        self.group = np.concatenate(groups)
        native = np.array([o in RELATIVE for o in self.observables])[self.group]
        want = np.array([self.log[o] for o in self.observables])[self.group]
        # +1: native ln y, fitted in y; -1: native y, fitted in ln y
        self._conv = native.astype(int) - want.astype(int)
        self.Y = np.where(want, np.log(np.where(want, self.y, 1.0)), self.y)
        self.n_points = {o: int(np.sum(self.group == i)) for i, o in enumerate(self.observables)}
        self.group_names = list(self.observables)
        self.exact = self.kind == "flow_curve"

    # ---------------------------------------------------------------- fit space
    def predictions(self, theta, tol=None):
        """Y_model (fit space) in the order of ``self.Y``."""
        return self._to_fit_space(self._predict(theta, tol))[0]

    def model_values(self, theta, tol=None):
        """The model's values y_model (user units) in the order of ``self.Y``."""
        P = self._predict(theta, tol)
        is_log = np.array([o in RELATIVE for o in self.observables])[self.group]
        return np.where(is_log, np.exp(np.where(is_log, P, 0.0)), P)

    def jacobian(self, theta, tol=None):
        """dY_model/dtheta in fit space (rows: data points; columns: free parameters)."""
        J = self._jac(theta, tol)
        if not self._conv.any():
            return J
        _, factor = self._to_fit_space(self._predict(theta, tol))
        return J * factor[:, None]

    def _to_fit_space(self, P):
        """Native predictions -> fit space, and the factor d(fit space)/d(native)."""
        conv = self._conv
        if not conv.any():
            return P, np.ones(P.size)
        out = P.copy()
        factor = np.ones(P.size)
        up = conv == 1
        if up.any():
            out[up] = np.exp(P[up])
            factor[up] = out[up]
        down = conv == -1
        if down.any():
            if not np.all(P[down] > 0):
                raise ModelError("a model value <= 0 where the noise model is relative")
            out[down] = np.log(P[down])
            factor[down] = 1.0 / P[down]
        return out, factor

    # ---------------------------------------------------------------- parameters
    def params(self, theta):
        """All parameters in user units: the fixed ones and ``theta`` for the free ones."""
        p = dict(self.fixed)
        for name, th in zip(self.free, theta):
            p[name] = from_theta(name, th)
        return p

    def theta(self, values):
        return np.array([to_theta(n, values[n]) for n in self.free])

    # ---------------------------------------------------------------- data
    def _curves(self, data):
        """Curves from the Dataset: imposed level along the first dim, t along the second."""
        dim = self.imposed
        out = []
        for i, level in enumerate(data[dim].values):
            t = data["t"].values
            have = np.zeros(t.size, dtype=bool)
            vals = {}
            for obs in self.observables:
                y = data[obs].values[i]
                ok = np.isfinite(y)
                have |= ok
                vals[obs] = ok
            tt = t[have]
            c = Curve(float(level), tt)
            for obs in self.observables:
                ok = vals[obs][have]
                if ok.any():
                    c.obs[obs] = (np.nonzero(ok)[0], data[obs].values[i][have][ok])
            if c.obs:
                out.append(c)
        return out

    def _predict(self, theta, tol):
        """Predictions in the native space (ln y for gdot and gamma, y for sigma)."""
        raise NotImplementedError

    def curves_out(self, theta, tol):
        """Model curves in user units on the data's coordinates: {obs: array like data[obs]}."""
        raise NotImplementedError

    def _assemble(self, per_curve):
        """Concatenate per-curve {obs: values at the curve's times} in data order."""
        out = []
        for c, vals in zip(self.curves, per_curve):
            for obs in self.observables:
                if obs in c.obs:
                    out.append(vals[obs][c.obs[obs][0]])
        return np.concatenate(out)

    def scatter(self, flat):
        """Values in the order of ``self.Y`` -> {obs: array on the data grid (NaN elsewhere)}."""
        out = {o: np.full(self.data[o].shape, np.nan) for o in self.observables}
        t_all = self.data["t"].values
        levels = self.data[self.imposed].values
        k = 0
        for c in self.curves:
            i = int(np.nonzero(levels == c.level)[0][0])
            for obs in self.observables:
                if obs in c.obs:
                    idx = c.obs[obs][0]
                    out[obs][i, np.searchsorted(t_all, c.t[idx])] = flat[k:k + idx.size]
                    k += idx.size
        return out

    def _grid(self, per_curve_full, obs):
        """Per-curve model values (at each curve's times) -> array on the data grid."""
        arr = np.full(self.data[obs].shape, np.nan)
        t_all = self.data["t"].values
        levels = self.data[self.imposed].values
        for c, vals in zip(self.curves, per_curve_full):
            i = int(np.nonzero(levels == c.level)[0][0])
            arr[i, np.searchsorted(t_all, c.t)] = vals[obs]
        return arr


class CreepProblem(Problem):
    kind = "creep"
    imposed = "sigma_ext"

    def __init__(self, data, observables, free, fixed, elastic_step=True, evaluator=None,
                 log_space=None):
        self.elastic = 1.0 if elastic_step else 0.0
        super().__init__(data, observables, free, fixed, evaluator, log_space)

    def _nd(self, p):
        return p["alpha"], p["s_d"] / p["sigma_c"]

    def _run(self, a, r, x, t_nd, tol):
        return self.ev.creep(a, r, x, t_nd, tol)

    def _fit_space(self, o, x, p):
        """{obs: ln y} of one scale-free run ``o`` at sigma_ext/sigma_c = x."""
        out = {}
        if "gdot" in self.observables:
            out["gdot"] = np.log(o["gdot"]) + np.log(p["sigma_c"] / (p["G0"] * p["tau"]))
        if "gamma" in self.observables:
            out["gamma"] = np.log(o["gamma"] + self.elastic * x) + np.log(p["sigma_c"] / p["G0"])
        return out

    def _predict(self, theta, tol):
        p = self.params(theta)
        a, r = self._nd(p)
        per = []
        for c in self.curves:
            x = c.level / p["sigma_c"]
            per.append(self._fit_space(self._run(a, r, x, c.t / p["tau"], tol), x, p))
        return self._assemble(per)

    def curves_out(self, theta, tol):
        p = self.params(theta)
        a, r = self._nd(p)
        per = []
        for c in self.curves:
            x = c.level / p["sigma_c"]
            o = self._run(a, r, x, c.t / p["tau"], tol)
            per.append({"gdot": o["gdot"] * p["sigma_c"] / (p["G0"] * p["tau"]),
                        "gamma": (o["gamma"] + self.elastic * x) * p["sigma_c"] / p["G0"]})
        return {obs: self._grid(per, obs) for obs in self.observables}

    def _jac(self, theta, tol):
        """d(ln y_model)/dtheta (rows: data points; columns: free parameters)."""
        p = self.params(theta)
        a, r = self._nd(p)
        h = fd_step(tol)
        need_a = "alpha" in self.free
        need_r = "s_d" in self.free or "sigma_c" in self.free
        need_x = "sigma_c" in self.free
        per = []
        for c in self.curves:
            x = c.level / p["sigma_c"]
            t_nd = c.t / p["tau"]
            o = self._run(a, r, x, t_nd, tol)
            Y0 = self._fit_space(o, x, p)
            d = {}
            if need_a:
                ha = h * a
                Y1 = self._fit_space(self._run(a + ha, r, x, t_nd, tol), x, p)
                d["a"] = {k: (Y1[k] - Y0[k]) / ha for k in Y0}
            if need_r:
                Y1 = self._fit_space(self._run(a, r * np.exp(h), x, t_nd, tol), x, p)
                d["r"] = {k: (Y1[k] - Y0[k]) / h for k in Y0}
            if need_x:
                x1 = x * np.exp(h)
                Y1 = self._fit_space(self._run(a, r, x1, t_nd, tol), x1, p)
                d["x"] = {k: (Y1[k] - Y0[k]) / h for k in Y0}
            cols = {}
            for k in Y0:
                n = Y0[k].size
                # d ln y / d ln t of the scale-free curve (exact slope for gdot)
                if k == "gdot":
                    dlnt = o["slope"]
                else:
                    dlnt = t_nd * o["gdot"] / (o["gamma"] + self.elastic * x)
                col = {"alpha": d["a"][k] if need_a else None,
                       "s_d": d["r"][k] if need_r else None,
                       "sigma_c": (1.0 - d["r"][k] - d["x"][k]) if need_x else None,
                       "G0": np.full(n, -1.0),
                       "tau": (-1.0 - dlnt) if k == "gdot" else -dlnt}
                cols[k] = np.column_stack([col[name] for name in self.free])
            per.append(cols)
        return self._assemble(per)


class StartupProblem(Problem):
    kind = "startup"
    imposed = "gdot"

    def _run(self, a, r, g, t_nd, tol):
        return self.ev.startup(a, r, g, t_nd, tol)["sigma"]

    def _g(self, p, level):
        return p["G0"] * level * p["tau"] / p["sigma_c"]

    def _predict(self, theta, tol):
        p = self.params(theta)
        a, r = p["alpha"], p["s_d"] / p["sigma_c"]
        per = []
        for c in self.curves:
            per.append({"sigma": p["sigma_c"] * self._run(a, r, self._g(p, c.level), c.t / p["tau"], tol)})
        return self._assemble(per)

    def curves_out(self, theta, tol):
        p = self.params(theta)
        a, r = p["alpha"], p["s_d"] / p["sigma_c"]
        per = [{"sigma": p["sigma_c"] * self._run(a, r, self._g(p, c.level), c.t / p["tau"], tol)}
               for c in self.curves]
        return {"sigma": self._grid(per, "sigma")}

    def _jac(self, theta, tol):
        p = self.params(theta)
        sc = p["sigma_c"]
        a, r = p["alpha"], p["s_d"] / sc
        h = fd_step(tol)
        free = set(self.free)
        need = {"a": "alpha" in free, "r": bool(free & {"s_d", "sigma_c"}),
                "g": bool(free & {"sigma_c", "G0", "tau"}), "t": "tau" in free}
        per = []
        for c in self.curves:
            g = self._g(p, c.level)
            t_nd = c.t / p["tau"]
            S0 = self._run(a, r, g, t_nd, tol)
            d = {}
            if need["a"]:
                d["a"] = (self._run(a + h * a, r, g, t_nd, tol) - S0) / (h * a)
            if need["r"]:
                d["r"] = (self._run(a, r * np.exp(h), g, t_nd, tol) - S0) / h
            if need["g"]:
                d["g"] = (self._run(a, r, g * np.exp(h), t_nd, tol) - S0) / h
            if need["t"]:
                d["t"] = (self._run(a, r, g, t_nd * np.exp(h), tol) - S0) / h
            col = {"alpha": sc * d.get("a", 0.0), "s_d": sc * d.get("r", 0.0),
                   "sigma_c": sc * (S0 - d.get("r", 0.0) - d.get("g", 0.0)),
                   "G0": sc * d.get("g", 0.0), "tau": sc * (d.get("g", 0.0) - d.get("t", 0.0))}
            per.append({"sigma": np.column_stack([np.broadcast_to(col[n], S0.shape) for n in self.free])})
        return self._assemble(per)


class FlowCurveProblem(Problem):
    kind = "flow_curve"
    imposed = "gdot"

    def _curves(self, data):
        y = data["sigma"].values
        ok = np.isfinite(y)
        c = Curve(np.nan, data["gdot"].values[ok])
        c.obs["sigma"] = (np.arange(int(ok.sum())), y[ok])
        self._ok = ok
        return [c]

    def _g(self, p):
        return p["G0_tau"] * self.curves[0].t / p["sigma_c"]

    def scatter(self, flat):
        arr = np.full(self.data["sigma"].shape, np.nan)
        arr[self._ok] = flat
        return {"sigma": arr}

    def _predict(self, theta, tol=None):
        p = self.params(theta)
        return p["sigma_c"] * self.ev.flow_curve(p["alpha"], self._g(p))["sigma"]

    def curves_out(self, theta, tol=None):
        arr = np.full(self.data["sigma"].shape, np.nan)
        arr[self._ok] = self._predict(theta)
        return {"sigma": arr}

    def _jac(self, theta, tol=None):
        p = self.params(theta)
        sc, a = p["sigma_c"], p["alpha"]
        g = self._g(p)
        h = 1.0e-6  # the stationary stress is exact to ~1e-13: a small step is safe
        S0 = self.ev.flow_curve(a, g)["sigma"]
        dA = (self.ev.flow_curve(a + h * a, g)["sigma"] - S0) / (h * a) if "alpha" in self.free else 0.0
        dG = (self.ev.flow_curve(a, g * np.exp(h))["sigma"] - S0) / h \
            if {"sigma_c", "G0_tau"} & set(self.free) else 0.0
        col = {"alpha": sc * dA, "sigma_c": sc * (S0 - dG), "G0_tau": sc * dG}
        return np.column_stack([np.broadcast_to(col[n], S0.shape) for n in self.free])
