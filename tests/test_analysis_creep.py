"""hlcreep.analysis.features on synthetic creep curves with known answers."""

import numpy as np
import pytest
import xarray as xr
from scipy.optimize import brentq
from scipy.special import expit

import hlcreep
from hlcreep.analysis import decode_flag, features

# ln gdot = -mu1 x + ln(1 + e^{p(x-x1)}) - (p-mu1)/q ln(1 + e^{q(x-x2)}),  x = ln t:
# power-law creep t^-mu1, a re-acceleration near t1, a plateau after t2.


def lny(x, mu1, p, q, x1, x2):
    return -mu1 * x + np.logaddexp(0, p * (x - x1)) - (p - mu1) / q * np.logaddexp(0, q * (x - x2))


def slope(x, mu1, p, q, x1, x2):
    return -mu1 + p * expit(p * (x - x1)) - (p - mu1) * expit(q * (x - x2))


def curv(x, mu1, p, q, x1, x2):
    s1, s2 = expit(p * (x - x1)), expit(q * (x - x2))
    return p * p * s1 * (1 - s1) - (p - mu1) * q * s2 * (1 - s2)


PAR = dict(mu1=0.8, p=3.0, q=2.0, x1=np.log(200.0), x2=np.log(2000.0))


def truth(par):
    xm = brentq(lambda x: slope(x, **par), 0.0, par["x1"] + 1)
    xf = brentq(lambda x: curv(x, **par), xm, par["x2"] + 3)
    return np.exp(xm), np.exp(lny(xm, **par)), np.exp(xf)


def grid(ppd, t_end):
    k = np.arange(-2 * ppd, int(round(np.log10(t_end) * ppd)) + 1)
    return 10.0 ** (k / ppd)


def run(par=PAR, ppd=50, t_end=1e5, exact=True, **attrs):
    t = grid(ppd, t_end)
    x = np.log(t)
    ds = xr.Dataset({"gdot": ("t", np.exp(lny(x, **par)))}, coords={"t": t})
    if exact:
        ds["dlngdot_dlnt"] = ("t", slope(x, **par))
    ds.attrs.update(attrs)
    return ds


@pytest.mark.parametrize("exact", [True, False])
def test_tau_m_tau_f_known(exact):
    tm, gm, tf = truth(PAR)
    f = features(run(exact=exact, stop_reason="steady"))
    assert abs(float(f.tau_m) / tm - 1) < 1e-5
    assert abs(float(f.gdot_min) / gm - 1) < 1e-6
    assert abs(float(f.tau_f) / tf - 1) < 1e-5
    assert decode_flag(f.outcome).item() == "fluidised"
    assert decode_flag(f.tau_f_flag).item() == "inflection_after_minimum"
    assert float(f.gdot_inf) == pytest.approx(np.exp(lny(np.log(1e5), **PAR)))
    assert float(f.slope_f) == pytest.approx(slope(np.log(tf), **PAR), rel=1e-6)


@pytest.mark.parametrize("exact", [True, False])
def test_tau_f_grid_refinement(exact):
    f1 = features(run(ppd=50, exact=exact))
    f2 = features(run(ppd=100, exact=exact))
    for v in ("tau_f", "tau_m"):
        assert abs(float(f2[v]) / float(f1[v]) - 1) < 1e-4


def test_gamma_f_from_gamma_variable_and_fallback():
    ds = run()
    t = ds.t.values
    # gamma by accurate quadrature on a fine grid, interpolated onto t
    tf_ = np.geomspace(1e-8, 1e5, 200001)
    g_f = np.exp(lny(np.log(tf_), **PAR))
    gam_f = np.concatenate([[0], np.cumsum(0.5 * (g_f[1:] + g_f[:-1]) * np.diff(tf_))])
    ds["gamma"] = ("t", np.interp(t, tf_, gam_f))
    _, _, tf = truth(PAR)
    want = np.interp(tf, tf_, gam_f)
    f = features(ds)
    assert float(f.gamma_f) == pytest.approx(want, rel=1e-5)
    f_nog = features(ds.drop_vars("gamma"))
    assert float(f_nog.gamma_f) == pytest.approx(want, rel=2e-2)  # approximate fallback
    assert "Simpson" in f_nog.attrs["gamma_source"]


