r"""Exact stationary solution of the Hébraud–Lequeux (HL) model at constant shear rate.

Model (dimensionless units sigma_c = G0 = tau = 1; ``g = G0 gdot tau / sigma_c``)::

    0 = -g P' - theta(|s|-1) P + Gamma delta(s) + D P'',
    Gamma = int_{|s|>1} P ds,   D = alpha Gamma,   int P ds = 1,
    sigma = int s P ds.

Piecewise solution
------------------
The flux ``J = g P - D P'`` obeys ``J' = -theta(|s|-1) P + Gamma delta(s)``.
Inside (|s| < 1) ``J`` is constant and ``P = a + b exp(lam s)`` with
``lam = g/D``; outside, ``D k^2 - g k - 1 = 0`` and the decaying roots are

    mu = (g - R)/(2D) = -2/S   (s > 1),     nu = (g + R)/(2D) = S/(2D)   (s < -1),
    R = sqrt(g^2 + 4D),  S = g + R.

With ``omega = 2g/S`` (= 1 + (lam - nu)/nu), ``E = exp(-lam)``, ``t = 1 - s``,
``psi(z) = (1 - e^{-z})/z`` and every exponential scaled to the end of its
region where it is largest (so all exponents are <= 0)::

    s > 1       P = A exp(mu (s - 1))
    0 < s < 1   P = A [1 + (2/S) t psi(lam t)]
    -1 < s < 0  P = b [exp(lam s) (1 - exp(-lam (s + 1))) + omega E]
    s < -1      P = B exp(nu (s + 1)),        B = b omega E

Continuity of P and P' at +-1 is built in (it fixes the inner coefficients in
terms of A and b); continuity of P at 0 and the flux jump ``D [P']_0 = -Gamma``
(equivalently ``g [a]_0 = Gamma``) then give

    N = Gamma / (g + h (1 - E^2 + omega E^2)),     h = 2D/S,
    A = N (1 - E + omega E),     b = N (1 + (2/S) psi(lam)).

Integrating ``J' = -P`` outside shows that ``int_{|s|>1} P = g [a]_0 = Gamma``
holds identically, and the first moment of the equation gives
``g = int_{|s|>1} s P`` identically: both are consistency checks, not
equations.  The stress is evaluated as ``sigma = g + int_0^1 s [P(s) - P(-s)]
ds`` with the manifestly positive odd part ``P(s) - P(-s) = (1 - e^{-lam s})
[A e^{-lam (1-s)} + b (1 - e^{-lam (1-s)})]`` (0 < s < 1), which stays accurate
when P is almost even.  The only equation left is the normalisation: since P is linear in
Gamma, ``Gamma * m(g, alpha Gamma) = 1`` with m the mass at unit Gamma.  It is
solved for ``log Gamma`` by a compiled Illinois root find (:mod:`hlcreep.kernels.stationary`).  All region integrals are written with
positive, cancellation-free special functions (series for small arguments).

Dynamic yield stress (g -> 0, 0 < alpha < 1/2)
-----------------------------------------------
Ansatz ``Gamma ~ g / (alpha Lam)``, i.e. ``D = alpha Gamma -> 0`` with
``lam = g/D -> Lam`` finite.  Then ``mu ~ -1/sqrt(D)``, ``nu ~ 1/sqrt(D)``:
the outer layers have width ``sqrt(D) -> 0``, carry mass O(sqrt D) and
``A, B = O(sqrt D)`` (absorbing boundaries at +-1).  The limits of the
coefficients are ``N (2/S) -> Gamma/(g (1 + e^{-Lam}))`` and ``b -> same``, so

    P0(s) = K (1 - exp(Lam (s - 1)))          0 < s < 1
    P0(s) = K (exp(Lam s) - exp(-Lam))        -1 < s < 0
    K = 1/(alpha Lam (1 + exp(-Lam))).

Normalisation: ``int P0 = K (1 - e^{-Lam}) = 1``, i.e. with ``x = Lam/2``

    tanh(x) = 2 alpha x,

which has a root x > 0 iff alpha < 1/2 (the slope of tanh at 0 is 1).  The
first moment ``int s P0 = K[(1 + e^{-Lam})/2 - (1 - e^{-Lam})/Lam]`` gives

    sigma_y(alpha) / sigma_c = (coth x - 1/x) / 2 = (1 - 2 alpha) / (4 alpha x),

half the Langevin function of x.  Limits: alpha -> 0 gives x -> 1/(2 alpha)
and sigma_y -> 1/2 (P uniform on (0, 1): plain advection to the threshold);
alpha -> 1/2 gives x^2 ~ 3 (1 - 2 alpha) and
``sigma_y ~ sqrt((1 - 2 alpha)/12)``.  [The expectation "sigma_y -> 1 as alpha
-> 0, ~ (1 - 2 alpha) near 1/2" found in some notes is not what this model
gives; the tests check the formula against the finite-g exact solution and
against an independent finite-volume solve.]  In the limit ``Gamma/g ->
coth(x)``.  The first correction comes from the outer layers of width
sqrt(D) ~ sqrt(g): ``sigma(g) = sigma_y + A g^(1/2) + O(g)``.
``x`` is found with brentq on ``1 - tanh(x)/x = 1 - 2 alpha`` (a monotone,
cancellation-free form) to xtol 1e-15.

For alpha >= 1/2 there is no yield stress: Gamma -> Gamma0 > 0 as g -> 0, with
``sqrt(Gamma0/alpha) + Gamma0 = 1 - 1/(2 alpha)`` (the g = 0 tent solution),
and the small-g flow is Newtonian, ``sigma ~ eta(alpha) g``.  The odd-part
form of sigma keeps full relative accuracy there; only the *check*
``int_{|s|>1} s P = g`` loses digits (like eps Gamma/g) at tiny g.

Units: inputs are nondimensionalised (s/sigma_c, alpha/sigma_c^2,
G0 gdot tau/sigma_c), solved, and converted back (sigma in the units of
sigma_c, Gamma in 1/tau, D in sigma_c^2/tau, P in 1/sigma_c).
"""

