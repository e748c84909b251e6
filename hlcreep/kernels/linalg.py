"""Linear algebra of the Rosenbrock stages (numba): W = M - U V^T with M tridiagonal
and a rank-2 update, solved by a two-ended (twisted) Thomas sweep plus a Woodbury
correction."""

from numba import njit

from .operators import FM


@njit(cache=True, fastmath=FM)
def dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True, fastmath=FM)
def factor_tridiag(lo, di, up, fw, bw, inv):
    """Twisted (two-ended) LU factorisation of the tridiagonal matrix M = (lo, di, up).

    Row i of M is lo_i x_{i-1} + di_i x_i + up_i x_{i+1}.  Rows 0..m-1 are
    eliminated from the top and rows n-1..m+1 from the bottom, m = n // 2, and the
    two eliminations meet in the twist row m (Meurant, SIAM J. Matrix Anal. Appl.
    13 (1992) 707; the "burn at both ends" form of the Thomas algorithm):

        top:    piv_i = di_i - lo_i up_{i-1} / piv_{i-1},
        bottom: piv_i = di_i - up_i lo_{i+1} / piv_{i+1},
        twist:  piv_m = di_m - lo_m up_{m-1} / piv_{m-1} - up_m lo_{m+1} / piv_{m+1}.

    Stores ``inv`` = 1 / piv, the forward multipliers ``fw`` (lo inv above the twist,
    up inv below it) and the back-substitution multipliers ``bw`` (up inv above,
    lo inv below; at the twist fw = lo inv, bw = up inv).  Why: the Thomas
    recurrence is one chain of dependent divisions, latency-bound (7.2 ns per cell,
    measured); the two halves are independent chains that the CPU overlaps, and
    the products lo_i up_{i-1} are taken off the chain (3.4 ns per cell).
    """
    n = di.shape[0]
    m = n // 2
    nb = n - 1 - m  # rows below the twist; the top has m = nb or nb + 1
    it = 0.0  # 1 / pivot of the previous top row
    ib = 0.0  # 1 / pivot of the previous bottom row
    for k in range(nb):
        i = k
        j = n - 1 - k
        et = lo[i] * up[i - 1] if i > 0 else 0.0
        eb = up[j] * lo[j + 1] if j < n - 1 else 0.0
        it = 1.0 / (di[i] - et * it)
        ib = 1.0 / (di[j] - eb * ib)
        inv[i] = it
        inv[j] = ib
        fw[i] = lo[i] * it
        bw[i] = up[i] * it
        fw[j] = up[j] * ib
        bw[j] = lo[j] * ib
    if m > nb:  # one more top row (n even)
        i = m - 1
        et = lo[i] * up[i - 1] if i > 0 else 0.0
        it = 1.0 / (di[i] - et * it)
        inv[i] = it
        fw[i] = lo[i] * it
        bw[i] = up[i] * it
    piv = di[m]
    if m > 0:
        piv -= lo[m] * up[m - 1] * inv[m - 1]
    if m < n - 1:
        piv -= up[m] * lo[m + 1] * inv[m + 1]
    inv[m] = 1.0 / piv
    fw[m] = lo[m] * inv[m]
    bw[m] = up[m] * inv[m]


@njit(cache=True, fastmath=FM)
def solve_tridiag(fw, bw, inv, r, x):
    """x = M^-1 r with the twisted factors of :func:`factor_tridiag`; r and x may be
    the same array.

    Forward: y_i = r_i / piv_i - fw_i y_{i-1} above the twist, y_i = r_i / piv_i -
    fw_i y_{i+1} below it, x_m = r_m / piv_m - fw_m y_{m-1} - bw_m y_{m+1}; back:
    x_i = y_i - bw_i x_{i+1} above, x_i = y_i - bw_i x_{i-1} below.  Each chain is
    one fused multiply-add per cell and the two halves run side by side.
    """
    n = r.shape[0]
    m = n // 2
    nb = n - 1 - m
    yt = 0.0
    yb = 0.0
    for k in range(nb):
        i = k
        j = n - 1 - k
        yt = r[i] * inv[i] - fw[i] * yt
        yb = r[j] * inv[j] - fw[j] * yb
        x[i] = yt
        x[j] = yb
    if m > nb:
        yt = r[m - 1] * inv[m - 1] - fw[m - 1] * yt
        x[m - 1] = yt
    # yt = y_{m-1} (0 without a top), yb = y_{m+1} (0 without a bottom)
    xm = r[m] * inv[m] - fw[m] * yt - bw[m] * yb
    x[m] = xm
    xt = xm
    xb = xm
    for k in range(nb):
        i = m - 1 - k
        j = m + 1 + k
        xt = x[i] - bw[i] * xt
        xb = x[j] - bw[j] * xb
        x[i] = xt
        x[j] = xb
    if m > nb:
        x[0] = x[0] - bw[0] * xt