def test_mu_on_long_power_law_creep():
    par = dict(PAR, x1=np.log(3000.0), x2=np.log(3e4))
    f = features(run(par, t_end=1e6))
    assert float(f.tau_m) > 10
    assert decode_flag(f.mu_reason).item() == "ok"
    # the fit window [1, tau_m] includes the bend towards the minimum: mu a bit below mu1
    assert 0.6 < float(f.mu) < 0.8
    assert 0 < float(f.mu_err) < 0.1
    # a pure power law on [1, tau_m] gives mu exactly
    t = grid(50, 1e4)
    g = t ** -1.1 * (1 + (t / 2000.0) ** 4)
    f = features(xr.Dataset({"gdot": ("t", g)}, coords={"t": t}))
    sel = (t >= 1) & (t <= float(f.tau_m))
    mu_ols = -np.polyfit(np.log(t[sel]), np.log(g[sel]), 1)[0]
    assert float(f.mu) == pytest.approx(mu_ols, rel=1e-12)


def test_short_creep_regime_gives_no_mu():
    par = dict(PAR, x1=np.log(3.0), x2=np.log(30.0))
    f = features(run(par, t_end=1e3))
    assert 1 < float(f.tau_m) < 10
    assert np.isnan(float(f.mu)) and np.isnan(float(f.mu_err))
    assert decode_flag(f.mu_reason).item() == "creep_regime_shorter_than_one_decade"
    assert np.isfinite(float(f.tau_f))


def test_no_minimum_inflection_before_t1():
    # accelerating from the start: inflection at t ~ 0.3, plateau afterwards
    par = dict(mu1=-0.5, p=1.0, q=3.0, x1=np.log(0.01), x2=np.log(0.3))
    f = features(run(par, t_end=1e2, stop_reason="steady"))
    assert np.isnan(float(f.tau_m))
    assert decode_flag(f.mu_reason).item() == "no_minimum_after_t_min"
    assert decode_flag(f.tau_f_flag).item() == "inflection_before_t_min"
    xf = brentq(lambda x: curv(x, **par), np.log(0.02), np.log(3.0))
    assert float(f.tau_f) == pytest.approx(np.exp(xf), rel=1e-4)


def test_exponential_arrest_from_data_and_from_stop_reason():
    t = grid(50, 2e4)
    ds = xr.Dataset({"gdot": ("t", t ** -0.5 * np.exp(-t / 50.0)),
                     "dlngdot_dlnt": ("t", -0.5 - t / 50.0)}, coords={"t": t})
    ds.attrs["stop_reason"] = "t_end"
    f = features(ds)
    assert decode_flag(f.outcome).item() == "arrested"
    assert np.isposinf(float(f.tau_f)) and float(f.gdot_inf) == 0.0
    assert decode_flag(f.tau_f_flag).item() == "arrested_infinite"
    # the same run stopped early by the solver (tail absent)
    short = ds.isel(t=slice(0, 150)).assign_attrs(stop_reason="arrested")
    assert decode_flag(features(short).outcome).item() == "arrested"
    # power-law creep at the end is not arrest
    slow = xr.Dataset({"gdot": ("t", t ** -1.0)}, coords={"t": t})
    assert decode_flag(features(slow).outcome).item() == "undecided"
    assert np.isnan(float(features(slow).tau_f))


def test_fluidised_from_gdot_steady():
    ds = run()
    g_end = float(ds.gdot[-1])
    assert decode_flag(features(ds.assign_attrs(gdot_steady=g_end * (1 + 5e-4))).outcome) \
        .item() == "fluidised"
    assert decode_flag(features(ds.assign_attrs(gdot_steady=g_end * 1.01)).outcome) \
        .item() == "undecided"