from __future__ import annotations

import functools
import math
from types import MappingProxyType

import numpy as np
from scipy.optimize import brentq

from .kernels import stationary as _nb
from .model import check_finite

__all__ = [
    "yield_stress",
    "stationary_state",
    "stationary_density",
    "stationary_cell_averages",
    "flow_curve",
    "gdot_of_sigma",
]

# --------------------------------------------------------------------------
# cancellation-free special functions of z >= 0 (scalar floats)
# --------------------------------------------------------------------------
_NSER = 30
_FACT = [math.factorial(k) for k in range(_NSER + 3)]
# psi, chi, I1, T1, T2 are the compiled scalar functions (one implementation for the
# Python paths here and the compiled root finds)
_psi, _chi, _I1, _T1, _T2 = _nb._psi, _nb._chi, _nb._I1, _nb._T1, _nb._T2


def _K1(z):
    """int_0^1 t (exp(-z t) - exp(-z)) dt = I1(z) - exp(-z)/2 (~ z/6)."""
    if z < 1.0:
        return sum(
            (-1.0) ** (k + 1) * z**k * k / (2.0 * _FACT[k] * (k + 2))
            for k in range(1, _NSER)
        )
    return _I1(z) - 0.5 * math.exp(-z)


def _M(z):
    """int_0^1 (1 - t) t psi(z t) dt = (1/2 - chi(z))/z,  M(0) = 1/6."""
    if z < 1.0:
        return sum(
            (-1.0) ** (k + 1) * z ** (k - 1) / (_FACT[k] * (k + 1) * (k + 2))
            for k in range(1, _NSER)
        )
    return (0.5 - _chi(z)) / z


def _psi_arr(z):
    z = np.asarray(z, dtype=float)
    out = np.ones_like(z)
    nz = z != 0.0
    out[nz] = -np.expm1(-z[nz]) / z[nz]
    return out


# --------------------------------------------------------------------------
# argument checking and units
# --------------------------------------------------------------------------
def _check_units(sigma_c, G0, tau):
    for name, val in (("sigma_c", sigma_c), ("G0", G0), ("tau", tau)):
        check_finite(name, val, positive=True)


