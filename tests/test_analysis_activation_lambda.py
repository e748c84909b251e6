"""first_activation_features and lambda_mapping on synthetic data with known answers."""

import numpy as np
import pytest
import xarray as xr

from hlcreep.analysis import decode_flag, first_activation_features, lambda_mapping


def _grid(ppd=50, t_end=1e4):
    return 10.0 ** (np.arange(-2 * ppd, int(np.log10(t_end) * ppd) + 1) / ppd)


def test_first_activation_known_crossing():
    t = _grid()
    gdot = t ** -0.8 * (1 + (t / 100.0) ** 3)
    # gdot_q/gdot - 1 = -(t/50)^2 : crosses -0.05 at t = 50 sqrt(0.05)
    gdot_q = gdot * (1 - (t / 50.0) ** 2)
    mass_q = np.exp(-t / 200.0)
    ds = xr.Dataset({"gdot": ("t", gdot), "gdot_q": ("t", gdot_q), "mass_q": ("t", mass_q)},
                    coords={"t": t})
    r = first_activation_features(ds, tau_m=30.0, tau_f=300.0)
    assert float(r.t_track) == pytest.approx(50 * np.sqrt(0.05), rel=2e-3)
    assert decode_flag(r.track_flag).item() == "ok"
    assert float(r.activated_at_tau_m) == pytest.approx(1 - np.exp(-30 / 200), rel=1e-8)
    assert float(r.activated_at_tau_f) == pytest.approx(1 - np.exp(-300 / 200), rel=1e-8)
    # tau_m, tau_f computed by features() when not given
    r2 = first_activation_features(ds)
    assert np.isfinite(float(r2.tau_m)) and np.isfinite(float(r2.activated_at_tau_m))
    # never deviates -> lower bound, flagged
    r3 = first_activation_features(ds.assign(gdot_q=ds.gdot), tau_m=30.0, tau_f=np.inf)
    assert decode_flag(r3.track_flag).item() == "tracks_to_end"
    assert np.isnan(float(r3.activated_at_tau_f))
    with pytest.raises(ValueError, match="mass_q"):
        first_activation_features(ds.drop_vars("mass_q"))


def _lambda_ds(t, sigma_ext=0.5, alpha=0.3):
    # s2(t) = sigma_ext^2 + s_d(t)^2 with s_d^2 = 0.04 + 0.02 tanh(ln t); choose gdot, then
    # K so that Eq. (S2) holds exactly: K = 2 sigma_ext gdot - d s2/dt
    x = np.log(t)
    sd2 = 0.04 + 0.02 * np.tanh(x)
    ds2dt = 0.02 / np.cosh(x) ** 2 / t
    gdot = 0.01 * (1 + np.tanh(x - 2))
    K = 2 * sigma_ext * gdot - ds2dt
    return xr.Dataset({"gdot": ("t", gdot), "s2": ("t", sigma_ext ** 2 + sd2), "K": ("t", K)},
                      coords={"t": t}, attrs={"sigma_ext": sigma_ext, "alpha": alpha}), sd2


def test_lambda_mapping_exact_and_cube():
    t = _grid()
    ds, sd2 = _lambda_ds(t)
    lm = lambda_mapping(ds)
    np.testing.assert_allclose(lm.s_d_t, np.sqrt(sd2), rtol=1e-12)
    np.testing.assert_allclose(lm["lambda"], np.exp(-sd2 / 0.25), rtol=1e-12)
    assert float(lm.S2_max_rel_residual) < 1e-6
    for v in lm.data_vars.values():
        assert {"units", "long_name", "description"} <= set(v.attrs)
    # a broken K is detected
    bad = lambda_mapping(ds.assign(K=ds.K * 1.01))
    assert float(bad.S2_max_rel_residual) > 1e-3
    # cube with a NaN tail and sigma_ext as a variable over dsigma
    a, _ = _lambda_ds(t, 0.5)
    b, _ = _lambda_ds(t, 0.6)
    b = b.where(b.t < 100)
    cube = xr.concat([a, b], dim=xr.DataArray([0.1, 0.2], dims="dsigma", name="dsigma"))
    cube = cube.assign(sigma_ext=("dsigma", [0.5, 0.6]))
    cube.attrs.pop("sigma_ext")
    lc = lambda_mapping(cube)
    assert lc.S2_max_rel_residual.dims == ("dsigma",)
    assert (lc.S2_max_rel_residual < 1e-6).all()
    assert lc.s_d_t.sel(dsigma=0.2).where(lc.t >= 100).isnull().all()


def test_lambda_mapping_needs_moments():
    ds, _ = _lambda_ds(_grid())
    with pytest.raises(ValueError, match="s2"):
        lambda_mapping(ds.drop_vars("s2"))
    with pytest.raises(ValueError, match="'t'"):
        lambda_mapping(ds.rename(t="time"))
