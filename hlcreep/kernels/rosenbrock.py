"""One Rosenbrock23 step of the HL system, its error norm, dense output and the
PI step-size controller (numba).

Rosenbrock23 of Shampine & Reichelt (MATLAB ode23s): L-stable, second order, one
factorisation of ``W = I - d h J`` per step, an embedded third-order error
estimate and a second-order continuous extension.  For y' = f(t, y) with
T = df/dt:

    k1 = W^-1 (F0 + d h T),                 F0 = f(t, y)
    k2 = W^-1 (F1 - k1) + k1,               F1 = f(t + h/2, y + h k1 / 2)
    y_new = y + h k2,                       F2 = f(t + h, y_new)
    k3 = W^-1 (F2 - e32 (k2 - F1) - 2 (k1 - F0) + d h T)
    error = h (k1 - 2 k2 + k3) / 6,         d = 1/(2 + sqrt 2), e32 = 6 + sqrt 2.

The state is (P, gamma): the strain is integrated as one more component so that
it is as accurate as P.  Under stress control (closure 1) the rate is
g = (g_e(t) + c.P) / h.P (with ``mass_norm``; the never-activated population of
paper Eq. 4, whose mass decays, takes g_e + c.P) with g_e = sigma'(t) and c.P the plastic rate (paper
Eq. 3 with the elastic term of a time-dependent stress): the discrete mean
moves by g h.P - c.P, so dividing by the discrete mass h.P (1 up to round-off)
makes the imposed stress an exact invariant whatever the mass's round-off
drift (with g = c.P alone, a mass error of 1e-9 moved the mean by 0.1 over
t = 1e9 of steady flow).  Under rate control (closure 0) g_e(t) is the
imposed rate.  The explicit time dependence enters
through T = (dg_e/dt) Adv P (and dg_e/dt in the strain row).
"""

from collections import namedtuple

import numpy as np
from numba import njit

from .linalg import (capacitance, dot, factor_tridiag, solve_tridiag2, solve_tridiag3, solve_W,
                     solve_W1, woodbury, woodbury1)
from .operators import FM, LIMITER_NONE, N_W, W_MEAN, build_M, rhs_of, woodbury_columns

D_ROS = 1.0 / (2.0 + np.sqrt(2.0))
E32 = 6.0 + np.sqrt(2.0)

#: work arrays of a run, allocated once
#: (amP, amS, amN: limited face weights at P, at the stage-2 state, at the new state)
Work = namedtuple("Work", ["lo", "di", "up", "fw", "bw", "inv", "F0", "F1", "F2", "k1", "k2", "k3", "Y",
                           "Pn", "u1", "u2", "z1", "z2", "r", "adv", "czero", "cj", "tmp", "tmp2",
                           "Ps", "oP", "o1", "o2", "oY", "amP", "amS", "amN"])


@njit(cache=True)
def make_work(n):
    e = np.empty
    return Work(e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n),
                e(n), e(n), e(n), e(n), e(n), e(n), np.zeros(n), e(n), e(n), e(n), e(n),
                e(N_W), e(N_W), e(N_W), e(N_W), e(n), e(n), e(n))


@njit(cache=True, fastmath=FM)
def closure_gradient(P, g, h, c, mass_norm, cj):
    """cj = dg/dP of the rate closure g = (g_e + c.P) / h.P: (c - g h) / h.P (with
    ``mass_norm``; else c).  Its h part is what keeps the mean an exact invariant of a
    step (with c alone, l^T J = g h^T and the round-off of h.F entered the mean
    multiplied by hd dt: 1e-6 a step at dt ~ 1e8)."""
    n = P.shape[0]
    mP = 1.0
    gh = 0.0
    if mass_norm:
        mP = 0.0
        for i in range(n):
            mP += h[i] * P[i]
        gh = g
    for i in range(n):
        cj[i] = (c[i] - gh * h[i]) / mP


#: the round-off of the plastic rate c.P relative to the part of sum |c_i P_i| that
#: cancels in it (a few hundred cells summed in double precision, with margin)
RATE_ROUNDOFF = 64.0 * np.finfo(np.float64).eps


#: below this |c.P| / Gamma the plastic rate may be cancellation: its round-off is sought
CANCELLATION = 1.0e-8


