"""The pipeline's logic without Snakemake: config schema and validation, sweep
expansion and naming, option merging, batching, the tables, code versions, locks."""

from __future__ import annotations

import copy
import multiprocessing as mp
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from hlcreep.workflow import config as wconfig
from hlcreep.workflow import protocols as wprot
from hlcreep.workflow import sweeps, versions
from hlcreep.workflow.analyses import ANALYSES
from hlcreep.workflow.scenes import SCENES

ROOT = Path(__file__).resolve().parents[1]
TEST_CONFIG = ROOT / "config" / "test.yaml"
PAPER_CONFIG = ROOT / "config" / "config.yaml"


def _cfg(path=TEST_CONFIG):
    return yaml.safe_load(path.read_text())


def _plan(cfg):
    return sweeps.plan(wconfig.load(cfg))


def _error(cfg):
    with pytest.raises(wconfig.ConfigError) as exc:
        _plan(cfg)
    return exc.value


# ------------------------------------------------------------------ config and schema

def test_config_accepts_yaml_1_1_exponents():
    cfg = _cfg()
    cfg["defaults"]["creep"]["rtol"] = "1e-5"     # what PyYAML makes of `rtol: 1e-5`
    cfg["defaults"]["creep"]["t_end"] = "1.0e4"
    out = wconfig.load(cfg)
    assert out["defaults"]["creep"]["rtol"] == 1e-5
    assert out["defaults"]["creep"]["t_end"] == 1e4
    assert yaml.safe_load("rtol: 1e-5")["rtol"] == "1e-5"  # the trap this handles


def test_config_accepts_command_line_strings():
    """snakemake --config 'runs={batch_size: 8, reuse: false}' gives strings."""
    cfg = _cfg()
    cfg["runs"] = {"batch_size": "8", "reuse": "false", "dtype": "float64"}
    out = wconfig.load(cfg)["runs"]
    assert out == {"batch_size": 8, "reuse": False, "dtype": "float64"}


@pytest.mark.parametrize("mutate, key", [
    (lambda c: c["analysis"].update(bogus=1), "analysis"),
    (lambda c: c["scenes"]["fig1a"]["sweeps"][0].update(s_d=[-0.3]), "scenes.fig1a.sweeps[0].s_d[0]"),
    (lambda c: c["scenes"]["fig1a"]["sweeps"][0].update(s_d={"start": -0.1, "stop": 0.3, "step": 0.1}),
     "scenes.fig1a.sweeps[0].s_d.start"),
    (lambda c: c["scenes"]["fig1a"]["sweeps"][0].update(alpha={"start": 0.3, "stop": 0.6, "step": 0.1}),
     "scenes.fig1a.sweeps[0].alpha.stop"),
    (lambda c: c["scenes"]["fig1a"]["sweeps"][0].update(dsigma={"start": 0.1, "stop": 5, "step": 0.1}),
     "scenes.fig1a.sweeps[0].dsigma.stop"),
    (lambda c: c["scenes"]["fig1a"]["sweeps"][0].update(alpha=[]), "scenes.fig1a.sweeps[0].alpha"),
    (lambda c: c["scenes"]["fig1a"].update(sweeps=[]), "scenes.fig1a.sweeps"),
    (lambda c: c["defaults"]["first_activation"].update(scheme="paper"),
     "defaults.first_activation.scheme"),
    (lambda c: c["scenes"]["fig2b"]["sweeps"][0].update(scheme="paper"),
     "scenes.fig2b.sweeps[0].scheme"),
    (lambda c: c["defaults"]["startup"].update(ppd=50), "defaults.startup"),
    (lambda c: c["scenes"].update(figZ={"sweeps": c["scenes"]["fig1a"]["sweeps"]}), "scenes"),
    (lambda c: c["scenes"]["figS2b"]["sweeps"][0].update(dsigma=[0.2]),
     "scenes.figS2b.sweeps[0]"),
    (lambda c: c["scenes"]["figS2b"]["sweeps"][0].pop("gdot"), "scenes.figS2b.sweeps[0]"),
    (lambda c: c["scenes"]["fig1a"]["sweeps"][0].update(protocol="startup"),
     "scenes.fig1a.sweeps[0].protocol"),
])
def test_schema_refuses_naming_the_key(mutate, key):
    cfg = _cfg()
    mutate(cfg)
    err = _error(cfg)
    assert err.key == key, (err.key, err.message)
    assert str(err).startswith(f"Invalid config at key '{key}'")


def test_the_schema_file_is_the_generated_schema():
    text = (ROOT / "workflow" / "schemas" / "config.schema.yaml").read_text()
    assert text == wconfig.schema_yaml(), "regenerate: python -m hlcreep.workflow.config"


