"""The run store: batch files, reuse of stored points, validation, bytes per point."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from hlcreep.results import load_results
from hlcreep.workflow import config as wconfig
from hlcreep.workflow import sweeps
from hlcreep.workflow.batches import check_batch, run_batch

ROOT = Path(__file__).resolve().parents[1]


def _plan(dsigma, t_end=10.0, **runs):
    cfg = yaml.safe_load((ROOT / "config" / "test.yaml").read_text())
    cfg["defaults"]["creep"]["t_end"] = t_end
    cfg["runs"].update(runs)
    cfg["scenes"] = {"fig1a": {"sweeps": [{"protocol": "creep", "alpha": [0.3], "s_d": [0.28],
                                           "dsigma": dsigma}]}}
    return sweeps.plan(wconfig.load(cfg))


def _per_point(ds, name):
    """A run quantity per point of a batch file: a variable, or a global attribute
    where the batch agrees on it."""
    if name in ds.data_vars:
        return ds[name].values
    return np.array([ds.attrs[name]] * ds.sizes["dsigma"])


def _only(plan):
    (batch,) = plan.batches["creep"].values()
    return batch


def test_a_batch_file_is_checked_against_the_plan(tmp_path):
    plan = _plan([0.2, 0.24])
    b = _only(plan)
    out = tmp_path / b.path
    assert check_batch(out, plan, b, "v1") == "missing"
    assert run_batch(plan, "creep", b.name, out, version="v1") == (2, 0)
    assert check_batch(out, plan, b, "v1") is None
    assert "point key" in check_batch(out, plan, b, "v2")          # other code version
    other = _plan([0.2, 0.24], t_end=20.0)                          # other options
    assert "point key" in check_batch(out, other, _only(other), "v1")
    wide = _plan([0.2, 0.24, 0.28])
    assert "point key" in check_batch(out, wide, _only(wide), "v1")
    more = _plan([0.2, 0.24], variables={"creep": ["gdot", "K"]})   # other stored variables
    assert "point key" in check_batch(out, more, _only(more), "v1")
    data = out.read_bytes()
    out.write_bytes(data[: len(data) // 3])
    assert check_batch(out, plan, b, "v1").startswith("unreadable")


def test_stored_points_are_reused_and_only_new_ones_solved(tmp_path):
    plan = _plan([0.2, 0.24])
    b = _only(plan)
    out = tmp_path / b.path
    run_batch(plan, "creep", b.name, out, version="v1")
    first = load_results(out)
    plan2 = _plan([0.16, 0.2, 0.24])
    b2 = _only(plan2)
    log = tmp_path / "log.txt"
    assert run_batch(plan2, "creep", b2.name, out, log, version="v1") == (1, 2)
    assert "reusing 2 stored point(s), solving 1" in log.read_text()
    second = load_results(out)
    assert check_batch(out, plan2, b2, "v1") is None
    for name in ("gdot", "gamma", "dlngdot_dlnt_companion"):
        np.testing.assert_array_equal(second[name].sel(dsigma=[0.2, 0.24]).values,
                                      first[name].values)
    for name in ("n_steps", "stop_reason", "wall_time", "mass_max"):
        np.testing.assert_array_equal(_per_point(second, name)[1:], _per_point(first, name))
    assert run_batch(plan2, "creep", b2.name, out, version="v2") == (3, 0)


def test_float32_is_the_default_precision_and_float64_on_request(tmp_path):
    for dtype, expect in (("float32", np.float32), ("float64", np.float64)):
        plan = _plan([0.2], dtype=dtype)
        b = _only(plan)
        out = tmp_path / dtype / b.path
        run_batch(plan, "creep", b.name, out, version="v1")
        ds = load_results(out)
        assert ds["gdot"].dtype == expect
        assert ds["t"].dtype == np.float64 and ds["mass_min"].dtype == np.float64


def test_a_failing_point_fails_its_batch_naming_the_point(tmp_path, monkeypatch):
    from hlcreep.workflow import protocols as wprot

    plan = _plan([0.2, 0.24])
    b = _only(plan)

    def broken(point, opts):
        raise ValueError("unrepresentable initial mean")

    import dataclasses

    monkeypatch.setitem(wprot.PROTOCOLS, "creep",
                        dataclasses.replace(wprot.PROTOCOLS["creep"], solve=broken))
    with pytest.raises(RuntimeError, match=r"creep point \{'alpha': 0.3, 's_d': 0.28, 'dsigma': 0.2\}"):
        run_batch(plan, "creep", b.name, tmp_path / b.path, version="v1")
    assert not (tmp_path / b.path).exists()


@pytest.mark.slow
def test_store_costs_below_10_kb_per_creep_point_at_the_default_outputs(tmp_path):
    """One row of the paper's sweeps at the default outputs (t_end 1e4, 50 per decade)."""
    cfg = yaml.safe_load((ROOT / "config" / "config.yaml").read_text())
    cfg["scenes"] = {"fig2a": {"sweeps": [{"protocol": "creep", "alpha": [0.3], "s_d": [0.26],
                                           "dsigma": {"start": 0.02, "stop": 0.40, "step": 0.02}}]}}
    plan = sweeps.plan(wconfig.load(cfg))
    b = _only(plan)
    out = tmp_path / b.path
    run_batch(plan, "creep", b.name, out, version="v1")
    ds = load_results(out)
    # the default output grid, 50 per decade from 1e-2 (up to t_end = 1e4: 301 times; the
    # row's runs stop earlier, at steady flow or arrest by the converging tail)
    t = ds["t"].values
    assert t[0] == pytest.approx(1e-2) and np.allclose(np.diff(np.log10(t)), 1 / 50)
    assert 100 < t.size <= 301
    per_point = os.path.getsize(out) / len(b.points)
    assert per_point < 10_000, per_point  # measured 7.9 kB (20 points; float64: 13.0 kB)


