"""Fits over sweeps (beta, static yield stress, overshoot) and the start-up overshoot."""

import numpy as np
import pytest
import xarray as xr

from hlcreep.analysis import decode_flag, fit_beta, fit_overshoot, fit_static_yield, overshoot


def test_fit_beta_power_law_and_effective_exponent():
    ds_ = np.array([0.12, 0.14, 0.16, 0.2, 0.24, 0.28])
    tau = 5.0 * ds_ ** -3.0
    r = fit_beta(xr.DataArray(tau, dims="dsigma", coords={"dsigma": ds_}))
    assert float(r.beta) == pytest.approx(3.0, rel=1e-10)
    assert float(r.A) == pytest.approx(5.0, rel=1e-10)
    assert float(r.beta_err) < 1e-8
    assert float(r.beta_eff) == pytest.approx(3.0, rel=1e-10)
    # convex in log-log (diverges at dsigma = 0.1): beta_eff at the smallest pair, > beta
    tau = (ds_ - 0.1) ** -2.0
    r = fit_beta(xr.DataArray(tau, dims="dsigma", coords={"dsigma": ds_}))
    assert float(r.beta_eff) > float(r.beta) + 1
    assert float(r.dsigma_eff) == pytest.approx(np.sqrt(0.12 * 0.14))
    want = -np.diff(np.log(tau[:2]))[0] / np.diff(np.log(ds_[:2]))[0]
    assert float(r.beta_eff) == pytest.approx(want)


def test_fit_beta_cube_and_too_few_points():
    ds_ = np.array([0.1, 0.2, 0.3, 0.4])
    tau = np.array([[10 * ds_ ** -2.0], [[np.inf, 30.0, np.nan, 2.0]]])[:, 0, :]
    da = xr.DataArray(tau, dims=("s_d", "dsigma"), coords={"s_d": [0.22, 0.3], "dsigma": ds_})
    r = fit_beta(da)
    assert r.beta.dims == ("s_d",)
    assert float(r.beta[0]) == pytest.approx(2.0)
    assert np.isnan(float(r.beta[1])) and np.isnan(float(r.beta_eff[1]))
    assert decode_flag(r.beta_reason).values.tolist() == ["ok", "too_few_points"]
    assert int(r.n_fit[1]) == 2
    with pytest.raises(ValueError, match="dsigma"):
        fit_beta(da.rename(dsigma="x"))


SIG = np.linspace(0.36, 0.60, 9)
S_TRUE, B_TRUE, A_TRUE = 0.30, 2.5, 3.0


def _tau(rng, noise=0.05):
    return A_TRUE * (SIG - S_TRUE) ** -B_TRUE * np.exp(noise * rng.standard_normal(SIG.size))


def test_static_yield_exact_recovery():
    tau = A_TRUE * (SIG - S_TRUE) ** -B_TRUE
    r = fit_static_yield(xr.DataArray(tau, dims="sigma_ext", coords={"sigma_ext": SIG}),
                         sigma_ext_dim="sigma_ext")
    assert float(r.sigma_y_s) == pytest.approx(S_TRUE, abs=1e-7)
    assert float(r.beta_s) == pytest.approx(B_TRUE, rel=1e-6)
    assert float(r.A_s) == pytest.approx(A_TRUE, rel=1e-5)
    assert decode_flag(r.fit_reason).item() == "ok"


def test_static_yield_noise_coverage_200_trials():
    rng = np.random.default_rng(20180111)
    n, cs, cb, cp = 200, 0, 0, 0
    for _ in range(n):
        da = xr.DataArray(_tau(rng), dims="sigma_ext", coords={"sigma_ext": SIG})
        r = fit_static_yield(da, sigma_ext_dim="sigma_ext")
        cs += abs(float(r.sigma_y_s) - S_TRUE) <= float(r.sigma_y_s_err)
        cb += abs(float(r.beta_s) - B_TRUE) <= float(r.beta_s_err)
        cp += float(r.sigma_y_s_prof_lo) <= S_TRUE <= float(r.sigma_y_s_prof_hi)
    assert 0.50 <= cs / n <= 0.85, cs / n
    assert 0.50 <= cb / n <= 0.85, cb / n
    assert 0.50 <= cp / n <= 0.85, cp / n


def test_static_yield_within_error_bars_single_trial():
    rng = np.random.default_rng(7)
    da = xr.DataArray(_tau(rng, 0.02), dims="sigma_ext", coords={"sigma_ext": SIG})
    r = fit_static_yield(da, sigma_ext_dim="sigma_ext")
    assert abs(float(r.sigma_y_s) - S_TRUE) < 3 * float(r.sigma_y_s_err)
    assert abs(float(r.beta_s) - B_TRUE) < 3 * float(r.beta_s_err)