@njit(cache=True, fastmath=FM)
def rate_roundoff(c, P, gc, Gam, mass):
    """The absolute floor of the rate's error control that its own round-off sets:
    RATE_ROUNDOFF (sum |c_i P_i| - |gc|) / mass, gc = c.P the plastic rate.

    Where the plastic flow on the two sides of the threshold cancels (zero stress on a
    symmetric state: the rate is zero by symmetry) c.P is round-off, 1e-21 against
    |c|.|P| ~ 1e-4, and an error control relative to it alone shrank the step without
    end (837,026 steps to t = 10).  The sum is taken, in a pass of its own, only where
    |gc| < CANCELLATION Gamma: a flowing or decaying creep, whose rate is of the order
    of its activity, keeps its relative control and its arithmetic unchanged."""
    if abs(gc) >= CANCELLATION * Gam:
        return 0.0
    ga = 0.0
    for i in range(P.shape[0]):
        ga += abs(c[i] * P[i])
    return RATE_ROUNDOFF * max(ga - abs(gc), 0.0) / mass


@njit(cache=True, fastmath=FM)
def error_norm(eP, hsum, bE, cE, Gam, Gamn, g, gn, closure, rtol, gamma_atol, g_atol):
    """The error norm of a step in units of the tolerance, from the sum eP of h (e / sc)^2
    over the cells and the errors bE = b.e of Gamma and cE = cj.e of the rate: the largest
    of the cell-width weighted RMS of P and the relative errors of Gamma (down to
    ``gamma_atol``) and, under stress control (``closure``), of the rate (down to
    ``g_atol``)."""
    err = np.sqrt(eP / hsum)
    eG = abs(bE) / (rtol * max(abs(Gam), abs(Gamn)) + gamma_atol + 1e-300)
    if eG > err:
        err = eG
    if closure:
        eg = abs(cE) / (rtol * max(abs(g), abs(gn)) + g_atol + 1e-300)
        if eg > err:
            err = eg
    return err


@njit(cache=True, fastmath=FM, error_model="numpy")
def step(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm, ge_half,
         ge_new, dge, rtol, atol, gamma_atol, g_atol, wk):
    """One Rosenbrock23 attempt (see :func:`_step`) under either control mode: the
    stress-controlled step (:func:`step_stress`) or the imposed-rate one
    (:func:`step_rate`)."""
    if closure:
        return step_stress(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure,
                           mass_norm, ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk)
    return step_rate(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm,
                     ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk)


@njit(cache=True, fastmath=FM, error_model="numpy")
def step_stress(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm,
                ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk):
    """:func:`step` under stress control (central faces, the rate closure; ``limiter``
    and ``closure`` are ignored), specialised for the vectoriser: with the mode and the
    limiter as run-time values inside the cell loops LLVM vectorised none of them
    (measured: 12x slower steps).  IEEE division (error_model "numpy"): Python's
    zero-division check is a branch in every loop that divides, which kept the error
    loop scalar; the one divisor here that can be zero, the parabola vertex of the
    positivity test, is masked where it is.  A function of its own so that a program
    of imposed stress compiles neither the limited faces nor the imposed-rate step."""
    return _step(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, LIMITER_NONE, 1, mass_norm,
                 ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk)


@njit(cache=True, fastmath=FM, error_model="numpy")
def step_rate(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm,
              ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk):
    """:func:`step` under an imposed rate (``closure`` and ``mass_norm`` are ignored),
    specialised by face type as :func:`step_stress` is by mode."""
    if limiter == LIMITER_NONE:
        return _step(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, LIMITER_NONE, 0, 0, ge_half,
                     ge_new, dge, rtol, atol, gamma_atol, g_atol, wk)
    return _step(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, 0, 0, ge_half, ge_new,
                 dge, rtol, atol, gamma_atol, g_atol, wk)