def test_reuse_false_solves_every_point_again(tmp_path):
    plan = _plan([0.2, 0.24])
    b = _only(plan)
    out = tmp_path / b.path
    run_batch(plan, "creep", b.name, out, version="v1")
    assert run_batch(plan, "creep", b.name, out, version="v1") == (0, 2)
    assert run_batch(plan, "creep", b.name, out, version="v1", reuse=False) == (2, 0)


@pytest.mark.slow
def test_a_paper_scheme_point_is_stored_without_the_fv_only_variables(tmp_path):
    """The paper's explicit scheme has no slope and no error-estimate companion."""
    cfg = yaml.safe_load((ROOT / "config" / "test.yaml").read_text())
    cfg["defaults"]["creep"].update(t_end=0.2, scheme="paper")
    cfg["scenes"] = {"fig1a": {"sweeps": [{"protocol": "creep", "alpha": [0.3], "s_d": [0.28],
                                           "dsigma": [0.2, 0.24]}]}}
    plan = sweeps.plan(wconfig.load(cfg))
    assert plan.warnings and "scheme 'paper'" in plan.warnings[0]
    b = _only(plan)
    out = tmp_path / b.path
    run_batch(plan, "creep", b.name, out, version="v1")
    assert check_batch(out, plan, b, "v1") is None
    ds = load_results(out)
    assert np.isfinite(ds["gdot"].values).any() and "gdot_companion" not in ds
    assert ds.attrs["scheme"] == "paper"


