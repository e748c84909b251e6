"""History scenes: stage extraction, stage cubes, the s_d mapping, the observables and
their plots, on small real runs (a few seconds in all)."""

import math

import numpy as np
import pytest
import xarray as xr
from matplotlib.figure import Figure

import hlcreep as h
from hlcreep.analysis import histories as H
from hlcreep.plotting import histories as P
from hlcreep.plotting import plot_scene

#: units a history analysis may write (UDUNITS); the model's scales go to units_scale
CF_UNITS = {"1", "s"}
MODEL_SCALES = {"tau", "1/tau", "sigma_c", "sigma_c^2", "1/sigma_c", "sigma_c^2/tau"}


# ----------------------------------------------------------------------------- stages
@pytest.fixture(scope="module")
def rest_then_creep():
    return h.run(0.3, h.Stationary(0.1), [h.Rest(2.0), h.Stress(0.42, 300.0, until="steady")],
                 estimate_error=False)


def test_stage_dataset_counts_time_from_the_stage_start(rest_then_creep):
    ds = rest_then_creep
    st = H.stage_dataset(ds, 1)
    on = ds.stage.values == 1
    np.testing.assert_allclose(st.t.values, ds.t.values[on] - 2.0, rtol=0, atol=1e-13)
    np.testing.assert_array_equal(st.gdot.values, ds.gdot.values[on])
    assert st.t.values[0] == pytest.approx(1e-2, rel=1e-9)  # the default grid of the stage
    assert st.attrs["stage_start"] == pytest.approx(2.0)
    assert st.attrs["stage_end_reason"] == st.attrs["stop_reason"] == "steady"
    # the stage began with the elastic step from the relaxed stress to 0.42
    rest_end = float(ds.sigma.values[ds.stage.values == 0][-1])
    assert st.attrs["stage_elastic_step"] == pytest.approx(0.42 - rest_end, abs=1e-6)
    assert st.attrs["gdot_steady"] == pytest.approx(h.gdot_of_sigma(0.3, 0.42), rel=1e-12)
    assert "P_final" not in st and "s_face" not in st  # not a property of one stage
    last = H.stage_dataset(ds, -1)
    np.testing.assert_array_equal(last.t.values, st.t.values)
    with pytest.raises(ValueError, match="out of range"):
        H.stage_dataset(ds, 2)


def test_a_stage_equals_the_same_stage_run_as_a_continuation(rest_then_creep):
    """The creep stage of rest+creep, in stage time, is the creep of a run continued from
    the rest alone (an independent cut of the same history)."""
    rest = h.run(0.3, h.Stationary(0.1), [h.Rest(2.0)], estimate_error=False)
    cont = h.run(0.3, rest, [h.Stress(0.42, 300.0, until="steady")], estimate_error=False)
    a, b = H.stage_dataset(rest_then_creep, 1), H.stage_dataset(cont, 0)
    n = min(a.t.size, b.t.size)
    np.testing.assert_allclose(a.t.values[:n], b.t.values[:n], rtol=1e-12)
    np.testing.assert_allclose(a.gdot.values[:n], b.gdot.values[:n], rtol=2e-4)
    assert H.tau_f_of_run(a) == pytest.approx(H.tau_f_of_run(b), rel=1e-3)


def test_stage_cube_has_the_sweep_dims_shared_grid_and_nan_after_a_stop():
    spec = H.aging_sweep(sigma_ext=[0.42], t_w=[0.1, 10.0])
    runs = H.run_sweep(spec)
    cube = H.stage_cube(runs, ("sigma_ext", "t_w"), per_run=("sigma_residual",))
    assert dict(cube.sizes) == {"sigma_ext": 1, "t_w": 2, "t": cube.sizes["t"]}
    assert cube.was_run.dtype == np.int32 and int(cube.was_run.sum()) == 2
    # one shared grid: a run that stops earlier is NaN after its stop, not shifted
    n_valid = np.isfinite(cube.gdot.values[0]).sum(axis=-1)
    assert sorted(n_valid.tolist()) == sorted(H.stage_dataset(r).t.size for r in runs)
    assert cube.t.values[0] == pytest.approx(1e-2, rel=1e-9)
    np.testing.assert_allclose(cube.sigma_residual.values[0],
                               [r.attrs["sigma_residual"] for r in runs])
    assert list(cube.stop_reason.values[0]) == ["steady", "steady"]
    with pytest.raises(ValueError, match="share the coordinates"):
        H.stage_cube(runs + runs[:1], ("sigma_ext", "t_w"))
    # a cube over the global time is refused, not read as stage time
    with pytest.raises(ValueError, match="not a stage cube"):
        H.aging_observables(cube.drop_attrs())


