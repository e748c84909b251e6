"""Tests of the exact stationary HL solution (hlcreep.stationary)."""

import math

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.linalg import solve_banded

from hlcreep import stationary as st
from hlcreep.stationary import (
    flow_curve,
    gdot_of_sigma,
    stationary_cell_averages,
    stationary_density,
    stationary_state,
    yield_stress,
)

ALPHAS = (0.05, 0.2, 0.3, 0.4, 0.49)
GS = (1e-12, 1e-9, 1e-6, 1e-3, 1e-1, 1.0, 10.0)


def _nd(state, key):
    return state["nd_" + key]


# ---------------------------------------------------------------- consistency
@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("g", GS)
def test_consistency(alpha, g):
    s = stationary_state(alpha, g)
    vals = [v for v in s.values() if isinstance(v, float)]
    assert all(math.isfinite(v) for v in vals)
    G = s["Gamma"]
    mass = sum(_nd(s, "m_" + r) for r in ("L", "Li", "Ri", "R"))
    assert mass == pytest.approx(1.0, rel=1e-13)
    # Gamma = int_{|s|>1} P
    assert _nd(s, "m_L") + _nd(s, "m_R") == pytest.approx(G, rel=1e-12)
    # plastic rate = imposed rate
    assert _nd(s, "s_L") + _nd(s, "s_R") == pytest.approx(g, rel=1e-12)
    assert s["D"] == pytest.approx(alpha * G, rel=1e-15)
    # stress: g + odd-part inner moment equals the plain sum of region moments
    sig = sum(_nd(s, "s_" + r) for r in ("L", "Li", "Ri", "R"))
    assert s["sigma"] == pytest.approx(sig, rel=1e-12)
    assert _nd(s, "s_Li") + _nd(s, "s_Ri") == pytest.approx(_nd(s, "s_in"), rel=1e-12)

    # continuity of P at -1, 0, 1 (one-sided values one ulp apart; allow the
    # change |P'/P| * 2 ulp over that distance)
    D = s["D"]
    steep = abs(_nd(s, "mu")) + _nd(s, "nu") + _nd(s, "lam")
    for x0 in (-1.0, 0.0, 1.0):
        pl, pr = stationary_density(alpha, g, [np.nextafter(x0, -2.0), np.nextafter(x0, 2.0)])
        assert pl == pytest.approx(pr, rel=1e-13 + 1e-15 * steep, abs=1e-300)
    # derivatives from the analytic coefficients
    A, b, B = _nd(s, "A"), _nd(s, "b"), _nd(s, "B")
    mu, nu, lam, E, om = (_nd(s, k) for k in ("mu", "nu", "lam", "E", "omega"))
    # P'(1+) = mu A ; P'(1-) = -(2/S) A d/dt[t psi(lam t)] at t=0 -> -(2/S) A
    assert mu * A == pytest.approx(-(2.0 / _nd(s, "S")) * A, rel=1e-14)
    # P'(-1+) = b lam E ; P'(-1-) = nu B
    assert nu * B == pytest.approx(b * lam * E, rel=1e-12, abs=1e-300)
    # flux jump: P'(0+) = -(2/S) A e^{-lam}, P'(0-) = b lam
    dP0p = -(2.0 / _nd(s, "S")) * A * E
    dP0m = b * lam
    assert D * (dP0p - dP0m) == pytest.approx(-G, rel=1e-11)
    # numerical derivative check of the continuity of P' at +-1
    if True:
        h = 1e-6 * min(1.0, math.sqrt(D))
        for x0 in (-1.0, 1.0):
            xs = np.array([x0 - 2 * h, x0 - h, x0, x0 + h, x0 + 2 * h])
            p = stationary_density(alpha, g, xs)
            dl = (3 * p[2] - 4 * p[1] + p[0]) / (2 * h)
            dr = (-3 * p[2] + 4 * p[3] - p[4]) / (2 * h)
            assert dl == pytest.approx(dr, rel=1e-3, abs=1e-6 * p[2] / h)