def test_a_quantity_constant_in_one_batch_and_varying_in_another_is_a_cube_variable(tmp_path):
    """Batch files keep row-constant run attributes as global attributes; the cube
    must still give every point its value."""
    from hlcreep.cubes import combine_batches

    cfg = yaml.safe_load((ROOT / "config" / "test.yaml").read_text())
    cfg["defaults"]["creep"]["t_end"] = 10.0
    cfg["scenes"] = {"fig1a": {"sweeps": [
        {"protocol": "creep", "alpha": [0.3], "s_d": [0.28], "dsigma": [0.2, 0.24]},
        {"protocol": "creep", "alpha": [0.3], "s_d": [0.30], "dsigma": [0.2, 0.24]},
        {"protocol": "creep", "alpha": [0.3], "s_d": [0.30], "dsigma": [0.3], "t_end": 20.0}]}}
    plan = sweeps.plan(wconfig.load(cfg))
    files = []
    for b in plan.batches["creep"].values():
        out = tmp_path / b.path
        run_batch(plan, "creep", b.name, out, version="v1")
        files.append(out)
    a, b2 = (load_results(f) for f in files)
    assert "t_stop" not in a.data_vars and "t_stop" in b2.data_vars  # 10 vs 10, 10, 20
    cube = combine_batches(files, ("alpha", "s_d", "dsigma"), "t")
    t_stop = cube["t_stop"].sel(alpha=0.3)
    assert float(t_stop.sel(s_d=0.28, dsigma=0.2)) == 10.0
    assert float(t_stop.sel(s_d=0.30, dsigma=0.3)) == 20.0
    assert "sigma_y" in cube.data_vars and np.isfinite(cube["sigma_y"].where(cube.was_run)).sum() == 5


# ------------------------------------------------------------------ the protocols beyond the paper

def _plan_of(scenes, **defaults):
    cfg = yaml.safe_load((ROOT / "config" / "test.yaml").read_text())
    cfg["scenes"] = scenes
    for k, v in defaults.items():
        cfg["defaults"].setdefault(k, {}).update(v)
    cfg.pop("fits", None)
    return sweeps.plan(wconfig.load(cfg))


def _cube(tmp_path, plan, protocol):
    from hlcreep.cubes import combine_batches
    from hlcreep.results import write_netcdf
    from hlcreep.workflow.protocols import PROTOCOLS

    paths = []
    for b in plan.batches[protocol].values():
        out = tmp_path / b.path
        assert run_batch(plan, protocol, b.name, out, version="v1")[0] == len(b.points)
        assert check_batch(out, plan, b, "v1") is None
        # stored points are reused as they are: the file written from them is the same
        before = load_results(out)
        assert run_batch(plan, protocol, b.name, out, version="v1") == (0, len(b.points))
        after = load_results(out)
        for v in before.data_vars:
            np.testing.assert_array_equal(before[v].values, after[v].values, err_msg=v)
            assert before[v].attrs == after[v].attrs, v
        paths.append(out)
    p = PROTOCOLS[protocol]
    cube = combine_batches(paths, p.axis_names, p.sample_dim)
    write_netcdf(cube, tmp_path / f"{protocol}.nc", overwrite=True)
    return load_results(tmp_path / f"{protocol}.nc")


def test_static_yield_points_as_stored_are_the_search(tmp_path):
    """One point with the power law, one without (n_power = 0, its one empty sample):
    the static_yield analysis gives back the values and attributes of
    hlcreep.static_yield_point, the flags as int32 tables."""
    import xarray as xr

    from hlcreep.analysis import decode_flag
    from hlcreep.static_yield import static_yield_point
    from hlcreep.workflow.analyses import static_yield

    plan = _plan_of({"figX_power_law": {"sweeps": [
        {"protocol": "static_yield", "alpha": [0.3], "s_d": [0.3], "n_power": 4},
        {"protocol": "static_yield", "alpha": [0.4], "s_d": [0.26], "n_power": 0}]}},
        static_yield={"tol": 2e-3})
    out = static_yield(_cube(tmp_path, plan, "static_yield"))
    direct = xr.combine_by_coords(
        [static_yield_point(0.3, 0.3, tol=2e-3, n_power=4),
         static_yield_point(0.4, 0.26, tol=2e-3, n_power=0)], combine_attrs="drop_conflicts",
        join="outer", compat="no_conflicts")
    for name in direct.data_vars:
        a, b = direct[name], out[name].transpose(*direct[name].dims)
        if "flag_meanings" in a.attrs:
            got = decode_flag(b).values
            want = decode_flag(a.fillna(-1).astype(int)).values
            ran = np.isfinite(a.values) if a.dtype.kind == "f" else np.ones(a.shape, bool)
            np.testing.assert_array_equal(got[ran], want[ran], err_msg=name)
            assert b.dtype == np.int32 and "no_data" in b.attrs["flag_meanings"], name
            continue
        if a.attrs.get("units") == "s":  # wall-clock time of the search: not reproducible
            assert np.isfinite(b.values).sum() == np.isfinite(a.values).sum(), name
            continue
        np.testing.assert_array_equal(b.values, a.values, err_msg=name)
        # the store writes a model unit as units = "1" with the scale in units_scale (CF)
        assert b.attrs.get("units_scale", b.attrs.get("units")) == a.attrs.get("units"), name
        for key in ("long_name", "description"):
            if key in a.attrs:
                assert b.attrs.get(key) == a.attrs[key], (name, key)
    assert float(out["n_power"].sel(alpha=0.4, s_d=0.26)) == 0
    assert np.isnan(out["beta_s_direct"].sel(alpha=0.4, s_d=0.26))  # no power law there
    assert out["k"].dtype == np.int32


