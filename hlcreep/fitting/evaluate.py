"""Model evaluations of a fit: the one place where the solver is called.

A fit evaluates the model in its scale-free form (units sigma_c = G0 = tau = 1):
the physics depends on alpha/sigma_c^2, s_d/sigma_c, sigma_ext/sigma_c (creep) or
G0 gdot tau/sigma_c (start-up, flow curve) and t/tau only; the scales multiply
the outputs (rate by sigma_c/(G0 tau), strain by sigma_c/G0, stress by sigma_c).
So a change of G0 alone never re-runs the solver, and the time-stepping sees the
same problem for every tau.

Runs use ``estimate_error=False`` (the fit checks the numerical error itself,
:mod:`hlcreep.fitting.solve`) and outputs at exactly the data times.  Creep runs do
not stop when steady (``stop_on_steady=False``: a stop at a parameter-dependent time
would make the outputs after it jump, and steady flow costs few steps), but do stop
on arrest, and are continued by their final power law (:func:`_continue_arrested`).
"""

from __future__ import annotations

import math
import warnings
from collections import OrderedDict

import numpy as np

from .parameters import S_D_REL_BOUNDS

#: scale-free inputs outside these ranges are refused before the solver sees them
#: (the optimiser's step is then rejected): they lie far outside any data's reach
_X_MAX = 50.0  # sigma_ext / sigma_c
_T_ND_MAX = 1.0e9  # t / tau
_G_RANGE = (1.0e-12, 1.0e6)  # G0 gdot tau / sigma_c


class ModelError(RuntimeError):
    """A model evaluation failed (inputs out of the solver's range, or the solver failed)."""


def solver_tolerance(tol):
    """Keyword arguments that request relative accuracy ``tol`` from the solver.

    The solver takes a relative tolerance ``rtol`` (its mesh follows it); this is
    the single place to change when it accepts a requested accuracy directly."""
    return {"rtol": float(tol)}


class Evaluator:
    """Runs the scale-free model, counts the runs, and keeps the last results.

    The cache matters because the optimiser asks for the residuals and then the
    Jacobian at the same point, and the tolerance ladder re-evaluates the point it
    has just checked."""

    def __init__(self, cache_size=256):
        self.n_runs = 0
        self.n_failed = 0
        self.n_warnings = 0
        self.run_time = 0.0
        self._cache = OrderedDict()
        self._size = cache_size

    def _cached(self, key, compute):
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        import time

        t0 = time.perf_counter()
        self.n_runs += 1
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                value = compute()
            self.n_warnings += len(caught)
        except ModelError:
            self.n_failed += 1
            raise
        except (ValueError, RuntimeError, FloatingPointError) as exc:
            self.n_failed += 1
            raise ModelError(str(exc)) from exc
        finally:
            self.run_time += time.perf_counter() - t0
        self._cache[key] = value
        if len(self._cache) > self._size:
            self._cache.popitem(last=False)
        return value

    # ------------------------------------------------------------------ creep
    def creep(self, a, r, x, t_nd, tol):
        """Scale-free creep at alpha = a, s_d = r, sigma_ext = x (units of sigma_c).

        Returns a dict of arrays at ``t_nd``: ``gdot`` (in sigma_c/(G0 tau)),
        ``gamma`` (the strain int_0^t gdot, in sigma_c/G0, without the elastic
        step) and ``slope`` (d ln gdot / d ln t, from the right-hand side)."""
        t_nd = np.asarray(t_nd, dtype=float)
        key = ("creep", float(a), float(r), float(x), float(tol), t_nd.tobytes())
        return self._cached(key, lambda: _creep(a, r, x, t_nd, tol))

    # --------------------------------------------------------------- start-up
    def startup(self, a, r, g, t_nd, tol):
        """Scale-free start-up at alpha = a, s_d = r, rate g = G0 gdot tau / sigma_c.

        Returns ``{"sigma": stress / sigma_c at t_nd}``."""
        t_nd = np.asarray(t_nd, dtype=float)
        key = ("startup", float(a), float(r), float(g), float(tol), t_nd.tobytes())
        return self._cached(key, lambda: _startup(a, r, g, t_nd, tol))

    # ------------------------------------------------------------- flow curve
    def flow_curve(self, a, g):
        """Exact steady stress / sigma_c at the scale-free rates ``g`` (no tolerance:
        the stationary solution is closed form up to a root find to 1e-13)."""
        g = np.asarray(g, dtype=float)
        key = ("flow_curve", float(a), g.tobytes())
        return self._cached(key, lambda: _flow_curve(a, g))