def _alpha_nd(alpha, sigma_c):
    return check_finite("alpha", alpha, positive=True) / float(sigma_c) ** 2


def _g_nd(gdot, sigma_c, G0, tau):
    gd = check_finite("gdot", gdot, positive=True)
    g = G0 * gd * tau / sigma_c
    if not (math.isfinite(g) and g > 0.0):
        raise ValueError(f"gdot out of range: G0*gdot*tau/sigma_c = {g!r}")
    return g


# --------------------------------------------------------------------------
# dynamic yield stress
# --------------------------------------------------------------------------
def _one_minus_tanhc(x):
    """q(x) = 1 - tanh(x)/x, monotone from 0 (x=0) to 1 (x=inf)."""
    if x < 0.1:
        x2 = x * x
        # tanh(x)/x = 1 - x^2/3 + 2x^4/15 - 17x^6/315 + 62x^8/2835 - ...
        return x2 * (1.0 / 3 - x2 * (2.0 / 15 - x2 * (17.0 / 315 - x2 * (62.0 / 2835 - x2 * 1382.0 / 155925))))
    return 1.0 - math.tanh(x) / x


@functools.lru_cache(maxsize=256)
def _yield_x(a):
    """Root x > 0 of tanh(x) = 2 a x (0 < a < 1/2).

    Cached: a run asks for sigma_y(alpha) four times (validation, mesh, steady
    target, attributes), 0.05 ms each, ~2% of a short creep run.

    For a near 1/2 (small x) solve ``1 - tanh(x)/x = 1 - 2a`` (series for
    small x, exact target); otherwise solve the well-conditioned
    ``log(tanh x) - log x = log(2a)``.
    """
    eps = np.finfo(float).eps
    if a > 0.38:
        target = 1.0 - 2.0 * a  # exact in binary for a near 1/2
        f = lambda x: _one_minus_tanhc(x) - target  # noqa: E731
        lo, hi = 0.0, 1.5
    else:
        la = math.log(2.0 * a)
        f = lambda x: math.log1p(-2.0 * math.exp(-2.0 * x) / (1.0 + math.exp(-2.0 * x))) - math.log(x) - la  # noqa: E731
        lo, hi = 0.5, 1.0 / (2.0 * a) + 1.0
    return brentq(f, lo, hi, xtol=1e-15, rtol=4 * eps, maxiter=500)


def yield_stress(alpha, sigma_c=1.0):
    """The dynamic yield stress, the limit of the flow curve at zero rate.

    ``sigma_y = sigma_c (coth x - 1/x) / 2`` with ``x > 0`` the root of
    ``tanh x = 2 a x`` and ``a = alpha / sigma_c**2`` (closed form, no solve of
    the dynamics).

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared), ``0 < a < 1/2``.
    sigma_c : float, default 1
        The local yield threshold.

    Returns
    -------
    float
        sigma_y, in the units of ``sigma_c``.

    Raises
    ------
    ValueError
        ``a`` outside (0, 1/2): the model has no yield stress there.

    Examples
    --------
    >>> import hlcreep
    >>> round(hlcreep.yield_stress(0.3), 10)
    0.2204264042
    >>> round(hlcreep.yield_stress(0.3 * 2.0**2, sigma_c=2.0), 10)
    0.4408528085
    """
    _check_units(sigma_c, 1.0, 1.0)
    a = _alpha_nd(alpha, sigma_c)
    if not a < 0.5:
        raise ValueError(
            f"alpha/sigma_c**2 must be < 1/2 for a yield stress, got alpha={alpha!r}"
        )
    x = _yield_x(a)
    return float(sigma_c) * (1.0 - 2.0 * a) / (4.0 * a * x)


