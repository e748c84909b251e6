"""Shared pieces of the benchmarks: the benchmark cases, feature extraction, timing.

Feature definitions (docs/model.md, "Observables"; as measured here):

* ``tau_m``: first local minimum of gdot(t) for t >= 1 after which ln gdot
  rises by at least ``MIN_RISE`` (1e-3), refined by the vertex of the parabola
  in ln t through ln gdot at the three samples around it;
* ``tau_f``: maximum of ``d ln gdot / d ln t`` over t > tau_m (t > 1 without a
  minimum), refined the same way (parabola in ln t through the three samples),
  only if the slope there is positive and ln gdot really rises through it:
  ``max ln gdot after it - min ln gdot between the window start and it >=
  MIN_RISE``.  The rise conditions are those of ``hlcreep.features`` (same
  threshold): without them a run that relaxes monotonically onto its steady
  plateau got a "minimum" and a "tau_f" from round-off wiggles of gdot on the
  plateau (slope ~ 4e-7), which differed between a run and its tighter
  reference by up to 80% (stress test: creep(0.4363, 0.3464, dsigma=0.4058),
  creep(0.445, 0.484, dsigma=-0.2349)).
  The default solver outputs the exact log-slope (``dlngdot_dlnt``, from the
  ODE right-hand side) and tau_m, tau_f and the slope there located on its own
  steps (``<name>_steps``), which replace the sampled ones (200 samples per
  decade place tau_f of case c 2.2e-3 early); for the paper's scheme, which
  has neither, the slope is a centred difference of ln gdot on the (dense)
  output grid;
* start-up: ``sigma_o = max sigma`` and the strain at the maximum, parabola in
  the strain through the three samples around the discrete maximum.

A maximum at the last sample (not bracketed) gives NaN: the feature was not
reached within the run.
"""

import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)
OUTDIR = os.path.join(ROOT, "results", "benchmarks")

# Benchmark cases.  t_end: the horizon over which every method is compared (a
# bit more than twice tau_f, so the log-slope maximum is bracketed).
CASES = {
    "a": dict(protocol="creep", alpha=0.3, s_d=0.28, dsigma=0.20, t_end=25.0,
              label="alpha=0.3, s_d=0.28, dsigma=0.20"),
    "b": dict(protocol="creep", alpha=0.3, s_d=0.22, dsigma=0.23, t_end=80.0,
              label="alpha=0.3, s_d=0.22, dsigma=0.23 (creep regime, tau_m > 10)"),
    "c": dict(protocol="creep", alpha=0.4, s_d=0.26, dsigma=0.20, t_end=800.0,
              label="alpha=0.4, s_d=0.26, dsigma=0.20 (near sigma_y^S)"),
    "d": dict(protocol="startup", alpha=0.2, s_d=0.26, gdot=1.0e-2, strain_end=1.5,
              label="start-up alpha=0.2, s_d=0.26, gdot=1e-2"),
}
# dense log-spaced output (200 per decade) shared by all methods; the contract's
# default 50-per-decade grid is a subset of it
PER_DECADE = 200


def case_times(case):
    """Output times of a case: log-spaced (creep) or uniform in strain (start-up)."""
    import hlcreep.solver as S

    if case["protocol"] == "creep":
        return S.output_times(case["t_end"], PER_DECADE)
    t_end = case["strain_end"] / case["gdot"]
    return np.linspace(0.0, t_end, 601)[1:]


def _vertex(x, y, i):
    """Abscissa and value of the parabola's vertex through samples i-1, i, i+1."""
    x0, x1, x2 = x[i - 1], x[i], x[i + 1]
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    d1 = (y1 - y0) / (x1 - x0)
    d2 = (y2 - y1) / (x2 - x1)
    a = (d2 - d1) / (x2 - x0)
    if a == 0.0:
        return x1, y1
    b = d1 - a * (x0 + x1)
    xv = -b / (2.0 * a)
    xv = min(max(xv, x0), x2)
    yv = y0 + (xv - x0) * (d1 + a * (xv - x1))
    return xv, yv


def log_slope_fd(t, g):
    """Centred difference of ln gdot in ln t (for outputs without the exact slope)."""
    lt, lg = np.log(t), np.log(np.where(g > 0, g, np.nan))
    s = np.full_like(lt, np.nan)
    s[1:-1] = (lg[2:] - lg[:-2]) / (lt[2:] - lt[:-2])
    return s


