"""The finite-volume HL operator and its pieces (numba).

Everything here is dimensionless (sigma_c = G0 = tau = 1).  Cells ``i = 0..N-1``
have widths ``h``, centres ``x`` and faces on -L, -1, 0, +1, +L.  The
semi-discrete HL equation (paper Eq. 1) for the cell averages is

    dP_i/dt = -(F_{i+1/2} - F_{i-1/2}) / h_i - theta_i P_i + Gamma e0_i,
    F_{j+1/2} = g (am_j P_j + ap_j P_{j+1}) - D (P_{j+1} - P_j) / (x_{j+1} - x_j),

with zero flux through the walls, exact theta (``theta_i = 1`` for cells
outside |s| = 1), the delta re-injection as Gamma/2 into each of the two cells
next to s = 0 (``e0``), and D = alpha Gamma.  The face weights are the
volume-weighted central ones ``am_j = h_j/(h_j+h_{j+1})``, ``ap_j = 1 - am_j``,
which make mass and the mean stress exact discrete invariants, or (imposed
rate, where the stress is an output) the positivity-limited weights of
:func:`limited_weights`.

The nonlocal scalars are linear functionals of P: Gamma = b.P (paper Eq. 2)
and, under stress control, the plastic part of the rate c.P (paper Eq. 3), so
the Jacobian is tridiagonal plus rank 2: ``J = T0 + u1 b^T + u2 c^T`` with
``u1 = alpha Diff P + e0`` and ``u2 = Adv P``.
"""

from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.extending import overload

# Floating-point contraction, reassociation and reciprocal approximation let LLVM
# vectorise the reductions and divisions; "nnan"/"ninf" stay off (fastmath=True
# would drop the NaN/Inf checks the step control and the monitors rely on).
FM = {"contract", "reassoc", "arcp", "nsz"}

# advective face limiters (imposed rate only; see limited_weights)
LIMITER_NONE = 0
LIMITER_VANLEER = 1
LIMITER_KOREN = 2
LIMITER_MINMOD = 3
#: fraction of the diffusive coupling the downwind weight may use up (< 1 keeps a margin)
PE_MARGIN = 0.5

#: Geometry of a mesh and the linear functionals of the model on it (see make_geometry)
Geometry = namedtuple("Geometry", ["x", "h", "ih", "dxc", "idx", "wm", "wp", "theta", "b", "c",
                                   "e0", "i0m", "i0p", "hsum", "W", "pe", "lf", "lb"])

# rows of the observables' weight matrix (see observable_weights)
W_GAMMA = 0
W_G = 1
W_MASS = 2
W_MEAN = 3
W_S2 = 4
W_K = 5
W_CADV = 6
W_CDIFF = 7
N_W = 8


@njit(cache=True, fastmath=FM)
def make_geometry(x, h, theta, reinject, alpha):
    """Cell geometry, face weights and the functionals b (Gamma = b.P), c (plastic
    rate c.P = int_{|s|>1} s P), e0 (re-injection, zero when ``reinject`` is 0:
    the never-activated population of paper Eq. 4) and the observable weights."""
    n = x.shape[0]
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
        c[i] = h[i] * theta[i] * x[i]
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
    W = np.empty((N_W, n))
    observable_weights(x, h, b, c, theta, alpha, wm, wp, ih, idx, W)
    # limited faces (see limited_weights): pe = m / (x_{j+1} - x_j), and 1 where the
    # limiter may act on face j for g > 0 (lf: an upwind-upwind cell exists, no sink
    # cell touches the face) and for g < 0 (lb), else 0
    pe = np.empty(n - 1)
    lf = np.empty(n - 1)
    lb = np.empty(n - 1)
    for j in range(n - 1):
        pe[j] = PE_MARGIN / dxc[j]
        open_face = theta[j] + theta[j + 1] == 0.0
        lf[j] = 1.0 if open_face and j > 0 else 0.0
        lb[j] = 1.0 if open_face and j < n - 2 else 0.0
    return Geometry(x, h, ih, dxc, idx, wm, wp, theta, b, c, e0, i0m, i0p, hsum, W, pe, lf, lb)


