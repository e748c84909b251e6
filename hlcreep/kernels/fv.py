"""Numba kernels of the default scheme: finite volumes in s, Rosenbrock23 in t.

Everything here is dimensionless (sigma_c = G0 = tau = 1); the Python layer
(:mod:`hlcreep.solver`) scales inputs and outputs.

Space (DESIGN §2).  Cells ``i = 0..N-1`` with widths ``h``, centres ``x`` and faces
on -L, -1, 0, +1, +L.  The semi-discrete HL equation (paper Eq. 1) for the cell
averages is

    dP_i/dt = -(F_{i+1/2} - F_{i-1/2}) / h_i - theta_i P_i + Gamma e0_i,
    F_{j+1/2} = g (wm_j P_j + wp_j P_{j+1}) - D (P_{j+1} - P_j) / (x_{j+1} - x_j),

with zero flux through the walls, exact theta (``theta_i = 1`` for cells outside
|s| = 1), the delta re-injection as Gamma/2 into each of the two cells next to
s = 0 (``e0``), and volume-weighted face values ``wm_j = h_j/(h_j+h_{j+1})``,
``wp_j = h_{j+1}/(h_j+h_{j+1})`` which make both mass and the mean stress exact
discrete invariants.  The nonlocal scalars are linear functionals of P:

    Gamma = b . P   (paper Eq. 2),    g = c . P   (creep, paper Eq. 3),

so the Jacobian is ``J = T0 + u1 b^T + u2 c^T``: tridiagonal plus rank 2, with
``u1 = alpha Diff P + e0`` and ``u2 = Adv P``.

Imposed rate (start-up) only, with ``limiter`` on: faces whose cell Péclet number
is too high for the central face to keep P >= 0 take limited weights
(:func:`limited_weights`, :func:`rhs_limited`); T0 then freezes those weights
(:func:`build_M_limited`), Gamma gets an absolute tolerance ``gamma_atol`` in the
step control and steps that dip below ``-pos_tol`` are rejected
(:func:`step_goes_negative`).  Creep never uses these paths (bit-for-bit unchanged).

Time.  Rosenbrock23 of Shampine & Reichelt (MATLAB ode23s): L-stable, second
order, one factorisation of ``W = I - d h J`` per step, an embedded third-order
error estimate and a second-order continuous extension (dense output).  Each
solve with W is a Thomas sweep plus a Woodbury correction of rank 2.  The step
size follows a PI controller.  The strain gamma is integrated as one more
component of the same Rosenbrock system so that it is as accurate as P.

``integrate`` releases the GIL (``nogil=True``), so a pipeline can run two
runs in two threads of one process and pay the interpreter, import and
cache-loading cost once.
"""

import numpy as np
from numba import njit

# Floating-point contraction, reassociation and reciprocal approximation let LLVM
# vectorise the reductions and divisions; "nnan"/"ninf" stay off (fastmath=True
# would drop the NaN/Inf checks the step control and the monitors rely on).
_FM = {"contract", "reassoc", "arcp", "nsz"}

# ode23s constants
_D = 1.0 / (2.0 + np.sqrt(2.0))
_E32 = 6.0 + np.sqrt(2.0)

# return status of integrate()
STATUS_OK = 0  # reached t_end
STATUS_STEADY = 1
STATUS_ARRESTED = 2
STATUS_WALL = 3  # mass reached the wall cells: domain too small
STATUS_MAX_STEPS = 4
STATUS_STEP_UNDERFLOW = 5
STATUS_NONFINITE = 6
STATUS_NEGATIVE = 7  # steps kept going negative down to the step-size floor

# indices into the per-output diagnostics row
DIAG_GDOT = 0
DIAG_GAMMA_STRAIN = 1
DIAG_GAMMA = 2
DIAG_MASS = 3
DIAG_MEAN = 4
DIAG_S2 = 5
DIAG_K = 6
DIAG_PMIN = 7
DIAG_DLNG = 8
N_DIAG = 9


@njit(cache=True, fastmath=_FM)
def apply_adv(P, wm, wp, ih, out):
    """out = Adv P: the advective part per unit rate g (volume-weighted faces)."""
    n = P.shape[0]
    for i in range(n):
        out[i] = 0.0
    for j in range(n - 1):
        F = wm[j] * P[j] + wp[j] * P[j + 1]
        out[j] -= F * ih[j]
        out[j + 1] += F * ih[j + 1]


@njit(cache=True, fastmath=_FM)
def apply_diff(P, idx, ih, out):
    """out = Diff P: the diffusive part per unit D (zero-flux walls)."""
    n = P.shape[0]
    for i in range(n):
        out[i] = 0.0
    for j in range(n - 1):
        F = -(P[j + 1] - P[j]) * idx[j]
        out[j] -= F * ih[j]
        out[j + 1] += F * ih[j + 1]


