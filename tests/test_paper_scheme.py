"""Tests of the paper's explicit scheme (baseline, ``scheme="paper"``)."""

import math

import numpy as np
import pytest

from hlcreep.kernels import paper as kp
from hlcreep.paper_scheme import (
    PaperSchemeError,
    paper_grid,
    paper_stability_limit,
    run_paper_scheme,
)

ALPHA = 0.3
SD = 0.28
SIG = 0.7  # ~ sigma_y(0.3) + 0.2


def gauss(mu, sd):
    return lambda s: np.exp(-0.5 * ((s - mu) / sd) ** 2)


def normal(s, var):
    return np.exp(-(s**2) / (2 * var)) / np.sqrt(2 * np.pi * var)


def discrete_D0(alpha, P0, N, L=5.0, sigma_c=1.0, tau=1.0):
    ds = 2 * L / N
    s, ds, theta, delta = paper_grid(N, L, 2 * ds, 1 / (2 * ds), sigma_c)
    P = P0(s)
    P = P / (ds * P.sum())
    st = kp.functionals(P, theta, s * theta, s)[0]
    return ds, alpha * ds * st / tau


@pytest.fixture(scope="module")
def creep_run():
    times = np.linspace(0.05, 2.0, 40)
    return run_paper_scheme(ALPHA, gauss(SIG, SD), t_end=2.0, times=times, N=1024, dt=1e-4)