# ----------------------------------------------------------------------------- s_d mapping
def test_tau_f_of_run_is_features_tau_f():
    ds = h.creep(0.3, 0.3, sigma_ext=0.42, estimate_error=False)
    assert H.tau_f_of_run(ds) == float(h.features(ds).tau_f)


def test_equivalent_s_d_returns_the_gaussian_with_that_tau_f():
    target = H.tau_f_of_run(h.creep(0.3, 0.30, sigma_ext=0.42, estimate_error=False))
    s, tf, flag = H.equivalent_s_d([target, 1e6, math.nan], alpha=0.3, sigma_ext=0.42,
                                   s_d_grid=(0.25, 0.35, 0.45))
    assert flag.tolist() == [H.S_D_FLAG.index("ok"), H.S_D_FLAG.index("outside_gaussian_range"),
                             H.S_D_FLAG.index("no_tau_f")]
    assert s[0] == pytest.approx(0.30, abs=1e-3)
    assert tf[0] == pytest.approx(target, rel=1e-3)
    # and the tau_f it reports is that of a fresh creep run at the root
    again = H.tau_f_of_run(h.creep(0.3, float(s[0]), sigma_ext=0.42, estimate_error=False))
    assert again == pytest.approx(tf[0], rel=1e-12)
    assert np.isnan(s[1:]).all()


def test_equivalent_s_d_finds_a_root_beyond_the_last_finite_grid_point():
    """At sigma_ext = 0.32 tau_f(s_d) is finite only up to s_d ~ 0.425 (beyond it the rate
    falls monotonically); a target between tau_f(0.40) and that edge needs the bisection
    towards the edge: the grid 0.40, 0.45 alone brackets nothing."""
    target = H.tau_f_of_run(h.creep(0.3, 0.415, sigma_ext=0.32, estimate_error=False))
    assert np.isnan(H.tau_f_of_run(h.creep(0.3, 0.45, sigma_ext=0.32, estimate_error=False)))
    s, tf, flag = H.equivalent_s_d([target], alpha=0.3, sigma_ext=0.32, s_d_grid=(0.40, 0.45))
    assert flag[0] == H.S_D_FLAG.index("ok")
    assert s[0] == pytest.approx(0.415, abs=1e-3) and tf[0] == pytest.approx(target, rel=1e-3)


# ----------------------------------------------------------------------------- scenes
def _check_cf(ds):
    for name, var in ds.variables.items():
        a = var.attrs
        assert "long_name" in a, name
        assert a.get("units") in CF_UNITS, (name, a.get("units"))
        if "units_scale" in a:
            assert a["units_scale"] in MODEL_SCALES, (name, a["units_scale"])
        if "flag_meanings" in a:
            assert var.dtype == np.int32, name
            assert len(a["flag_values"]) == len(a["flag_meanings"].split()), name


@pytest.fixture(scope="module")
def aging():
    runs = H.run_sweep(H.aging_sweep(sigma_ext=[0.42, 0.52], t_w=[0.1, 30.0]))
    return H.aging_analysis(runs, s_d_grid=(0.35, 0.40, 0.45, 0.50))


@pytest.fixture(scope="module")
def recovery():
    runs = H.run_sweep(H.recovery_sweep(sigma_ext=[0.27, 0.47], t_load=[1.0, 30.0],
                                        t_recover=100.0))
    return H.recovery_analysis(runs)