@njit(cache=True, fastmath=_FM)
def face_weights(g, D, dxc, wm, wp, pe_max, j):
    """Face weights of the advective flux at face j+1/2.

    Volume-weighted (stress-conserving) by default.  With pe_max > 0 (imposed
    rate only, where stress is an output, not an invariant), faces whose cell
    Péclet number |g| dxc / D exceeds pe_max switch to upwind: central fluxes
    there would make P negative behind the fronts that advection carries away
    from |s| = 1 while D is tiny.  The switch is piecewise constant in D, so the
    exact Jacobian needs no extra term.
    """
    if pe_max > 0.0 and abs(g) * dxc[j] > pe_max * D:
        if g > 0.0:
            return 1.0, 0.0
        return 0.0, 1.0
    return wm[j], wp[j]


# advective face limiters (imposed rate only; see limited_weights)
LIMITER_NONE = 0
LIMITER_VANLEER = 1
LIMITER_KOREN = 2
LIMITER_MINMOD = 3
#: fraction of the diffusive coupling the downwind weight may use up (< 1 keeps a margin)
PE_MARGIN = 0.5


@njit(cache=True, fastmath=_FM, inline="always")
def limiter_psi(num, den, limiter):
    """Flux limiter psi(r), r = num / den, capped at 1 (never more downwind than the
    central face), without data-dependent branches: psi = 0 for r <= 0 or den = 0;
    van Leer min(1, (r + |r|)/(1 + |r|)), Koren min(1, 2r, (1 + 2r)/3), minmod min(1, r)."""
    r = num / (den if den != 0.0 else 1.0)
    r = max(0.0, r if den != 0.0 else 0.0)
    if limiter == LIMITER_VANLEER:
        return min(1.0, 2.0 * r / (1.0 + r))
    if limiter == LIMITER_KOREN:
        return min(1.0, 2.0 * r, (1.0 + 2.0 * r) / 3.0)
    return min(1.0, r)  # minmod


@njit(cache=True, fastmath=_FM, inline="always")
def limited_weights(P, g, D, dxc, wm, wp, theta, limiter, j):
    """Face weights (am, ap) of the positivity-limited advective flux at face j+1/2.

    The face value is written from the upwind cell u toward the downwind cell d
    (u = j, d = j+1 for g > 0; mirrored for g < 0):

        P_f = P_u + lam (P_d - P_u),
        lam = max(w_d psi(r), min(w_d, m D / (|g| (x_{j+1} - x_j)))),   m = PE_MARGIN,
        r = [(P_u - P_uu) / (x_u - x_uu)] / [(P_d - P_u) / (x_d - x_u)],

    with w_d the volume weight of the downwind cell (wp_j for g > 0, wm_j for
    g < 0; lam = w_d is the volume-weighted central face of :func:`face_weights`)
    and psi <= 1 a limiter (:func:`limiter_psi`).  So the face is central where
    the diffusion alone keeps it positive with a margin (cell Péclet number
    |g| dx / D <= m / w_d, about 1), limited where it cannot, and lam is
    continuous in D in between (a discontinuous switch cost step rejections).
    The margin m = 1/2 leaves a net coupling (1 - m) D / dx > 0 to the downwind
    cell, which pulls round-off-level negative values back up; with m = 1 it is
    exactly zero and the step guard rejected ~2/3 of the steps (measured).
    Where P is smooth r = 1 + O(h) and psi = 1 + O(h): the face value is the
    central one up to O(h^2) (second order); at extrema and jumps (r <= 0) it
    falls back to upwind plus whatever diffusion allows.  Faces touching a sink
    cell (|s| > 1) and the wall faces take psi = 0.

    Positivity: in the semi-discrete equation for cell i, the flux difference
    of the advective parts is g [(1 - lam_{i-1/2}) (P_i - P_{i-1}) + lam_{i+1/2}
    (P_{i+1} - P_i)]; with 0 <= lam <= 1 each face either has
    lam <= m D / (|g| dx) (the diffusion outweighs the downwind weight) or
    lam = w_d psi(r) = (w_d psi(r) / r) x (upwind gradient ratio) with
    psi(r)/r >= 0, so dP_i/dt = sum_k a_ik (P_k - P_i) - theta_i P_i + source
    with a_ik >= 0: local-extremum diminishing, P >= 0 under the exact flow.
    Mass stays exact (flux form); the mean stress is not an invariant here
    (imposed rate only).
    """
    n1 = dxc.shape[0]  # number of faces
    if g >= 0.0:
        wd = wp[j]
        lam_d = min(wd, PE_MARGIN * D / (g * dxc[j])) if g > 0.0 else wd
        if lam_d >= wd:
            return wm[j], wp[j]
        psi = 0.0
        if j > 0:
            psi = limiter_psi((P[j] - P[j - 1]) * dxc[j], (P[j + 1] - P[j]) * dxc[j - 1], limiter)
        psi = 0.0 if theta[j] + theta[j + 1] > 0.0 else psi
        lam = max(wd * psi, lam_d)
        return 1.0 - lam, lam
    wd = wm[j]
    lam_d = min(wd, PE_MARGIN * D / (-g * dxc[j]))
    if lam_d >= wd:
        return wm[j], wp[j]
    psi = 0.0
    if j < n1 - 1:
        psi = limiter_psi((P[j + 1] - P[j + 2]) * dxc[j], (P[j] - P[j + 1]) * dxc[j + 1], limiter)
    psi = 0.0 if theta[j] + theta[j + 1] > 0.0 else psi
    lam = max(wd * psi, lam_d)
    return lam, 1.0 - lam