@pytest.mark.parametrize("alpha", (0.7, 2.0))
@pytest.mark.parametrize("g", (1e-6, 1e-2, 1.0, 10.0))
def test_alpha_above_half(alpha, g):
    s = stationary_state(alpha, g)
    assert math.isfinite(s["sigma"]) and s["sigma"] > 0
    assert _nd(s, "s_L") + _nd(s, "s_R") == pytest.approx(g, rel=1e-6)
    assert _nd(s, "m_L") + _nd(s, "m_R") == pytest.approx(s["Gamma"], rel=1e-12)


def test_alpha_above_half_newtonian():
    # alpha > 1/2: sigma = eta g at small g, computed without cancellation
    for alpha in (0.7, 2.0):
        eta = [stationary_state(alpha, g)["sigma"] / g for g in (1e-12, 1e-10, 1e-8)]
        assert eta[0] == pytest.approx(eta[2], rel=1e-7)
        assert eta[0] == pytest.approx(eta[1], rel=1e-9)


def test_alpha_above_half_zero_rate_limit():
    # g -> 0, alpha > 1/2: Gamma -> Gamma0 with sqrt(Gamma0/alpha) + Gamma0 = 1 - 1/(2 alpha)
    for alpha in (0.7, 2.0):
        G = stationary_state(alpha, 1e-10)["Gamma"]
        assert math.sqrt(G / alpha) + G == pytest.approx(1 - 1 / (2 * alpha), rel=1e-8)


def test_density_quadrature_and_moments():
    for alpha in (0.2, 0.4):
        for g in (1e-4, 0.5):
            s = stationary_state(alpha, g)
            f = lambda x: stationary_density(alpha, g, np.array([x]))[0]  # noqa: E731
            fs = lambda x: x * f(x)  # noqa: E731
            pts = [-1.0, 0.0, 1.0]
            m = sum(quad(f, a, b, epsabs=1e-14, epsrel=1e-12, limit=200)[0] for a, b in
                    [(-np.inf, -1), (-1, 0), (0, 1), (1, np.inf)])
            sig = sum(quad(fs, a, b, epsabs=1e-14, epsrel=1e-12, limit=200)[0] for a, b in
                      [(-np.inf, -1), (-1, 0), (0, 1), (1, np.inf)])
            assert m == pytest.approx(1.0, rel=1e-10)
            assert sig == pytest.approx(s["sigma"], rel=1e-9)
            del pts


def test_density_no_overflow_and_nonnegative():
    x = np.concatenate([np.linspace(-50, 50, 2001), [-1, 0, 1, np.inf, -np.inf]])
    for alpha in (0.01, 0.05, 0.49, 3.0):
        for g in (1e-12, 1e-3, 10.0, 100.0):
            with np.errstate(over="raise", invalid="raise", divide="raise"):
                p = stationary_density(alpha, g, x)
            assert np.all(np.isfinite(p)) and np.all(p >= 0)