def _cube():
    alphas, sds, dsigmas = [0.3, 0.4], [0.22, 0.28], [0.1, 0.2, 0.3]
    t = grid(50, 1e5)
    x = np.log(t)
    shape = (2, 2, 3, t.size)
    g = np.full(shape, np.nan)
    sl = np.full(shape, np.nan)
    sr = np.empty(shape[:3], dtype=object)
    want = np.full(shape[:3], np.nan)
    for i in range(2):
        for j in range(2):
            for k in range(3):
                if (i, j, k) == (1, 0, 0):  # arrested, stopped early at t = 300
                    n = np.searchsorted(t, 300.0)
                    g[i, j, k, :n] = t[:n] ** -0.5 * np.exp(-t[:n] / 20.0)
                    sl[i, j, k, :n] = -0.5 - t[:n] / 20.0
                    sr[i, j, k] = "arrested"
                    want[i, j, k] = np.inf
                    continue
                t1 = 100.0 * (1 + i + 2 * j) / (1 + k)
                par = dict(PAR, x1=np.log(t1), x2=np.log(10 * t1))
                n = np.searchsorted(t, 200 * t1)  # stopped on the plateau: NaN tail
                g[i, j, k, :n] = np.exp(lny(x[:n], **par))
                sl[i, j, k, :n] = slope(x[:n], **par)
                sr[i, j, k] = "steady"
                want[i, j, k] = truth(par)[2]
    dims = ("alpha", "s_d", "dsigma", "t")
    coords = {"alpha": alphas, "s_d": sds, "dsigma": dsigmas, "t": t}
    ds = xr.Dataset({"gdot": (dims, g), "dlngdot_dlnt": (dims, sl),
                     "stop_reason": (dims[:3], sr.astype(str))}, coords=coords)
    return ds, want


def test_cube_with_nan_tails():
    ds, want = _cube()
    f = features(ds)
    assert f.tau_f.dims == ("alpha", "s_d", "dsigma")
    assert list(f.dsigma.values) == [0.1, 0.2, 0.3]
    got = f.tau_f.values
    fin = np.isfinite(want)
    assert np.allclose(got[fin], want[fin], rtol=1e-5)
    assert np.isposinf(got[1, 0, 0])
    out = decode_flag(f.outcome).values
    assert out[1, 0, 0] == "arrested" and (out[fin] == "fluidised").all()
    # single run selected from the cube gives the same answer
    one = features(ds.isel(alpha=0, s_d=1, dsigma=2))
    assert float(one.tau_f) == pytest.approx(got[0, 1, 2], rel=1e-12)


def test_cube_dask_backed():
    pytest.importorskip("dask")
    ds, want = _cube()
    f = features(ds.chunk({"alpha": 1}))
    assert f.tau_f.chunks is not None
    assert np.allclose(f.tau_f.values[np.isfinite(want)], want[np.isfinite(want)], rtol=1e-5)


def test_metadata_on_every_output():
    f = features(run())
    for name, v in f.data_vars.items():
        for a in ("units", "long_name", "description"):
            assert a in v.attrs, (name, a)
    assert "flag_meanings" in f.outcome.attrs
    assert f.attrs["slope_source"] == "solver dlngdot_dlnt"


def test_bad_input():
    ds = run()
    with pytest.raises(ValueError, match="'t'"):
        features(ds.rename({"t": "time"}))
    with pytest.raises(ValueError, match="gdot"):
        features(ds.drop_vars("gdot"))
    nan = ds.copy()
    nan["gdot"] = nan.gdot * np.nan
    nan["dlngdot_dlnt"] = nan.dlngdot_dlnt * np.nan
    f = features(nan)
    assert np.isnan(float(f.tau_f)) and np.isnan(float(f.tau_m)) and np.isnan(float(f.mu))
    assert decode_flag(f.outcome).item() == "no_data"
    assert decode_flag(f.mu_reason).item() == "no_data"
    assert decode_flag(f.tau_f_flag).item() == "no_data"