@njit(cache=True, fastmath=_FM)
def rhs(P, g, Gam, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, pe_max, out, d_extra=0.0):
    """out = f(P) for given g and Gamma (paper Eq. 1, finite-volume form)."""
    n = P.shape[0]
    D = alpha * Gam + d_extra
    for i in range(n):
        out[i] = -theta[i] * P[i]
    for j in range(n - 1):
        am, ap = face_weights(g, D, dxc, wm, wp, pe_max, j)
        F = g * (am * P[j] + ap * P[j + 1]) - D * (P[j + 1] - P[j]) * idx[j]
        out[j] -= F * ih[j]
        out[j + 1] += F * ih[j + 1]
    if reinject:
        out[i0m] += 0.5 * Gam * ih[i0m]
        out[i0p] += 0.5 * Gam * ih[i0p]


@njit(cache=True, fastmath=_FM)
def rhs_limited(P, g, Gam, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, limiter, out):
    """out = f(P) as :func:`rhs`, with the advective face values of :func:`limited_weights`."""
    n = P.shape[0]
    D = alpha * Gam
    for i in range(n):
        out[i] = -theta[i] * P[i]
    for j in range(n - 1):
        am, ap = limited_weights(P, g, D, dxc, wm, wp, theta, limiter, j)
        F = g * (am * P[j] + ap * P[j + 1]) - D * (P[j + 1] - P[j]) * idx[j]
        out[j] -= F * ih[j]
        out[j + 1] += F * ih[j + 1]
    if reinject:
        out[i0m] += 0.5 * Gam * ih[i0m]
        out[i0p] += 0.5 * Gam * ih[i0p]


@njit(cache=True, fastmath=_FM)
def rhs_step(P, g, Gam, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, pe_max, out, d_extra,
             limiter):
    """The right-hand side used by the time stepper: :func:`rhs`, or :func:`rhs_limited`
    when a limiter is on (imposed rate; d_extra is a test-only term and must be 0 then)."""
    if limiter != LIMITER_NONE:
        rhs_limited(P, g, Gam, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, limiter, out)
    else:
        rhs(P, g, Gam, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, pe_max, out, d_extra)


@njit(cache=True, fastmath=_FM)
def step_goes_negative(P, Pn, k1, k2, dt, pos_tol):
    """True if the step P -> Pn = P + dt k2 dips below -pos_tol min(1, max Pn) anywhere,
    at the end or inside the step (the dense output
    Y(th) = P + dt (th (k1 - 2d k2) + th^2 (k2 - k1)) / (1 - 2d), a parabola per cell).

    A safety net for imposed-rate runs: the L-stable Rosenbrock23 is not
    positivity-preserving (its stability function R(z) = (1 + (1 - 2d) z) /
    (1 - d z)^2 is negative for z < -1/(1 - 2d) = -2.41), and the width-weighted
    RMS error norm lets a thin cell carry a local error far above atol.  With
    the limited faces it rarely fires (measured: 0-3 rejections per run).
    """
    pmax = 0.0
    for i in range(Pn.shape[0]):
        if Pn[i] > pmax:
            pmax = Pn[i]
    floor = -pos_tol * min(1.0, pmax)
    c = dt / (1.0 - 2.0 * _D)
    for i in range(Pn.shape[0]):
        if Pn[i] < floor:
            return True
        qa = k2[i] - k1[i]
        qb = k1[i] - 2.0 * _D * k2[i]
        if qa > 0.0 and qb < 0.0 and -qb < 2.0 * qa:
            th = -qb / (2.0 * qa)
            if P[i] + c * th * (qb + qa * th) < floor:
                return True
    return False