# --------------------------------------------------------------------------- grid
def test_grid_coefficients():
    N, L = 512, 5.0
    ds = 2 * L / N
    s, ds2, theta, delta = paper_grid(N, L, 2 * ds, 1 / (2 * ds), 1.0)
    assert ds2 == ds
    assert s[0] == -L and np.allclose(np.diff(s), ds, rtol=0, atol=1e-14)
    assert np.array_equal(s[1:], -s[1:][::-1])  # exactly antisymmetric
    assert abs(ds * delta.sum() - 1.0) < 1e-14  # discretely normalised source
    assert abs(np.sum(s * delta)) < 1e-14  # stress-neutral source
    assert theta[N // 2] == 0.0 and theta[0] == 1.0
    assert np.array_equal(theta[1:], theta[1:][::-1])  # even
    assert np.all(np.diff(theta[N // 2:]) >= 0)  # monotone step on s >= 0
    i1 = np.searchsorted(s, 1.0)
    assert theta[i1 - 1] < 0.5 < theta[i1]  # half height at sigma_c
    assert paper_stability_limit(0.1, 0.5) == pytest.approx(0.01)
    assert paper_stability_limit(0.1, 0.0) == math.inf


# ---------------------------------------------------------------- pure diffusion
def test_pure_diffusion_second_order():
    """Same stencil, g = 0, no sink/source: Gaussian spreading, O(ds^2) at fixed r."""
    L, D, v0, T = 5.0, 1.0, 0.2**2, 0.05
    errs = []
    for N in (256, 512, 1024):
        ds = 2 * L / N
        s = (np.arange(N) - N / 2) * ds
        n = int(round(T / (0.4 * ds**2 / D)))
        P = normal(s, v0)
        kp.run_diffusion(P, ds, T / n, D, n)
        assert abs(ds * P.sum() - 1.0) < 1e-12
        errs.append(np.max(np.abs(P - normal(s, v0 + 2 * D * T))))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all((orders > 1.8) & (orders < 2.3)), (errs, orders)
    assert errs[-1] < 2e-4


# ------------------------------------------------------------ conservation laws
def test_mass_and_stress_conserved(creep_run):
    r = creep_run
    assert r["status"] == 0
    assert np.max(np.abs(r["mass"] - 1.0)) < 1e-12
    s = r["s"]
    ds = r["ds"]
    P0 = gauss(SIG, SD)(s)
    sig0 = np.sum(s * P0) / P0.sum()
    assert np.max(np.abs(r["sigma"] - sig0)) / sig0 < 1e-6
    assert abs(ds * r["P"].sum() - 1.0) < 1e-12


def test_first_activation_mass_balance():
    """reinject=False: no source; mass_{n+1} = mass_n - dt Gamma_n exactly."""
    dt, n = 1e-4, 400
    times = dt * np.arange(1, n + 1)
    r = run_paper_scheme(ALPHA, gauss(0.9, SD), t_end=n * dt, times=times, N=512,
                         dt=dt, reinject=False)
    m, G = r["mass"], r["Gamma"]
    assert np.all(np.diff(m) < 0) and m[-1] < 1.0
    assert np.max(np.abs(np.diff(m) + dt * G[:-1])) < 1e-13
    assert np.allclose(r["D"], ALPHA * G, rtol=1e-14, atol=0)


def test_startup_elastic_loading():
    """Rate control with Gamma ~ 0: <s> = gdot t, gamma = gdot t."""
    gd = 0.05
    times = np.linspace(0.1, 1.0, 10)
    r = run_paper_scheme(ALPHA, gauss(0.0, 0.1), protocol="startup", gdot=gd, t_end=1.0,
                         times=times, N=512, dt=1e-4)
    assert np.all(r["gdot"] == gd)
    assert np.allclose(r["gamma"], gd * times, rtol=1e-10, atol=0)
    assert np.allclose(r["sigma"], gd * times, rtol=0, atol=1e-10)
    assert r["gdot_imposed"] == gd


def test_output_interpolation_is_linear_between_steps():
    dt = 1e-4
    n = 100
    t_a, t_b = n * dt, (n + 1) * dt
    r = run_paper_scheme(ALPHA, gauss(SIG, SD), t_end=0.02,
                         times=[t_a, 0.5 * (t_a + t_b), t_b], N=256, dt=dt)
    for key in ("gdot", "gamma", "Gamma", "D", "sigma", "mass"):
        v = r[key]
        assert v[1] == pytest.approx(0.5 * (v[0] + v[2]), rel=1e-12, abs=1e-15), key
    assert r["gamma"][2] > r["gamma"][0]


# ------------------------------------------------------------------------- creep
def test_short_creep_run(creep_run):
    r = creep_run
    assert np.all(np.isfinite(r["gdot"])) and np.all(r["gdot"] > 0)
    assert np.all(np.diff(r["gamma"]) > 0)
    assert np.all(r["Gamma"] > 0)
    # trapezoid of the recorded gdot agrees with the accumulated strain
    g_trap = r["gamma"][0] + np.concatenate(
        [[0.0], np.cumsum(0.5 * np.diff(r["t"]) * (r["gdot"][1:] + r["gdot"][:-1]))])
    assert np.allclose(g_trap, r["gamma"], rtol=5e-3)
    assert r["n_steps"] == 20000 and r["wall_time"] > 0
    ds = 10.0 / 1024
    assert r["ds"] == ds and r["xi1"] == 2 * ds and r["xi2"] == 1 / (2 * ds)
    assert r["N"] == 1024 and r["dt"] == 1e-4 and r["L"] == 5.0
    assert r["P"].shape == r["s"].shape == (1024,)
    assert r["P"].min() > -1e-3 * r["P"].max()


def test_smoothing_overrides_recorded():
    r = run_paper_scheme(ALPHA, gauss(SIG, SD), t_end=1e-3, times=[1e-3], N=256, dt=1e-4,
                         xi1=0.05, xi2=30.0)
    assert r["xi1"] == 0.05 and r["xi2"] == 30.0


# ------------------------------------------------------------------------ guards
@pytest.mark.parametrize("tau", [1.0, 0.7])
def test_precheck_exactly_at_stability_limit(tau):
    P0 = gauss(0.0, 1.0)  # broad: Gamma(P0) large and initially decreasing
    N, alpha = 256, 0.45
    ds, D0 = discrete_D0(alpha, P0, N, tau=tau)
    lim = paper_stability_limit(ds, D0)
    assert lim == pytest.approx(ds**2 / (2 * D0), rel=1e-14)
    dt_ok = lim * (1 - 1e-9)
    r = run_paper_scheme(alpha, P0, t_end=3 * dt_ok, times=[3 * dt_ok], N=N, dt=dt_ok,
                         tau=tau)
    assert r["status"] == 0 and r["n_steps"] == 3
    assert r["dt_stability_limit0"] == pytest.approx(lim, rel=1e-14)
    dt_bad = lim * (1 + 1e-9)
    with pytest.raises(ValueError, match="stability") as ei:
        run_paper_scheme(alpha, P0, t_end=3 * dt_bad, times=[3 * dt_bad], N=N, dt=dt_bad,
                         tau=tau)
    msg = str(ei.value)
    assert "dt=" in msg and "ds=" in msg and "D0" in msg


def test_midrun_instability_raises():
    P0 = gauss(SIG, SD)
    N = 1024
    ds, D0 = discrete_D0(ALPHA, P0, N)
    dt = 0.9 * paper_stability_limit(ds, D0)  # passes the pre-check; D grows in creep
    with pytest.raises(PaperSchemeError, match="stability") as ei:
        run_paper_scheme(ALPHA, P0, t_end=2.0, times=np.linspace(0.01, 2, 200), N=N, dt=dt)
    e = ei.value
    assert isinstance(e, RuntimeError) and e.status == kp.STATUS_UNSTABLE
    assert 0 < e.t_reached < 2.0 and f"t={e.t_reached:.6g}" in str(e)
    res = e.result
    reached = res["t"] <= e.t_reached
    assert np.all(np.isfinite(res["gdot"][reached])) and np.all(np.isnan(res["gdot"][~reached]))
    # outputs before the stop are within the limit; the returned state is the
    # first one whose D exceeds it (that step was not taken)
    lim_D = ds**2 / (2 * dt)
    assert np.all(res["D"][res["t"] <= e.t_reached - dt] <= lim_D)
    s, _, theta, _ = paper_grid(N, 5.0, 2 * ds, 1 / (2 * ds), 1.0)
    D_end = ALPHA * ds * kp.functionals(res["P"], theta, s * theta, s)[0]
    assert D_end > lim_D and res["n_steps"] == round(e.t_reached / dt)


def test_blowup_raises():
    """Central advection at huge cell Peclet number (D ~ 0) oscillates negative."""
    with pytest.raises(PaperSchemeError, match="blew up") as ei:
        run_paper_scheme(0.05, gauss(0.0, 0.1), protocol="startup", gdot=20.0, t_end=1.0,
                         times=[1.0], N=128, dt=1e-3)
    assert ei.value.status == kp.STATUS_BLOWUP


@pytest.mark.parametrize(
    "P0, match",
    [
        (lambda s: np.where(np.abs(s) < 0.01, np.nan, 1.0), "NaN"),
        (lambda s: np.exp(-(s**2)) - 0.1, "negative"),
        (lambda s: np.zeros_like(s), "zero mass"),
        (lambda s: np.ones(3), "shape"),
    ],
)
def test_bad_initial_condition_refused(P0, match):
    with pytest.raises(ValueError, match=match):
        run_paper_scheme(ALPHA, P0, t_end=1e-3, times=[1e-3], N=64, dt=1e-5)


@pytest.mark.parametrize(
    "kw, name",
    [
        (dict(N=8), "N"),
        (dict(N=100.0), "N"),
        (dict(dt=0.0), "dt"),
        (dict(dt=float("nan")), "dt"),
        (dict(L=0.9), "L"),
        (dict(xi1=0.0), "xi1"),
        (dict(xi2=-1.0), "xi2"),
        (dict(times=[0.0]), "times"),
        (dict(times=[2e-3]), "times"),
        (dict(times=[1e-3, 5e-4]), "times"),
        (dict(protocol="startup"), "gdot"),
        (dict(gdot=0.1), "gdot"),
        (dict(protocol="oscillatory"), "protocol"),
        (dict(alpha=-0.1), "alpha"),
        (dict(t_end=-1.0), "t_end"),
    ],
)
def test_invalid_inputs(kw, name):
    args = dict(alpha=ALPHA, P0=gauss(SIG, SD), t_end=1e-3, times=[1e-3], N=64, dt=1e-5)
    args.update(kw)
    alpha = args.pop("alpha")
    P0 = args.pop("P0")
    with pytest.raises(ValueError, match=name):
        run_paper_scheme(alpha, P0, **args)