# --------------------------------------------------------------------------
# finite-g solution (dimensionless)
# --------------------------------------------------------------------------
def _coeffs(g, D, Gamma=1.0):
    """Piecewise coefficients (dimensionless) for given g, D and Gamma."""
    R = math.sqrt(g * g + 4.0 * D)
    S = g + R
    mu = -2.0 / S
    nu = S / (2.0 * D)
    h = 2.0 * D / S
    om = 2.0 * g / S
    lam = g / D
    E = math.exp(-lam)
    psl = _psi(lam)
    den = g + h * (-math.expm1(-2.0 * lam) + om * E * E)
    N = Gamma / den
    A = N * (-math.expm1(-lam) + om * E)
    b = N * (1.0 + (2.0 / S) * psl)
    B = b * om * E
    return dict(g=g, D=D, Gamma=Gamma, S=S, mu=mu, nu=nu, h=h, omega=om, lam=lam, E=E, A=A, b=b, B=B)


def _moments(c):
    """Masses and first moments of the four regions (L, Li, Ri, R)."""
    A, b, B, S, h, lam, E, om = (c[k] for k in ("A", "b", "B", "S", "h", "lam", "E", "omega"))
    m_R = A * S / 2.0
    m_Ri = A * (1.0 + (2.0 / S) * _chi(lam))
    m_Li = b * (lam * _I1(lam) + om * E)
    m_L = B * h
    s_R = A * (S / 2.0 + S * S / 4.0)
    s_Ri = A * (0.5 + (2.0 / S) * _M(lam))
    s_Li = -b * (_K1(lam) + 0.5 * om * E)
    s_L = -B * (h + h * h)
    # int_{-1}^{1} s P = int_0^1 s [P(s) - P(-s)] ds, with the cancellation-free
    # odd part P(s) - P(-s) = (1 - e^{-lam s}) [A e^{-lam t} + b (1 - e^{-lam t})]
    s_in = lam * A * _T1(lam) + lam * lam * b * _T2(lam)
    return dict(
        m_L=m_L, m_Li=m_Li, m_Ri=m_Ri, m_R=m_R, s_L=s_L, s_Li=s_Li, s_Ri=s_Ri, s_R=s_R, s_in=s_in
    )


def _solve_gamma(a, g, hint=None):
    """Gamma(g) from the normalisation Gamma * m(g, a Gamma) = 1.

    ``hint`` (a nearby Gamma, e.g. from the previous step of an outer root find)
    narrows the bracket to a factor e^(+-1/2) around it when it brackets the root
    (compiled: :func:`hlcreep.kernels.stationary.gamma_of_rate`).
    """
    G = _nb.gamma_of_rate(a, g, hint if hint is not None and hint > 0.0 else 0.0)
    if not math.isfinite(G):
        raise RuntimeError("could not bracket Gamma")
    return float(G)


@functools.lru_cache(maxsize=1024)
def _solve_nd_cached(a, g):
    """:func:`_solve_nd` without a hint, cached (read-only results): a run asks for the
    same stationary states several times (steady target, mesh hints, attributes),
    23 us each."""
    c, m, sigma = _solve_nd(a, g)
    return MappingProxyType(c), MappingProxyType(m), sigma


def _solve_nd(a, g, hint=None):
    G = _solve_gamma(a, g, hint)
    c = _coeffs(g, a * G, G)
    m = _moments(c)
    mass = m["m_L"] + m["m_Li"] + m["m_Ri"] + m["m_R"]
    # renormalise exactly (removes the residual of the root find)
    for k in ("A", "b", "B"):
        c[k] /= mass
    for k in m:
        m[k] /= mass
    # sigma = int_{|s|>1} s P + int_{|s|<1} s P, where the first term equals g
    # identically (first moment of the stationary equation); this form has no
    # cancellation even when P is almost even (alpha >= 1/2, tiny g).
    sigma = g + m["s_in"]
    return c, m, sigma