@njit(cache=True, fastmath=_FM)
def dot(a, b):
    s = 0.0
    for i in range(a.shape[0]):
        s += a[i] * b[i]
    return s


@njit(cache=True, fastmath=_FM)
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


@njit(cache=True, fastmath=_FM)
def solve_tridiag(lo, cp, inv, r, x):
    """Solve with the stored Thomas factors; r and x may be the same array."""
    n = r.shape[0]
    x[0] = r[0] * inv[0]
    for i in range(1, n):
        x[i] = (r[i] - lo[i] * x[i - 1]) * inv[i]
    for i in range(n - 2, -1, -1):
        x[i] -= cp[i] * x[i + 1]


@njit(cache=True, fastmath=_FM)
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


@njit(cache=True, fastmath=_FM)
def solve_W(lo, cp, inv, r, x, z1, z2, b, c, C11, C12, C21, C22, det):
    """x = W^{-1} r for W = M - U V^T: a Thomas sweep with M, then the rank-2
    Woodbury correction."""
    solve_tridiag(lo, cp, inv, r, x)
    woodbury(x, z1, z2, b, c, C11, C12, C21, C22, det)


@njit(cache=True, fastmath=_FM)
def woodbury(x, z1, z2, b, c, C11, C12, C21, C22, det):
    """x <- x + Z C^{-1} V^T x, turning x = M^{-1} r into W^{-1} r
    (Z = M^{-1} U, C = I - V^T Z, V = [b, c])."""
    vb = dot(b, x)
    vc = dot(c, x)
    a1 = (C22 * vb - C12 * vc) / det
    a2 = (-C21 * vb + C11 * vc) / det
    for i in range(x.shape[0]):
        x[i] += z1[i] * a1 + z2[i] * a2


@njit(cache=True, fastmath=_FM)
def build_M(g, D, hd, wm, wp, dxc, ih, idx, theta, pe_max, lo, di, up):
    """M = I - hd * T0, T0 the tridiagonal transport-and-sink operator at fixed (g, D).

    Face j+1/2 carries F_j = a_j P_j + c_j P_{j+1} with a_j = g wm_j + D / dx_j,
    c_j = g wp_j - D / dx_j, and enters row j as -F_j / h_j and row j+1 as
    +F_j / h_{j+1}.  Each row is written once from its two faces (a gather):
    scattering into di[j] and di[j+1] from one face was 13x slower (the
    read-modify-write chain through memory kept LLVM from vectorising).
    """
    n = ih.shape[0]
    a_prev = 0.0  # face i-1/2 (none before the first cell: zero-flux wall)
    c_prev = 0.0
    for i in range(n):
        if i < n - 1:
            am, ap = face_weights(g, D, dxc, wm, wp, pe_max, i)
            a = g * am + D * idx[i]
            c = g * ap - D * idx[i]
        else:  # zero-flux wall after the last cell
            a = 0.0
            c = 0.0
        s = hd * ih[i]
        di[i] = 1.0 + hd * theta[i] + s * (a - c_prev)
        up[i] = s * c
        lo[i] = -s * a_prev
        a_prev = a
        c_prev = c


# rows of the observables' weight matrix (see observable_weights)
_W_GAMMA = 0
_W_G = 1
_W_MASS = 2
_W_MEAN = 3
_W_S2 = 4
_W_K = 5
_W_CADV = 6
_W_CDIFF = 7
_N_W = 8


@njit(cache=True, fastmath=_FM)
def build_M_limited(g, D, hd, wm, wp, dxc, ih, idx, theta, limiter, P, lo, di, up):
    """M = I - hd * T0 as :func:`build_M`, T0 with the limited face weights frozen at P.

    The limited flux is nonlinear in P; T0 is its Picard (frozen-weight)
    linearisation, tridiagonal.  Rosenbrock23 is a W-method: it keeps order 2
    with this approximate Jacobian (its error estimate is then less sharp).
    Rows are gathered from their two faces, as in :func:`build_M`.
    """
    n = ih.shape[0]
    a_prev = 0.0
    c_prev = 0.0
    for i in range(n):
        if i < n - 1:
            am, ap = limited_weights(P, g, D, dxc, wm, wp, theta, limiter, i)
            a = g * am + D * idx[i]
            c = g * ap - D * idx[i]
        else:
            a = 0.0
            c = 0.0
        s = hd * ih[i]
        di[i] = 1.0 + hd * theta[i] + s * (a - c_prev)
        up[i] = s * c
        lo[i] = -s * a_prev
        a_prev = a
        c_prev = c