def test_public_api_lazy_export():
    assert hlcreep.features is features


def test_cube_per_run_vars_broadcast_over_t():
    # combine_by_coords(data_vars="all") broadcasts per-run values over t: still accepted
    ds, want = _cube()
    b = ds.assign(stop_reason=ds.stop_reason.broadcast_like(ds.gdot))
    f = features(b)
    fin = np.isfinite(want)
    assert np.allclose(f.tau_f.values[fin], want[fin], rtol=1e-5)
    assert decode_flag(f.outcome).values[1, 0, 0] == "arrested"
    bad = ds.assign(gdot_steady=ds.gdot.fillna(1.0))  # varies along t: refused
    with pytest.raises(ValueError, match="varies along"):
        features(bad)


def test_no_tau_f_from_slope_wiggles_on_a_plateau():
    """A run relaxing monotonically onto its plateau has no fluidisation time, even
    though round-off makes d ln gdot/d ln t wiggle around 0 (|m| ~ 1e-7) there."""
    t = grid(50, 1e4)
    x = np.log(t)
    rng = np.random.default_rng(0)
    lg = np.log(2e-3) + 2.8 * np.exp(-t / 50.0)  # decays onto a plateau, never rises
    m = -2.8 * t / 50.0 * np.exp(-t / 50.0) + 1e-7 * rng.standard_normal(t.size)
    ds = xr.Dataset({"gdot": ("t", np.exp(lg + 1e-12 * rng.standard_normal(t.size))),
                     "dlngdot_dlnt": ("t", m)}, coords={"t": t},
                    attrs=dict(stop_reason="steady"))
    f = features(ds)
    assert decode_flag(f.outcome).item() == "fluidised"
    assert np.isnan(float(f.tau_f)), float(f.tau_f)
    assert decode_flag(f.tau_f_flag).item() == "no_rising_inflection"
    assert np.isnan(float(f.tau_m))
    # a genuine re-acceleration (rise >> min_rise) is still found
    assert np.isfinite(float(features(run(stop_reason="steady")).tau_f))


def test_step_extrema_keep_a_shallow_minimum_below_the_plateau():
    """A rate that falls through its plateau value to a shallow minimum below it (alpha
    0.2, s_d 0.22, dsigma 0.4: 1.4e-3 below) touches the plateau band on its way down;
    the trace is read up to the final plateau, not to that first touch (on some meshes
    the minimum was lost there, measured)."""
    from hlcreep.analysis.creep_features import PLATEAU_RTOL, step_extrema

    t = np.geomspace(1.0, 200.0, 600)
    x = np.log(t / 5.4)
    g_end = 0.3994
    # down through g_end to 1.4e-3 below it at t = 5.4, then up onto g_end for good
    lg = np.log(g_end) + np.where(x < 0, 0.0266 * x ** 2, 0.0) - 1.4e-3 * np.exp(-x ** 2 / 0.5)
    lg = np.where(t > 60.0, np.log(g_end), lg)
    m = np.gradient(lg, np.log(t))
    # a step that lands in the band on the way down
    k = int(np.argmin(np.abs(np.exp(lg[t < 5.4]) / g_end - 1.0)))
    lg[k] = np.log(g_end * (1.0 + 0.5 * PLATEAU_RTOL))
    out = step_extrema(t, np.exp(lg), m, np.cumsum(np.exp(lg)) * 0.01, gdot_steady=g_end)
    assert out["tau_m"] == pytest.approx(5.4, rel=1e-2)
    # a companion told where the main run's minimum is finds the same one
    near = step_extrema(t, np.exp(lg), m, np.cumsum(np.exp(lg)) * 0.01, gdot_steady=g_end,
                        near=out)
    assert near["tau_m"] == out["tau_m"]