@njit(cache=True, fastmath=FM)
def solve_tridiag3(fw, bw, inv, r1, x1, r2, x2, r3, x3):
    """Three solves with the same factors in one sweep (:func:`solve_tridiag` for
    each): six independent recurrences side by side."""
    n = r1.shape[0]
    m = n // 2
    nb = n - 1 - m
    t1 = 0.0
    t2 = 0.0
    t3 = 0.0
    b1 = 0.0
    b2 = 0.0
    b3 = 0.0
    for k in range(nb):
        i = k
        j = n - 1 - k
        vi, fi = inv[i], fw[i]
        vj, fj = inv[j], fw[j]
        t1 = r1[i] * vi - fi * t1
        t2 = r2[i] * vi - fi * t2
        t3 = r3[i] * vi - fi * t3
        b1 = r1[j] * vj - fj * b1
        b2 = r2[j] * vj - fj * b2
        b3 = r3[j] * vj - fj * b3
        x1[i] = t1
        x2[i] = t2
        x3[i] = t3
        x1[j] = b1
        x2[j] = b2
        x3[j] = b3
    if m > nb:
        i = m - 1
        vi, fi = inv[i], fw[i]
        t1 = r1[i] * vi - fi * t1
        t2 = r2[i] * vi - fi * t2
        t3 = r3[i] * vi - fi * t3
        x1[i] = t1
        x2[i] = t2
        x3[i] = t3
    vm, fm, gm = inv[m], fw[m], bw[m]
    t1 = r1[m] * vm - fm * t1 - gm * b1
    t2 = r2[m] * vm - fm * t2 - gm * b2
    t3 = r3[m] * vm - fm * t3 - gm * b3
    x1[m] = t1
    x2[m] = t2
    x3[m] = t3
    b1 = t1
    b2 = t2
    b3 = t3
    for k in range(nb):
        i = m - 1 - k
        j = m + 1 + k
        ci = bw[i]
        cj = bw[j]
        t1 = x1[i] - ci * t1
        t2 = x2[i] - ci * t2
        t3 = x3[i] - ci * t3
        b1 = x1[j] - cj * b1
        b2 = x2[j] - cj * b2
        b3 = x3[j] - cj * b3
        x1[i] = t1
        x2[i] = t2
        x3[i] = t3
        x1[j] = b1
        x2[j] = b2
        x3[j] = b3
    if m > nb:
        c0 = bw[0]
        x1[0] = x1[0] - c0 * t1
        x2[0] = x2[0] - c0 * t2
        x3[0] = x3[0] - c0 * t3


@njit(cache=True, fastmath=FM)
def solve_tridiag2(fw, bw, inv, r1, x1, r2, x2):
    """Two solves with the same factors in one sweep (:func:`solve_tridiag` for each)."""
    n = r1.shape[0]
    m = n // 2
    nb = n - 1 - m
    t1 = 0.0
    t2 = 0.0
    b1 = 0.0
    b2 = 0.0
    for k in range(nb):
        i = k
        j = n - 1 - k
        vi, fi = inv[i], fw[i]
        vj, fj = inv[j], fw[j]
        t1 = r1[i] * vi - fi * t1
        t2 = r2[i] * vi - fi * t2
        b1 = r1[j] * vj - fj * b1
        b2 = r2[j] * vj - fj * b2
        x1[i] = t1
        x2[i] = t2
        x1[j] = b1
        x2[j] = b2
    if m > nb:
        i = m - 1
        vi, fi = inv[i], fw[i]
        t1 = r1[i] * vi - fi * t1
        t2 = r2[i] * vi - fi * t2
        x1[i] = t1
        x2[i] = t2
    vm, fm, gm = inv[m], fw[m], bw[m]
    t1 = r1[m] * vm - fm * t1 - gm * b1
    t2 = r2[m] * vm - fm * t2 - gm * b2
    x1[m] = t1
    x2[m] = t2
    b1 = t1
    b2 = t2
    for k in range(nb):
        i = m - 1 - k
        j = m + 1 + k
        ci = bw[i]
        cj = bw[j]
        t1 = x1[i] - ci * t1
        t2 = x2[i] - ci * t2
        b1 = x1[j] - cj * b1
        b2 = x2[j] - cj * b2
        x1[i] = t1
        x2[i] = t2
        x1[j] = b1
        x2[j] = b2
    if m > nb:
        c0 = bw[0]
        x1[0] = x1[0] - c0 * t1
        x2[0] = x2[0] - c0 * t2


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
    (Z = M^{-1} U, C = I - V^T Z, V = [b, c]).  Returns c.x of the corrected x,
    c.x + (c.z1) a1 + (c.z2) a2 with c.z1 = -C21, c.z2 = 1 - C22: no pass of its own."""
    vb = dot(b, x)
    vc = dot(c, x)
    a1 = (C22 * vb - C12 * vc) / det
    a2 = (-C21 * vb + C11 * vc) / det
    for i in range(x.shape[0]):
        x[i] += z1[i] * a1 + z2[i] * a2
    return vc - C21 * a1 + (1.0 - C22) * a2


@njit(cache=True, fastmath=FM)
def woodbury1(x, z1, b, C11):
    """The rank-1 case of :func:`woodbury` (U = [u1], V = [b], C = 1 - b.z1): imposed
    rates, whose rate does not depend on P."""
    a1 = dot(b, x) / C11
    for i in range(x.shape[0]):
        x[i] += z1[i] * a1


@njit(cache=True, fastmath=FM)
def solve_W(fw, bw, inv, r, x, z1, z2, b, c, C11, C12, C21, C22, det):
    """x = W^{-1} r for W = M - U V^T: a sweep with the factors of M, then the rank-2
    Woodbury correction; returns c.x (see :func:`woodbury`)."""
    solve_tridiag(fw, bw, inv, r, x)
    return woodbury(x, z1, z2, b, c, C11, C12, C21, C22, det)


@njit(cache=True, fastmath=FM)
def solve_W1(fw, bw, inv, r, x, z1, b, C11):
    """x = W^{-1} r for W = M - u1 b^T (rank-1 :func:`solve_W`)."""
    solve_tridiag(fw, bw, inv, r, x)
    woodbury1(x, z1, b, C11)