def test_schema_is_derived_from_the_tables():
    s = wconfig.schema()
    assert set(s["properties"]["scenes"]["properties"]) == set(SCENES)
    assert set(s["properties"]["defaults"]["properties"]) == set(wprot.PROTOCOLS)
    for name, scene in SCENES.items():
        sweep = s["properties"]["scenes"]["properties"][name]["properties"]["sweeps"]["items"]
        assert sweep["properties"]["protocol"]["enum"] == list(scene.protocols)
    for p in wprot.PROTOCOLS.values():
        schemes = s["properties"]["defaults"]["properties"][p.name]["properties"].get("scheme")
        if schemes is not None:
            assert schemes["enum"] == list(p.schemes)


def test_both_configs_are_valid_and_every_scene_has_a_caption():
    for path in (TEST_CONFIG, PAPER_CONFIG):
        plan = _plan(_cfg(path))
        assert plan.scenes
    for s in SCENES.values():
        assert len(s.caption) > 40 and s.caption.startswith("**"), s.name
        assert callable(s.plot_function()), s.name
        for product in s.inputs.values():
            kind, name = product.split(":")
            assert name in (wprot.PROTOCOLS if kind == "cube" else ANALYSES), product


def test_plotting_registry_is_derived_from_the_scene_table():
    from hlcreep import plotting

    assert set(plotting.SCENE_FUNCTIONS) == set(SCENES)
    assert plotting.SCENE_FUNCTIONS["figS1a"] == "flow"


# ------------------------------------------------------------------ expansion and naming

def test_shared_points_run_once_with_merged_options():
    cfg = _cfg()
    cfg["scenes"]["fig1a"]["sweeps"][0].update(t_end=5e3, rtol=1e-6)
    plan = _plan(cfg)
    # fig1a (0.30 x 3 dsigma) lies inside fig2a (2 s_d x 5 dsigma)
    assert plan.n_points("creep") == 10
    shared = plan.points["creep"][(0.3, 0.3, 0.2)]
    assert shared["t_end"] == 5e3 and shared["rtol"] == 1e-6
    alone = plan.points["creep"][(0.3, 0.26, 0.2)]
    assert alone["t_end"] == 1e3 and alone["rtol"] == 1e-5


def test_conflicting_equal_options_are_refused_naming_both_sweeps():
    cfg = _cfg()
    cfg["limits"] = {"paper_scheme_core_hours": 1e9}
    cfg["scenes"]["fig1a"]["sweeps"][0]["scheme"] = "paper"
    err = _error(cfg)
    assert "conflicting 'scheme'" in err.message
    assert "scenes.fig" in err.key and " and scenes.fig" in err.key


def test_values_finer_than_the_file_names_are_refused():
    cfg = _cfg()
    cfg["scenes"]["fig1a"]["sweeps"][0]["alpha"] = [0.40001]
    err = _error(cfg)
    assert err.key == "scenes.fig1a.sweeps[0].alpha[0]"
    assert "finer than the file-name resolution" in err.message
    cfg["scenes"]["fig1a"]["sweeps"][0]["alpha"] = [0.4]
    cfg["scenes"]["fig1a"]["sweeps"][0]["dsigma"] = {"start": 0.1, "stop": 0.1001, "step": 0.00005}
    assert _error(cfg).key == "scenes.fig1a.sweeps[0].dsigma"


def test_log_ranges_are_named_to_five_digits_and_cannot_collide():
    cfg = _cfg()
    plan = _plan(cfg)
    gd = sorted({k[2] for k in plan.points["startup"]})
    assert gd == [0.01, 0.031623, 0.1, 0.31623]
    cfg["scenes"]["figS2b"]["sweeps"][0]["gdot"] = {"log10_start": -2.0, "log10_stop": -1.99999,
                                                     "log10_step": 0.000001}
    err = _error(cfg)
    assert "same file name" in err.message and err.key.endswith(".gdot")


def test_range_must_contain_its_stop():
    cfg = _cfg()
    cfg["scenes"]["fig1a"]["sweeps"][0]["dsigma"] = {"start": 0.1, "stop": 0.25, "step": 0.1}
    assert "does not contain its stop" in _error(cfg).message


def test_axis_labels_round_trip():
    for axis, value, label in ((wprot.ALPHA, 0.30000000000000004, "0.3000"),
                               (wprot.DSIGMA, -0.0, "0.0000"), (wprot.DSIGMA, -0.02, "-0.0200"),
                               (wprot.GDOT, 10 ** -2.5, "3.1623e-03")):
        assert axis.label(value) == label
        import re

        assert re.fullmatch(axis.regex, label)


