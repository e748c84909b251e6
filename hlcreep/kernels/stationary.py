"""Numba versions of the scalar pieces of the exact stationary solution.

The closed-form stationary density (see :mod:`hlcreep.stationary` and docs/model.md)
is piecewise exponential; its mass and its first moment inside |s| < 1 need
cancellation-free special functions of z = g / D >= 0.  Root finds for
Gamma(g) and for the inverse flow curve evaluate them a few hundred times per
call, which in pure Python costs milliseconds; here each evaluation costs
about a microsecond.  The special functions here are the only implementation
(:mod:`hlcreep.stationary` imports them); ``mass_and_inner_moment`` is the
compiled form of its ``_coeffs``/``_moments``, whose tests pin them against the
density integrated numerically.
"""

import math

import numpy as np
from numba import njit

_NSER = 30
_FACT = np.array([float(math.factorial(k)) for k in range(_NSER + 5)])
# series coefficients of T1 (z < 2) and T2 (z < 2), as in hlcreep.stationary
_T1C = np.array([(-1.0) ** k * (1.0 / _FACT[k + 2] - 0.5 / _FACT[k]) for k in range(1, _NSER + 1)])
_T2C = np.array([(-1.0) ** k * (0.5 / _FACT[k] - 1.0 / (_FACT[k] * (k + 2)) - 1.0 / _FACT[k + 2])
                 for k in range(2, _NSER + 2)])


@njit(cache=True)
def _psi(z):
    """(1 - exp(-z)) / z, psi(0) = 1."""
    if z == 0.0:
        return 1.0
    return -math.expm1(-z) / z


@njit(cache=True)
def _chi(z):
    """(z - 1 + exp(-z)) / z^2,  chi(0) = 1/2."""
    if z < 1.0:
        s = 0.0
        p = 1.0
        for k in range(_NSER):
            s += p / _FACT[k + 2]
            p *= -z
        return s
    return (z - 1.0 + math.exp(-z)) / (z * z)


@njit(cache=True)
def _I1(z):
    """int_0^1 t exp(-z t) dt,  I1(0) = 1/2."""
    if z < 1.0:
        s = 0.0
        p = 1.0
        for k in range(_NSER):
            s += p / (_FACT[k] * (k + 2))
            p *= -z
        return s
    return (1.0 - math.exp(-z) * (1.0 + z)) / (z * z)


@njit(cache=True)
def _T1(z):
    """(chi(z) - e^{-z}/2) / z,  T1(0) = 1/3."""
    if z < 2.0:
        s = 0.0
        p = 1.0
        for j in range(_T1C.shape[0]):
            s += _T1C[j] * p
            p *= z
        return s
    return (_chi(z) - 0.5 * math.exp(-z)) / z


@njit(cache=True)
def _T2(z):
    """int_0^1 s (1 - e^{-z s}) (1 - e^{-z (1-s)}) ds / z^2,  T2(0) = 1/12."""
    if z < 2.0:
        s = 0.0
        p = 1.0
        for j in range(_T2C.shape[0]):
            s += _T2C[j] * p
            p *= z
        return s
    return (0.5 - _I1(z) - _chi(z) + 0.5 * math.exp(-z)) / (z * z)


@njit(cache=True)
def mass_and_inner_moment(g, D):
    """(mass, int_{-1}^{1} s P ds) of the stationary density for Gamma = 1.

    Same closed form as ``hlcreep.stationary._coeffs`` / ``_moments``: regions
    s < -1 (mass B h), (-1, 0) (b (lam I1(lam) + omega E)), (0, 1)
    (A (1 + 2 chi(lam) / S)) and s > 1 (A S / 2), with S = g + sqrt(g^2 + 4 D),
    lam = g / D, E = exp(-lam), omega = 2 g / S, h = 2 D / S.
    """
    R = math.sqrt(g * g + 4.0 * D)
    S = g + R
    h = 2.0 * D / S
    om = 2.0 * g / S
    lam = g / D
    E = math.exp(-lam)
    den = g + h * (-math.expm1(-2.0 * lam) + om * E * E)
    N = 1.0 / den
    A = N * (-math.expm1(-lam) + om * E)
    b = N * (1.0 + (2.0 / S) * _psi(lam))
    B = b * om * E
    mass = B * h + b * (lam * _I1(lam) + om * E) + A * (1.0 + (2.0 / S) * _chi(lam)) + A * S / 2.0
    s_in = lam * A * _T1(lam) + lam * lam * b * _T2(lam)
    return mass, s_in


@njit(cache=True)
def log_normalisation(y, a, g):
    """log(Gamma m(g, a Gamma)) at Gamma = exp(y): zero at the normalised state."""
    G = math.exp(y)
    m, _ = mass_and_inner_moment(g, a * G)
    return math.log(G * m)


