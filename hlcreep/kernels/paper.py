"""Numba kernel for the paper's explicit scheme (the *baseline*, ``scheme="paper"``).

This is a faithful, compiled transcription of the finite-difference Euler
scheme of the supplement of Liu, Martens & Barrat, PRL 120, 028004 (2018),
section "Numerical Implementation", applied to the Hébraud–Lequeux model of
the main text, Eqs. (1)-(3) (and, with ``reinject=0``, to the first-activation
equation for ``P_q``, Eq. (4)).

Discretisation (supplement; the finite-difference formulas labelled ``1std``,
``2std`` and ``evol`` in the source, i.e. Eqs. (S6)-(S8) when the supplement's
equations are counted from (S1)):

* uniform periodic grid ``s_i``, ``i = 0..N-1``, spacing ``ds`` (``P_N = P_0``);
* centred first derivative  ``(P_{i+1} - P_{i-1}) / (2 ds)``            (S6);
* centred second derivative ``(P_{i+1} - 2 P_i + P_{i-1}) / ds**2``      (S7);
* forward Euler                                                           (S8)::

    P_i <- P_i + dt * ( -g (P_{i+1}-P_{i-1})/(2 ds)
                        + D (P_{i+1}-2 P_i+P_{i-1})/ds**2
                        - theta_i P_i / tau + Gamma delta_i )

  with ``Gamma = (1/tau) sum_i ds theta_i P_i``, ``D = alpha Gamma`` (main text
  Eq. (2)) and, under stress control, ``g = G0 gdot`` with
  ``gdot = 1/(G0 tau) sum_i ds theta_i s_i P_i`` (main text Eq. (3)); under rate
  control ``gdot`` is imposed.

The update is written as ``Pn_i = a P_{i-1} + (b - q theta_i) P_i + c P_{i+1}
+ src delta_i`` with ``a = dt (D/ds**2 + g/(2 ds))``, ``c = dt (D/ds**2 -
g/(2 ds))``, ``b = 1 - 2 dt D / ds**2``, ``q = dt / tau``, ``src = dt Gamma``
(``0`` when ``reinject == 0``); algebraically identical to (S8).

The functionals of the *new* state (``sum theta P``, ``sum theta s P``,
``sum P``, ``sum s P``) are accumulated in the same step, in one sweep right
after the stencil sweep while the data are still in cache, with four
interleaved partial sums (no ``fastmath``: NaN/Inf propagate and are
detected). Measured at N = 8192 on one core: one fully fused loop (stencil and
the four reductions together) 16 us/step, because the serial reductions stop
the stencil from vectorising; stencil sweep + 4-way-unrolled reduction sweep
10.6 us/step (stencil alone 4.5 us); the complete kernel, guards and outputs
included, 12-13 us/step. The whole time loop is compiled; the only allocation
is one work buffer per call.

Status codes returned by :func:`run_explicit`:
``STATUS_OK`` (0), ``STATUS_UNSTABLE`` (1: ``dt > ds**2 / (2 D)`` at the start
of a step; that step is not taken), ``STATUS_BLOWUP`` (2: NaN/Inf, mass outside
[0.5, 2] with re-injection, or ``min P < -1e-3 max P``).
"""

import numba as nb
import numpy as np

STATUS_OK = 0
STATUS_UNSTABLE = 1
STATUS_BLOWUP = 2

#: The sign check ``min P < -NEG_TOL * max P`` is a full sweep; it is done
#: every ``MINMAX_EVERY`` steps (and on the last step). NaN/Inf and the mass
#: window are checked every step through the fused sums.
MINMAX_EVERY = 16
NEG_TOL = 1e-3
MASS_MIN = 0.5
MASS_MAX = 2.0