def test_a_scene_without_its_inputs_is_refused():
    cfg = _cfg()
    cfg["scenes"] = {"figS1a": {"sweeps": [{"protocol": "flow_curve", "alpha": [0.3]}]}}
    err = _error(cfg)
    assert err.key == "scenes.figS1a" and "creep_features" in err.message
    # creep points of another scene are not figS1a's: it reads its own points only
    cfg["scenes"]["fig1a"] = _cfg()["scenes"]["fig1a"]
    err = _error(cfg)
    assert err.key == "scenes.figS1a" and "none of its own sweeps" in err.message


def test_paper_scheme_is_costed_before_anything_runs():
    cfg = _cfg()
    cfg["defaults"]["creep"]["scheme"] = "paper"
    err = _error(cfg)  # 10 points x 1e8 steps x 12 us: ~3 core-hours at t_end = 1e3
    assert err.key == "scheme" and "core-hours" in err.message
    assert "limits.paper_scheme_core_hours" in err.message
    cfg["defaults"]["creep"]["t_end"] = 1.0
    plan = _plan(cfg)
    assert plan.warnings and "scheme 'paper'" in plan.warnings[0]


def test_options_reach_every_solver_call(monkeypatch):
    """Each option a protocol declares arrives in its solver call (ppd as per_decade,
    the axes and options of the histories as the presets' arguments)."""
    import xarray as xr

    import hlcreep.protocols as hp
    import hlcreep.static_yield as hsy
    import hlcreep.stationary as hs

    calls = {}

    def recorder(name):
        def f(*args, **kwargs):
            calls[name] = (args, kwargs)
            return xr.Dataset()
        return f

    for name in ("creep", "startup", "first_activation", "aged_creep", "recovery", "relaxation",
                 "oscillatory"):
        monkeypatch.setattr(hp, name, recorder(name))
    monkeypatch.setattr(hs, "flow_curve", recorder("flow_curve"))
    monkeypatch.setattr(hsy, "static_yield_point", recorder("static_yield"))
    special = {"ppd": 37, "n_out": 123, "t_end": 77.0, "strain_end": 2.5, "rtol": 3e-6,
               "tol": 2e-4, "mesh_scale": 0.7, "scheme": "fv", "h_min": 3e-7, "t_max": 1e5,
               "n_power": 5, "x_lo": 2e-3, "x_hi": 0.2, "gdot_pre": 0.05, "t_creep": 55.0,
               "s_d": 0.31, "t_recover": 66.0, "t_relax": 88.0, "omega": 0.25, "cycles": 3,
               "initial": {"type": "Stationary", "gdot": 0.0}}
    per_protocol = {"flow_curve": {"gdot": {"log10_start": -2.0, "log10_stop": 0.0,
                                            "log10_step": 1.0}},
                    "relaxation": {"gdot": 0.02}}
    # the preset argument each option (and axis) arrives as, where it is not its own name
    renamed = {"ppd": "per_decade"}
    positional = {  # protocol -> the arguments the preset takes by position
        "recovery": ("alpha", "s_d", "sigma_ext", "t_load", "t_recover"),
        "relaxation": ("alpha", "s_d", "gdot", "strain", "t_relax"),
        "aged_creep": ("alpha", "sigma_ext"), "oscillatory": ("alpha", "initial"),
        "static_yield": ("alpha", "s_d"),
    }
    for p in wprot.PROTOCOLS.values():
        opts = {k: per_protocol.get(p.name, {}).get(k, special.get(k)) for k in p.option_names}
        point = {a: 0.3 if a != "gdot" else 0.01 for a in p.axis_names}
        p.solve(point, opts)
        args, kwargs = calls[p.name]
        given = dict(zip(positional.get(p.name, ()), args))
        for k in p.option_names:
            if k == "scheme" and p.name == "first_activation":
                continue  # fv only: the schema refuses anything else
            if k == "gdot" and p.name == "flow_curve":
                np.testing.assert_allclose(args[1], [0.01, 0.1, 1.0])
            elif k == "initial":
                assert type(given["initial"]).__name__ == "Stationary", p.name
            else:
                got = given[k] if k in given else kwargs[renamed.get(k, k)]
                assert got == opts[k], (p.name, k)
        for a in p.axis_names:
            if p.name in positional or p.name in ("aged_creep", "oscillatory"):
                got = given.get(a, kwargs.get(a))
                assert got == point[a], (p.name, a)