@pytest.fixture(scope="module")
def relaxation():
    return H.relaxation_analysis(H.run_sweep(H.relaxation_sweep(strain=[0.1, 2.0], t_relax=300.0)))


@pytest.fixture(scope="module")
def laos():
    spec = H.laos_sweep(gamma0=[0.01, 2.0], omega=1.0, cycles=3)
    return H.laos_analysis(H.run_sweep(spec))


def test_aging_observables(aging):
    _check_cf(aging)
    assert set(aging.tau_f.dims) == {"sigma_ext", "t_w"}
    sr = aging.sigma_residual.transpose("sigma_ext", "t_w").values
    # the residual stress does not depend on the later creep stress (up to the mesh, which
    # is chosen for the whole program); it relaxes with t_w
    np.testing.assert_allclose(sr[0], sr[1], rtol=1e-4)
    assert sr[0, 0] > sr[0, 1] > 0.1
    ok = aging.s_d_flag.values == H.S_D_FLAG.index("ok")
    assert ok.all()
    np.testing.assert_allclose(aging.tau_f_equivalent.values, aging.tau_f.values, rtol=1e-3)
    # the runs' companions give tau_f an error estimate, of the solver's size (~1e-3)
    rel = (aging.tau_f_err_est / aging.tau_f).values
    assert np.all((rel > 0) & (rel < 1e-2))
    # the stored Gaussian curve is the one at the root: its own tau_f is the target
    c = aging.isel(sigma_ext=0, t_w=1)
    curve = xr.Dataset({"gdot": c.gdot_equivalent.dropna("t")})
    assert float(h.features(curve).tau_f) == pytest.approx(float(c.tau_f), rel=2e-3)


def test_recovery_observables(recovery):
    _check_cf(recovery)
    r = recovery.transpose("sigma_ext", "t_load", "t")
    # 1e-2 tau after the release the recovered strain is the elastic recoil sigma/G0
    np.testing.assert_allclose(r.gamma_recovered.values[..., 0],
                               r.sigma_ext.values[:, None] * np.ones((1, 2)), rtol=5e-3)
    # nearly final by the end: the last decade changed the delayed part by < 5 %
    assert np.all(np.abs(r.final_change.values) < 0.05 * np.abs(r.gamma_delayed_final.values))
    # below the static yield stress the creep strain stays (a few per cent comes back);
    # after fluidisation the sample keeps flowing forward after the release
    assert 0 < float(r.delayed_fraction.sel(sigma_ext=0.27, t_load=30.0)) < 0.1
    assert float(r.gamma_delayed_final.sel(sigma_ext=0.47, t_load=30.0)) < 0
    assert np.isnan(float(r.tau_f_loading.sel(sigma_ext=0.27)))
    assert 3.0 < float(r.tau_f_loading.sel(sigma_ext=0.47)) < 6.0


def test_relaxation_observables(relaxation):
    _check_cf(relaxation)
    flag = relaxation.relaxation_flag
    assert int(flag.sel(alpha=0.6, strain=2.0)) == H.RELAX_FLAG.index("relaxed_to_zero")
    assert int(flag.sel(alpha=0.3, strain=2.0)) == H.RELAX_FLAG.index("residual_stress")
    assert 0.1 < float(relaxation.sigma_residual.sel(alpha=0.3, strain=2.0)) < 0.2
    frac = relaxation.relaxed_fraction.sel(strain=0.1).values
    assert np.all(frac < 0.02)  # a small pre-strain stays elastic: nothing relaxes
    th = float(relaxation.t_half.sel(alpha=0.3, strain=2.0))
    s = relaxation.sel(alpha=0.3, strain=2.0)
    half = 0.5 * (float(s.sigma_start) + float(s.sigma_residual))
    assert float(s.sigma.interp(t=th)) == pytest.approx(half, rel=2e-3)