@nb.njit(cache=True)
def functionals(P, theta, stheta, s):
    """Raw sums ``(sum theta P, sum theta s P, sum P, sum s P)`` (no ``ds``).

    Same summation order as the kernel (four interleaved partial sums), so that
    the driver's pre-check and the kernel's first step agree bit for bit.
    """
    N = P.size
    a0 = a1 = a2 = a3 = 0.0
    b0 = b1 = b2 = b3 = 0.0
    m0 = m1 = m2 = m3 = 0.0
    x0 = x1 = x2 = x3 = 0.0
    n4 = N - N % 4
    for i in range(0, n4, 4):
        p0 = P[i]
        p1 = P[i + 1]
        p2 = P[i + 2]
        p3 = P[i + 3]
        a0 += theta[i] * p0
        a1 += theta[i + 1] * p1
        a2 += theta[i + 2] * p2
        a3 += theta[i + 3] * p3
        b0 += stheta[i] * p0
        b1 += stheta[i + 1] * p1
        b2 += stheta[i + 2] * p2
        b3 += stheta[i + 3] * p3
        m0 += p0
        m1 += p1
        m2 += p2
        m3 += p3
        x0 += s[i] * p0
        x1 += s[i + 1] * p1
        x2 += s[i + 2] * p2
        x3 += s[i + 3] * p3
    st = (a0 + a1) + (a2 + a3)
    sst = (b0 + b1) + (b2 + b3)
    m = (m0 + m1) + (m2 + m3)
    ms = (x0 + x1) + (x2 + x3)
    for i in range(n4, N):
        p = P[i]
        st += theta[i] * p
        sst += stheta[i] * p
        m += p
        ms += s[i] * p
    return st, sst, m, ms


@nb.njit(cache=True)
def euler_step(P, Pn, a, b, c, q, theta, src, delta):
    """One sweep of the periodic three-point stencil (S6)-(S8): ``P -> Pn``.

    ``Pn_i = a P_{i-1} + (b - q theta_i) P_i + c P_{i+1} + src delta_i``.
    Shared by :func:`run_explicit` and :func:`run_diffusion` (tests).
    """
    N = P.size
    Pn[0] = a * P[N - 1] + (b - q * theta[0]) * P[0] + c * P[1] + src * delta[0]
    for i in range(1, N - 1):
        Pn[i] = a * P[i - 1] + (b - q * theta[i]) * P[i] + c * P[i + 1] + src * delta[i]
    i = N - 1
    Pn[i] = a * P[i - 1] + (b - q * theta[i]) * P[i] + c * P[0] + src * delta[i]


@nb.njit(cache=True)
def _sign_ok(P):
    """False if ``min P < -NEG_TOL * max P`` (or any NaN)."""
    pmin = P[0]
    pmax = P[0]
    for i in range(1, P.size):
        p = P[i]
        if p < pmin:
            pmin = p
        if p > pmax:
            pmax = p
    return pmin >= -NEG_TOL * pmax