def test_history_protocols_are_the_sweeps_of_the_history_module():
    """The default config's history scenes, their options and the table's defaults are
    the sweeps of hlcreep.analysis.histories (whose measured numbers docs/histories.md
    quotes), and each protocol's solve function is its preset with those arguments."""
    from hlcreep.analysis import histories as H

    plan = _plan(_cfg(PAPER_CONFIG))
    protocol_of = {"figX_aging": "aged_creep", "figX_recovery": "recovery",
                   "figX_relaxation": "relaxation", "figX_laos": "oscillatory"}
    for scene, protocol in protocol_of.items():
        spec = H.SWEEPS[scene]()
        want = {}
        for prot, kwargs, coords in H.sweep_points(spec):
            assert prot == protocol
            want[tuple(coords[a] for a in wprot.PROTOCOLS[protocol].axis_names)] = kwargs
        assert set(plan.points[protocol]) == set(want), scene
        for coords, kwargs in want.items():
            opts = plan.points[protocol][coords]
            p = wprot.PROTOCOLS[protocol]
            for k in p.option_names:
                if k == "initial":
                    assert opts[k] == {"center": 0.0, **kwargs[k]} or opts[k] == kwargs[k], k
                else:
                    assert opts[k] == kwargs[k], (scene, k, opts[k], kwargs[k])


# ------------------------------------------------------------------ batching

def test_batches_are_rows_split_by_scene_group_and_at_the_batch_size():
    cfg = _cfg()
    plan = _plan(cfg)
    g_all = sweeps.scene_group(["fig1a", "fig2a", "fig2d", "figS1a"])
    g_fit = sweeps.scene_group(["fig2a", "fig2d"])
    # row s_d 0.30: dsigma 0.20-0.28 are fig1a's and figS1a's too, 0.12 and 0.16 are not
    assert sorted(plan.batches["creep"]) == sorted(
        ["alpha0.3000/s_d0.2600", f"alpha0.3000/s_d0.3000_{g_all}",
         f"alpha0.3000/s_d0.3000_{g_fit}"])
    sizes = {n: len(b.points) for n, b in plan.batches["creep"].items()}
    assert sizes == {"alpha0.3000/s_d0.2600": 5, f"alpha0.3000/s_d0.3000_{g_all}": 3,
                     f"alpha0.3000/s_d0.3000_{g_fit}": 2}
    assert list(plan.batches["flow_curve"]) == ["all"]
    cfg["runs"]["batch_size"] = 2
    plan = _plan(cfg)
    names = sorted(plan.batches["creep"])
    assert names[:3] == ["alpha0.3000/s_d0.2600_part000", "alpha0.3000/s_d0.2600_part001",
                         "alpha0.3000/s_d0.2600_part002"]
    assert f"alpha0.3000/s_d0.3000_{g_all}_part001" in names
    assert sum(len(b.points) for b in plan.batches["creep"].values()) == 10
    import re

    rx = wprot.PROTOCOLS["creep"].batch_regex()
    assert all(re.fullmatch(rx, n) for n in names)
    for b in plan.batches["creep"].values():
        assert plan.batch_of_path(b.path) is b


@pytest.mark.parametrize("path", [TEST_CONFIG, PAPER_CONFIG], ids=["test", "paper"])
def test_every_point_is_in_one_batch_of_the_scenes_that_use_it(path):
    plan = _plan(_cfg(path))
    cfg = wconfig.load(_cfg(path))
    for protocol, table in plan.points.items():
        seen = [c for b in plan.batches[protocol].values() for c, _ in b.points]
        assert sorted(seen) == sorted(table), protocol  # each point exactly once
        for b in plan.batches[protocol].values():
            for c, _ in b.points:
                users = {s for s, spec in plan.scenes.items() for sw in spec["sweeps"]
                         if sw["protocol"] == protocol
                         and all(v in sw[a] for a, v in zip(wprot.PROTOCOLS[protocol].axis_names,
                                                             c))}
                assert set(b.scenes) == users, (protocol, b.name, c)
    assert set(plan.scene_paths) == set(cfg["scenes"])


def _scene_points(plan, scene, protocol):
    """The points the cube a scene reads for ``protocol`` holds (through its analyses)."""
    def cubes(path):
        if path in plan.subsets:
            spec = plan.subset(path)
            if spec["kind"] == "cube":
                return {spec["name"]: spec["batches"]}
            out = {}
            for p in spec["inputs"].values():
                out.update(cubes(p))
            return out
        kind = "cube" if path.startswith("results/cubes/") else "analysis"
        name = Path(path).stem
        if kind == "cube":
            return {name: list(plan.batches[name])}
        out = {}
        for p in plan.analysis_inputs(name).values():
            out.update(cubes(p))
        return out

    found = {}
    for path in plan.scene_inputs(scene).values():
        found.update(cubes(path))
    names = found.get(protocol, [])
    return sorted(c for n in names for c, _ in plan.batches[protocol][n].points)