def stationary_state(alpha, gdot, *, sigma_c=1.0, G0=1.0, tau=1.0):
    """The exact stationary HL state at the constant strain rate ``gdot > 0``.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    gdot : float
        The strain rate (units of ``1/tau``), > 0.
    sigma_c, G0, tau : float, default 1
        The model's units (keyword arguments): stresses in units of ``sigma_c``,
        rates of ``1/tau``; ``alpha`` is then in units of stress squared.

    Returns
    -------
    dict
        Floats: ``sigma`` (the stress), ``Gamma`` (the plastic activity, 1/tau),
        ``D`` (= alpha Gamma), ``gdot``, ``alpha`` and the units, plus the
        dimensionless piecewise data used by :func:`stationary_density`
        (keys ``nd_*``, in units sigma_c = G0 = tau = 1).

    Raises
    ------
    ValueError
        A parameter that is not a finite positive number.

    Examples
    --------
    >>> import hlcreep
    >>> st = hlcreep.stationary_state(0.3, 0.1)
    >>> round(st["sigma"], 10), round(st["Gamma"], 10)
    (0.3870231697, 0.0838225105)
    """
    _check_units(sigma_c, G0, tau)
    a = _alpha_nd(alpha, sigma_c)
    g = _g_nd(gdot, sigma_c, G0, tau)
    c, m, sig = _solve_nd_cached(float(a), float(g))
    out = dict(
        sigma=float(sigma_c) * sig,
        Gamma=c["Gamma"] / tau,
        D=c["D"] * sigma_c**2 / tau,
        gdot=float(gdot),
        alpha=float(alpha),
        sigma_c=float(sigma_c),
        G0=float(G0),
        tau=float(tau),
    )
    for k in ("g", "D", "Gamma", "A", "b", "B", "mu", "nu", "lam", "S", "omega", "E", "h"):
        out["nd_" + k] = float(c[k])
    for k, v in m.items():
        out["nd_" + k] = float(v)
    return out


def _density_nd(st, x):
    """Dimensionless density at dimensionless points x (array)."""
    x = np.asarray(x, dtype=float)
    A, b, B = st["nd_A"], st["nd_b"], st["nd_B"]
    mu, nu, lam, S, om, E = (st["nd_" + k] for k in ("mu", "nu", "lam", "S", "omega", "E"))
    P = np.zeros_like(x)
    r = x > 1.0
    P[r] = A * np.exp(mu * (x[r] - 1.0))
    ri = (x >= 0.0) & (x <= 1.0)
    t = 1.0 - x[ri]
    P[ri] = A * (1.0 + (2.0 / S) * t * _psi_arr(lam * t))
    li = (x < 0.0) & (x >= -1.0)
    xl = x[li]
    P[li] = b * (-np.exp(lam * xl) * np.expm1(-lam * (xl + 1.0)) + om * E)
    lft = x < -1.0
    P[lft] = B * np.exp(nu * (x[lft] + 1.0))
    P[np.isnan(x)] = np.nan
    return P


def stationary_density(alpha, gdot, s, **units):
    """The exact stationary density P(s) at the strain rate ``gdot``.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    gdot : float
        The strain rate (units of ``1/tau``), > 0.
    s : array_like
        Local stresses at which to evaluate it (units of ``sigma_c``).
    sigma_c, G0, tau : float, default 1
        The model's units (keyword arguments): stresses in units of ``sigma_c``,
        rates of ``1/tau``; ``alpha`` is then in units of stress squared.

    Returns
    -------
    numpy.ndarray
        P(s), units of ``1/sigma_c``: piecewise exponential, unit mass.

    Examples
    --------
    >>> import numpy as np, hlcreep
    >>> s = np.linspace(-15.0, 15.0, 300001)
    >>> round(float(np.trapezoid(hlcreep.stationary_density(0.3, 0.1, s), s)), 6)
    1.0
    """
    st = stationary_state(alpha, gdot, **units)
    sc = st["sigma_c"]
    s = np.asarray(s, dtype=float)
    return _density_nd(st, s / sc) / sc


def _int_exp(k, a, b, ref):
    """int_a^b exp(k (s - ref)) ds for a <= b in a region where k (s - ref) <= 0.

    Factors out the endpoint where the exponential is largest (stable, no
    overflow, relative accuracy ~ eps).
    """
    w = b - a
    if k == 0.0:
        return w
    if k > 0.0:  # increasing: largest at b
        return math.exp(k * (b - ref)) * (-math.expm1(-k * w)) / k
    return math.exp(k * (a - ref)) * (-math.expm1(k * w)) / (-k)


