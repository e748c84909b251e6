"""Local polynomials of the analysis, compiled (:mod:`hlcreep.analysis._numerics`).

A polynomial through the 6-7 samples around a point, its value, its roots and
its extrema in a bracket: the refinements of tau_m, tau_f and the values there.
Every creep run applies them to its step trace and its companion's; as numpy
calls (a Vandermonde solve, ``np.roots``, Polynomial objects) they took ~0.3 ms
per trace, a tenth of a short run (measured).  Polynomials are in u = (x - xc) / h
with coefficients in increasing powers.
"""

import numpy as np
from numba import njit

#: subintervals scanned for sign changes when rooting in a bracket
_SCAN = 32


@njit(cache=True)
def fit(x, f, lo, hi, deg, xc, h):
    """Coefficients of the least-squares polynomial of degree ``deg`` (interpolating
    when deg + 1 = hi - lo) through the samples lo:hi, in u = (x - xc) / h."""
    n = hi - lo
    deg = min(deg, n - 1)
    V = np.empty((n, deg + 1))
    b = np.empty(n)
    for i in range(n):
        u = (x[lo + i] - xc) / h
        v = 1.0
        for j in range(deg + 1):
            V[i, j] = v
            v *= u
        b[i] = f[lo + i]
    if deg + 1 == n:
        return np.linalg.solve(V, b)
    return np.linalg.lstsq(V, b)[0]


@njit(cache=True)
def peval(c, u):
    """Value at u of the polynomial with coefficients c (increasing powers)."""
    v = 0.0
    for j in range(c.size - 1, -1, -1):
        v = v * u + c[j]
    return v


@njit(cache=True)
def deriv(c):
    out = np.empty(max(c.size - 1, 1))
    if c.size == 1:
        out[0] = 0.0
        return out
    for j in range(1, c.size):
        out[j - 1] = j * c[j]
    return out


@njit(cache=True)
def _bisect(c, a, b, fa):
    for _ in range(80):
        m = 0.5 * (a + b)
        fm = peval(c, m)
        if fm == 0.0:
            return m
        if (fm < 0.0) == (fa < 0.0):
            a, fa = m, fm
        else:
            b = m
        if b - a <= 1e-15 * max(1.0, abs(m)):
            break
    return 0.5 * (a + b)


@njit(cache=True)
def sign_change_roots(c, a, b):
    """The roots of c in [a, b] where it changes sign (scan of _SCAN subintervals, then
    bisection): the extrema of a polynomial whose derivative is c, the crossings of c."""
    out = np.empty(_SCAN + 1)
    k = 0
    u0 = a
    f0 = peval(c, u0)
    if f0 == 0.0:
        out[k] = u0
        k += 1
    for i in range(1, _SCAN + 1):
        u1 = a + (b - a) * i / _SCAN
        f1 = peval(c, u1)
        if f1 == 0.0:
            out[k] = u1
            k += 1
        elif f0 != 0.0 and (f0 < 0.0) != (f1 < 0.0):
            out[k] = _bisect(c, u0, u1, f0)
            k += 1
        u0, f0 = u1, f1
    return out[:k]