@njit(cache=True, fastmath=_FM)
def observable_weights(x, h, b, c, theta, alpha, wm, wp, ih, idx, W):
    """Weights of the observables as linear functionals of the cell averages.

    Rows: Gamma = b.P (Eq. 2), g = c.P (Eq. 3), mass = h.P, <s> = (h x).P,
    <s^2> = (h x^2).P, K = (h theta (x^2 - 2 alpha)).P, and the two pieces of
    c.f(P) = -c.P + g (Adv^T c).P + D (Diff^T c).P + Gamma c.e0 (c.e0 = 0: no cell
    next to s = 0 yields), i.e. d g / dt along the solution.  Every observable of
    the dense-output state Y = P + dt (w1 k1 + w2 k2) is then a combination of
    W.P, W.k1 and W.k2: O(1) per output time instead of a sweep over the mesh.
    """
    n = x.shape[0]
    for i in range(n):
        W[_W_GAMMA, i] = b[i]
        W[_W_G, i] = c[i]
        W[_W_MASS, i] = h[i]
        W[_W_MEAN, i] = h[i] * x[i]
        W[_W_S2, i] = h[i] * x[i] * x[i]
        W[_W_K, i] = h[i] * theta[i] * (x[i] * x[i] - 2.0 * alpha)
        W[_W_CADV, i] = 0.0
        W[_W_CDIFF, i] = 0.0
    for j in range(n - 1):
        # face j+1/2 moves flux F from cell j to j+1: c.(div F) picks up F * delta_j
        delta = c[j + 1] * ih[j + 1] - c[j] * ih[j]
        W[_W_CADV, j] += wm[j] * delta
        W[_W_CADV, j + 1] += wp[j] * delta
        W[_W_CDIFF, j] += idx[j] * delta
        W[_W_CDIFF, j + 1] -= idx[j] * delta


@njit(cache=True, fastmath=_FM)
def apply_weights(W, v, out):
    """out[k] = W[k, :] . v for every observable row k."""
    for k in range(_N_W):
        out[k] = dot(W[k], v)


@njit(cache=True, fastmath=_FM)
def apply_weights3(W, v1, v2, v3, o1, o2, o3):
    """W.v1, W.v2, W.v3 row by row: each row is one vectorised pass with three
    accumulators (6x faster than accumulating all rows cell by cell)."""
    n = v1.shape[0]
    for k in range(_N_W):
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for i in range(n):
            w = W[k, i]
            a1 += w * v1[i]
            a2 += w * v2[i]
            a3 += w * v3[i]
        o1[k] = a1
        o2[k] = a2
        o3[k] = a3


@njit(cache=True, fastmath=_FM)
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


@njit(cache=True, fastmath=_FM)
def write_diagnostics(o, gam_strain, pmin, g_imposed, creep, alpha, d_extra, t, row):
    """One output row from the observables ``o`` (= W.Y) of a state Y.

    d ln g / d ln t = t (c.f(Y)) / g with c.f(Y) from the weight rows
    (see observable_weights): -g + g (Adv^T c).Y + D (Diff^T c).Y, D = alpha Gamma.
    """
    Gam = o[_W_GAMMA]
    g = o[_W_G] if creep else g_imposed
    dlng = 0.0
    if creep and g != 0.0:
        D = alpha * Gam + d_extra
        dlng = t * (-g + g * o[_W_CADV] + D * o[_W_CDIFF]) / g
    row[DIAG_GDOT] = g
    row[DIAG_GAMMA_STRAIN] = gam_strain
    row[DIAG_GAMMA] = Gam
    row[DIAG_MASS] = o[_W_MASS]
    row[DIAG_MEAN] = o[_W_MEAN]
    row[DIAG_S2] = o[_W_S2]
    row[DIAG_K] = o[_W_K]
    row[DIAG_PMIN] = pmin
    row[DIAG_DLNG] = dlng