def _cell_integral_nd(st, a, b):
    """int_a^b P ds (dimensionless), a <= b, split at -1, 0, 1."""
    total = 0.0
    edges = [-math.inf, -1.0, 0.0, 1.0, math.inf]
    A, bb, B = st["nd_A"], st["nd_b"], st["nd_B"]
    mu, nu, lam, S, om, E = (st["nd_" + k] for k in ("mu", "nu", "lam", "S", "omega", "E"))
    for reg in range(4):
        lo = max(a, edges[reg])
        hi = min(b, edges[reg + 1])
        if not hi > lo:
            continue
        if reg == 0:  # s < -1: B exp(nu (s+1))
            if lo == -math.inf:
                total += B * math.exp(nu * (hi + 1.0)) / nu
            else:
                total += B * _int_exp(nu, lo, hi, -1.0)
        elif reg == 1:  # (-1,0): b [exp(lam s) - E + om E]
            w = hi - lo
            # int (e^{lam s} - E) = e^{lam hi} w [psi(lam w) - exp(-lam (hi+1))]
            #   = e^{lam hi} w [-expm1(-lam (hi+1)) - lam w chi(lam w)]   (both >= 0)
            core = -math.expm1(-lam * (hi + 1.0)) - lam * w * _chi(lam * w)
            total += bb * (math.exp(lam * hi) * w * max(core, 0.0) + om * E * w)
        elif reg == 2:  # (0,1): A [1 + (2/S) (1 - e^{-lam t})/lam],  t = 1 - s
            t0 = 1.0 - hi
            w = hi - lo
            # int_{t0}^{t1} (1-e^{-lam t})/lam dt = w [t0 psi(lam t0) + e^{-lam t0} w chi(lam w)]
            inner = w * (t0 * _psi(lam * t0) + math.exp(-lam * t0) * w * _chi(lam * w))
            total += A * (w + (2.0 / S) * inner)
        else:  # s > 1: A exp(mu (s-1))
            if hi == math.inf:
                total += A * math.exp(mu * (lo - 1.0)) / (-mu)
            else:
                total += A * _int_exp(mu, lo, hi, 1.0)
    return total


def stationary_cell_averages(alpha, gdot, faces, **units):
    """Exact cell averages of P over cells ``[faces[i], faces[i+1]]``.

    ``faces`` must be increasing (in stress units); the result has
    ``len(faces) - 1`` entries, in 1/sigma_c.  Integrals are analytic.
    """
    st = stationary_state(alpha, gdot, **units)
    sc = st["sigma_c"]
    f = np.asarray(faces, dtype=float).ravel() / sc
    if f.size < 2 or not np.all(np.diff(f) > 0):
        raise ValueError("faces must be a strictly increasing array of length >= 2")
    out = np.empty(f.size - 1)
    for i in range(f.size - 1):
        lo, hi = float(f[i]), float(f[i + 1])
        out[i] = _cell_integral_nd(st, lo, hi) / (hi - lo)
    return out / sc