@njit(cache=True, fastmath=FM, inline="always")
def _step(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm, ge_half,
          ge_new, dge, rtol, atol, gamma_atol, g_atol, wk):
    """One Rosenbrock23 attempt of size dt from (P, gam) with F0 = f(t, P) in wk.F0.

    ``Gam``, ``g``: Gamma and the rate at t; ``F0g`` = g (the strain's right-hand
    side); ``ge_half``, ``ge_new``: the explicit part of the rate at t + dt/2 and
    t + dt; ``dge`` = dg_e/dt at t.  Fills wk.Pn (new state), wk.k1, wk.k2 (dense
    output), wk.F2 (= f at the new state), wk.amN (its limited face weights; the
    Jacobian takes those at P from wk.amP).  Returns (err, Gamma_new, g_new,
    gamma_new, k1g, k2g, mass_new, mean_new, pn_min, pn_max, y_min) with err the
    error norm in units of the tolerance: the cell-width weighted RMS of P plus the
    relative errors of Gamma (down to the absolute ``gamma_atol``) and, under stress
    control, of the rate (down to ``g_atol``); pn_min, pn_max the extremes of the new
    state and y_min (rate control only, else +inf) the least value of the dense
    output over the step (see :func:`goes_negative`, whose scan it replaces there at
    no cost: it rides on the error loop).
    """
    n = P.shape[0]
    b, h, hx = geo.b, geo.h, geo.W[W_MEAN]
    c = geo.c if closure else wk.czero
    cj = wk.cj if closure else wk.czero
    if closure:
        closure_gradient(P, g, h, c, mass_norm, cj)
    lo, di, up, fw, bw, inv = wk.lo, wk.di, wk.up, wk.fw, wk.bw, wk.inv
    F0, F1, F2, k1, k2, k3 = wk.F0, wk.F1, wk.F2, wk.k1, wk.k2, wk.k3
    Y, Pn, u1, u2, z1, z2, r, adv = wk.Y, wk.Pn, wk.u1, wk.u2, wk.z1, wk.z2, wk.r, wk.adv
    hd = D_ROS * dt
    D = alpha * Gam + d_extra
    # --- W = M - hd (u1 b^T + u2 c^T), Woodbury data (rank 1 under rate control: c = 0)
    build_M(g, D, hd, geo, limiter, wk.amP, lo, di, up)
    factor_tridiag(lo, di, up, fw, bw, inv)
    woodbury_columns(P, geo, alpha, hd, closure != 0 or dge != 0.0, u1, u2, adv)
    # stage-1 right-hand side F0 + hd T, T = dge Adv P
    r1 = F0
    if dge != 0.0:
        for i in range(n):
            r[i] = F0[i] + hd * dge * adv[i]
        r1 = r
    # Z = M^{-1} U and the stage-1 sweep share one pass
    C11, C12, C21, C22, det = 1.0, 0.0, 0.0, 1.0, 1.0
    if closure:
        solve_tridiag3(fw, bw, inv, u1, z1, u2, z2, r1, k1)
        C11, C12, C21, C22 = capacitance(b, cj, z1, z2)
        det = C11 * C22 - C12 * C21
        cjk1 = woodbury(k1, z1, z2, b, cj, C11, C12, C21, C22, det)
    else:
        solve_tridiag2(fw, bw, inv, u1, z1, r1, k1)
        C11 = 1.0 - dot(b, z1)
        woodbury1(k1, z1, b, C11)
        cjk1 = 0.0
    # the strain row of the augmented system: W_gg = 1, W_gP = -hd cj^T, T_g = dge
    k1g = F0g + hd * dge + hd * cjk1

    # stage 2
    GamY = 0.0
    gY = 0.0
    mY = 0.0
    for i in range(n):
        Y[i] = P[i] + 0.5 * dt * k1[i]
        GamY += b[i] * Y[i]
        gY += c[i] * Y[i]
        if closure:
            mY += h[i] * Y[i]
    gY = (ge_half + gY) / (mY if mass_norm else 1.0) if closure else ge_half
    rhs_of(limiter, Y, gY, GamY, alpha, d_extra, geo, F1, wk.amS)
    F1g = gY
    for i in range(n):
        r[i] = F1[i] - k1[i]
    if closure:
        cjk2 = solve_W(fw, bw, inv, r, k2, z1, z2, b, cj, C11, C12, C21, C22, det)
    else:
        solve_W1(fw, bw, inv, r, k2, z1, b, C11)
        cjk2 = 0.0
    k2g = (F1g - k1g) + hd * cjk2 + k1g

    # new solution
    Gamn = 0.0
    gn = 0.0
    mn = 0.0
    sn = 0.0
    pn_min = np.inf
    pn_max = -np.inf
    for i in range(n):
        w = k2[i] + k1[i]  # k2 of the method (W^-1 (F1 - k1) + k1)
        k2[i] = w
        v = P[i] + dt * w
        Pn[i] = v
        Gamn += b[i] * v
        gn += c[i] * v
        mn += h[i] * v
        sn += hx[i] * v
        pn_min = min(pn_min, v)
        pn_max = max(pn_max, v)
    g_floor = g_atol + rate_roundoff(c, Pn, gn, Gamn, mn if mass_norm else 1.0) if closure \
        else g_atol
    gn = (ge_new + gn) / (mn if mass_norm else 1.0) if closure else ge_new
    gamn = gam + dt * k2g
    rhs_of(limiter, Pn, gn, Gamn, alpha, d_extra, geo, F2, wk.amN)

    # stage 3 (error estimate only)
    for i in range(n):
        r[i] = F2[i] - E32 * (k2[i] - F1[i]) - 2.0 * (k1[i] - F0[i])
    if dge != 0.0:
        for i in range(n):
            r[i] += hd * dge * adv[i]
    if closure:
        solve_W(fw, bw, inv, r, k3, z1, z2, b, cj, C11, C12, C21, C22, det)
    else:
        solve_W1(fw, bw, inv, r, k3, z1, b, C11)

    # error: cell-width weighted RMS of P, and the relative errors of Gamma and g;
    # under rate control also the least value of the dense output (goes_negative)
    eP = 0.0
    bE = 0.0
    cE = 0.0
    y_min = np.inf
    cc = dt / (1.0 - 2.0 * D_ROS)
    for i in range(n):
        e = dt / 6.0 * (k1[i] - 2.0 * k2[i] + k3[i])
        bE += b[i] * e
        cE += cj[i] * e
        # + 1e-300: with atol = 0 a cell with P = Pn = 0 (and e = 0) is no error, not 0/0
        sc = atol + rtol * max(abs(P[i]), abs(Pn[i])) + 1e-300
        eP += h[i] * (e / sc) ** 2
        if not closure:
            qa = k2[i] - k1[i]
            qb = k1[i] - 2.0 * D_ROS * k2[i]
            th = -qb / (2.0 * qa)  # vertex of the parabola in th (masked when not inside)
            inside = qa > 0.0 and qb < 0.0 and -qb < 2.0 * qa
            yv = P[i] + cc * th * (qb + qa * th)
            y_min = min(y_min, yv if inside else Pn[i], Pn[i])
    err = error_norm(eP, geo.hsum, bE, cE, Gam, Gamn, g, gn, closure, rtol, gamma_atol, g_floor)
    return err, Gamn, gn, gamn, k1g, k2g, mn, sn, pn_min, pn_max, y_min