def test_a_scene_reads_products_of_its_own_points_only():
    plan = _plan(_cfg(PAPER_CONFIG))
    n_checked = 0
    for scene, spec in plan.scenes.items():
        for protocol in {sw["protocol"] for sw in spec["sweeps"]}:
            got = _scene_points(plan, scene, protocol)
            if not got:
                continue  # a sweep whose protocol the plot does not read
            want = sorted({tuple(c) for sw in spec["sweeps"] if sw["protocol"] == protocol
                           for c in _product(sw, wprot.PROTOCOLS[protocol])})
            assert got == want, (scene, protocol, len(got), len(want))
            n_checked += 1
    assert n_checked >= 20
    # fig1a: its six points, in two batches; fig2a: creep only, no start-up, no static yield
    assert len(_scene_points(plan, "fig1a", "creep")) == 6
    assert _scene_points(plan, "fig2a", "startup") == []
    assert _scene_points(plan, "fig2a", "static_yield") == []
    assert len(_scene_points(plan, "fig2a", "creep")) == 3 * 7 * 15
    # scenes with the same points share their products; the full ones are used where equal
    assert plan.scene_inputs("figS1a")["creep_features"] == \
        plan.scene_inputs("fig2a")["creep_features"]
    assert plan.scene_inputs("figX_aging")["aging"] == "results/analysis/figX_aging.nc"


def _product(sweep, protocol):
    import itertools

    return itertools.product(*(sweep[a] for a in protocol.axis_names))


def test_batch_digest_changes_with_its_points_only():
    cfg = _cfg()
    plan = _plan(cfg)
    d0 = {n: b.digest(plan.store_spec("creep")) for n, b in plan.batches["creep"].items()}
    cfg2 = copy.deepcopy(cfg)
    cfg2["scenes"]["fig2a"]["sweeps"][0]["s_d"] = [0.26, 0.30, 0.34]  # a new row
    plan2 = _plan(cfg2)
    d2 = {n: b.digest(plan2.store_spec("creep")) for n, b in plan2.batches["creep"].items()}
    assert all(d2[n] == d for n, d in d0.items())
    assert set(d2) - set(d0) == {"alpha0.3000/s_d0.3400"}
    assert plan2.batches["creep"]["alpha0.3000/s_d0.3400"].scenes == ("fig2a",)


def test_the_10k_sweep_plans_fast():
    """The pure-Python part of planning 10^4 points (Snakemake adds its DAG)."""
    cfg = _cfg()
    cfg["scenes"] = {"fig1a": {"sweeps": [{
        "protocol": "creep", "alpha": {"start": 0.1, "stop": 0.46, "step": 0.04},
        "s_d": {"start": 0.1, "stop": 0.34, "step": 0.01},
        "dsigma": {"start": 0.01, "stop": 0.40, "step": 0.01}}]}}
    t = time.perf_counter()
    plan = _plan(cfg)
    dt = time.perf_counter() - t
    assert plan.n_points("creep") == 10 * 25 * 40
    assert len(plan.batches["creep"]) == 250
    assert dt < 2.0, dt  # measured 0.1 s


# ------------------------------------------------------------------ numerics: tol or rtol

def test_a_sweep_with_tol_replaces_the_default_rtol():
    cfg = _cfg()
    cfg["scenes"] = {"fig1a": cfg["scenes"]["fig1a"]}
    cfg["scenes"]["fig1a"]["sweeps"][0]["tol"] = 1e-3  # the defaults say rtol 1e-5
    cfg.pop("fits", None)
    opts = next(iter(_plan(cfg).points["creep"].values()))
    assert opts["tol"] == 1e-3 and opts["rtol"] is None and opts["mesh_scale"] is None
    cfg["defaults"]["creep"] = {"t_end": 1e3, "tol": 1e-2}  # and the other way round
    cfg["scenes"]["fig1a"]["sweeps"][0].pop("tol")
    cfg["scenes"]["fig1a"]["sweeps"][0]["rtol"] = 1e-6
    opts = next(iter(_plan(cfg).points["creep"].values()))
    assert opts["rtol"] == 1e-6 and opts["tol"] is None


def test_a_point_is_asked_for_one_numerics():
    cfg = _cfg()
    cfg["scenes"]["fig1a"]["sweeps"][0].update(tol=1e-3, rtol=1e-5)
    err = _error(cfg)
    assert err.key == "scenes.fig1a.sweeps[0]" and "give tol or the expert" in err.message
    cfg = _cfg()
    cfg["defaults"]["creep"]["tol"] = 1e-3  # beside its rtol
    assert _error(cfg).key == "defaults.creep"
    cfg = _cfg()
    cfg["scenes"]["fig1a"]["sweeps"][0]["tol"] = 1e-3  # fig2a shares its points at rtol
    err = _error(cfg)
    assert "asked for with tol by one" in err.message and " and scenes.fig" in err.key
    cfg = _cfg()
    cfg["limits"] = {"paper_scheme_core_hours": 1e9}
    cfg["defaults"]["creep"] = {"t_end": 1.0, "tol": 1e-3}
    cfg["scenes"] = {"fig1a": cfg["scenes"]["fig1a"]}
    cfg["scenes"]["fig1a"]["sweeps"][0]["scheme"] = "paper"
    assert "takes no tol" in _error(cfg).message