def _check_common(a, r, t_nd):
    if not (0.0 < a < 10.0):
        raise ModelError(f"alpha/sigma_c^2 = {a:g} out of range")
    if r is not None and not (S_D_REL_BOUNDS[0] <= r <= S_D_REL_BOUNDS[1]):
        raise ModelError(f"s_d/sigma_c = {r:g} outside [{S_D_REL_BOUNDS[0]:g}, {S_D_REL_BOUNDS[1]:g}]")
    if t_nd is not None and not (np.all(np.isfinite(t_nd)) and t_nd[-1] <= _T_ND_MAX):
        raise ModelError(f"t/tau up to {t_nd[-1]:g} out of range")


def _creep(a, r, x, t_nd, tol):
    from ..protocols import creep

    _check_common(a, r, t_nd)
    if not (0.0 < x <= _X_MAX):
        raise ModelError(f"sigma_ext/sigma_c = {x:g} out of range")
    ds = creep(a, r, sigma_ext=x, times=t_nd, t_end=float(t_nd[-1]) if t_nd[-1] > 0 else 1e-12,
               estimate_error=False, stop_on_steady=False, stop_on_arrest=True,
               **solver_tolerance(tol))
    out = {"gdot": ds["gdot"].values, "gamma": ds["gamma"].values,
           "slope": ds["dlngdot_dlnt"].values}
    n = out["gdot"].size
    if n < t_nd.size:
        if ds.attrs.get("stop_reason") != "arrested" or n == 0:
            raise ModelError(f"creep run returned {n} of {t_nd.size} output times "
                             f"(stop reason {ds.attrs.get('stop_reason')!r})")
        out = _continue_arrested(out, t_nd, n)
    if not np.all(out["gdot"] > 0):
        raise ModelError("creep run with a rate <= 0 (relative errors need gdot > 0)")
    return out


def _continue_arrested(out, t_nd, n):
    """Outputs after an arrest (Gamma < 1e-12 and falling): the final power law.

    An arrested run stops (running on costs seconds while nothing moves); its rate
    is then ~1e-12 of the rate scale or less, far below the data, and decays at
    least like 1/t.  The strain gains the integral of that power law."""
    t0, g0, G0 = t_nd[n - 1], out["gdot"][n - 1], out["gamma"][n - 1]
    s = min(float(out["slope"][n - 1]), -1.0 - 1e-6)
    t = t_nd[n:]
    ratio = t / t0
    gdot = g0 * ratio**s
    gamma = G0 + g0 * t0 * (ratio ** (s + 1.0) - 1.0) / (s + 1.0)
    return {"gdot": np.concatenate([out["gdot"], gdot]),
            "gamma": np.concatenate([out["gamma"], gamma]),
            "slope": np.concatenate([out["slope"], np.full(t.size, s)])}


def _startup(a, r, g, t_nd, tol):
    from ..protocols import startup

    _check_common(a, r, t_nd)
    if not (_G_RANGE[0] <= g <= _G_RANGE[1]):
        raise ModelError(f"G0 gdot tau / sigma_c = {g:g} out of range")
    ds = startup(a, r, g, times=t_nd, t_end=float(t_nd[-1]), estimate_error=False,
                 **solver_tolerance(tol))
    sigma = ds["sigma"].values
    if sigma.shape != t_nd.shape or not np.all(np.isfinite(sigma)):
        raise ModelError("start-up run did not reach every output time")
    return {"sigma": sigma}


def _flow_curve(a, g):
    from ..stationary import stationary_state

    _check_common(a, None, None)
    if not (np.all(g >= _G_RANGE[0]) and np.all(g <= _G_RANGE[1])):
        raise ModelError("G0 gdot tau / sigma_c out of range")
    out = np.empty(g.size)
    for i, v in enumerate(g):
        out[i] = stationary_state(a, float(v))["sigma"]
    if not np.all(np.isfinite(out)):
        raise ModelError("stationary stress not finite")
    return {"sigma": out}


def fd_step(tol):
    """Forward-difference step in the scale-free inputs (log of ratios, relative for alpha).

    The solver's output is smooth in its inputs except for jumps of relative size
    ~tol where the mesh gains a cell or the step sequence changes; a step h turns
    them into Jacobian errors ~tol/h, while the truncation error is ~h f''/2 with
    f'' ~ 1e2 (measured).  h = 0.1 sqrt(tol) balances the two (about 3e-4 at
    tol = 1e-5: both errors ~0.1-1% of the derivatives)."""
    return max(1.0e-6, 0.1 * math.sqrt(tol))
