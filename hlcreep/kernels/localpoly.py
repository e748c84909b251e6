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
_TINY = np.finfo(np.float64).tiny


@njit(cache=True)
def fit(x, f, lo, hi, deg, xc, h):
    """Coefficients of the least-squares polynomial of degree ``deg`` (interpolating
    when deg + 1 = hi - lo) through the samples lo:hi, in u = (x - xc) / h.

    Householder QR of the Vandermonde matrix V (V_ij = u_i^j), then R c = Q^T f: the
    least-squares solution, exact (to round-off) when V is square and regular.  Where
    a column is dependent on the previous ones (|R_jj| <= 1e-13 of the largest |R_kk|,
    coincident abscissae) the degree is lowered to the columns before it.  Written out
    because numba's ``np.linalg.solve`` and ``lstsq`` (LAPACK wrappers) took ~6 s to
    compile for the 7 x 7 systems here (measured, cold cache).
    """
    n = hi - lo
    deg = min(deg, n - 1)
    m = deg + 1
    A = np.empty((n, m))
    b = np.empty(n)
    for i in range(n):
        u = (x[lo + i] - xc) / h
        v = 1.0
        for j in range(m):
            A[i, j] = v
            v *= u
        b[i] = f[lo + i]
    rank = m
    rmax = 0.0
    for j in range(m):
        # the reflector that zeroes A[j+1:, j]
        norm = 0.0
        for i in range(j, n):
            norm += A[i, j] * A[i, j]
        norm = np.sqrt(norm)
        if norm <= 1e-13 * rmax or norm == 0.0:
            rank = j
            break
        alpha = -norm if A[j, j] >= 0.0 else norm
        v0 = A[j, j] - alpha
        A[j, j] = alpha
        vnorm2 = v0 * v0
        for i in range(j + 1, n):
            vnorm2 += A[i, j] * A[i, j]
        if vnorm2 > 0.0:
            for k in range(j + 1, m):
                s = v0 * A[j, k]
                for i in range(j + 1, n):
                    s += A[i, j] * A[i, k]
                s *= 2.0 / vnorm2
                A[j, k] -= s * v0
                for i in range(j + 1, n):
                    A[i, k] -= s * A[i, j]
            s = v0 * b[j]
            for i in range(j + 1, n):
                s += A[i, j] * b[i]
            s *= 2.0 / vnorm2
            b[j] -= s * v0
            for i in range(j + 1, n):
                b[i] -= s * A[i, j]
        rmax = max(rmax, norm)
    c = np.zeros(max(rank, 1))
    for j in range(rank - 1, -1, -1):
        s = b[j]
        for k in range(j + 1, rank):
            s -= A[j, k] * c[k]
        c[j] = s / A[j, j]
    return c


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


@njit(cache=True)
def window(k, n, half):
    """Samples lo:hi of the 2 half + 1 around sample k, shifted inward at an end."""
    lo = max(k - half, 0)
    hi = min(k + half + 1, n)
    size = min(2 * half + 1, n)
    if hi - lo < size:
        if lo == 0:
            hi = size
        else:
            lo = n - size
    return lo, hi


@njit(cache=True)
def value_at(x, f, x0, half, deg):
    """Value at x0 of the polynomial of degree ``deg`` fitted to the 2 half + 1 samples
    around the first sample k at or after x0 (k >= 1), in u = (x - x[k-1]) / (x[k] - x[k-1])."""
    n = x.size
    k = min(max(np.searchsorted(x, x0), 1), n - 1)
    lo, hi = window(k, n, half)
    h = max(x[k] - x[k - 1], _TINY)
    p = fit(x, f, lo, hi, deg, x[k - 1], h)
    return peval(p, (x0 - x[k - 1]) / h)


@njit(cache=True)
def root_in(x, f, k, half, deg):
    """Root of f in [x[k], x[k+1]] (opposite signs at the ends): the sign change of the
    polynomial of degree ``deg`` through the 2 half samples around the bracket nearest
    the linear interpolation's root, or that root when the polynomial has none there."""
    n = x.size
    lo = max(k - half + 1, 0)
    hi = min(k + half + 1, n)
    if hi - lo < min(2 * half, n):
        if lo == 0:
            hi = min(2 * half, n)
        else:
            lo, hi = max(n - 2 * half, 0), n
    h = max(x[k + 1] - x[k], _TINY)
    lin = f[k] / (f[k] - f[k + 1]) if f[k + 1] != f[k] else 0.0
    p = fit(x, f, lo, hi, deg, x[k], h)
    fa, fb = peval(p, 0.0), peval(p, 1.0)
    if np.sign(fa) != np.sign(fb) and fa != 0.0 and fb != 0.0:
        roots = sign_change_roots(p, 0.0, 1.0)
        if roots.size:
            best = 0  # the root nearest the linear one (a loop: no array temporaries)
            for r in range(1, roots.size):
                if abs(roots[r] - lin) < abs(roots[best] - lin):
                    best = r
            return x[k] + h * roots[best]
    return x[k] + (x[k + 1] - x[k]) * lin


@njit(cache=True)
def extremum_near(x, f, k, sign, half, deg):
    """(x, f) of the extremum (a maximum for sign = 1, a minimum for -1) in
    [x[k-1], x[k+1]] of the polynomial of degree ``deg`` fitted to the 2 half + 1
    samples around k (the largest, or smallest, of several); else of the 3-point
    parabola; else the sample k itself."""
    n = x.size
    if n < 3:
        return x[k], f[k]
    lo, hi = window(k, n, half)
    h = max(x[min(k + 1, n - 1)] - x[max(k - 1, 0)], _TINY) / 2.0
    xc = x[k]
    a = (x[max(k - 1, 0)] - xc) / h
    b = (x[min(k + 1, n - 1)] - xc) / h
    p = fit(x, f, lo, hi, deg, xc, h)
    dp = deriv(p)
    d2p = deriv(dp)
    found = False
    best_u, best_v = 0.0, 0.0
    for r in sign_change_roots(dp, a, b):
        if sign * peval(d2p, r) < 0.0:
            v = peval(p, r)
            if not found or sign * v > sign * best_v:
                found, best_u, best_v = True, r, v
    if not found and 0 < k < n - 1:  # the 3-point parabola
        q = fit(x, f, k - 1, k + 2, np.int64(2), xc, h)  # int64: a literal 2 compiled fit again
        c2 = q[2] if q.size > 2 else 0.0
        if sign * c2 < 0.0:
            r = -q[1] / (2.0 * c2)
            if a <= r <= b:
                found, best_u, best_v = True, r, peval(q, r)
    if not found:
        return x[k], f[k]
    return xc + h * best_u, best_v