def test_tol_reaches_the_solver_and_the_runs_meet_it():
    """A creep point at tol runs under global error control (tol_met, its estimate
    below tol); at rtol it is the expert mode (no tol_met)."""
    from hlcreep.workflow.batches import solve_record

    cfg = _cfg()
    cfg["scenes"] = {"fig1a": {"sweeps": [{"protocol": "creep", "alpha": [0.3], "s_d": [0.3],
                                           "dsigma": [0.3], "tol": 1e-3, "t_end": 100.0}]}}
    cfg.pop("fits", None)
    plan = _plan(cfg)
    (coords, opts), = plan.points["creep"].items()
    rec = solve_record("creep", coords, opts, plan.store_spec("creep"), "k")
    assert rec["attrs"]["tol"] == 1e-3 and rec["attrs"]["tol_met"] == 1
    assert rec["attrs"]["err_est_total"] <= 1e-3


# ------------------------------------------------------------------ one point per batch, fits

def test_static_yield_points_are_one_job_each():
    plan = _plan(_cfg())
    names = sorted(plan.batches["static_yield"])
    assert names == ["alpha0.3000/s_d0.2600", "alpha0.3000/s_d0.3000"]
    import re

    rx = wprot.PROTOCOLS["static_yield"].batch_regex()
    assert all(re.fullmatch(rx, n) for n in names) and not re.fullmatch(rx, "alpha0.3000")
    # shared between fig2d (search alone) and figX_power_law: the larger n_power
    assert plan.points["static_yield"][(0.3, 0.3)]["n_power"] == 4
    assert plan.points["static_yield"][(0.3, 0.26)]["n_power"] == 0
    spec = plan.store_spec("static_yield")
    assert spec["required"] == [] and "sigma_y_s" in spec["scalars"]
    assert "scalars" not in plan.store_spec("creep")  # the creep point keys are unchanged
    assert plan.analysis_inputs("fits").keys() == {"creep_features", "startup_features",
                                                   "static_yield"}


def test_fits_need_creep_or_startup_features_not_the_static_yield_alone():
    cfg = _cfg()
    cfg["scenes"] = {"figX_power_law": cfg["scenes"]["figX_power_law"]}
    plan = _plan(cfg)
    assert plan.available("analysis:static_yield") and not plan.available("analysis:fits")
    assert "results/figures/figX_power_law.pdf" in plan.products()
    assert "fits" not in plan.scene_inputs("figX_power_law")


@pytest.mark.parametrize("mutate, key", [
    (lambda f: f.update(bogus=1), "fits.sample_creep"),
    (lambda f: f.update(kind="relaxation"), "fits.sample_creep.kind"),
    (lambda f: f.pop("data"), "fits.sample_creep"),
    (lambda f: f.update(free=["alpha", "beta"]), "fits.sample_creep.free[1]"),
])
def test_fit_scenes_are_checked(mutate, key):
    cfg = _cfg()
    mutate(cfg["fits"]["sample_creep"])
    assert _error(cfg).key == key


def test_fit_scenes_are_products():
    plan = _plan(_cfg())
    assert {"results/fits/sample_creep.nc", "results/fits/sample_creep.png"} <= set(
        plan.products())
    from hlcreep.fitting.scene import KEYS

    fit_keys = wconfig.schema()["properties"]["fits"]["additionalProperties"]["properties"]
    assert set(fit_keys) == set(KEYS)


# ------------------------------------------------------------------ a new protocol