def _direct_runs(plan, protocol):
    """The runs of a plan's history points, made by hlcreep.analysis.histories itself."""
    import json

    from hlcreep.analysis import histories as H
    from hlcreep.workflow.protocols import PROTOCOLS

    p = PROTOCOLS[protocol]
    runs = []
    for coords, opts in plan.points[protocol].items():
        point = dict(zip(p.axis_names, coords))
        kwargs = {H.PRESETS[protocol].get(a, a): v for a, v in point.items()}
        kwargs.update({k: v for k, v in opts.items() if v is not None})
        ds = H.run_point(protocol, kwargs)
        ds.attrs["sweep_coords"] = json.dumps(point, sort_keys=True)
        runs.append(ds)
    return runs


HISTORY_SCENES = {
    "figX_aging": ("aged_creep", {"alpha": [0.3], "sigma_ext": [0.42], "t_w": [1.0, 100.0]}),
    "figX_recovery": ("recovery", {"alpha": [0.3], "sigma_ext": [0.27, 0.47], "t_load": [10.0]}),
    "figX_relaxation": ("relaxation", {"alpha": [0.3, 0.6], "strain": [0.2, 2.0]}),
    "figX_laos": ("oscillatory", {"alpha": [0.3], "gamma0": [0.1, 1.0]}),
}


@pytest.mark.parametrize("scene", sorted(HISTORY_SCENES))
def test_history_analyses_from_the_cube_equal_those_of_the_runs(scene, tmp_path):
    """The store keeps what hlcreep.analysis.histories reads of a run (stage, series,
    per-cycle moduli, the mesh, the stages' times as JSON): rebuilt from the cube, the
    runs give the analysis of the runs themselves, to the last bit."""
    from hlcreep.analysis import histories as H
    from hlcreep.workflow.analyses import ANALYSES

    protocol, axes = HISTORY_SCENES[scene]
    plan = _plan_of({scene: {"sweeps": [{"protocol": protocol, **axes}]}})
    cube = _cube(tmp_path, plan, protocol)
    got = ANALYSES[scene].run(**{protocol: cube})
    want = H.ANALYSES[scene](_direct_runs(plan, protocol))
    assert set(want.data_vars) <= set(got.data_vars)
    for name in want.data_vars:
        a, b = want[name], got[name].transpose(*want[name].dims)
        if a.dtype.kind in "OUS":
            np.testing.assert_array_equal(a.values.astype(str), b.values.astype(str))
        else:
            np.testing.assert_array_equal(b.values, a.values, err_msg=name)
    for flag in [v for v in got.data_vars if "flag_meanings" in got[v].attrs]:
        assert "no_data" in got[flag].attrs["flag_meanings"].split(), flag


def test_a_history_analysis_takes_one_value_of_its_other_axes(tmp_path):
    from hlcreep.workflow.analyses import runs_from_cube

    plan = _plan_of({"figX_recovery": {"sweeps": [
        {"protocol": "recovery", "alpha": [0.3, 0.4], "sigma_ext": [0.47], "t_load": [1.0]}]}})
    cube = _cube(tmp_path, plan, "recovery")
    with pytest.raises(ValueError, match=r"one value of \['alpha'\]"):
        runs_from_cube(cube, "recovery")