# ------------------------------------------------------ independent FV check
def _fv_steady(alpha, g, Gamma, L=None, n_per_unit=4000):
    """Finite-volume steady state (faces on -L,-1,0,1,L; central fluxes) for
    fixed D = alpha Gamma, unit source; returns faces, cell averages, Gamma_FV."""
    D = alpha * Gamma
    mu = -2.0 / (g + math.sqrt(g * g + 4 * D))
    if L is None:
        L = 1.0 + 30.0 / (-mu)
    n_out = int(math.ceil((L - 1.0) * n_per_unit))
    L = 1.0 + n_out / n_per_unit  # uniform mesh of width 1/n_per_unit
    n_in = n_per_unit
    faces = np.concatenate([
        np.linspace(-L, -1, n_out + 1)[:-1], np.linspace(-1, 0, n_in + 1)[:-1],
        np.linspace(0, 1, n_in + 1)[:-1], np.linspace(1, L, n_out + 1)])
    h = np.diff(faces)
    xc = 0.5 * (faces[1:] + faces[:-1])
    n = h.size
    theta = (np.abs(xc) > 1).astype(float)
    # flux at interior face j (between i=j-1 and i=j): J = g (w- P_l + w+ P_r) - D (P_r - P_l)/dx
    hl, hr = h[:-1], h[1:]
    dx = 0.5 * (hl + hr)
    wl, wr = hr / (hl + hr), hl / (hl + hr)  # linear interpolation to the face
    # dP_i/dt h_i = J_{i-1/2} - J_{i+1/2} - h_i theta_i P_i + src_i
    ab = np.zeros((3, n))
    diag = -h * theta
    # contributions of face between i and i+1 to row i (minus J) and row i+1 (plus J)
    cl = g * wl + D / dx   # coefficient of P_l in J
    cr = g * wr - D / dx   # coefficient of P_r in J
    diag[:-1] -= cl
    diag[1:] += cr
    ab[1] = diag
    ab[0, 1:] = -cr     # row i, column i+1
    ab[2, :-1] = cl     # row i+1, column i
    src = np.zeros(n)
    i0 = np.searchsorted(faces, 0.0)  # faces[i0] == 0
    src[i0 - 1] = 0.5
    src[i0] = 0.5
    P = solve_banded((1, 1), ab, -src)
    mass = np.sum(h * P)
    return faces, P / mass, 1.0 / mass


@pytest.mark.parametrize("alpha,g", [(0.3, 0.1), (0.2, 1.0), (0.45, 0.01)])
def test_independent_finite_volume(alpha, g):
    s = stationary_state(alpha, g)
    G = s["Gamma"]
    res = []
    for n in (2000, 4000):
        faces, P, Gfv = _fv_steady(alpha, g, G, n_per_unit=n)
        xc = 0.5 * (faces[1:] + faces[:-1])
        sig = np.sum(np.diff(faces) * xc * P)
        exact = stationary_cell_averages(alpha, g, faces)
        res.append((Gfv, sig, np.max(np.abs(P - exact)) / np.max(exact)))
    # second-order convergence, Richardson-extrapolated agreement to ~1e-8
    (G1, s1, e1), (G2, s2, e2) = res
    assert abs(G2 - G) / G < 1e-5 and abs(s2 - s["sigma"]) < 1e-6
    assert e2 < 1e-5
    assert abs((4 * G2 - G1) / 3 - G) / G < 1e-8
    assert abs((4 * s2 - s1) / 3 - s["sigma"]) < 1e-8
    assert e1 / e2 == pytest.approx(4.0, rel=0.2)


# ------------------------------------------------------------- yield stress
def test_yield_stress_values_and_monotone():
    a = np.linspace(1e-3, 0.5 - 1e-6, 400)
    sy = np.array([yield_stress(x) for x in a])
    assert np.all(np.diff(sy) < 0)
    assert np.all((sy > 0) & (sy < 1))
    # limits: alpha -> 0 : 1/2 ;  alpha -> 1/2 : sqrt((1 - 2 alpha)/12)
    assert yield_stress(1e-6) == pytest.approx(0.5 - 1e-6, rel=1e-12)
    eps = 1e-8
    assert yield_stress(0.5 - eps / 2) == pytest.approx(math.sqrt(eps / 12), rel=1e-6)
    # closed form: tanh(x) = 2 alpha x, sigma_y = (coth x - 1/x)/2
    for al in (0.2, 0.3, 0.4):
        sy = yield_stress(al)
        x = (1 - 2 * al) / (4 * al * sy)
        assert math.tanh(x) == pytest.approx(2 * al * x, rel=1e-14)
        assert sy == pytest.approx(0.5 * (1 / math.tanh(x) - 1 / x), rel=1e-13)
    # units: sigma_y scales with sigma_c at fixed alpha/sigma_c^2
    assert yield_stress(0.3 * 4.0, sigma_c=2.0) == pytest.approx(2 * yield_stress(0.3), rel=1e-14)


