"""Noise models of measured observables: relative, absolute, and mixed.

A rheometer's stress (and the rate or strain it derives from the motor's
position) is accurate to a fraction of its value, plus an absolute floor set by
the torque (or displacement) resolution.  The three models, for one point with
datum ``y`` and model value ``m``, and the normalised residual ``r`` that the fit
minimises as ``sum r^2``:

* ``"relative"``: ``ln y = ln m + e``, ``e ~ N(0, s_rel^2)``;
  ``r = ln(y / m) / s_rel`` (for small s_rel the same as ``y = m (1 + s_rel e)``;
  it needs y > 0).
* ``"absolute"``: ``y = m + e``, ``e ~ N(0, s_abs^2)``; ``r = (y - m) / s_abs``.
* ``"mixed"``: ``y = m + e``, ``e ~ N(0, s_rel^2 m^2 + s_abs^2)``;
  ``r = (y - m) / sqrt(s_rel^2 m^2 + s_abs^2)``.  The variance depends on the
  model: it is evaluated at the current estimate and held fixed while the
  optimiser runs, then updated and the fit polished again (iteratively
  reweighted least squares, which converges to the generalised least-squares
  estimate; putting the variance inside the residual would pull the fit towards
  larger m, where the residuals weigh less).

Noise levels that are not given are estimated from the residuals: ``s_rel`` or
``s_abs`` of a one-component model as ``sqrt(SSR / (n - p n / N))`` of its
group's unnormalised residuals (n points of N, p free parameters); the two
components of a mixed model by maximum likelihood of the residuals,
``min sum_k [res_k^2 / v_k + ln v_k]`` with ``v_k = s_rel^2 m_k^2 + s_abs^2``,
then scaled by the same ``n / (n - p n / N)`` for the degrees of freedom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .parameters import positive_number

MODELS = ("relative", "absolute", "mixed")

#: defaults per (kind, observable): rheometer errors are relative; a start-up's stress
#: starts from zero, where only the absolute floor of the torque resolution is left
DEFAULTS = {
    ("creep", "gdot"): "relative",
    ("creep", "gamma"): "relative",
    ("startup", "sigma"): "mixed",
    ("flow_curve", "sigma"): "relative",
}

DEFINITIONS = {
    "relative": "ln y_data = ln y_model + e, e ~ N(0, s_rel^2); residual ln(y_data/y_model)",
    "absolute": "y_data = y_model + e, e ~ N(0, s_abs^2); residual y_data - y_model",
    "mixed": ("y_data = y_model + e, e ~ N(0, s_rel^2 y_model^2 + s_abs^2) (a relative part and an "
              "absolute floor); residual y_data - y_model, normalised by "
              "sqrt(s_rel^2 y_model^2 + s_abs^2) at the fitted model"),
}


@dataclass
class NoiseSpec:
    """The noise model of one group of points (one observable of one data set).

    ``rel`` / ``abs`` are the given levels (None: estimated from the residuals);
    a relative model has no ``abs`` and an absolute one no ``rel``."""

    model: str
    rel: float | None = None
    abs: float | None = None
    given: bool = False

    @property
    def log_space(self):
        return self.model == "relative"

    def describe(self, units=""):
        lv = []
        if self.model in ("relative", "mixed"):
            lv.append(f"s_rel = {self.rel:.4g}" if self.rel is not None else "s_rel estimated")
        if self.model in ("absolute", "mixed"):
            u = f" {units}" if units and units != "1" else ""
            lv.append(f"s_abs = {self.abs:.4g}{u}" if self.abs is not None else "s_abs estimated")
        return f"{self.model} ({', '.join(lv)}): {DEFINITIONS[self.model]}"


def resolve(kind, observables, noise_model=None, noise=None, prefix=""):
    """{observable: NoiseSpec} from the user's ``noise_model=`` and ``noise=``.

    Parameters
    ----------
    kind : ``"creep"``, ``"startup"`` or ``"flow_curve"``
    observables : the observables fitted
    noise_model : None (the defaults, :data:`DEFAULTS`), one of ``"relative"``,
        ``"absolute"``, ``"mixed"``, or ``{observable: model}``
    noise : None (every level estimated), a number (the level of every
        observable: relative or absolute by its model), or ``{observable: level}``
        where a mixed model's level is ``(s_rel, s_abs)`` or
        ``{"relative": s_rel, "absolute": s_abs}`` (either may be None: estimated)
    prefix : prepended to the observable in error messages (data set of a joint fit)

    Raises
    ------
    ValueError
        naming the observable for an unknown model, a level that is not a
        positive number, a single number given for a mixed model, or a noise
        entry for an observable that is not fitted.
    """
    obs = tuple(observables)
    if noise_model is None or isinstance(noise_model, str):
        models = {o: noise_model or DEFAULTS[(kind, o)] for o in obs}
    elif isinstance(noise_model, dict):
        extra = [o for o in noise_model if o not in obs]
        if extra:
            raise ValueError(f"noise_model: {prefix}{extra[0]!r} is not a fitted observable "
                             f"(fitted: {', '.join(obs)})")
        models = {o: noise_model.get(o) or DEFAULTS[(kind, o)] for o in obs}
    else:
        raise ValueError(f"noise_model must be one of {', '.join(MODELS)} or a dict per observable, "
                         f"got {noise_model!r}")
    for o, m in models.items():
        if m not in MODELS:
            raise ValueError(f"noise_model of {prefix}{o}: {m!r} is not one of {', '.join(MODELS)}")
    if isinstance(noise, dict):
        extra = [o for o in noise if o not in obs]
        if extra:
            raise ValueError(f"noise: {prefix}{extra[0]!r} is not a fitted observable "
                             f"(fitted: {', '.join(obs)})")
        levels = {o: noise.get(o) for o in obs}
    else:
        levels = {o: noise for o in obs}
    out = {}
    for o in obs:
        m, lv = models[o], levels[o]
        label = f"noise of {prefix}{o}"
        if lv is None:
            out[o] = NoiseSpec(m)
        elif m == "mixed":
            if isinstance(lv, dict):
                unknown = set(lv) - {"relative", "absolute"}
                if unknown:
                    raise ValueError(f"{label} (mixed): keys are 'relative' and 'absolute', "
                                     f"got {sorted(unknown)}")
                rel, ab = lv.get("relative"), lv.get("absolute")
            elif isinstance(lv, (tuple, list)) and len(lv) == 2:
                rel, ab = lv
            else:
                raise ValueError(f"{label} (mixed) needs two levels, (s_rel, s_abs) or "
                                 f"{{'relative': ..., 'absolute': ...}}, got {lv!r}")
            rel = None if rel is None else positive_number(f"{label} (relative part)", rel)
            ab = None if ab is None else positive_number(f"{label} (absolute floor)", ab)
            out[o] = NoiseSpec(m, rel, ab, given=rel is not None and ab is not None)
        else:
            if isinstance(lv, (tuple, list, dict)):
                raise ValueError(f"{label} ({m}) is one number, got {lv!r}")
            v = positive_number(label, lv)
            out[o] = NoiseSpec(m, v if m == "relative" else None, v if m == "absolute" else None,
                               given=True)
    return out


def sd_of(spec, model_values, level=None):
    """Standard deviation of each point (in fit space) under ``spec``.

    ``level``: the estimated ``(s_rel, s_abs)`` for components not given (None
    in either place: use 1 for a one-component model, the provisional split of a
    mixed one)."""
    rel, ab = spec.rel, spec.abs
    if level is not None:
        rel = rel if rel is not None else level[0]
        ab = ab if ab is not None else level[1]
    m = np.abs(np.asarray(model_values, float))
    if spec.model == "relative":
        return np.full(m.size, rel if rel is not None else 1.0)
    if spec.model == "absolute":
        return np.full(m.size, ab if ab is not None else 1.0)
    # provisional split of an unknown mixed noise: 1 % of each point and 1 % of the
    # median magnitude, so that neither the large nor the small values dominate the
    # first pass
    scale = float(np.median(m)) if m.size else 1.0
    rel = 0.01 if rel is None else rel
    ab = 0.01 * scale if ab is None else ab
    sd = np.sqrt((rel * m) ** 2 + ab**2)
    # a zero floor and a model value of zero would give an infinite weight
    return np.maximum(sd, 1e-12 * max(float(m.max(initial=0.0)), 1e-300))


def estimate(spec, residuals, model_values, dof_factor):
    """Estimated (s_rel, s_abs) of one group from its unnormalised residuals.

    ``residuals``: data - model in fit space (ln for the relative model);
    ``dof_factor``: n / (n - p n / N).  Components given in ``spec`` are kept."""
    r = np.asarray(residuals, float)
    m = np.abs(np.asarray(model_values, float))
    if spec.model == "relative":
        return (math.sqrt(np.mean(r**2) * dof_factor), None)
    if spec.model == "absolute":
        return (None, math.sqrt(np.mean(r**2) * dof_factor))
    from scipy.optimize import minimize

    r2 = r**2
    scale = max(float(np.median(m)), 1e-300)
    rel0 = spec.rel
    ab0 = spec.abs

    def unpack(u):
        rel = rel0 if rel0 is not None else math.exp(u[0])
        ab = ab0 if ab0 is not None else math.exp(u[-1]) * scale
        return rel, ab

    def nll(u):
        rel, ab = unpack(u)
        v = (rel * m) ** 2 + ab**2
        return float(np.sum(r2 / v + np.log(v)))

    n_free = (rel0 is None) + (ab0 is None)
    if n_free == 0:
        return (rel0, ab0)
    # start from the least-squares split of r^2 over (m^2, 1) (non-negative)
    from scipy.optimize import nnls

    A = np.column_stack([m**2, np.ones_like(m)])
    (a, b), _ = nnls(A, r2)
    tot = max(float(np.mean(r2)), 1e-300)
    a = a if a > 0 else 1e-6 * tot / scale**2
    b = b if b > 0 else 1e-6 * tot
    u0 = []
    if rel0 is None:
        u0.append(0.5 * math.log(a))
    if ab0 is None:
        u0.append(0.5 * math.log(b) - math.log(scale))
    # a component the residuals do not show may go to zero: 1e-8 of the scales is zero here
    lo = math.log(1e-8)
    bounds = [(lo, math.log(10.0))] * n_free
    u0 = np.clip(u0, lo, math.log(10.0))
    sol = minimize(nll, u0, method="L-BFGS-B", bounds=bounds)
    rel, ab = unpack(sol.x)
    f = math.sqrt(dof_factor)
    return (rel * f if rel0 is None else rel, ab * f if ab0 is None else ab)