def test_a_new_protocol_is_one_table_entry_and_one_solve_function(monkeypatch, tmp_path):
    """A toy relaxation protocol with a fourth axis: schema, plan, batches, store and cube
    follow from its entry alone."""
    import xarray as xr

    from hlcreep.cubes import combine_batches
    from hlcreep.workflow import scenes as wscenes
    from hlcreep.workflow.batches import check_batch, run_batch

    def solve(point, opts):
        t = np.geomspace(0.1, opts["t_relax"], 30)
        sigma = point["strain"] * np.exp(-point["alpha"] * t) + point["s_d"] * point["gdot"]
        return xr.Dataset({"sigma": ("t", sigma, {"units": "sigma_c", "long_name": "stress"})},
                          coords={"t": t}, attrs={"stop_reason": "t_end", "wall_time": 1e-3})

    relax = wprot.Protocol(
        "toy_relaxation", axes=(wprot.ALPHA_ANY, wprot.S_D, wprot.GDOT, wprot.STRAIN),
        options=(wprot.RTOL, wprot.Option("t_relax", wprot.POSITIVE, "max")),
        defaults={"rtol": 1e-5, "t_relax": 10.0}, solve=solve, modules=("hlcreep.stationary",),
        sample_dim="t", store=("sigma",))
    monkeypatch.setitem(wprot.PROTOCOLS, "toy_relaxation", relax)
    monkeypatch.setitem(wscenes.SCENES, "figX_toy", wscenes.Scene(
        "figX_toy", ("toy_relaxation",), {"toy_relaxation": "cube:toy_relaxation"},
        "hlcreep.plotting.creep_curves:plot_fig1a", "**Relaxation.** A toy scene for the test."))
    cfg = _cfg()
    cfg["scenes"] = {"figX_toy": {"sweeps": [{
        "protocol": "toy_relaxation", "alpha": [0.3, 0.6], "s_d": [0.26], "gdot": [0.1],
        "strain": [0.1, 0.5, 1.0], "t_relax": 20.0}]}}
    cfg.pop("fits", None)
    sch = wconfig.schema()
    assert "sweep_toy_relaxation" in sch["$defs"]
    assert "toy_relaxation" in sch["properties"]["defaults"]["properties"]
    plan = _plan(cfg)
    assert sorted(plan.batches["toy_relaxation"]) == [
        "alpha0.3000/s_d0.2600_gdot1.0000e-01", "alpha0.6000/s_d0.2600_gdot1.0000e-01"]
    paths = []
    for b in plan.batches["toy_relaxation"].values():
        out = tmp_path / b.path
        run_batch(plan, "toy_relaxation", b.name, out, version="v1")
        assert check_batch(out, plan, b, "v1") is None
        paths.append(out)
    cube = combine_batches(paths, relax.axis_names, "t")
    assert cube["sigma"].dims == ("alpha", "s_d", "gdot", "strain", "t")
    assert int(cube["was_run"].sum()) == 6
    bad = copy.deepcopy(cfg)
    bad["scenes"]["figX_toy"]["sweeps"][0]["strain"] = [-1.0]
    assert _error(bad).key == "scenes.figX_toy.sweeps[0].strain[0]"


# ------------------------------------------------------------------ code versions

