"""One Rodas4 step of the HL system, its error norm and dense output (numba).

Rodas4 of Hairer & Wanner (Solving ODEs II, section IV.7, code RODAS): a
Rosenbrock method of order 4 with an embedded order-3 solution, six stages, one
factorisation of ``W = I - gamma dt J`` per step, L-stable and stiffly accurate,
with a continuous extension of order 3.  In the form of its implementations
(k_i in units of the state), for y' = f(t, y) with T = df/dt:

    Y_i = y + sum_{j<i} a_ij k_j,
    k_i = gamma dt W^-1 (f(t + c_i dt, Y_i) + sum_{j<i} (C_ij / dt) k_j + d_i dt T),
    y_new = y + sum_i b_i k_i = Y_6 + k_6,        error = k_6,
    y(t + th dt) = (1 - th) y + th (y_new + (1 - th) (H1 + th H2)),
    H1 = sum_{j<6} h_1j k_j,  H2 = sum_{j<6} h_2j k_j.

Measured on the creep system against rtol 1e-10 (benchmark case c near sigma_y^S
on one mesh of 1,206 cells): the global error of gdot(t) is 0.72-0.80 x rtol over
rtol 1e-4 .. 1e-8, in 144-1,461 steps, where Rosenbrock23 takes 5,567 steps for
2.3e-5 at rtol 1e-8.  A step costs 1.9-2.3x a Rosenbrock23 step (six right-hand
sides and six solves against two and three; benchmarks/kernel_profile.py), so
Rodas4 takes the tight tolerances (:mod:`hlcreep.extrapolation`).

It is a Rosenbrock method, not a W-method: its order needs the exact Jacobian,
which the central faces have (tridiagonal plus rank 2, as for Rosenbrock23: see
:mod:`hlcreep.kernels.rosenbrock`) and the limited faces of imposed rates do not
(their weights are frozen); stages with a limiter take Rosenbrock23.  The strain
is integrated as one more component, and under stress control the rate closure
keeps the imposed stress an exact invariant, as there.
"""

from collections import namedtuple

import numpy as np
from numba import njit

from .linalg import capacitance, dot, factor_tridiag, solve_tridiag, solve_tridiag2, woodbury, \
    woodbury1
from .operators import FM, LIMITER_NONE, rhs_central, build_M, woodbury_columns
from .rosenbrock import closure_gradient, error_norm, rate_roundoff

#: the order of the error estimate's local error, O(dt^ORDER): the step controller's
#: (:func:`hlcreep.kernels.rosenbrock.pi_factor`, ``reject_factor``)
ORDER = 4.0
N_STAGES = 6
GAMMA = 0.25
# a_ij, C_ij (row i, columns j < i), c_i, d_i, h_1j, h_2j (Hairer & Wanner's RODAS4 set)
A = np.zeros((N_STAGES, N_STAGES))
A[1, 0] = 1.544
A[2, :2] = (0.9466785280815826, 0.2557011698983284)
A[3, :3] = (3.314825187068521, 2.896124015972201, 0.9986419139977817)
A[4, :4] = (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950)
A[5, :5] = (1.221224509226641, 6.019134481288629, 12.53708332932087, -0.6878860361058950, 1.0)
C = np.zeros((N_STAGES, N_STAGES))
C[1, 0] = -5.6688
C[2, :2] = (-2.430093356833875, -0.2063599157091915)
C[3, :3] = (-0.1073529058151375, -9.594562251023355, -20.47028614809616)
C[4, :4] = (7.496443313967647, -10.24680431464352, -33.99990352819905, 11.70890893206160)
C[5, :5] = (8.083246795921522, -7.981132988064893, -31.52159432874371, 16.31930543123136,
            -6.058818238834054)
#: stage times (c_6 = c_5 = 1) and the weights of T
CT = np.array([0.0, 0.386, 0.21, 0.63, 1.0, 1.0])
DT = np.array([0.25, -0.1043, 0.1035, -0.0362, 0.0, 0.0])
H = np.zeros((2, N_STAGES))
H[0, :5] = (10.12623508344586, -7.487995877610167, -34.80091861555747, -7.992771707568823,
            1.025137723295662)
H[1, :5] = (-0.6762803392801253, 6.087714651680015, 16.43084320892478, 24.76722511418386,
            -6.594389125716872)

