"""The power-law analysis above the direct sigma_y^S, and the plots that draw direct values.

Synthetic data with known answers: an exact power law has a constant local
exponent and is recovered by the two-parameter fit; a shifted sigma_y^S bends
the local exponent as b x' / (x' + delta) does.
"""

import matplotlib
import numpy as np
import pytest
import xarray as xr

from hlcreep.analysis import (
    compare_fits,
    decode_flag,
    fit_power_law,
    merge_direct,
    power_law_stresses,
)

matplotlib.use("Agg")


def test_stresses_geometric_from_ten_brackets_to_x_hi():
    p = power_law_stresses(0.3, 2e-4, n=12)
    x = p.dsigma_s.values
    assert x[0] == pytest.approx(2e-3) and x[-1] == pytest.approx(1e-1)  # max(1e-3, 10 * 2e-4)
    assert np.allclose(np.diff(np.log(x)), np.log(x[1] / x[0]))
    assert np.allclose(p.sigma_ext.values, 0.3 + x)
    S = xr.DataArray([[0.3, 0.4]], dims=("alpha", "s_d"))
    w = xr.DataArray([[1e-5, 2e-2]], dims=("alpha", "s_d"))
    q = power_law_stresses(S, w, n=5)
    assert q.dsigma_s.dims == ("alpha", "s_d", "k")
    assert q.dsigma_s.values[0, 0, 0] == pytest.approx(1e-3)
    assert np.all(np.isnan(q.dsigma_s.values[0, 1]))  # 10 * bracket >= x_hi: no points
    for kw in (dict(n=2), dict(x_lo=0.0), dict(x_lo=0.2)):
        with pytest.raises(ValueError):
            power_law_stresses(0.3, 0.0, **kw)


def _cube(beta=np.array([[1.3, 1.6], [2.0, 1.45]]), A=np.array([[0.2, 0.5], [1.0, 3.0]]), n=12):
    x = np.geomspace(1e-3, 1e-1, n)
    tau = A[..., None] * x ** -beta[..., None]
    da = xr.DataArray(tau, dims=("alpha", "s_d", "k"),
                      coords={"alpha": [0.3, 0.4], "s_d": [0.22, 0.28], "k": np.arange(n)})
    return da, xr.DataArray(x, dims="k"), beta, A


def test_exact_power_law_recovered_on_a_cube():
    tau, x, beta, A = _cube()
    r = fit_power_law(tau, x)
    assert r.beta_local.dims == ("alpha", "s_d", "k")
    np.testing.assert_allclose(r.beta_local.values, np.broadcast_to(beta[..., None], tau.shape),
                               rtol=1e-10)
    np.testing.assert_allclose(r.beta_s_direct.values, beta, rtol=1e-12)
    np.testing.assert_allclose(r.A_direct.values, A, rtol=1e-10)
    assert np.all(r.fit_rms_direct.values < 1e-10)
    assert (decode_flag(r.fit_reason_direct).values == "ok").all()
    for name, v in r.data_vars.items():
        for a in ("units", "long_name", "description"):
            assert a in v.attrs, (name, a)


def test_dask_cube_stays_lazy():
    pytest.importorskip("dask")
    tau, x, beta, _ = _cube()
    r = fit_power_law(tau.chunk({"alpha": 1}), x)
    assert r.beta_s_direct.chunks is not None
    np.testing.assert_allclose(r.beta_s_direct.values, beta, rtol=1e-12)