@njit(cache=True)
def stress_of(a, g, Gamma):
    """sigma = g + (int_{-1}^{1} s P) / mass for the state (g, D = a Gamma).

    The first moment outside |s| = 1 equals g identically (first moment of the
    stationary equation), so only the inner part is integrated."""
    m, s_in = mass_and_inner_moment(g, a * Gamma)
    return g + s_in / m


@njit(cache=True)
def _illinois_update(lo, hi, flo, fhi, y, fy, side):
    """One bracket update of the Illinois method (regula falsi for an increasing
    residual, flo < 0 < fhi): y replaces the end of its sign; when the same end is
    replaced twice running, the other end's residual is halved so that it moves too.
    Returns (lo, hi, flo, fhi, side) with side -1 (lo moved) or +1 (hi moved)."""
    if fy < 0.0:
        if side == -1:
            fhi *= 0.5
        return y, hi, fy, fhi, -1
    if side == 1:
        flo *= 0.5
    return lo, y, flo, fy, 1


@njit(cache=True)
def _gamma_residual_bracket(a, g, hint):
    """A bracket [lo, hi] of log Gamma with residual signs (-, +), as in
    ``hlcreep.stationary._solve_gamma``: e^(+-1/2) around ``hint`` when that
    brackets, else from log(1e-3 min(g, 1)) (stepping down) to 0 (Gamma = 1)."""
    if hint > 0.0:
        lo = math.log(hint) - 0.5
        hi = min(0.0, math.log(hint) + 0.5)
        if lo < hi:
            flo = log_normalisation(lo, a, g)
            fhi = log_normalisation(hi, a, g)
            if flo < 0.0 < fhi:
                return lo, hi, flo, fhi
    hi = 0.0
    fhi = log_normalisation(hi, a, g)
    lo = math.log(1e-3 * min(g, 1.0))
    flo = log_normalisation(lo, a, g)
    while flo >= 0.0 and lo > -700.0:
        lo -= 7.0
        flo = log_normalisation(lo, a, g)
    return lo, hi, flo, fhi


@njit(cache=True)
def gamma_of_rate(a, g, hint):
    """Gamma(g) from the normalisation Gamma m(g, a Gamma) = 1 (root in log Gamma by
    the Illinois variant of regula falsi, |d log Gamma| < 1e-15).  Returns NaN if
    no bracket is found (cannot happen analytically)."""
    lo, hi, flo, fhi = _gamma_residual_bracket(a, g, hint)
    if not (flo < 0.0 and fhi >= 0.0):
        return 1.0 if fhi <= 0.0 and flo < 0.0 else math.nan
    if fhi == 0.0:
        return math.exp(hi)
    y = hi
    side = 0
    for _ in range(200):
        y = (lo * fhi - hi * flo) / (fhi - flo)
        fy = log_normalisation(y, a, g)
        if fy == 0.0:
            break
        lo, hi, flo, fhi, side = _illinois_update(lo, hi, flo, fhi, y, fy, side)
        if hi - lo < 1e-15 * max(1.0, abs(y)):
            break
    return math.exp(y)


@njit(cache=True)
def rate_of_stress(a, s):
    """Steady rate g > 0 with sigma(g) = s on the flowing branch (s above the yield
    stress): root in log g on [log 1e-12, log 10] (widened as needed) by the
    Illinois method to |d log g| < 1e-13, each step warm-starting Gamma(g) from the
    previous one.  Returns (g, status): status 0 converged, 1 below the bracket
    (s too close to the yield stress: the lower end is returned), 2 no bracket."""
    G = 0.0
    lo = math.log(1e-12)
    G = gamma_of_rate(a, math.exp(lo), G)
    flo = stress_of(a, math.exp(lo), G) - s
    while flo > 0.0 and lo > -690.0:
        lo -= 5.0
        G = gamma_of_rate(a, math.exp(lo), G)
        flo = stress_of(a, math.exp(lo), G) - s
    if flo > 0.0:
        return math.exp(lo), 1
    hi = math.log(10.0)
    G_hi = gamma_of_rate(a, math.exp(hi), 0.0)
    fhi = stress_of(a, math.exp(hi), G_hi) - s
    while fhi < 0.0:
        hi += 2.0
        if hi > 700.0:
            return math.nan, 2
        G_hi = gamma_of_rate(a, math.exp(hi), G_hi)
        fhi = stress_of(a, math.exp(hi), G_hi) - s
    side = 0
    y = hi
    for _ in range(300):
        y = (lo * fhi - hi * flo) / (fhi - flo)
        g = math.exp(y)
        G = gamma_of_rate(a, g, G)
        fy = stress_of(a, g, G) - s
        if fy == 0.0:
            break
        lo, hi, flo, fhi, side = _illinois_update(lo, hi, flo, fhi, y, fy, side)
        if hi - lo < 1e-13 * max(1.0, abs(y)):
            break
    return math.exp(y), 0
