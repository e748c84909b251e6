"""Small numerical kernels shared by the analysis modules (1-D, numpy only).

Everything here works on one series sampled at strictly increasing abscissae
``x`` (in practice ``x = ln t`` on the solver's log-spaced output grid).  The
routines are local, so a NaN-padded tail only needs to be cut off first
(:func:`valid_prefix`).

Why local polynomials and not a global spline: tau_m and tau_f are extrema of
``ln gdot`` and of its log-slope.  A 3-point parabola through samples at
50 points per decade places a maximum with an O(h^2) ~ 1e-3 error in ln t,
which moves tau_f by ~1e-3 relative when the grid is refined -- ten times the
1e-4 budget of the spec.  On real runs the log-slope peak at tau_f is sharp
and asymmetric (m drops by 10x within 0.4 in ln t after it): measured on
alpha=0.3, s_d=0.28, dsigma=0.2 at 50 points per decade against an 800-ppd
reference, the tau_f error is 9.9e-4 (3-point parabola), 2.9e-4 (7-point
least-squares quartic), 1.1e-5 (global cubic spline) and 2.3e-6 (7-point
interpolating sextic, the default here).  The solver's slope is accurate to
its rtol, so interpolation (no smoothing) is the right trade-off.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "valid_prefix",
    "local_derivative",
    "local_extremum",
    "local_root",
    "local_value",
]


def valid_prefix(t, *series, positive=None):
    """Indices of usable samples: finite t > 0 and finite series values.

    Samples are kept only up to the first invalid one *after* the first valid
    one, so an interior hole ends the run (a solver that stopped early pads its
    tail with NaN; an interior NaN is not interpolated over).  ``positive`` is
    a list of booleans, one per series: if true, that series must also be > 0
    (needed before taking a logarithm).
    """
    t = np.asarray(t, dtype=float)
    ok = np.isfinite(t) & (t > 0)
    positive = positive or [False] * len(series)
    for s, pos in zip(series, positive):
        s = np.asarray(s, dtype=float)
        ok &= np.isfinite(s)
        if pos:
            ok &= s > 0
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        return idx
    start = idx[0]
    # stop at the first hole after start
    holes = np.flatnonzero(~ok[start:])
    stop = start + holes[0] if holes.size else ok.size
    return np.arange(start, stop)


def _stencil_start(i, n, k):
    """First index of a k-point stencil centred on i, shifted to stay inside [0, n)."""
    j0 = i - (k - 1) // 2
    return int(min(max(j0, 0), max(n - k, 0)))


def local_derivative(x, y, k=7):
    """dy/dx at every node from the interpolating polynomial through k neighbours.

    Works on non-uniform x (weights from a small Vandermonde solve per node,
    Fornberg-style); order k-1 in the interior and near the ends (the stencil is
    shifted, not shortened).  With fewer than k points the stencil shrinks to n.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if n < 2:
        return np.full(n, np.nan)
    k = min(k, n)
    starts = np.array([_stencil_start(i, n, k) for i in range(n)])
    idx = starts[:, None] + np.arange(k)[None, :]  # (n, k)
    dx = x[idx] - x[:, None]
    scale = np.maximum(np.max(np.abs(dx), axis=1), np.finfo(float).tiny)
    u = dx / scale[:, None]  # (n, k) in [-1, 1]
    # V[i, a, b] = u_b ** a ; solve V w = e_1  (d/du of u^a at 0 is delta_a1)
    V = u[:, None, :] ** np.arange(k)[None, :, None]
    rhs = np.zeros((n, k))
    rhs[:, 1] = 1.0
    w = np.linalg.solve(V, rhs[..., None])[..., 0]
    return np.einsum("ij,ij->i", w, y[idx]) / scale


def local_extremum(x, f, k, kind="max", half=3, deg=6):
    """Refine the discrete extremum f[k] with a local polynomial.

    A polynomial of degree ``deg`` (default 2*half: interpolating) is fitted to
    the 2*half+1 samples around k;
    the extremum of that polynomial inside [x[k-1], x[k+1]] is returned as
    ``(x_ext, f_ext)``.  Falls back to the 3-point parabola, then to the sample
    itself, if the polynomial has no extremum of the right kind there.
    """
    from ..kernels import localpoly

    x = np.ascontiguousarray(x, dtype=float)
    f = np.ascontiguousarray(f, dtype=float)
    xe, fe = localpoly.extremum_near(x, f, int(k), 1.0 if kind == "max" else -1.0,
                                     int(half), int(deg))
    return float(xe), float(fe)


def local_root(x, f, k, half=3, deg=5):
    """Root of f between x[k] and x[k+1] (f[k], f[k+1] of opposite sign).

    Local polynomial through the 2*half samples around the bracket
    (interpolating for the default deg = 2*half - 1), its sign change in the
    bracket (the one nearest the linear interpolation's if several);
    fallback to linear interpolation of the samples.
    """
    from ..kernels import localpoly

    x = np.ascontiguousarray(x, dtype=float)
    f = np.ascontiguousarray(f, dtype=float)
    return float(localpoly.root_in(x, f, int(k), int(half), int(deg)))


def local_value(x, f, x0, half=3, deg=6):
    """Value at x0 of the local polynomial fitted around the nearest samples (compiled:
    :func:`hlcreep.kernels.localpoly.value_at`)."""
    from ..kernels import localpoly

    x = np.ascontiguousarray(x, dtype=float)
    f = np.ascontiguousarray(f, dtype=float)
    if x.size == 0 or not np.isfinite(x0):
        return np.nan
    if x.size == 1:
        return float(f[0])
    return float(localpoly.value_at(x, f, float(x0), int(half), int(deg)))