@njit(cache=True, nogil=True, fastmath=_FM)
def integrate(P, x, h, theta, alpha, creep, g_imposed, reinject,
              t_end, t_out, snap_idx, snaps,
              rtol, atol, h0, max_steps,
              steady_g, steady_tol, steady_slope, steady_hold,
              gamma_floor, wall_tol, upwind_pe, d_extra, fixed_dt, diag_out, stats,
              limiter=LIMITER_NONE, gamma_atol=0.0, pos_tol=0.0):
    """Integrate the HL equation from t = 0 to t_end (or a stopping rule).

    Parameters
    ----------
    P : (N,) initial cell averages, overwritten with the final state.
    x, h, theta : cell centres, widths and the exact yield indicator (0/1).
    creep : 1 for imposed stress (g = c.P, paper Eq. 3), 0 for imposed rate g_imposed.
    reinject : 1 for the full model; 0 for the never-activated population P_q
        (paper Eq. 4: no delta source, g and D from P_q alone).
    t_out : sorted output times; diagnostics rows go into diag_out[k, :].
    snap_idx : for each output time the snapshot slot (-1: none); snaps[slot, :] = P.
    steady_g : exact stationary rate for the stopping rule (0 disables it; negative
        for a negative stress, which flows backward): steady
        when |g/steady_g - 1| < steady_tol (the flowing branch; the mesh's own
        error in the steady rate is ~1e-3) and |d ln g / d ln t| < steady_slope,
        held until t >= steady_hold * (first time both held).
    gamma_floor : arrest when Gamma < gamma_floor and decreasing (<= 0 disables).
    d_extra : constant diffusion added to alpha Gamma (0 for the HL model; with
        theta = 0 and g = 0 it gives the pure diffusion equation used in tests).
    fixed_dt : > 0 disables error control and takes constant steps (order tests).
    upwind_pe : imposed rate only: faces with cell Péclet number above this use
        upwind values (0 disables; see face_weights).
    stats : float64[8] filled with n_steps, n_rejected, t_reached, err_sum,
        err_max, h_last, n_out_written, t_steady.
    limiter : imposed rate only: LIMITER_* of the limited advective faces used where the
        central face is not positive (see limited_weights; 0 disables, creep ignores it).
    gamma_atol : absolute tolerance of Gamma in the step control (0: Gamma is
        controlled to rtol relative at any size, as creep needs).
    pos_tol : > 0 rejects a step whose new state or dense output has
        min P < -pos_tol min(1, max P) (see step_goes_negative; 0 disables); a run
        whose steps keep failing it down to the step floor returns STATUS_NEGATIVE.

    Returns the status code (STATUS_*).
    """
    n = P.shape[0]
    n_out = t_out.shape[0]
    # upwind switch at high cell Péclet number: imposed rate only (see face_weights)
    pe_max = 0.0 if creep else upwind_pe
    lim = LIMITER_NONE if creep else limiter
    # geometry
    dxc = np.empty(n - 1)
    wm = np.empty(n - 1)
    wp = np.empty(n - 1)
    ih = np.empty(n)
    idx = np.empty(n - 1)
    for i in range(n):
        ih[i] = 1.0 / h[i]
    for j in range(n - 1):
        dxc[j] = x[j + 1] - x[j]
        idx[j] = 1.0 / dxc[j]
        wm[j] = h[j] / (h[j] + h[j + 1])
        wp[j] = h[j + 1] / (h[j] + h[j + 1])
    b = np.empty(n)
    c = np.empty(n)
    i0p = 0
    for i in range(n):
        b[i] = h[i] * theta[i]
        c[i] = h[i] * theta[i] * x[i] if creep else 0.0
        if x[i] > 0.0 and (i == 0 or x[i - 1] < 0.0):
            i0p = i
    i0m = i0p - 1
    e0 = np.zeros(n)
    if reinject:
        e0[i0m] = 0.5 / h[i0m]
        e0[i0p] = 0.5 / h[i0p]
    hsum = 0.0
    for i in range(n):
        hsum += h[i]
    W = np.empty((_N_W, n))
    observable_weights(x, h, b, c, theta, alpha, wm, wp, ih, idx, W)
    oP = np.empty(_N_W)
    o1 = np.empty(_N_W)
    o2 = np.empty(_N_W)
    oY = np.empty(_N_W)

    # work arrays (allocated once)
    lo = np.empty(n)
    di = np.empty(n)
    up = np.empty(n)
    cp = np.empty(n)
    inv = np.empty(n)
    F0 = np.empty(n)
    F1 = np.empty(n)
    F2 = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    Y = np.empty(n)
    Pn = np.empty(n)
    u1 = np.empty(n)
    u2 = np.empty(n)
    z1 = np.empty(n)
    z2 = np.empty(n)
    r = np.empty(n)

    t = 0.0
    gam_strain = 0.0
    Gam = dot(b, P)
    g = dot(c, P) if creep else g_imposed
    rhs_step(P, g, Gam, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, pe_max, F0, d_extra, lim)
    F0g = g  # d gamma / dt

    dt = fixed_dt if fixed_dt > 0.0 else h0
    if dt <= 0.0:
        # initial step from the size of the right-hand side (Hairer-Wanner style)
        nrm = 0.0
        for i in range(n):
            sc = atol + rtol * abs(P[i])
            nrm += h[i] * (F0[i] / sc) ** 2
        nrm = np.sqrt(nrm / hsum)
        dt = 0.01 / nrm if nrm > 0.0 else 1e-6
        dt = min(max(dt, 1e-12), 1e-3, t_end)

    pmin_cur = P[0]
    for i in range(n):
        pmin_cur = min(pmin_cur, P[i])
    neg_step = False
    k_out = 0
    n_steps = 0
    n_rej = 0
    err_sum = 0.0
    err_max = 0.0
    err_prev = 1.0
    t_steady = -1.0
    status = STATUS_OK
    # output times at t = 0 (if any)
    while k_out < n_out and t_out[k_out] <= 0.0:
        apply_weights(W, P, oP)
        write_diagnostics(oP, 0.0, pmin_cur, g_imposed, creep, alpha, d_extra, 0.0, diag_out[k_out])
        if snap_idx[k_out] >= 0:
            snaps[snap_idx[k_out], :] = P
        k_out += 1

    while t < t_end:
        if n_steps + n_rej >= max_steps:
            status = STATUS_MAX_STEPS
            break
        if dt < 1e-14 * max(t, 1e-2):
            status = STATUS_NEGATIVE if neg_step else STATUS_STEP_UNDERFLOW
            break
        last = False
        if t + dt >= t_end:
            dt = t_end - t
            last = True
        hd = _D * dt
        D = alpha * Gam + d_extra
        # --- W = M - hd (u1 b^T + u2 c^T), Woodbury data
        if lim != LIMITER_NONE:
            build_M_limited(g, D, hd, wm, wp, dxc, ih, idx, theta, lim, P, lo, di, up)
        else:
            build_M(g, D, hd, wm, wp, dxc, ih, idx, theta, pe_max, lo, di, up)
        factor_tridiag(lo, di, up, cp, inv)
        apply_diff(P, idx, ih, u1)
        for i in range(n):
            u1[i] = hd * (alpha * u1[i] + e0[i])
        if creep:
            apply_adv(P, wm, wp, ih, u2)
            for i in range(n):
                u2[i] *= hd
        else:
            for i in range(n):
                u2[i] = 0.0
        # Z = M^{-1} U and the stage-1 sweep M^{-1} F0 share one pass
        solve_tridiag3(lo, cp, inv, u1, z1, u2, z2, F0, k1)
        # capacitance C = I - V^T Z, V = [b, c]
        C11, C12, C21, C22 = capacitance(b, c, z1, z2)
        det = C11 * C22 - C12 * C21

        # stage 1: W k1 = F0 (Woodbury correction of the sweep above)
        woodbury(k1, z1, z2, b, c, C11, C12, C21, C22, det)
        # the strain row of the augmented system: W_gg = 1, W_gP = -hd c^T
        k1g = F0g + hd * dot(c, k1)

        # stage 2
        GamY = 0.0
        gY = 0.0
        for i in range(n):
            Y[i] = P[i] + 0.5 * dt * k1[i]
            GamY += b[i] * Y[i]
            gY += c[i] * Y[i]
        if not creep:
            gY = g_imposed
        rhs_step(Y, gY, GamY, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, pe_max, F1, d_extra, lim)
        F1g = gY
        for i in range(n):
            r[i] = F1[i] - k1[i]
        solve_W(lo, cp, inv, r, k2, z1, z2, b, c, C11, C12, C21, C22, det)
        k2g = (F1g - k1g) + hd * dot(c, k2) + k1g
        for i in range(n):
            k2[i] += k1[i]

        # new solution
        Gamn = 0.0
        gn = 0.0
        for i in range(n):
            Pn[i] = P[i] + dt * k2[i]
            Gamn += b[i] * Pn[i]
            gn += c[i] * Pn[i]
        if not creep:
            gn = g_imposed
        gamn = gam_strain + dt * k2g
        rhs_step(Pn, gn, Gamn, alpha, reinject, wm, wp, dxc, ih, idx, theta, i0m, i0p, pe_max, F2, d_extra, lim)
        F2g = gn

        # stage 3 (error estimate only)
        for i in range(n):
            r[i] = F2[i] - _E32 * (k2[i] - F1[i]) - 2.0 * (k1[i] - F0[i])
        solve_W(lo, cp, inv, r, k3, z1, z2, b, c, C11, C12, C21, C22, det)

        # error: cell-width weighted RMS of P, and the relative errors of Gamma and g
        eP = 0.0
        bE = 0.0
        cE = 0.0
        for i in range(n):
            e = dt / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i])
            bE += b[i] * e
            cE += c[i] * e
            sc = atol + rtol * max(abs(P[i]), abs(Pn[i]))
            eP += h[i] * (e / sc) ** 2
        err = np.sqrt(eP / hsum)
        eG = abs(bE) / (rtol * max(abs(Gam), abs(Gamn)) + gamma_atol + 1e-300)
        if eG > err:
            err = eG
        if creep:
            eg = abs(cE) / (rtol * max(abs(g), abs(gn)) + 1e-300)
            if eg > err:
                err = eg
        neg_step = False
        if pos_tol > 0.0 and err <= 1.0:
            neg_step = step_goes_negative(P, Pn, k1, k2, dt, pos_tol)
            if neg_step:
                err = 4.0  # reject: shrink the step (fac ~ 0.57) and retry
        if not np.isfinite(err):
            err = 1e10  # treat as a rejected step: shrink and retry
        if fixed_dt > 0.0:
            err = 0.0

        if err <= 1.0:
            # ---- accepted: dense output for output times in (t, t+dt]
            t_new = t_end if last else t + dt
            # the new state's minimum and finiteness in one pass
            pmin_new = Pn[0]
            nonfinite = False
            for i in range(n):
                v = Pn[i]
                if v < pmin_new:
                    pmin_new = v
                if not np.isfinite(v):
                    nonfinite = True
            # p_min of an output: the smaller of the two step-end states around it
            # (the computed solution; an O(n) sweep of the interpolant per output
            # cost as much as the rest of the output)
            pmin = min(pmin_cur, pmin_new)
            if k_out < n_out and t_out[k_out] <= t_new:
                apply_weights3(W, P, k1, k2, oP, o1, o2)
            while k_out < n_out and t_out[k_out] <= t_new:
                th = (t_out[k_out] - t) / dt
                if th > 1.0:
                    th = 1.0
                w1 = th * (1.0 - th) / (1.0 - 2.0 * _D)
                w2 = th * (th - 2.0 * _D) / (1.0 - 2.0 * _D)
                a1 = dt * w1
                a2 = dt * w2
                for k in range(_N_W):
                    oY[k] = oP[k] + a1 * o1[k] + a2 * o2[k]
                gY = gam_strain + dt * (w1 * k1g + w2 * k2g)
                write_diagnostics(oY, gY, pmin, g_imposed, creep, alpha, d_extra, t_out[k_out],
                                  diag_out[k_out])
                if snap_idx[k_out] >= 0:
                    for i in range(n):
                        snaps[snap_idx[k_out], i] = P[i] + a1 * k1[i] + a2 * k2[i]
                k_out += 1
            dGam = Gamn - Gam
            t = t_new
            for i in range(n):
                P[i] = Pn[i]
                F0[i] = F2[i]
            gam_strain = gamn
            Gam = Gamn
            g = gn
            F0g = F2g
            n_steps += 1
            err_sum += err
            if err > err_max:
                err_max = err
            # ---- monitors and stopping rules
            pmin_cur = pmin_new
            if nonfinite or not np.isfinite(gam_strain):
                status = STATUS_NONFINITE
                break
            if h[0] * abs(P[0]) + h[n - 1] * abs(P[n - 1]) > wall_tol:
                status = STATUS_WALL
                break
            if steady_g != 0.0 and t > 1.0:
                dlng = t * dot(c, F0) / g if (creep and g != 0.0) else 0.0
                if abs(g / steady_g - 1.0) < steady_tol and abs(dlng) < steady_slope:
                    if t_steady < 0.0:
                        t_steady = t
                    elif t >= steady_hold * t_steady:
                        status = STATUS_STEADY
                        break
                else:
                    t_steady = -1.0
            if gamma_floor > 0.0 and Gam < gamma_floor and dGam < 0.0 and t > 1.0:
                status = STATUS_ARRESTED
                break
            # PI step-size controller (Gustafsson), local error O(dt^3)
            e_use = max(err, 1e-10)
            fac = 0.9 * e_use ** (-0.7 / 3.0) * err_prev ** (0.4 / 3.0)
            fac = min(5.0, max(0.2, fac))
            err_prev = e_use
            dt = fixed_dt if fixed_dt > 0.0 else dt * fac
        else:
            n_rej += 1
            fac = max(0.1, 0.9 * err ** (-1.0 / 3.0))
            dt = dt * fac

    stats[0] = n_steps
    stats[1] = n_rej
    stats[2] = t
    stats[3] = err_sum
    stats[4] = err_max
    stats[5] = dt
    stats[6] = k_out
    stats[7] = t_steady
    return status