#: ln gdot must rise by this much after tau_m and through tau_f (as in hlcreep.features)
MIN_RISE = 1e-3


def _fmax(a):
    """Largest finite value (-inf if none), without the all-NaN warning of nanmax."""
    a = a[np.isfinite(a)]
    return float(a.max()) if a.size else -np.inf


def _fmin(a):
    a = a[np.isfinite(a)]
    return float(a.min()) if a.size else np.inf


def creep_features(t, gdot, slope):
    """tau_m, tau_f, and the slope at tau_f (NaN when not bracketed in the run, or
    when gdot does not rise by MIN_RISE in ln: see the module docstring)."""
    t = np.asarray(t, float)
    g = np.asarray(gdot, float)
    y = np.asarray(slope, float)
    lt = np.log(t)
    with np.errstate(divide="ignore", invalid="ignore"):
        lg = np.log(np.where(g > 0, g, np.nan))
    tau_m = np.nan
    for i in range(1, len(t) - 1):
        if t[i] >= 1.0 and g[i] <= g[i - 1] and g[i] < g[i + 1] and \
                _fmax(lg[i:]) - lg[i] > MIN_RISE:
            tau_m = float(np.exp(_vertex(lt, lg, i)[0]))
            break
    t0 = tau_m if np.isfinite(tau_m) else 1.0
    ok = (t > t0) & np.isfinite(y)
    if not ok.any():
        return tau_m, np.nan, np.nan
    idx = np.where(ok)[0]
    i = idx[np.argmax(y[idx])]
    if i == len(t) - 1 or i == idx[0] or not np.isfinite(y[i + 1]):
        return tau_m, np.nan, np.nan
    rise = _fmax(lg[i:]) - _fmin(lg[idx[0]:i + 1])
    if not (y[i] > 0 and rise >= MIN_RISE):
        return tau_m, np.nan, np.nan
    x, v = _vertex(lt, y, i)
    return tau_m, float(np.exp(x)), float(v)


def startup_features(gamma, sigma):
    """Overshoot sigma_o and the strain at it."""
    gamma = np.asarray(gamma, float)
    sigma = np.asarray(sigma, float)
    i = int(np.nanargmax(sigma))
    if i == 0 or i == len(sigma) - 1:
        return np.nan, np.nan
    x, v = _vertex(gamma, sigma, i)
    return float(v), float(x)


def features(ds):
    """Features of a run Dataset (default solver or paper scheme)."""
    if ds.attrs["protocol"] == "startup":
        so, go = startup_features(ds.gamma.values, ds.sigma.values)
        return dict(sigma_o=so, strain_o=go, gamma_end=float(ds.gamma.values[-1]))
    t = ds.t.values
    g = ds.gdot.values
    slope = ds.dlngdot_dlnt.values if "dlngdot_dlnt" in ds else log_slope_fd(t, g)
    tm, tf, sf = creep_features(t, g, slope)
    if "tau_f_steps" in ds.attrs:
        # the default solver locates them on its own steps (hlcreep.features does the same):
        # the output grid does not resolve the slope peak near sigma_y^S
        tm, tf, sf = (float(ds.attrs[k + "_steps"]) if np.isfinite(v) else v
                      for k, v in (("tau_m", tm), ("tau_f", tf), ("slope_f", sf)))
    return dict(tau_m=tm, tau_f=tf, slope_f=sf, gamma_end=float(ds.gamma.values[-1]))


def run_case(case, **kw):
    """Run one benchmark case with the given method options; returns the Dataset."""
    import hlcreep

    times = kw.pop("times", None)
    if times is None:
        times = case_times(case)
    if case["protocol"] == "creep":
        return hlcreep.creep(case["alpha"], case["s_d"], dsigma=case["dsigma"],
                             t_end=case["t_end"], times=times, stop_on_steady=False,
                             stop_on_arrest=False, **kw)
    return hlcreep.startup(case["alpha"], case["s_d"], case["gdot"],
                           strain_end=case["strain_end"], times=times, **kw)


def timed(fn, repeats):
    """Median wall time of ``repeats`` calls (the result of the last one)."""
    ts = []
    out = None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, float(np.median(ts)), ts