@njit(cache=True, fastmath=FM)
def observable_weights(x, h, b, c, theta, alpha, wm, wp, ih, idx, W):
    """Weights of the observables as linear functionals of the cell averages.

    Rows: Gamma = b.P (Eq. 2), c.P (Eq. 3), mass = h.P, <s> = (h x).P,
    <s^2> = (h x^2).P, K = (h theta (x^2 - 2 alpha)).P, and the two pieces of
    c.f(P) = -c.P + g (Adv^T c).P + D (Diff^T c).P + Gamma c.e0 (c.e0 = 0: no cell
    next to s = 0 yields), i.e. d(c.P)/dt along the solution.  Every observable of
    the dense-output state Y = P + dt (w1 k1 + w2 k2) is then a combination of
    W.P, W.k1 and W.k2: O(1) per output time instead of a sweep over the mesh.
    """
    n = x.shape[0]
    for i in range(n):
        W[W_GAMMA, i] = b[i]
        W[W_G, i] = c[i]
        W[W_MASS, i] = h[i]
        W[W_MEAN, i] = h[i] * x[i]
        W[W_S2, i] = h[i] * x[i] * x[i]
        W[W_K, i] = h[i] * theta[i] * (x[i] * x[i] - 2.0 * alpha)
        W[W_CADV, i] = 0.0
        W[W_CDIFF, i] = 0.0
    for j in range(n - 1):
        # face j+1/2 moves flux F from cell j to j+1: c.(div F) picks up F * delta_j
        delta = c[j + 1] * ih[j + 1] - c[j] * ih[j]
        W[W_CADV, j] += wm[j] * delta
        W[W_CADV, j + 1] += wp[j] * delta
        W[W_CDIFF, j] += idx[j] * delta
        W[W_CDIFF, j + 1] -= idx[j] * delta


@njit(cache=True, fastmath=FM)
def woodbury_columns(P, geo, alpha, hd, with_adv, u1, u2, adv):
    """The columns of the rank-2 part of the Jacobian times hd:

        u1 = hd (alpha Diff P + e0),   Diff P_i = (F_{i-1/2} - F_{i+1/2}) / h_i,
                                       F_{j+1/2} = -(P_{j+1} - P_j) / (x_{j+1} - x_j),
        adv = Adv P (= df/dg),         Adv P_i = (G_{i-1/2} - G_{i+1/2}) / h_i,
                                       G_{j+1/2} = wm_j P_j + wp_j P_{j+1},
        u2 = hd adv   (with ``with_adv``; zero-flux walls),

    in one pass that gathers each cell's two faces (Diff P, Adv P and their scalings
    were five passes).
    """
    n = P.shape[0]
    idx, ih, wm, wp, e0 = geo.idx, geo.ih, geo.wm, geo.wp, geo.e0
    ad = alpha * hd
    if with_adv:
        fd_prev = 0.0  # face i-1/2 (zero-flux wall before the first cell)
        fa_prev = 0.0
        for i in range(n):
            if i < n - 1:
                fd = -(P[i + 1] - P[i]) * idx[i]
                fa = wm[i] * P[i] + wp[i] * P[i + 1]
            else:
                fd = 0.0
                fa = 0.0
            a = (fa_prev - fa) * ih[i]
            u1[i] = ad * ((fd_prev - fd) * ih[i]) + hd * e0[i]
            adv[i] = a
            u2[i] = hd * a
            fd_prev = fd
            fa_prev = fa
    else:
        fd_prev = 0.0
        for i in range(n):
            fd = -(P[i + 1] - P[i]) * idx[i] if i < n - 1 else 0.0
            u1[i] = ad * ((fd_prev - fd) * ih[i]) + hd * e0[i]
            fd_prev = fd