def test_static_yield_bracket_dsigma_axis_and_cube():
    sigma_y = xr.DataArray([0.25, 0.20], dims="alpha", coords={"alpha": [0.3, 0.4]})
    dsig = np.round(np.arange(0.04, 0.31, 0.02), 2)
    tau = np.empty((2, dsig.size))
    for i, sy in enumerate(sigma_y.values):
        sig = sy + dsig
        tau[i] = np.where(sig > S_TRUE + 0.05, A_TRUE * np.abs(sig - S_TRUE) ** -B_TRUE, np.inf)
    tau[1, 3] = np.nan  # an undecided run, ignored
    da = xr.DataArray(tau, dims=("alpha", "dsigma"), coords={"alpha": [0.3, 0.4], "dsigma": dsig})
    r = fit_static_yield(da, sigma_y)
    assert r.sigma_y_s.dims == ("alpha",)
    np.testing.assert_allclose(r.sigma_y_s, S_TRUE, atol=1e-6)
    np.testing.assert_allclose(r.sigma_y_s_minus_sigma_y, S_TRUE - sigma_y.values, atol=1e-6)
    for i, sy in enumerate(sigma_y.values):
        sig = sy + dsig
        fl = np.isfinite(tau[i])
        arr = np.isposinf(tau[i])
        assert float(r.sigma_y_s_hi[i]) == pytest.approx(sig[fl].min())
        assert float(r.sigma_y_s_lo[i]) == pytest.approx(sig[arr].max())
    # fitted shift 0.30 below the bracket [0.33, 0.35]: reported, not hidden
    assert (r.sigma_y_s_bracket_diff < -0.02).all()
    assert (decode_flag(r.sigma_y_s_agree) == "disagree").all()
    with pytest.raises(ValueError, match="sigma_y"):
        fit_static_yield(da)


def test_static_yield_too_few_points():
    sig = np.array([0.3, 0.35, 0.4, 0.45])
    tau = np.array([np.inf, np.inf, 100.0, 20.0])
    r = fit_static_yield(xr.DataArray(tau, dims="sigma_ext", coords={"sigma_ext": sig}),
                         sigma_ext_dim="sigma_ext")
    assert np.isnan(float(r.sigma_y_s)) and np.isnan(float(r.beta_s))
    assert decode_flag(r.fit_reason).item() == "too_few_points"
    assert float(r.sigma_y_s_lo) == 0.35 and float(r.sigma_y_s_hi) == 0.4  # bracket still there
    for v in r.data_vars.values():
        assert {"units", "long_name", "description"} <= set(v.attrs)


G = 10.0 ** np.arange(-3.5, 0.01, 0.5)


def test_fit_overshoot_noise():
    rng = np.random.default_rng(3)
    n, cover = 100, 0
    for _ in range(n):
        so = 0.5 + 0.3 * G ** 0.4 + 0.002 * rng.standard_normal(G.size)
        r = fit_overshoot(xr.DataArray(so, dims="gdot", coords={"gdot": G}))
        cover += abs(float(r.sigma_o_s) - 0.5) <= float(r.sigma_o_s_err)
        assert abs(float(r.n) - 0.4) < 5 * float(r.n_err)
    assert 0.5 <= cover / n <= 0.9
    exact = fit_overshoot(xr.DataArray(0.5 + 0.3 * G ** 0.4, dims="gdot", coords={"gdot": G}))
    assert float(exact.sigma_o_s) == pytest.approx(0.5, abs=1e-7)
    assert float(exact.n) == pytest.approx(0.4, rel=1e-6)
    few = fit_overshoot(xr.DataArray([0.6, 0.7, 0.8], dims="gdot", coords={"gdot": [1e-3, 1e-2, 1e-1]}))
    assert np.isnan(float(few.sigma_o_s)) and decode_flag(few.fit_reason).item() == "too_few_points"


def test_overshoot_refined_and_cube():
    rate = xr.DataArray([1e-2, 1e-1], dims="gdot")
    k = np.arange(-100, 301)
    t = 10.0 ** (k / 50)
    out = []
    g0 = np.array([0.5, 0.8])  # strain of the maximum
    for i, r in enumerate(rate.values):
        gam = r * t
        # sigma = 0.6 + 0.2 u e^{1-u}, u = gamma/g0: maximum 0.8 at gamma = g0 exactly
        u = gam / g0[i]
        out.append((0.6 * (1 - np.exp(-5 * u)) + 0.2 * u * np.exp(1 - u), gam))
    sig = np.array([o[0] for o in out])
    gam = np.array([o[1] for o in out])
    ds = xr.Dataset({"sigma": (("gdot", "t"), sig), "gamma": (("gdot", "t"), gam)},
                    coords={"gdot": rate.values, "t": t})
    # exact maximum by dense evaluation
    r = overshoot(ds)
    for i in range(2):
        gg = np.geomspace(0.1, 3, 2_000_001) * g0[i]
        uu = gg / g0[i]
        s = 0.6 * (1 - np.exp(-5 * uu)) + 0.2 * uu * np.exp(1 - uu)
        j = np.argmax(s)
        assert float(r.sigma_o[i]) == pytest.approx(s[j], rel=1e-7)
        assert float(r.gamma_o[i]) == pytest.approx(gg[j], rel=1e-4)
    # monotone start-up: no overshoot -> NaN with a reason
    mono = ds.assign(sigma=0.6 * (1 - np.exp(-ds.gamma)))
    rm = overshoot(mono)
    assert np.isnan(rm.sigma_o).all()
    assert (decode_flag(rm.overshoot_reason) == "no_interior_maximum").all()
    with pytest.raises(ValueError, match="'t'"):
        overshoot(ds.rename(t="time"))