@pytest.mark.parametrize("alpha", ALPHAS)
def test_small_rate_limit(alpha):
    sy = yield_stress(alpha)
    sig = lambda g: stationary_state(alpha, g)["sigma"]  # noqa: E731
    # local exponent of sigma - sigma_y between 1e-8 and 1e-6
    g1, g2 = 1e-8, 1e-6
    p = math.log((sig(g2) - sy) / (sig(g1) - sy)) / math.log(g2 / g1)
    assert p == pytest.approx(0.5, abs=0.02)
    s12 = sig(1e-12)
    assert s12 == pytest.approx(sy, abs=1e-5)
    # remove the sqrt correction by Richardson: sigma_y ~ 2 s(g) - s(4 g)
    extr = 2 * s12 - sig(4e-12)
    assert extr == pytest.approx(sy, abs=1e-9)


@pytest.mark.parametrize("bad", [0.0, -0.1, 0.5, 0.7, float("nan"), float("inf")])
def test_yield_stress_bad_alpha(bad):
    with pytest.raises(ValueError, match="alpha"):
        yield_stress(bad)


def test_yield_stress_bad_alpha_units():
    with pytest.raises(ValueError, match="alpha"):
        yield_stress(0.3, sigma_c=0.5)  # alpha/sigma_c^2 = 1.2


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_gdot(bad):
    with pytest.raises(ValueError, match="gdot"):
        stationary_state(0.3, bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan")])
def test_bad_alpha_state(bad):
    with pytest.raises(ValueError, match="alpha"):
        stationary_state(bad, 0.1)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_bad_sigma(bad):
    with pytest.raises(ValueError, match="sigma"):
        gdot_of_sigma(0.3, bad)


# ------------------------------------------------------ flow curve, inverse
def test_flow_curve_dataset():
    g = np.logspace(-8, 1, 13)
    ds = flow_curve(0.3, g)
    assert ds.sizes["gdot"] == 13
    np.testing.assert_array_equal(ds["gdot"].values, g)
    for v, u in (("sigma", "sigma_c"), ("Gamma", "1/tau"), ("D", "sigma_c^2/tau")):
        assert ds[v].attrs["units"] == u and ds[v].attrs["long_name"]
    assert ds["gdot"].attrs["units"] == "1/tau"
    assert np.all(np.diff(ds["sigma"].values) > 0)
    assert ds.attrs["alpha"] == 0.3
    assert ds.attrs["sigma_y"] == pytest.approx(yield_stress(0.3), rel=1e-15)
    from hlcreep._version import __version__

    assert ds.attrs["hlcreep_version"] == __version__
    assert isinstance(ds.attrs["description"], str)
    np.testing.assert_allclose(ds["D"].values, 0.3 * ds["Gamma"].values, rtol=1e-15)
    # scalar input, alpha >= 1/2
    ds1 = flow_curve(0.8, 0.1)
    assert ds1.sizes["gdot"] == 1 and math.isnan(ds1.attrs["sigma_y"])


def test_gdot_of_sigma_inverts_flow_curve():
    for alpha in (0.2, 0.4):
        g = np.logspace(-9, 1, 6)
        ds = flow_curve(alpha, g)
        for gi, si in zip(g, ds["sigma"].values):
            assert gdot_of_sigma(alpha, si) == pytest.approx(gi, rel=1e-9)
        sy = yield_stress(alpha)
        assert gdot_of_sigma(alpha, sy) == 0.0
        assert gdot_of_sigma(alpha, sy - 0.01) == 0.0
        assert gdot_of_sigma(alpha, -1.0) == 0.0
    assert gdot_of_sigma(1.0, 0.3) == pytest.approx(
        gdot_of_sigma(1.0, stationary_state(1.0, gdot_of_sigma(1.0, 0.3))["sigma"]), rel=1e-9)


def test_units():
    sc, G0, tau, alpha, gd = 2.0, 3.0, 0.5, 0.3, 0.07
    s = stationary_state(alpha, gd, sigma_c=sc, G0=G0, tau=tau)
    ref = stationary_state(alpha / sc**2, G0 * gd * tau / sc)
    assert s["sigma"] == pytest.approx(sc * ref["sigma"], rel=1e-14)
    assert s["Gamma"] == pytest.approx(ref["Gamma"] / tau, rel=1e-14)
    assert s["D"] == pytest.approx(ref["D"] * sc**2 / tau, rel=1e-14)
    x = np.linspace(-3, 3, 31)
    np.testing.assert_allclose(
        stationary_density(alpha, gd, x, sigma_c=sc, G0=G0, tau=tau),
        stationary_density(alpha / sc**2, G0 * gd * tau / sc, x / sc) / sc, rtol=1e-14)
    faces = np.linspace(-6, 6, 25)
    ca = stationary_cell_averages(alpha, gd, faces, sigma_c=sc, G0=G0, tau=tau)
    assert np.sum(ca * np.diff(faces)) == pytest.approx(1.0, abs=1e-6)
    assert gdot_of_sigma(alpha, s["sigma"], sigma_c=sc, G0=G0, tau=tau) == pytest.approx(gd, rel=1e-9)


# ------------------------------------------------------------ cell averages
@pytest.mark.parametrize("alpha,g", [(0.3, 1e-6), (0.3, 0.05), (0.05, 10.0), (0.49, 1e-3), (1.5, 1e-4)])
def test_cell_averages(alpha, g):
    rng = np.random.default_rng(1)
    inner = np.sort(rng.uniform(-3, 3, 60))
    faces = np.unique(np.concatenate([[-np.inf, -1.0, 0.0, 1.0, np.inf], inner,
                                      [-1 - 1e-9, 1 + 1e-9, 1e-12]]))
    ca = stationary_cell_averages(alpha, g, faces[1:-1])
    w = np.diff(faces[1:-1])
    total = np.sum(ca * w)
    # mass outside [-3,3] (tails) from the open-ended cells
    tails = stationary_cell_averages(alpha, g, [-1e300, faces[1]])[0] * (faces[1] + 1e300)
    tails += stationary_cell_averages(alpha, g, [faces[-2], 1e300])[0] * (1e300 - faces[-2])
    assert total + tails == pytest.approx(1.0, rel=1e-12)
    assert np.all(ca >= 0) and np.all(np.isfinite(ca))
    # against quadrature of the density, cell by cell
    f = lambda x: stationary_density(alpha, g, np.array([x]))[0]  # noqa: E731
    for i in range(0, len(w), 7):
        a, b = faces[1 + i], faces[2 + i]
        q = quad(f, a, b, epsabs=0, epsrel=1e-13, points=[p for p in (-1, 0, 1) if a < p < b])[0]
        assert ca[i] * w[i] == pytest.approx(q, rel=1e-10, abs=1e-300)
    # tiny cells: average -> point value
    for x0 in (-1.0 + 1e-3, -1e-3, 0.5, 1.0 + 1e-4, -1.2):
        c = stationary_cell_averages(alpha, g, [x0, x0 + 1e-9])[0]
        assert c == pytest.approx(stationary_density(alpha, g, [x0 + 5e-10])[0], rel=1e-7)


def test_cell_averages_whole_line():
    for alpha, g in ((0.3, 1e-9), (0.2, 2.0)):
        faces = np.array([-1e308, -1.0, -0.3, 0.0, 0.4, 1.0, 1.5, 1e308])
        ca = stationary_cell_averages(alpha, g, faces)
        # widths overflow for the outer pair, so integrate regions directly
        ints = [st._cell_integral_nd(stationary_state(alpha, g), a, b)
                for a, b in zip([-np.inf, *faces[1:-1]], [*faces[1:-1], np.inf])]
        assert sum(ints) == pytest.approx(1.0, rel=1e-13)
        assert np.all(np.isfinite(ca))
    with pytest.raises(ValueError):
        stationary_cell_averages(0.3, 0.1, [0.0, 0.0, 1.0])