@njit(cache=True, fastmath=FM, inline="always")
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


@njit(cache=True, fastmath=FM, inline="always")
def limited_weights(P, g, D, dxc, wm, wp, theta, limiter, j):
    """Face weights (am, ap) of the positivity-limited advective flux at face j+1/2: the
    definition, face by face (the time loop uses :func:`face_weights`, all faces in one
    vectorised pass, tested against this).

    The face value is written from the upwind cell u toward the downwind cell d
    (u = j, d = j+1 for g > 0; mirrored for g < 0):

        P_f = P_u + lam (P_d - P_u),
        lam = max(w_d psi(r), min(w_d, m D / (|g| (x_{j+1} - x_j)))),   m = PE_MARGIN,
        r = [(P_u - P_uu) / (x_u - x_uu)] / [(P_d - P_u) / (x_d - x_u)],

    with w_d the volume weight of the downwind cell (lam = w_d is the central
    face) and psi <= 1 a limiter (:func:`limiter_psi`).  So the face is central
    where the diffusion alone keeps it positive with a margin (cell Péclet
    number |g| dx / D <= m / w_d, about 1), limited where it cannot, and lam is
    continuous in D in between (a discontinuous switch cost step rejections).
    The margin m = 1/2 leaves a net coupling (1 - m) D / dx > 0 to the downwind
    cell, which pulls round-off-level negative values back up; with m = 1 it is
    exactly zero and the step guard rejected ~2/3 of the steps (measured).
    Where P is smooth r = 1 + O(h) and psi = 1 + O(h): the face value is the
    central one up to O(h^2) (second order); at extrema and jumps (r <= 0) it
    falls back to upwind plus whatever diffusion allows.  Faces touching a sink
    cell (|s| > 1) and the wall faces take psi = 0.

    Positivity: the advective flux difference in cell i is g [(1 - lam_{i-1/2})
    (P_i - P_{i-1}) + lam_{i+1/2} (P_{i+1} - P_i)] with 0 <= lam <= 1, each face
    either diffusion-dominated or limited with psi(r)/r >= 0, so
    dP_i/dt = sum_k a_ik (P_k - P_i) - theta_i P_i + source with a_ik >= 0:
    local-extremum diminishing, P >= 0 under the exact flow.  Mass stays exact
    (flux form); the mean stress is not an invariant here (imposed rate only).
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


@njit(cache=True, fastmath=FM, inline="always")
def _psi_of(num, den, limiter):
    """limiter_psi(num, den) for num * den > 0 (r = num / den > 0); any value otherwise
    (the caller masks it): van Leer 2r / (1 + r) = 2 num / (num + den), one division."""
    if limiter == LIMITER_VANLEER:
        return min(1.0, 2.0 * num / (num + den))
    r = num / den
    if limiter == LIMITER_KOREN:
        return min(1.0, 2.0 * r, (1.0 + 2.0 * r) / 3.0)
    return min(1.0, r)  # minmod


@njit(cache=True, fastmath=FM, inline="always")
def _face_weights(P, g, D, geo, limiter, am):
    n1 = P.shape[0] - 1
    wm, wp, dxc, pe = geo.wm, geo.wp, geo.dxc, geo.pe
    if g > 0.0:
        lf = geo.lf
        Dg = D / g
        for j in range(n1):
            wd = wp[j]
            lam_d = min(wd, Dg * pe[j])
            jm = j - 1 if j > 0 else 0  # face 0 has no upwind-upwind cell (lf = 0)
            num = (P[j] - P[jm]) * dxc[j]
            den = (P[j + 1] - P[j]) * dxc[jm]
            same = (num > 0.0 and den > 0.0) or (num < 0.0 and den < 0.0)
            psi = _psi_of(num, den, limiter)
            psi = psi * lf[j] if same else 0.0
            am[j] = 1.0 - max(wd * psi, lam_d)
    elif g < 0.0:
        lb = geo.lb
        Dg = -D / g
        for j in range(n1):
            wd = wm[j]
            lam_d = min(wd, Dg * pe[j])
            jp = j + 2 if j < n1 - 1 else n1  # the last face has none (lb = 0)
            num = (P[j + 1] - P[jp]) * dxc[j]
            den = (P[j] - P[j + 1]) * dxc[jp - 1]
            same = (num > 0.0 and den > 0.0) or (num < 0.0 and den < 0.0)
            psi = _psi_of(num, den, limiter)
            psi = psi * lb[j] if same else 0.0
            am[j] = max(wd * psi, lam_d)
    else:
        for j in range(n1):
            am[j] = wm[j]


@njit(cache=True, fastmath=FM, error_model="numpy")
def face_weights(P, g, D, geo, limiter, am):
    """am[j] = the upwind-side weight a_m of face j+1/2 of :func:`limited_weights` for
    every face (a_p = 1 - a_m), in one branch-free pass.

    Why a pass of its own: the per-face function has data-dependent branches (central
    or limited, the limiter's cases), which kept the flux loops scalar; here every
    case is a select, the limiter's ratio is formed only as num / (num + den) for van
    Leer, and the division is IEEE (error_model "numpy": the masked lanes may divide
    by zero), so the loop vectorises and its cost no longer depends on the state:
    rhs 4.7 -> 2.7 ns per cell at t = 5 of the default start-up (596 of 877 faces
    limited), 2.7 -> 2.7 at t = 150 (49 limited); with the stored weights the
    Jacobian costs what the central one does (4.7 and 2.4 -> 1.6), measured.
    """
    if limiter == LIMITER_VANLEER:
        _face_weights(P, g, D, geo, LIMITER_VANLEER, am)
    elif limiter == LIMITER_KOREN:
        _face_weights(P, g, D, geo, LIMITER_KOREN, am)
    else:
        _face_weights(P, g, D, geo, LIMITER_MINMOD, am)


@njit(cache=True, fastmath=FM)
def rhs(P, g, Gam, alpha, d_extra, geo, limiter, out, am):
    """out = f(P) for given rate g and activity Gamma (paper Eq. 1, finite-volume form).

    ``limiter`` selects the advective faces: central (LIMITER_NONE) or limited; the
    limited face weights a_m at P are left in ``am`` (unused with central faces), from
    where the Jacobian of the next step takes them (:func:`build_M`).
    The choice is made once per call, not per face: a branch inside the face
    loop kept LLVM from vectorising it (measured: 2x slower steps).
    ``d_extra`` is a constant diffusion added to alpha Gamma (0 for the HL model;
    with theta = 0 and g = 0 it gives the pure diffusion equation of the tests)."""
    if limiter == LIMITER_NONE:
        rhs_central(P, g, Gam, alpha, d_extra, geo, out)
    else:
        face_weights(P, g, alpha * Gam + d_extra, geo, limiter, am)
        _rhs_weighted(P, g, Gam, alpha, d_extra, geo, am, out)


def rhs_of(limiter, P, g, Gam, alpha, d_extra, geo, out, am):
    """:func:`rhs` (same arguments, the limiter first), compiled for central faces only
    where ``limiter`` is the constant LIMITER_NONE in the calling compiled code (a
    stress-controlled step): its limited faces (:func:`face_weights`, three limiters)
    are not compiled for runs that never use them.  Callable from compiled code only."""
    raise TypeError("rhs_of is for compiled code; call rhs")


@overload(rhs_of, prefer_literal=True)
def _rhs_of(limiter, P, g, Gam, alpha, d_extra, geo, out, am):
    if isinstance(limiter, types.IntegerLiteral) and limiter.literal_value == LIMITER_NONE:
        def central(limiter, P, g, Gam, alpha, d_extra, geo, out, am):
            rhs_central(P, g, Gam, alpha, d_extra, geo, out)
        return central

    def any_faces(limiter, P, g, Gam, alpha, d_extra, geo, out, am):
        rhs(P, g, Gam, alpha, d_extra, geo, limiter, out, am)
    return any_faces


@njit(cache=True, fastmath=FM)
def rhs_central(P, g, Gam, alpha, d_extra, geo, out):
    n = P.shape[0]
    D = alpha * Gam + d_extra
    theta, idx, ih, wm, wp = geo.theta, geo.idx, geo.ih, geo.wm, geo.wp
    for i in range(n):
        out[i] = -theta[i] * P[i]
    for j in range(n - 1):
        F = g * (wm[j] * P[j] + wp[j] * P[j + 1]) - D * (P[j + 1] - P[j]) * idx[j]
        out[j] -= F * ih[j]
        out[j + 1] += F * ih[j + 1]
    # re-injection (e0 = 0 for the never-activated population)
    i0m, i0p, e0 = geo.i0m, geo.i0p, geo.e0
    out[i0m] += Gam * e0[i0m]
    out[i0p] += Gam * e0[i0p]


@njit(cache=True, fastmath=FM)
def _rhs_weighted(P, g, Gam, alpha, d_extra, geo, am, out):
    """:func:`rhs_central` with the face weights (am, 1 - am)."""
    n = P.shape[0]
    D = alpha * Gam + d_extra
    theta, idx, ih = geo.theta, geo.idx, geo.ih
    for i in range(n):
        out[i] = -theta[i] * P[i]
    for j in range(n - 1):
        F = g * (P[j + 1] + am[j] * (P[j] - P[j + 1])) - D * (P[j + 1] - P[j]) * idx[j]
        out[j] -= F * ih[j]
        out[j + 1] += F * ih[j + 1]
    i0m, i0p, e0 = geo.i0m, geo.i0p, geo.e0
    out[i0m] += Gam * e0[i0m]
    out[i0p] += Gam * e0[i0p]


@njit(cache=True, fastmath=FM)
def build_M(g, D, hd, geo, limiter, am, lo, di, up):
    """M = I - hd * T0, T0 the tridiagonal transport-and-sink operator at fixed (g, D).

    Face j+1/2 carries F_j = a_j P_j + c_j P_{j+1} with a_j = g am_j + D / dx_j,
    c_j = g ap_j - D / dx_j, and enters row j as -F_j / h_j and row j+1 as
    +F_j / h_{j+1}.  Each row is written once from its two faces (a gather):
    scattering into di[j] and di[j+1] from one face was 13x slower (the
    read-modify-write chain through memory kept LLVM from vectorising).  With a
    limiter the weights are frozen at P, ``am`` as :func:`rhs` left them there (the
    right-hand side at P is evaluated before every step): the Picard linearisation
    of the limited flux; Rosenbrock23 is a W-method and keeps its order with it.
    """
    if limiter == LIMITER_NONE:
        _build_M(g, D, hd, geo, 0, geo.wm, lo, di, up)
    else:
        _build_M(g, D, hd, geo, 1, am, lo, di, up)


@njit(cache=True, fastmath=FM, inline="always")
def _build_M(g, D, hd, geo, weighted, am, lo, di, up):
    n = geo.ih.shape[0]
    ih, idx, theta, wp = geo.ih, geo.idx, geo.theta, geo.wp
    a_prev = 0.0  # face i-1/2 (none before the first cell: zero-flux wall)
    c_prev = 0.0
    for i in range(n):
        if i < n - 1:
            a = g * am[i] + D * idx[i]
            if weighted:
                c = g * (1.0 - am[i]) - D * idx[i]
            else:
                c = g * wp[i] - D * idx[i]
        else:  # zero-flux wall after the last cell
            a = 0.0
            c = 0.0
        s = hd * ih[i]
        di[i] = 1.0 + hd * theta[i] + s * (a - c_prev)
        up[i] = s * c
        lo[i] = -s * a_prev
        a_prev = a
        c_prev = c
