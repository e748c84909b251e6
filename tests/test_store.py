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
    assert ds.sizes["t"] == 301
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
