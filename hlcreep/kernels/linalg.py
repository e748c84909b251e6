"""Linear algebra of the Rosenbrock stages (numba): W = M - U V^T with M tridiagonal
and a rank-2 update, solved by a Thomas sweep plus a Woodbury correction."""

from numba import njit

from .operators import FM


@njit(cache=True, fastmath=FM)
def dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True, fastmath=FM)
def factor_tridiag(lo, di, up, cp, inv):
    """Thomas factorisation of the tridiagonal matrix (lo, di, up).

    Stores the modified super-diagonal ``cp`` and the reciprocal pivots ``inv``.
    """
    n = di.shape[0]
    inv[0] = 1.0 / di[0]
    cp[0] = up[0] * inv[0]
    for i in range(1, n):
        piv = di[i] - lo[i] * cp[i - 1]
        inv[i] = 1.0 / piv
        if i < n - 1:
            cp[i] = up[i] * inv[i]


@njit(cache=True, fastmath=FM)
def solve_tridiag(lo, cp, inv, r, x):
    """Solve with the stored Thomas factors; r and x may be the same array."""
    n = r.shape[0]
    x[0] = r[0] * inv[0]
    for i in range(1, n):
        x[i] = (r[i] - lo[i] * x[i - 1]) * inv[i]
    for i in range(n - 2, -1, -1):
        x[i] -= cp[i] * x[i + 1]


@njit(cache=True, fastmath=FM)
def solve_tridiag3(lo, cp, inv, r1, x1, r2, x2, r3, x3):
    """Three solves with the same Thomas factors in one sweep: the three
    recurrences are independent, so interleaving them hides their latency."""
    n = r1.shape[0]
    x1[0] = r1[0] * inv[0]
    x2[0] = r2[0] * inv[0]
    x3[0] = r3[0] * inv[0]
    for i in range(1, n):
        li, vi = lo[i], inv[i]
        x1[i] = (r1[i] - li * x1[i - 1]) * vi
        x2[i] = (r2[i] - li * x2[i - 1]) * vi
        x3[i] = (r3[i] - li * x3[i - 1]) * vi
    for i in range(n - 2, -1, -1):
        ci = cp[i]
        x1[i] -= ci * x1[i + 1]
        x2[i] -= ci * x2[i + 1]
        x3[i] -= ci * x3[i + 1]


@njit(cache=True, fastmath=FM)
def capacitance(b, c, z1, z2):
    """C = I - V^T Z for V = [b, c], Z = [z1, z2], in one pass."""
    s11 = 0.0
    s12 = 0.0
    s21 = 0.0
    s22 = 0.0
    for i in range(b.shape[0]):
        s11 += b[i] * z1[i]
        s12 += b[i] * z2[i]
        s21 += c[i] * z1[i]
        s22 += c[i] * z2[i]
    return 1.0 - s11, -s12, -s21, 1.0 - s22


@njit(cache=True, fastmath=FM)
def woodbury(x, z1, z2, b, c, C11, C12, C21, C22, det):
    """x <- x + Z C^{-1} V^T x, turning x = M^{-1} r into W^{-1} r
    (Z = M^{-1} U, C = I - V^T Z, V = [b, c])."""
    vb = dot(b, x)
    vc = dot(c, x)
    a1 = (C22 * vb - C12 * vc) / det
    a2 = (-C21 * vb + C11 * vc) / det
    for i in range(x.shape[0]):
        x[i] += z1[i] * a1 + z2[i] * a2


@njit(cache=True, fastmath=FM)
def solve_W(lo, cp, inv, r, x, z1, z2, b, c, C11, C12, C21, C22, det):
    """x = W^{-1} r for W = M - U V^T: a Thomas sweep with M, then the rank-2
    Woodbury correction."""
    solve_tridiag(lo, cp, inv, r, x)
    woodbury(x, z1, z2, b, c, C11, C12, C21, C22, det)