@nb.njit(cache=True)
def run_explicit(P, s, theta, stheta, delta, ds, dt, n_steps_max, t_out,
                 alpha, tau, G0, protocol_is_creep, gdot_imposed, reinject,
                 out_gdot, out_gamma, out_Gamma, out_D, out_sigma, out_mass):
    """Integrate the paper's explicit scheme (S8) for up to ``n_steps_max`` steps.

    Parameters
    ----------
    P : float64[N]
        Initial density on the grid (unit discrete mass expected); overwritten
        in place with the last accepted state.
    s, theta, stheta, delta : float64[N]
        Grid points, smoothed step ``theta_i``, ``s_i theta_i``, and the
        discretely normalised source ``delta_i`` (``ds * sum(delta) == 1``).
    ds, dt : float
        Grid spacing and time step.
    n_steps_max : int
        Number of steps to take (the run ends at ``t = n_steps_max * dt``).
    t_out : float64[K], sorted
        Output times. A value in ``[t_n, t_{n+1}]`` is recorded by linear
        interpolation between the two bracketing steps; values ``<= 0`` take
        the initial state. Outputs never reached are left untouched.
    alpha, tau, G0 : float
        Coupling, yield time, shear modulus.
    protocol_is_creep : int
        1: stress control, ``gdot`` from Eq. (3); 0: rate control, ``gdot =
        gdot_imposed``.
    reinject : int
        1: full HL model (source ``Gamma delta``); 0: first activation (Eq. 4,
        no source; ``P`` is ``P_q`` and ``Gamma``, ``D``, ``gdot`` are ``P_q``'s).
    out_* : float64[K]
        Filled with ``gdot``, ``gamma = int gdot dt`` (trapezoid rule),
        ``Gamma``, ``D = alpha Gamma``, ``sigma = ds sum s P`` and
        ``mass = ds sum P`` at ``t_out``.

    Returns
    -------
    (status, n_steps_done, t_reached)
    """
    N = P.size
    K = t_out.size
    Pw = np.empty(N)          # the one work buffer; swap with P each step
    cur = P
    nxt = Pw
    inv_tau = 1.0 / tau
    q = dt * inv_tau
    gmul = 1.0 / (G0 * tau)
    rdiff = dt / (ds * ds)
    radv = dt / (2.0 * ds)
    lim_num = ds * ds          # stability: dt > ds^2 / (2 D)
    rein = 1.0 if reinject != 0 else 0.0

    st, sst, m, ms = functionals(cur, theta, stheta, s)
    Gam = ds * st * inv_tau
    if protocol_is_creep != 0:
        gd = ds * sst * gmul
    else:
        gd = gdot_imposed
    D = alpha * Gam
    mass = ds * m
    sig = ds * ms
    gam = 0.0

    k = 0
    while k < K and t_out[k] <= 0.0:
        out_gdot[k] = gd
        out_gamma[k] = gam
        out_Gamma[k] = Gam
        out_D[k] = D
        out_sigma[k] = sig
        out_mass[k] = mass
        k += 1

    status = STATUS_OK
    n_done = 0
    swapped = False
    if not (np.isfinite(Gam) and np.isfinite(gd) and np.isfinite(mass) and np.isfinite(sig)):
        status = STATUS_BLOWUP
    while status == STATUS_OK and n_done < n_steps_max:
        # stability of the diffusive part, at the start of the step
        if D > 0.0 and dt > lim_num / (2.0 * D):
            status = STATUS_UNSTABLE
            break
        g = G0 * gd
        a = rdiff * D + radv * g
        c = rdiff * D - radv * g
        b = 1.0 - 2.0 * rdiff * D
        euler_step(cur, nxt, a, b, c, q, theta, rein * dt * Gam, delta)
        st, sst, m, ms = functionals(nxt, theta, stheta, s)
        Gam_n = ds * st * inv_tau
        if protocol_is_creep != 0:
            gd_n = ds * sst * gmul
        else:
            gd_n = gdot_imposed
        D_n = alpha * Gam_n
        mass_n = ds * m
        sig_n = ds * ms
        gam_n = gam + 0.5 * dt * (gd + gd_n)

        bad = not (np.isfinite(Gam_n) and np.isfinite(gd_n)
                   and np.isfinite(mass_n) and np.isfinite(sig_n))
        if (not bad) and reinject != 0 and (mass_n < MASS_MIN or mass_n > MASS_MAX):
            bad = True
        if (not bad) and ((n_done + 1) % MINMAX_EVERY == 0 or n_done + 1 == n_steps_max):
            bad = not _sign_ok(nxt)
        if bad:
            status = STATUS_BLOWUP
            break

        # record outputs bracketed by [t_n, t_{n+1}]
        t0 = n_done * dt
        t1 = (n_done + 1) * dt
        while k < K and t_out[k] <= t1 + 1e-9 * dt:
            w = (t_out[k] - t0) / dt
            if w < 0.0:
                w = 0.0
            elif w > 1.0:
                w = 1.0
            v = 1.0 - w
            out_gdot[k] = v * gd + w * gd_n
            out_gamma[k] = v * gam + w * gam_n
            out_Gamma[k] = v * Gam + w * Gam_n
            out_D[k] = v * D + w * D_n
            out_sigma[k] = v * sig + w * sig_n
            out_mass[k] = v * mass + w * mass_n
            k += 1

        tmp = cur
        cur = nxt
        nxt = tmp
        swapped = not swapped
        Gam = Gam_n
        gd = gd_n
        D = D_n
        mass = mass_n
        sig = sig_n
        gam = gam_n
        n_done += 1

    if swapped:
        P[:] = cur
    return status, n_done, n_done * dt


@nb.njit(cache=True)
def run_diffusion(P, ds, dt, D, n_steps):
    """Pure diffusion ``dP/dt = D d2P/ds2`` with the same stencil (tests only).

    Uses :func:`euler_step` with ``g = 0``, no sink and no source; ``P`` is
    overwritten with the state after ``n_steps`` steps.
    """
    N = P.size
    zero = np.zeros(N)
    Pw = np.empty(N)
    cur = P
    nxt = Pw
    r = dt * D / (ds * ds)
    swapped = False
    for _ in range(n_steps):
        euler_step(cur, nxt, r, 1.0 - 2.0 * r, r, 0.0, zero, 0.0, zero)
        tmp = cur
        cur = nxt
        nxt = tmp
        swapped = not swapped
    if swapped:
        P[:] = cur