#: work arrays of the Rodas4 stages: K (stages x N), the dense-output vectors H1, H2,
#: the step D = y_new - y, and the strain's stage values kg
RodasWork = namedtuple("RodasWork", ["K", "H1", "H2", "D", "kg"])


@njit(cache=True)
def make_rodas_work(n):
    return RodasWork(np.zeros((N_STAGES, n)), np.zeros(n), np.zeros(n), np.zeros(n),
                     np.zeros(N_STAGES))


@njit(cache=True, fastmath=FM, error_model="numpy")
def rodas_step(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge, rtol,
               atol, gamma_atol, g_atol, wk, rk):
    """One Rodas4 attempt (see :func:`_rodas`) under either control mode (central faces
    only): :func:`rodas_stress` or :func:`rodas_rate`."""
    if closure:
        return rodas_stress(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm,
                            ges, dge, rtol, atol, gamma_atol, g_atol, wk, rk)
    return rodas_rate(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge,
                      rtol, atol, gamma_atol, g_atol, wk, rk)


@njit(cache=True, fastmath=FM, error_model="numpy")
def rodas_stress(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge,
                 rtol, atol, gamma_atol, g_atol, wk, rk):
    """:func:`rodas_step` under stress control (``closure`` is ignored), specialised for
    the vectoriser as :func:`hlcreep.kernels.rosenbrock.step_stress` is."""
    return _rodas(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, 1, mass_norm, ges, dge, rtol,
                  atol, gamma_atol, g_atol, wk, rk)


@njit(cache=True, fastmath=FM, error_model="numpy")
def rodas_rate(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge,
               rtol, atol, gamma_atol, g_atol, wk, rk):
    """:func:`rodas_step` under an imposed rate (``closure``, ``mass_norm`` ignored)."""
    return _rodas(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, 0, 0, ges, dge, rtol, atol,
                  gamma_atol, g_atol, wk, rk)