def test_laos_observables(laos):
    _check_cf(laos)
    small = laos.sel(gamma0=0.01)
    G = complex(float(small.G_storage_last.sel(alpha=0.6)), float(small.G_loss_last.sel(alpha=0.6)))
    G_lin = complex(float(laos.G_storage_linear.sel(alpha=0.6)),
                    float(laos.G_loss_linear.sel(alpha=0.6)))
    assert abs(G - G_lin) < 3e-3 * abs(G_lin)
    assert int(laos.linear_flag.sel(alpha=0.3)) == H.LINEAR_FLAG.index("elastic_solid")
    # the quenched solid below 1/2: elastic at small strain, yielding at large strain
    assert float(small.G_storage_last.sel(alpha=0.3)) == pytest.approx(1.0, abs=1e-3)
    big = laos.sel(gamma0=2.0)
    assert float(big.G_storage_last.sel(alpha=0.3)) < 0.9
    assert np.all(big.I3_I1_last.values > 10 * small.I3_I1_last.values)
    # the moduli's error estimate (from the companion run) covers the linear-response check
    err = float(np.hypot(small.G_storage_err_est_last.sel(alpha=0.6),
                         small.G_loss_err_est_last.sel(alpha=0.6)))
    assert 0 < err and abs(G - G_lin) < 3 * err


# ----------------------------------------------------------------------------- plots
def _labels(fig):
    return " ".join(ax.get_xlabel() + " " + ax.get_ylabel() for ax in fig.axes)


def test_plot_aging(aging):
    fig = plot_scene("figX_aging", aging=aging, scene=H.aging_sweep())
    assert isinstance(fig, Figure)
    assert len(fig.axes) == aging.sizes["sigma_ext"] + 3 + 1  # curves, 3 summaries, colour bar
    assert r"\tau_f" in _labels(fig) and "equivalent $s_d" in _labels(fig)
    assert all(ax.has_data() for ax in fig.axes[:-1])


def test_plot_recovery(recovery):
    fig = P.plot_figX_recovery(recovery)
    assert len(fig.axes) == recovery.sizes["sigma_ext"] + 3 + 1
    assert "recovered" in _labels(fig)
    assert all(ax.has_data() for ax in fig.axes[:-1])


def test_plot_relaxation(relaxation):
    fig = P.plot_figX_relaxation(relaxation)
    assert len(fig.axes) == relaxation.sizes["alpha"] + 1 + 1
    assert "pre-strain" in _labels(fig)


def test_plot_laos(laos):
    fig = P.plot_figX_laos(laos)
    assert len(fig.axes) == 2 * (laos.sizes["alpha"] + 1)
    labels = _labels(fig)
    assert r"\dot\gamma/(\gamma_0\omega)" in labels and "G''" in labels
    # two Lissajous curves per alpha panel (the two amplitudes), drawn
    assert len(fig.axes[0].get_lines()) == 2


def test_plots_state_missing_data_instead_of_failing(relaxation):
    empty = relaxation.copy()
    for v in ("sigma", "sigma_start", "sigma_residual"):
        empty[v] = empty[v] * np.nan
    fig = P.plot_figX_relaxation(empty)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert "no data" in texts


# ----------------------------------------------------------------------------- sweeps
def test_default_sweeps_are_small_tables_of_runs():
    sizes = {name: len(H.sweep_points(f())) for name, f in H.SWEEPS.items()}
    assert sizes == {"figX_aging": 33, "figX_recovery": 21, "figX_relaxation": 12,
                     "figX_laos": 18}
    prot, kw, coords = H.sweep_points(H.aging_sweep())[0]
    assert prot == "aged_creep" and kw["sigma"] == coords["sigma_ext"] == 0.32
    assert kw["gdot_pre"] == 0.1 and kw["h_min"] == H.HISTORY_OPTIONS["h_min"]
    laos_rows = H.laos_sweep()["sweeps"]
    assert [r["fixed"]["initial"]["type"] for r in laos_rows] == ["Gaussian", "Stationary"]
    with pytest.raises(ValueError, match="type must be"):
        H.initial_state({"type": "Lorentzian"})