@njit(cache=True, fastmath=FM)
def initial_dt(P, F0, h, hsum, rtol, atol, duration):
    """First step from the size of the right-hand side (Hairer-Wanner style)."""
    nrm = 0.0
    for i in range(P.shape[0]):
        sc = atol + rtol * abs(P[i])
        nrm += h[i] * (F0[i] / sc) ** 2
    nrm = np.sqrt(nrm / hsum)
    dt = 0.01 / nrm if nrm > 0.0 else 1e-6
    return min(max(dt, 1e-12), 1e-3, duration)


@njit(cache=True, fastmath=FM)
def goes_negative(P, Pn, k1, k2, dt, pos_tol):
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
    cc = dt / (1.0 - 2.0 * D_ROS)
    for i in range(Pn.shape[0]):
        if Pn[i] < floor:
            return True
        qa = k2[i] - k1[i]
        qb = k1[i] - 2.0 * D_ROS * k2[i]
        if qa > 0.0 and qb < 0.0 and -qb < 2.0 * qa:
            th = -qb / (2.0 * qa)
            if P[i] + cc * th * (qb + qa * th) < floor:
                return True
    return False


@njit(cache=True, fastmath=FM)
def dense_weights(th):
    """(w1, w2) of the continuous extension y(t + th dt) = y + dt (w1 k1 + w2 k2)."""
    w1 = th * (1.0 - th) / (1.0 - 2.0 * D_ROS)
    w2 = th * (th - 2.0 * D_ROS) / (1.0 - 2.0 * D_ROS)
    return w1, w2


@njit(cache=True, fastmath=FM)
def pi_factor(err, err_prev, order=3.0):
    """Step growth after an accepted step: PI controller (Gustafsson) for a local error
    estimate O(dt^order) (Rosenbrock23's: 3)."""
    fac = 0.9 * err ** (-0.7 / order) * err_prev ** (0.4 / order)
    return min(5.0, max(0.2, fac))


@njit(cache=True, fastmath=FM)
def reject_factor(err, order=3.0):
    """Step reduction after a rejected step (local error O(dt^order))."""
    return max(0.1, 0.9 * err ** (-1.0 / order))