def test_shifted_static_yield_bends_the_local_exponent():
    """tau = A x^-b measured against a sigma_y^S too high by delta: x' = x - delta and
    -d ln tau/d ln x' = b x' / (x' + delta) (fine grid: the parabola's error is O(h^2))."""
    b, delta = 1.5, 2e-4
    xt = np.geomspace(1e-3, 1e-1, 120)
    tau = xr.DataArray(2.0 * xt**-b, dims="k")
    xp = xt - delta
    r = fit_power_law(tau, xr.DataArray(xp, dims="k"))
    want = b * xp / (xp + delta)
    np.testing.assert_allclose(r.beta_local.values[1:-1], want[1:-1], rtol=2e-4)
    # the systematic error from +-delta: with x' = x -+ delta the exponent is b (x -+ delta)/x,
    # so half the spread is b delta / x
    r2 = fit_power_law(xr.DataArray(2.0 * xt**-b, dims="k"), xr.DataArray(xt, dims="k"), delta)
    half = b * delta / xt
    np.testing.assert_allclose(r2.beta_local_err_sys.values[1:-1], half[1:-1], rtol=2e-3)
    assert float(r2.beta_s_direct_err_sys) > 0
    # a shift larger than the smallest distance: no systematic estimate possible -> inf
    r3 = fit_power_law(xr.DataArray(2.0 * xt**-b, dims="k"), xr.DataArray(xt, dims="k"), 2e-3)
    assert np.isposinf(float(r3.beta_s_direct_err_sys))


def test_too_few_points_and_bad_input():
    tau, x, _, _ = _cube(n=4)
    t2 = tau.copy()
    t2[0, 0, :2] = np.nan
    t2[0, 0, 2] = np.inf  # arrested
    r = fit_power_law(t2, x)
    assert decode_flag(r.fit_reason_direct).values[0, 0] == "too_few_points"
    assert np.isnan(float(r.beta_s_direct[0, 0]))
    assert int(r.n_fit_direct[0, 1]) == 4
    with pytest.raises(ValueError, match="dim"):
        fit_power_law(tau.rename(k="j"), x)
    with pytest.raises(TypeError):
        fit_power_law(tau.values, x)


def _fits_and_direct():
    coords = {"alpha": [0.3, 0.4], "s_d": [0.22, 0.28]}
    dims = ("alpha", "s_d")
    sy = xr.DataArray([[0.22, 0.22], [0.14, 0.14]], dims=dims, coords=coords)
    S_dir = sy + xr.DataArray([[0.211, 0.1175], [0.266, 0.196]], dims=dims, coords=coords)
    fits = xr.Dataset({
        "sigma_y": sy, "sigma_y_s": S_dir - 0.001, "sigma_y_s_err": S_dir * 0 + 0.0004,
        "beta_s": S_dir * 0 + 1.7, "beta_s_err": S_dir * 0 + 0.1, "A_s": S_dir * 0 + 0.3,
        "sigma_y_s_lo": S_dir - 0.01, "sigma_y_s_hi": S_dir + 0.02})
    tau, x, beta, A = _cube()
    direct = fit_power_law(tau, x)
    direct["sigma_y_s"] = S_dir
    direct["sigma_y_s_lo"] = S_dir - 5e-5
    direct["sigma_y_s_hi"] = S_dir + 5e-5
    direct["sigma_y_s_err_num"] = S_dir * 0 + 3e-5
    direct["sigma_y"] = sy
    direct["tau_f"] = tau
    return fits, direct, beta


def test_compare_and_merge_direct_into_fits():
    fits, direct, beta = _fits_and_direct()
    c = compare_fits(fits, direct, direct)
    np.testing.assert_allclose(c.sigma_y_s_fit_minus_direct.values, -0.001, rtol=1e-9)
    np.testing.assert_allclose(c.sigma_y_s_fit_n_err.values, -2.5, rtol=1e-9)
    np.testing.assert_allclose(c.beta_s_fit_minus_direct.values, 1.7 - beta, rtol=1e-9)
    # a fits grid larger than the direct one: NaN where there is no direct value
    big = fits.reindex(s_d=[0.22, 0.28, 0.34])
    m = merge_direct(big, direct)
    assert np.isnan(float(m.sigma_y_s_direct.sel(alpha=0.3, s_d=0.34)))
    assert float(m.sigma_y_s_direct.sel(alpha=0.4, s_d=0.28)) == pytest.approx(0.336)
    assert float(m.beta_s_direct.sel(alpha=0.3, s_d=0.22)) == pytest.approx(1.3)
    assert m.sigma_y_s_direct.attrs["units"] == "sigma_c"
    assert "sigma_y_s_fit_minus_direct" in m and "beta" not in m  # nothing invented
    with pytest.raises(ValueError, match="sigma_y_s_err"):
        compare_fits(fits.drop_vars("sigma_y_s_err"), direct)