def _package_copy(tmp_path):
    dst = tmp_path / "hlcreep"
    shutil.copytree(ROOT / "hlcreep", dst, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _run_hash(root):
    return versions._hash_files(versions.closure(
        ("hlcreep.protocols", "hlcreep.stationary"), versions.RUN_EXCLUDE, root=root))


def _a_kernel_module(root):
    """A module of hlcreep.kernels in the run closure (whatever the kernels are called)."""
    files = versions.closure(("hlcreep.protocols", "hlcreep.stationary"), versions.RUN_EXCLUDE,
                             root=root)
    name = next(n for n in sorted(files) if n.startswith("hlcreep.kernels.")
                and '"""' in files[n].read_text())
    return files[name]


def test_run_version_ignores_docstrings_and_comments_but_not_code(tmp_path):
    root = _package_copy(tmp_path)
    before = _run_hash(root)
    fv = _a_kernel_module(root)
    src = fv.read_text()
    fv.write_text(src.replace('"""', '"""Edited docstring. ', 1) + "\n# a new comment\n\n\n")
    grid = root / "hlcreep" / "grid.py"
    grid.write_text(grid.read_text().replace("\n", "\n# reformatted\n", 3))
    assert _run_hash(root) == before
    solver = root / "hlcreep" / "solver.py"
    text = solver.read_text()
    assert "_H_FAR = 0.5" in text
    solver.write_text(text.replace("_H_FAR = 0.5", "_H_FAR = 0.6"))
    assert _run_hash(root) != before


def test_run_closure_follows_imports_and_leaves_out_metadata():
    files = versions.closure(("hlcreep.protocols", "hlcreep.stationary"), versions.RUN_EXCLUDE)
    for needed in ("hlcreep.solver", "hlcreep.runner", "hlcreep.grid", "hlcreep.initial",
                   "hlcreep.model", "hlcreep.stationary", "hlcreep.kernels.stationary"):
        assert needed in files, needed
    kernels = {Path(p).stem for p in (ROOT / "hlcreep" / "kernels").glob("*.py")} - {"__init__"}
    assert sum(f"hlcreep.kernels.{k}" in files for k in kernels) >= 3, sorted(files)
    for other in ("hlcreep.results", "hlcreep.plotting", "hlcreep.cli",
                  "hlcreep.workflow.sweeps", "hlcreep.analysis.histories"):
        assert other not in files, other
    # the static-yield search: its module, the analysis it classifies runs with, the solver
    sy = versions.closure(wprot.PROTOCOLS["static_yield"].modules, versions.RUN_EXCLUDE)
    for needed in ("hlcreep.static_yield", "hlcreep.analysis.creep_features",
                   "hlcreep.analysis.power_law", "hlcreep.solver", "hlcreep.runner"):
        assert needed in sy, needed
    # the history presets and their initial states
    hist = versions.closure(wprot.PROTOCOLS["oscillatory"].modules, versions.RUN_EXCLUDE)
    for needed in ("hlcreep.protocols", "hlcreep.initial", "hlcreep.analysis.oscillation",
                   "hlcreep.program", "hlcreep.runner"):
        assert needed in hist, needed


def test_figure_and_analysis_versions_cover_their_modules():
    """A figure's version covers the module of its plot function (named as a string in
    the scene table, reached by no import); the analyses cover the history analyses
    (imported inside functions) and the fit scene its fitting modules."""
    stage = versions.closure(("hlcreep.workflow.figures", "hlcreep.plotting",
                              "hlcreep.plotting.histories"), ("hlcreep._version",))
    assert "hlcreep.plotting.histories" in stage
    v = versions.versions()
    assert {f"figure:{s}" for s in SCENES} <= set(v)
    assert {f"analysis:{a}" for a in ANALYSES} <= set(v) and "fit" in v
    assert v["figure:fig2a"] == v["figure:fig2c"]  # one module, fluidisation
    assert v["figure:fig2a"] != v["figure:figX_aging"]
    analysis = versions.closure(("hlcreep.workflow.analyses", "hlcreep.analysis"),
                                ("hlcreep._version",))
    for needed in ("hlcreep.analysis.histories", "hlcreep.static_yield", "hlcreep.protocols"):
        assert needed in analysis, needed
    fit = versions.closure(("hlcreep.fitting.scene",), ("hlcreep._version",))
    assert "hlcreep.fitting.api" in fit and "hlcreep.plotting.fit" in fit


def test_versions_cover_every_stage_and_the_env_override(monkeypatch):
    v = versions.versions()
    assert ({f"run:{p}" for p in wprot.PROTOCOLS} | {"cube", "fit"}
            | {f"analysis:{a}" for a in ANALYSES} | {f"figure:{s}" for s in SCENES}) == set(v)
    versions.run_version.cache_clear()
    monkeypatch.setenv("HLCREEP_SOLVER_VERSION", "forced")
    try:
        assert versions.run_version(("hlcreep.protocols",)) == "forced"
    finally:
        versions.run_version.cache_clear()


# ------------------------------------------------------------------ locks

def _hold(path, started, seconds):
    from hlcreep.workflow.locks import output_lock

    with output_lock(path):
        started.set()
        time.sleep(seconds)


def test_output_lock_excludes_other_processes_and_dies_with_its_holder(tmp_path):
    from hlcreep.workflow.locks import is_locked, output_lock

    target = tmp_path / "cube.nc"
    ctx = mp.get_context("fork")
    started = ctx.Event()
    holder = ctx.Process(target=_hold, args=(target, started, 30.0))
    holder.start()
    assert started.wait(10)
    assert is_locked(target)
    with pytest.raises(TimeoutError):
        with output_lock(target, timeout=0.3):
            pass
    holder.kill()  # SIGKILL: the kernel releases the lock
    holder.join()
    with output_lock(target, timeout=5):
        assert True
    assert not is_locked(target)


def test_a_batch_may_reuse_the_points_of_every_file_of_its_row(tmp_path):
    from hlcreep.workflow.batches import reuse_candidates

    row = tmp_path / "alpha0.3000"
    row.mkdir()
    names = ["s_d0.3000.nc", "s_d0.3000_gabcdef.nc", "s_d0.3000_gabcdef_part001.nc",
             "s_d0.3000_g123456.nc", "s_d0.30001.nc", "s_d0.3000_gabcdef.log",
             ".s_d0.3000.nc.tmp", "s_d0.2600.nc"]
    for n in names:
        (row / n).write_text("")
    got = [p.name for p in reuse_candidates(row / "s_d0.3000_g123456.nc")]
    # its own previous file first, then the other groups and parts of the same row
    assert got == ["s_d0.3000_g123456.nc", "s_d0.3000.nc", "s_d0.3000_gabcdef.nc",
                   "s_d0.3000_gabcdef_part001.nc"]
    assert [p.name for p in reuse_candidates(row / "s_d0.2600_g000000.nc")] == ["s_d0.2600.nc"]
    assert reuse_candidates(tmp_path / "none" / "all.nc") == []