@njit(cache=True, fastmath=FM, inline="always")
def _rodas(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge, rtol, atol,
           gamma_atol, g_atol, wk, rk):
    """One Rodas4 attempt of size dt from (P, gam) with F0 = f(t, P) in wk.F0.

    ``ges[i]``: the explicit part of the rate at t + c_i dt (i < 6) and at t + dt
    (``ges[6]``); the other arguments and the return value as
    :func:`hlcreep.kernels.rosenbrock._step`'s (k1g, k2g there are 0 here: the dense
    output of the strain is in ``rk.kg``), with wk.Pn, wk.F2 (f at the new state) and
    rk.D, rk.H1, rk.H2 (dense output) filled; y_min is +inf (no positivity scan).
    """
    n = P.shape[0]
    b, h, hx = geo.b, geo.h, geo.W[3]
    c = geo.c if closure else wk.czero
    cj = wk.cj if closure else wk.czero
    if closure:
        closure_gradient(P, g, h, c, mass_norm, cj)
    lo, di, up, fw, bw, inv = wk.lo, wk.di, wk.up, wk.fw, wk.bw, wk.inv
    F0, F1, F2 = wk.F0, wk.F1, wk.F2
    Y, Pn, u1, u2, z1, z2, r, adv = wk.Y, wk.Pn, wk.u1, wk.u2, wk.z1, wk.z2, wk.r, wk.adv
    K, H1, H2, Dv, kg = rk.K, rk.H1, rk.H2, rk.D, rk.kg
    hd = GAMMA * dt
    D = alpha * Gam + d_extra
    build_M(g, D, hd, geo, LIMITER_NONE, wk.amP, lo, di, up)
    factor_tridiag(lo, di, up, fw, bw, inv)
    with_t = dge != 0.0
    woodbury_columns(P, geo, alpha, hd, closure != 0 or with_t, u1, u2, adv)
    C11, C12, C21, C22, det = 1.0, 0.0, 0.0, 1.0, 1.0
    if closure:
        solve_tridiag2(fw, bw, inv, u1, z1, u2, z2)
        C11, C12, C21, C22 = capacitance(b, cj, z1, z2)
        det = C11 * C22 - C12 * C21
    else:
        solve_tridiag(fw, bw, inv, u1, z1)
        C11 = 1.0 - dot(b, z1)
    idt = 1.0 / dt
    for s in range(N_STAGES):
        # the stage state Y = P + sum a_sj k_j and r = sum C_sj k_j / dt in one pass over
        # the k_j, then the stage's right-hand side (stage 0: the step's start, F0)
        Fs = F0
        gY = F0g
        tc = DT[s] * dt * dge
        if s == 0:
            for i in range(n):
                r[i] = hd * (F0[i] + tc * adv[i])
        else:
            GamY = 0.0
            cY = 0.0
            mY = 0.0
            for i in range(n):
                v = P[i]
                w = 0.0
                for j in range(s):
                    kji = K[j, i]
                    v += A[s, j] * kji
                    w += C[s, j] * kji
                Y[i] = v
                r[i] = w * idt + tc * adv[i]
                GamY += b[i] * v
                cY += c[i] * v
                mY += h[i] * v
            ge = ges[s]
            gY = (ge + cY) / (mY if mass_norm else 1.0) if closure else ge
            rhs_central(Y, gY, GamY, alpha, d_extra, geo, F1)
            for i in range(n):
                r[i] = hd * (F1[i] + r[i])
        ks = K[s]
        solve_tridiag(fw, bw, inv, r, ks)
        if closure:
            cjk = woodbury(ks, z1, z2, b, cj, C11, C12, C21, C22, det)
        else:
            woodbury1(ks, z1, b, C11)
            cjk = 0.0
        vg = gY + DT[s] * dt * dge
        for j in range(s):
            vg += C[s, j] * idt * kg[j]
        kg[s] = hd * vg + hd * cjk

    # new solution y + sum b_i k_i = Y_6 + k_6 (b = a_6j, 1), error k_6
    Gamn = 0.0
    gn = 0.0
    mn = 0.0
    sn = 0.0
    pn_min = np.inf
    pn_max = -np.inf
    eP = 0.0
    bE = 0.0
    cE = 0.0
    for i in range(n):
        e = K[5, i]
        v = Y[i] + e
        Pn[i] = v
        Dv[i] = v - P[i]
        Gamn += b[i] * v
        gn += c[i] * v
        mn += h[i] * v
        sn += hx[i] * v
        pn_min = min(pn_min, v)
        pn_max = max(pn_max, v)
        bE += b[i] * e
        cE += cj[i] * e
        sc = atol + rtol * max(abs(P[i]), abs(v)) + 1e-300
        eP += h[i] * (e / sc) ** 2
        a1 = 0.0  # the dense output's H1, H2 (stages 0..4)
        a2 = 0.0
        for j in range(N_STAGES - 1):
            kji = K[j, i]
            a1 += H[0, j] * kji
            a2 += H[1, j] * kji
        H1[i] = a1
        H2[i] = a2
    g_floor = g_atol + rate_roundoff(c, Pn, gn, Gamn, mn if mass_norm else 1.0) if closure \
        else g_atol
    gn = (ges[6] + gn) / (mn if mass_norm else 1.0) if closure else ges[6]
    gamn = gam
    for j in range(N_STAGES - 1):
        gamn += A[5, j] * kg[j]
    gamn += kg[5]
    rhs_central(Pn, gn, Gamn, alpha, d_extra, geo, F2)
    err = error_norm(eP, geo.hsum, bE, cE, Gam, Gamn, g, gn, closure, rtol, gamma_atol, g_floor)
    return err, Gamn, gn, gamn, 0.0, 0.0, mn, sn, pn_min, pn_max, np.inf


@njit(cache=True, fastmath=FM)
def rodas_dense(th):
    """(w_D, w_1, w_2) of the continuous extension y(t + th dt) = y + w_D D + w_1 H1 + w_2 H2
    (D = y_new - y)."""
    return th, th * (1.0 - th), th * th * (1.0 - th)


@njit(cache=True, fastmath=FM)
def rodas_strain(gam, gamn, kg, th):
    """The strain at t + th dt by the same continuous extension."""
    a1 = 0.0
    a2 = 0.0
    for j in range(N_STAGES - 1):
        a1 += H[0, j] * kg[j]
        a2 += H[1, j] * kg[j]
    wd, w1, w2 = rodas_dense(th)
    return gam + wd * (gamn - gam) + w1 * a1 + w2 * a2