# ------------------------------------------------------------------- plots of direct values
def _scene(*alphas, sds=(0.22, 0.28), dsig=(0.12, 0.2, 0.3)):
    return {"sweeps": [{"protocol": "creep", "alpha": list(alphas), "s_d": list(sds),
                        "dsigma": list(dsig)}]}


def _features(fits):
    d = np.array([0.12, 0.2, 0.3])
    S = fits.sigma_y_s + 0.001 - fits.sigma_y  # direct sigma_y^S - sigma_y
    tau = 0.3 * (d[None, None, :] - S.values[..., None]).clip(1e-3) ** -1.5
    return xr.Dataset({"tau_f": (("alpha", "s_d", "dsigma"), tau)},
                      coords={"alpha": fits.alpha, "s_d": fits.s_d, "dsigma": d})


def test_fig2d_draws_direct_filled_and_fit_open():
    from hlcreep.plotting.fluidisation import plot_fig2d

    fits, direct, _ = _fits_and_direct()
    m = merge_direct(fits, direct)
    fig = plot_fig2d(fits=m, scene=_scene(0.3, 0.4))
    ax = fig.axes[0]
    ys = []
    for c in ax.containers:  # errorbar containers: (line, caps, bars)
        line = c.lines[0]
        ys.append((line.get_markerfacecolor() != "none", np.asarray(line.get_ydata(), float)))
    filled = np.sort(np.concatenate([y for f, y in ys if f]))
    opened = np.sort(np.concatenate([y for f, y in ys if not f]))
    want = np.sort((m.sigma_y_s_direct - m.sigma_y).values.ravel())
    np.testing.assert_allclose(filled, want)
    np.testing.assert_allclose(opened, want - 0.001)
    # without direct values the figure is the fit alone (the pipeline's old inputs)
    fig = plot_fig2d(fits=fits, scene=_scene(0.3, 0.4))
    assert all(c.lines[0].get_markerfacecolor() == "none" for c in fig.axes[0].containers)


@pytest.mark.parametrize("scene_name", ["fig2c", "figX_static_yield", "figS2d", "figX_power_law"])
def test_other_direct_plots_accept_direct_values(scene_name):
    from hlcreep.plotting import plot_scene

    fits, direct, _ = _fits_and_direct()
    m = merge_direct(fits, direct)
    m["sigma_o_s"] = m.sigma_y_s_direct + 0.01
    m["sigma_o_s_err"] = m.sigma_y_s_direct * 0 + 1e-3
    scene = _scene(0.3, 0.4)
    if scene_name == "figS2d":
        scene["sweeps"].append({"protocol": "startup", "alpha": [0.3, 0.4], "s_d": [0.22, 0.28],
                                "gdot": [1e-3]})
    if scene_name == "figX_power_law":
        scene = {"sweeps": [{"protocol": "static_yield", "alpha": [0.3, 0.4], "s_d": [0.22, 0.28]}]}
    kwargs = dict(fits=m, scene=scene, static_yield=direct, creep_features=_features(fits))
    fig = plot_scene(scene_name, **kwargs)
    assert fig.axes and any(ax.lines or ax.collections for ax in fig.axes)
    if scene_name == "figX_power_law":
        ax = fig.axes[0]  # alpha 0.3: the local exponents of the exact power laws
        y = np.concatenate([np.asarray(c.lines[0].get_ydata(), float) for c in ax.containers])
        assert np.allclose(np.sort(np.unique(np.round(y, 9))), [1.3, 1.6])


def test_local_polynomials_take_least_squares_on_coincident_abscissae():
    # the interpolating system is singular with a repeated sample: least squares (a
    # family of polynomials through the distinct samples; at a sample, its value)
    from hlcreep.analysis._numerics import local_extremum, local_root, local_value

    x = np.array([0.0, 1.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    f = (x - 2.5) ** 2
    assert local_value(x, f, 3.0) == pytest.approx(0.25, rel=1e-9)
    assert local_extremum(x, -f, 3)[0] == pytest.approx(2.5, rel=1e-9)
    assert local_root(x, f - 1.0, 4) == pytest.approx(3.5, rel=1e-9)