# --------------------------------------------------------------------------
# flow curve and its inverse
# --------------------------------------------------------------------------
def flow_curve(alpha, gdot, **units):
    """The exact flow curve sigma(gdot), with Gamma(gdot) and D(gdot).

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    gdot : array_like
        Strain rates (units of ``1/tau``), > 0.
    sigma_c, G0, tau : float, default 1
        The model's units (keyword arguments): stresses in units of ``sigma_c``,
        rates of ``1/tau``; ``alpha`` is then in units of stress squared.

    Returns
    -------
    xarray.Dataset
        ``sigma``, ``Gamma`` and ``D`` over ``gdot``, with CF ``units`` and
        ``long_name``; attributes ``alpha``, ``sigma_y`` and the units.

    Examples
    --------
    >>> import hlcreep
    >>> fc = hlcreep.flow_curve(0.3, [1e-3, 1e-1])
    >>> fc.sigma.values.round(4)
    array([0.2334, 0.387 ])
    """
    import xarray as xr

    from ._version import __version__

    sigma_c = float(units.get("sigma_c", 1.0))
    G0 = float(units.get("G0", 1.0))
    tau = float(units.get("tau", 1.0))
    _check_units(sigma_c, G0, tau)
    a = _alpha_nd(alpha, sigma_c)
    raw = np.atleast_1d(np.asarray(gdot, dtype=object)).ravel()
    if raw.size == 0:
        raise ValueError("gdot must not be empty: give the rates of the flow curve")
    for v in raw.tolist():  # strings and booleans are not rates (float("1e-3") would pass)
        if isinstance(v, (bool, np.bool_, str, bytes)) or v is None:
            raise ValueError(f"gdot must be real numbers, got {v!r}")
    gd = np.asarray(raw, dtype=float)
    sig = np.empty(gd.size)
    Gam = np.empty(gd.size)
    Dd = np.empty(gd.size)
    for i, v in enumerate(gd):
        st = stationary_state(alpha, v, sigma_c=sigma_c, G0=G0, tau=tau)
        sig[i], Gam[i], Dd[i] = st["sigma"], st["Gamma"], st["D"]
    sy = yield_stress(alpha, sigma_c) if a < 0.5 else float("nan")
    ds = xr.Dataset(
        data_vars=dict(
            sigma=("gdot", sig, {"units": "sigma_c", "long_name": "steady shear stress"}),
            Gamma=("gdot", Gam, {"units": "1/tau", "long_name": "plastic activity rate Gamma"}),
            D=("gdot", Dd, {"units": "sigma_c^2/tau", "long_name": "mechanical noise diffusivity D = alpha Gamma"}),
        ),
        coords=dict(gdot=("gdot", gd, {"units": "1/tau", "long_name": "imposed shear rate"})),
        attrs=dict(
            alpha=float(alpha),
            sigma_y=float(sy),
            sigma_c=sigma_c,
            G0=G0,
            tau=tau,
            hlcreep_version=__version__,
            description=(
                "Exact stationary flow curve of the Hebraud-Lequeux model "
                "(piecewise-exponential solution, hlcreep.stationary); sigma_y is "
                "the dynamic yield stress lim_{gdot->0} sigma (NaN if alpha/sigma_c^2 >= 1/2)."
            ),
        ),
    )
    return ds


def gdot_of_sigma(alpha, sigma, **units):
    """The steady strain rate at an imposed stress: the inverse flow curve.

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared).
    sigma : float
        The imposed stress (units of ``sigma_c``).
    sigma_c, G0, tau : float, default 1
        The model's units (keyword arguments): stresses in units of ``sigma_c``,
        rates of ``1/tau``; ``alpha`` is then in units of stress squared.

    Returns
    -------
    float
        The steady rate (units of ``1/tau``), found by root-finding sigma(gdot) in
        log(gdot) to 1e-13; 0.0 at or below the yield stress (and for
        ``sigma <= 0`` when alpha >= 1/2).

    Examples
    --------
    >>> import hlcreep
    >>> round(hlcreep.gdot_of_sigma(0.3, hlcreep.stationary_state(0.3, 0.1)["sigma"]), 10)
    0.1
    >>> hlcreep.gdot_of_sigma(0.3, 0.2)      # below sigma_y = 0.2204...
    0.0
    """
    sigma_c = float(units.get("sigma_c", 1.0))
    G0 = float(units.get("G0", 1.0))
    tau = float(units.get("tau", 1.0))
    _check_units(sigma_c, G0, tau)
    sv = check_finite("sigma", sigma)
    a = _alpha_nd(alpha, sigma_c)
    s_nd = sv / sigma_c
    sy = yield_stress(alpha, sigma_c) / sigma_c if a < 0.5 else 0.0
    if s_nd <= sy:
        return 0.0

    return _rate_of_stress(float(a), float(s_nd)) * sigma_c / (G0 * tau)


@functools.lru_cache(maxsize=1024)
def _rate_of_stress(a, s_nd):
    """Dimensionless inverse flow curve, cached: a creep run asks for its steady rate
    twice (the preset's attributes, the stage's steady target), 51 us each."""
    # compiled root find in log gdot (Illinois), Gamma(gdot) warm-started inside
    g, status = _nb.rate_of_stress(a, s_nd)
    if status == 2:
        raise RuntimeError("could not bracket gdot")
    return float(g)
