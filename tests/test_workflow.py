"""The Snakemake pipeline on config/test.yaml: end to end, CF compliance, reruns of
what changed only, a bad store file, kill safety, concurrent invocations, the
dask.distributed run stage, lint and formatting, the SLURM profile, bad configs.

Each workflow runs in a temporary working directory with ``--directory`` (the
Snakefile, rules and hlcreep package stay in the checkout). Runs share the numba
cache of the checkout, so only the first one pays the compilation.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from hlcreep.workflow import config as wconfig
from hlcreep.workflow import sweeps

ROOT = Path(__file__).resolve().parents[1]
SNAKEFILE = ROOT / "Snakefile"
TEST_CONFIG = ROOT / "config" / "test.yaml"
PROFILE = ROOT / "workflow" / "profiles" / "default"
SNAKEMAKE = [str(Path(sys.executable).with_name("snakemake"))]


def _cmd(workdir, *args, configfile=TEST_CONFIG):
    cmd = [*SNAKEMAKE, "-s", str(SNAKEFILE), "--directory", str(workdir),
           "--workflow-profile", str(PROFILE)]
    if configfile is not None:
        cmd += ["--configfile", str(configfile)]
    return cmd + list(args)


def snakemake(workdir, *args, configfile=TEST_CONFIG, check=True, timeout=600, env=None):
    env = dict(os.environ if env is None else env)
    env.setdefault("NUMBA_NUM_THREADS", "1")
    res = subprocess.run(_cmd(workdir, *args, configfile=configfile), capture_output=True,
                         text=True, timeout=timeout, env=env)
    if check and res.returncode != 0:
        raise AssertionError(f"snakemake {' '.join(args)} failed ({res.returncode}):\n"
                             f"{res.stdout[-4000:]}\n{res.stderr[-6000:]}")
    return res


def _job_counts(res):
    counts = {}
    for ln in (res.stdout + res.stderr).splitlines():
        parts = ln.split()
        if len(parts) == 2 and parts[1].isdigit():
            counts[parts[0]] = int(parts[1])
    return counts


def _config(tmp_path, mutate, name="config.yaml"):
    cfg = yaml.safe_load(TEST_CONFIG.read_text())
    mutate(cfg)
    path = tmp_path / name
    path.write_text(yaml.safe_dump(cfg))
    return path


def _copy_workdir(src, dst):
    shutil.copytree(src, dst, symlinks=True, dirs_exist_ok=True)
    return dst


def _scenes():
    return sorted(yaml.safe_load(TEST_CONFIG.read_text())["scenes"])


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """config/test.yaml run end to end with -j2 in a fresh directory."""
    wd = tmp_path_factory.mktemp("e2e")
    t0 = time.perf_counter()
    res = snakemake(wd, "-j2")
    wd.joinpath("wall_time.txt").write_text(f"{time.perf_counter() - t0:.1f}\n")
    return wd, res


def _load(path):
    from hlcreep.results import load_results

    return load_results(path)


# ------------------------------------------------------------------ end to end


@pytest.mark.slow
def test_cubes_dims_units_provenance(done):
    wd, _ = done
    expect = {
        "creep": ("alpha", "s_d", "dsigma", "t"),
        "startup": ("alpha", "s_d", "gdot", "gamma"),
        "first_activation": ("alpha", "s_d", "dsigma", "t"),
        "flow_curve": ("alpha", "gdot"),
    }
    for name, dims in expect.items():
        ds = _load(wd / "results" / "cubes" / f"{name}.nc")
        assert set(ds.dims) == set(dims), (name, ds.dims)
        for d in dims:
            assert "units" in ds[d].attrs and "long_name" in ds[d].attrs, (name, d)
            assert np.all(np.diff(ds[d].values) > 0), (name, d)
        for v in ds.data_vars:
            assert "long_name" in ds[v].attrs, (name, v)
        for key in ("hlcreep_version", "git_commit", "config_hash", "version_cube", "history"):
            assert key in ds.attrs and str(ds.attrs[key]), (name, key)
        assert ds.attrs["Conventions"] == "CF-1.8"
        assert ds["was_run"].dtype == bool
        assert int(ds.attrs["n_runs"]) == int(ds["was_run"].sum())
    creep = _load(wd / "results" / "cubes" / "creep.nc")
    assert {"gdot", "gamma", "Gamma", "dlngdot_dlnt", "gdot_companion"} <= set(creep.data_vars)
    # the observables located on the solver's steps (run attributes) reach the cube, per run
    from hlcreep.analysis.creep_features import STEP_ESTIMATED, STEP_LOCATED

    names = [f"{k}_steps" for k in STEP_LOCATED] + [f"{k}_steps_companion" for k in STEP_ESTIMATED]
    assert set(names) <= set(creep.data_vars)
    assert creep["tau_f_steps"].dims == ("alpha", "s_d", "dsigma")
    assert creep["tau_f_steps"].attrs["units"] == "1"  # model units: units_scale "tau"
    assert np.isfinite(creep["tau_f_steps"].values).sum() >= 4
    assert creep["gdot"].dtype == np.float32  # the store's precision
    assert creep["gdot"].attrs["units"] == "1" and creep["gdot"].attrs["units_scale"] == "1/tau"
    # the invariants stay checkable: mass and mean stress over each run
    run = creep.sel(alpha=0.3, s_d=0.30, dsigma=0.20, method="nearest", tolerance=1e-9)
    assert abs(float(run["mass_max"]) - 1) < 1e-9 and abs(float(run["mass_min"]) - 1) < 1e-9
    assert float(run["sigma_max"]) - float(run["sigma_min"]) < 1e-9
    assert np.isfinite(run.gdot).any()
    import xarray as xr

    with pytest.raises(KeyError):
        creep.gdot.sel(alpha=0.33, method="nearest", tolerance=1e-9)
    assert set(np.unique(creep["stop_reason"].values)) <= {"t_end", "steady", "arrested", ""}
    with xr.open_dataset(wd / "results" / "cubes" / "creep.nc", chunks={}) as lazy:
        assert lazy["gdot"].chunks is not None


@pytest.mark.slow
def test_analysis_products_keep_attributes_and_integer_flags(done):
    wd, _ = done
    feat = _load(wd / "results" / "analysis" / "creep_features.nc")
    assert {"tau_f", "tau_m", "mu", "outcome", "was_run"} <= set(feat.data_vars)
    assert set(feat["tau_f"].dims) == {"alpha", "s_d", "dsigma"}
    fits = _load(wd / "results" / "analysis" / "fits.nc")
    for v in ("beta", "beta_s", "sigma_y_s", "sigma_o_s", "sigma_y"):
        assert v in fits, v
    assert set(fits["beta"].dims) == {"alpha", "s_d"}
    assert np.isfinite(fits["beta"].values).any()
    for ds in (feat, fits, _load(wd / "results" / "analysis" / "startup_features.nc")):
        for name, var in ds.data_vars.items():
            assert "long_name" in var.attrs, name
            if "flag_meanings" in var.attrs:
                assert var.dtype == np.int32, name
                assert var.attrs["flag_values"].dtype == np.int32, name
                assert "no_data" in var.attrs["flag_meanings"].split(), name
                assert len(var.attrs["flag_meanings"].split()) == len(var.attrs["flag_values"])
            elif var.dtype.kind == "f" and name != "was_run":
                assert "units" in var.attrs, name
    from hlcreep.analysis import decode_flag

    reasons = set(decode_flag(fits["beta_reason"]).values.ravel())
    assert reasons <= set(fits["beta_reason"].attrs["flag_meanings"].split())
    # points of the outer grid that were never run are no_data, not a float NaN
    unrun = ~feat["was_run"].values
    if unrun.any():
        codes = feat["outcome"].values[unrun]
        assert set(codes) == {feat["outcome"].attrs["flag_meanings"].split().index("no_data")}


@pytest.mark.slow
def test_figures_are_valid(done):
    wd, _ = done
    for scene in _scenes():
        pdf = wd / "results" / "figures" / f"{scene}.pdf"
        png = wd / "results" / "figures" / f"{scene}.png"
        assert pdf.read_bytes()[:5] == b"%PDF-", pdf
        assert pdf.read_bytes().rstrip().endswith(b"%%EOF"), pdf
        assert b"CreationDate" not in pdf.read_bytes()
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png


@pytest.mark.slow
def test_every_batch_has_a_log_and_no_temporary_file_is_left(done):
    wd, _ = done
    runs = sorted((wd / "results" / "runs").rglob("*.nc"))
    plan = sweeps.plan(wconfig.load(yaml.safe_load(TEST_CONFIG.read_text())))
    assert len(runs) == sum(len(b) for b in plan.batches.values())
    for nc in runs:
        rel = str(nc.relative_to(wd / "results" / "runs"))[: -len(".nc")]
        assert (wd / "results" / "logs" / "runs" / f"{rel}.log").exists(), rel
    assert not list((wd / "results").rglob(".*tmp*")), "temporary files left behind"


@pytest.mark.slow
def test_second_invocation_does_nothing(done):
    wd, _ = done
    res = snakemake(wd, "-n", "-j2")
    assert "Nothing to be done" in res.stdout + res.stderr, res.stdout + res.stderr


@pytest.mark.slow
def test_report_has_captions_from_the_scene_table(done):
    from hlcreep.workflow.scenes import SCENES

    wd, _ = done
    snakemake(wd, "--report", str(wd / "report.zip"))
    import zipfile

    with zipfile.ZipFile(wd / "report.zip") as z:
        text = "".join(z.read(n).decode("utf8", "replace") for n in z.namelist()
                       if n.endswith((".html", ".js")))
    assert "fig1a" in text and "creep curves" in text.lower()
    assert "first activations" in SCENES["fig2b"].caption and "first activations" in text


@pytest.mark.slow
def test_solver_version_change_reruns_runs(done):
    """The run rules' params carry the run stage's code version: a new one reruns every
    run job (and what follows), nothing else changes without it."""
    wd, _ = done
    env = dict(os.environ, HLCREEP_SOLVER_VERSION="a-new-solver")
    counts = _job_counts(snakemake(wd, "-n", "--quiet", "rules", env=env))
    plan = sweeps.plan(wconfig.load(yaml.safe_load(TEST_CONFIG.read_text())))
    assert counts["run_creep"] == len(plan.batches["creep"]) == 3, counts
    assert counts["run_startup"] == 1, counts
    assert "warmup" not in counts  # the kernels' cache does not depend on that version


@pytest.mark.slow
def test_a_new_warmup_key_reruns_the_warmup_alone(done):
    """Another numba cache (NUMBA_CACHE_DIR is part of the key) is warmed again; the
    marker is read through ancient(), so no job after it reruns."""
    wd, _ = done
    env = dict(os.environ, NUMBA_CACHE_DIR=str(wd / "another-cache"))
    counts = _job_counts(snakemake(wd, "-n", "--quiet", "rules", env=env))
    assert counts == {"warmup": 1, "total": 1}, counts


@pytest.mark.slow
def test_the_warmup_ran_first_and_alone(done):
    """Every other job started after the warm-up had finished (the Snakemake log), and
    its marker records the key of this checkout's cache."""
    from hlcreep.workflow import warmup

    wd, res = done
    marker = json.loads((wd / warmup.MARKER).read_text())
    assert marker["key"] == warmup.warmup_key()
    assert set(marker["paths"]) == set(warmup.DEFAULT_PATHS)
    events = []
    for ln in (res.stdout + res.stderr).splitlines():
        ln = ln.strip()
        if ln.startswith(("rule ", "localrule ")):
            events.append(("start", ln.split()[1].rstrip(":")))
        elif ln.startswith("Finished jobid:"):
            events.append(("end", ln.split("(Rule: ")[1].rstrip(")")))
    assert events[:2] == [("start", "warmup"), ("end", "warmup")], events[:4]
    log = (wd / "results" / "logs" / "warmup.log").read_text()
    assert all(f"warmup {name} " in log for name in warmup.DEFAULT_PATHS), log


@pytest.mark.slow
def test_every_netcdf_passes_the_cf_checker(done):
    """IOOS compliance-checker, cf:1.8: no high-priority failure in any file the test
    config writes. The one medium-priority note allowed is CF 2.3's recommendation
    that names differ in more than case (gamma is the strain, Gamma the plastic
    activity: the paper's and the package's names)."""
    from compliance_checker.runner import CheckSuite, ComplianceChecker

    wd, _ = done
    suite = CheckSuite()
    suite.load_all_available_checkers()
    files = sorted((wd / "results").rglob("*.nc"))
    assert len(files) >= 12
    allowed_medium = {"Variables are not case sensitive. Duplicate variables named: gamma"}
    for f in files:
        out = wd / "cc.json"
        ComplianceChecker.run_checker(str(f), ["cf:1.8"], 0, "normal", output_filename=str(out),
                                      output_format="json")
        rep = json.loads(out.read_text())["cf:1.8"]
        high = [m for r in rep["high_priorities"] for m in r["msgs"]]
        medium = {m for r in rep["medium_priorities"] for m in r["msgs"]}
        assert not high, (f, high)
        assert medium <= allowed_medium, (f, medium)


# ------------------------------------------------------------------ reruns of what changed


@pytest.mark.slow
def test_a_new_point_solves_only_that_point(done, tmp_path):
    wd = _copy_workdir(done[0], tmp_path / "wd")
    cfg = _config(tmp_path, lambda c: c["scenes"]["fig2a"]["sweeps"][0].update(
        dsigma={"start": 0.12, "stop": 0.32, "step": 0.04}))
    t_start = time.time()
    res = snakemake(wd, "-j2", configfile=cfg)
    counts = _job_counts(res)
    # dsigma 0.32 is fig2a's alone: each row gains a batch of the fig2a-only points, and
    # row s_d 0.26 (no longer used by one set of scenes) is renamed into two
    assert counts.get("run_creep") == 3 and "run_startup" not in counts, counts
    assert "cube_startup" not in counts and "figure_figS2b" not in counts, counts
    assert "warmup" not in counts, counts
    solved = reused = 0
    for log in (wd / "results" / "logs" / "runs" / "creep" / "alpha0.3000").glob("*.log"):
        if log.stat().st_mtime < t_start:
            continue
        line = next(ln for ln in log.read_text().splitlines() if "stored point(s), solving" in ln)
        reused += int(line.split("reusing ")[1].split()[0])
        solved += int(line.split("solving ")[1].split()[0])
    assert (solved, reused) == (2, 5), (solved, reused)  # the new points only
    cube = _load(wd / "results" / "cubes" / "creep.nc")
    assert 0.32 in np.round(cube["dsigma"].values, 9)
    # the reused points are the stored ones, unchanged
    old = _load(done[0] / "results" / "cubes" / "creep.nc")
    pt = dict(alpha=0.3, s_d=0.26, dsigma=0.2)
    np.testing.assert_array_equal(
        cube.gdot.sel(pt, method="nearest", tolerance=1e-9).dropna("t").values,
        old.gdot.sel(pt, method="nearest", tolerance=1e-9).dropna("t").values)


@pytest.mark.slow
def test_bad_run_files_are_removed_and_their_batches_rerun(done, tmp_path):
    """One batch file truncated, one replaced by a valid file of another batch (its
    provenance does not match the job): the cube job finds both, removes them and
    solves their batches again before it reads them."""
    wd = _copy_workdir(done[0], tmp_path / "wd")
    creep = wd / "results" / "runs" / "creep" / "alpha0.3000"
    truncated = creep / "s_d0.2600.nc"
    data = truncated.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    foreign = wd / "results" / "runs" / "first_activation" / "alpha0.3000" / "s_d0.3000.nc"
    shutil.copy(sorted(creep.glob("s_d0.3000_g*.nc"))[0], foreign)  # a batch of that row
    res = snakemake(wd, "-j2", "results/cubes/creep.nc", "results/cubes/first_activation.nc")
    for cube, bad in (("creep", truncated), ("first_activation", foreign)):
        log = (wd / "results" / "logs" / "cubes" / f"{cube}.log").read_text()
        rel = bad.relative_to(wd)
        assert f"bad run file {rel}" in log, log
        assert "removed, its batch is solved again" in log
    assert "unreadable" in (wd / "results" / "logs" / "cubes" / "creep.log").read_text()
    assert "holds creep/" in (wd / "results" / "logs" / "cubes" / "first_activation.log").read_text()
    assert not {"run_creep", "run_first_activation"} & set(_job_counts(res))
    from hlcreep.results import load_results

    assert load_results(truncated).attrs["batch"] == "alpha0.3000/s_d0.2600"
    assert load_results(foreign).attrs["protocol"] == "first_activation"
    assert int(_load(wd / "results" / "cubes" / "creep.nc")["was_run"].sum()) == 10
    assert "Nothing to be done" in snakemake(wd, "-n", "results/cubes/creep.nc",
                                             "results/cubes/first_activation.nc").stdout


@pytest.mark.slow
def test_float32_store_changes_features_far_below_their_error_estimate(done, tmp_path):
    cfg = _config(tmp_path, lambda c: c["runs"].update(dtype="float64"))
    wd = tmp_path / "wd"
    snakemake(wd, "-j2", "results/analysis/creep_features.nc", configfile=cfg)
    f64 = _load(wd / "results" / "analysis" / "creep_features.nc")
    f32 = _load(done[0] / "results" / "analysis" / "creep_features.nc")
    assert _load(wd / "results" / "cubes" / "creep.nc")["gdot"].dtype == np.float64
    for name in ("tau_f", "tau_m"):
        a, b = f32[name].values, f64[name].values
        err = f64[f"{name}_err_est"].values
        ok = np.isfinite(b) & np.isfinite(err)
        assert ok.sum() >= 4, name
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b))
        # measured: |float32 - float64| <= 4e-7 tau_f, the estimate >= 2e-4 tau_f
        assert np.all(np.abs(a[ok] - b[ok]) <= 1e-2 * err[ok]), name
    for name in ("outcome", "tau_f_flag", "mu_reason"):
        np.testing.assert_array_equal(f32[name].values, f64[name].values)


# ------------------------------------------------------------------ kill safety, locks


def _processes_in(wd):
    import psutil

    out = []
    for p in psutil.process_iter(["pid", "cwd", "cmdline"]):
        try:
            if p.info["cwd"] and Path(p.info["cwd"]).resolve() == Path(wd).resolve():
                out.append(p.info)
        except (psutil.Error, OSError):
            pass
    return out


def _wait_for(path, timeout=120):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if Path(path).exists():
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
def test_kill_leaves_no_orphan_and_nothing_written_after_it(done, tmp_path):
    """SIGKILL to Snakemake while its cube job runs (held at the cube's lock by this
    test) and its solver processes are up: no process of the workflow survives and
    the cube is never written by one; the restart builds everything, with no
    half-written file, and the worker processes gave the job threads' results."""
    from hlcreep.workflow.locks import output_lock

    wd = tmp_path / "wd"
    cfg = _config(tmp_path, lambda c: c["runs"].update(workers=2))  # with solver processes
    cube = wd / "results" / "cubes" / "creep.nc"
    with output_lock(cube):
        proc = subprocess.Popen(_cmd(wd, "-j2", "results/cubes/creep.nc", configfile=cfg),
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                start_new_session=True)
        try:
            assert _wait_for(wd / "results" / "logs" / "cubes" / "creep.log"), "cube never started"
            time.sleep(0.5)
            assert proc.poll() is None
        finally:
            os.kill(proc.pid, signal.SIGKILL)  # Snakemake only, not its process group
            proc.wait()
        time.sleep(1.0)
        assert not _processes_in(wd), _processes_in(wd)
    time.sleep(1.0)
    assert not cube.exists(), "a job wrote the cube after Snakemake was killed"
    snakemake(wd, "--unlock", "results/cubes/creep.nc", configfile=cfg)
    snakemake(wd, "-j2", "results/cubes/creep.nc", configfile=cfg)
    for nc in sorted((wd / "results").rglob("*.nc")):
        _load(nc)
    assert not list((wd / "results").rglob(".*tmp*"))
    assert "Nothing to be done" in snakemake(wd, "-n", "results/cubes/creep.nc",
                                             configfile=cfg).stdout
    log = (wd / "results" / "logs" / "runs" / "creep" / "alpha0.3000" / "s_d0.2600.log").read_text()
    assert "executor 2 worker processes" in log
    a, b = _load(cube), _load(done[0] / "results" / "cubes" / "creep.nc")
    np.testing.assert_array_equal(a["gdot"].values, b["gdot"].values)
    np.testing.assert_array_equal(a["n_steps"].values, b["n_steps"].values)
    time.sleep(1.0)
    assert not _processes_in(wd), "a worker process outlived Snakemake"


@pytest.mark.slow
def test_concurrent_invocations_cannot_interleave_writes_to_one_output(done, tmp_path):
    """Invocation A builds the creep cube while B builds a disjoint target and C the
    creep cube again without Snakemake's lock (which does not keep C out once B has
    finished: B removes the whole lock directory; measured by
    benchmarks/pipeline_scale.py --locks). Our output lock holds A and C until the
    test releases it, and they then write the cube one after the other."""
    from hlcreep.workflow.locks import output_lock

    wd = _copy_workdir(done[0], tmp_path / "wd")
    for f in (wd / "results" / "cubes").glob("*.nc"):
        f.unlink()
    cube = wd / "results" / "cubes" / "creep.nc"
    log = wd / "results" / "logs" / "cubes" / "creep.log"
    log.unlink()
    with output_lock(cube):
        a = subprocess.Popen(_cmd(wd, "-j1", "results/cubes/creep.nc"), stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        assert _wait_for(log), "A's cube job never started"
        snakemake(wd, "-j1", "results/cubes/startup.nc")  # B, disjoint
        c = subprocess.Popen(_cmd(wd, "-j1", "--nolock", "results/cubes/creep.nc"),
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        time.sleep(3.0)
        assert a.poll() is None and not cube.exists(), "a writer passed the lock"
    out_a, _ = a.communicate(timeout=300)
    out_c, _ = c.communicate(timeout=300)
    assert a.returncode == 0, out_a[-3000:]
    assert c.returncode == 0, out_c[-3000:]
    ds = _load(cube)
    assert int(ds.attrs["n_runs"]) == 10
    assert not list((wd / "results").rglob(".*tmp*"))


# ------------------------------------------------------------------ executors


@pytest.mark.slow
def test_dask_run_stage_gives_the_same_store(done, tmp_path):
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:
        cfg = _config(tmp_path, lambda c: c["runs"].update(dask_scheduler=cluster.scheduler_address))
        wd = tmp_path / "wd"
        snakemake(wd, "-j4", "results/cubes/creep.nc", "results/cubes/startup.nc", configfile=cfg)
        logs = list((wd / "results" / "logs" / "runs" / "creep").rglob("*.log"))
        assert logs and all("executor dask tcp://" in p.read_text() for p in logs)
    for name in ("creep", "startup"):
        a, b = _load(wd / "results" / "cubes" / f"{name}.nc"), _load(done[0] / "results" / "cubes" / f"{name}.nc")
        main = "gdot" if name == "creep" else "sigma"
        np.testing.assert_array_equal(a[main].values, b[main].values)
        np.testing.assert_array_equal(a["n_steps"].values, b["n_steps"].values)


# ------------------------------------------------------------------ bad config

BAD = {
    "negative s_d": ("s_d: [0.30]", "s_d: [-0.30]", "s_d"),
    "negative s_d in a range": ("s_d: [0.30]", "s_d: {start: -0.1, stop: 0.3, step: 0.1}", "s_d"),
    "alpha at 1/2": ("alpha: [0.3]\n        s_d: [0.30]\n        dsigma: {start",
                     "alpha: [0.5]\n        s_d: [0.30]\n        dsigma: {start", "alpha"),
    "unknown key": ("  min_points: 4", "  min_points: 4\n  bogus_option: 1", "bogus_option"),
    "empty list": ("s_d: [0.30]", "s_d: []", "s_d"),
    "paper scheme without one": ("  first_activation:\n    t_end: 1e3",
                                 "  first_activation:\n    scheme: paper\n    t_end: 1e3",
                                 "defaults.first_activation.scheme"),
    "too fine for the names": ("s_d: [0.30]", "s_d: [0.30001]", "finer than the file-name"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_fails_before_any_job(case, tmp_path):
    old, new, key = BAD[case]
    text = TEST_CONFIG.read_text()
    assert old in text, case
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace(old, new, 1))
    res = snakemake(tmp_path, "-j2", configfile=bad, check=False)
    out = res.stdout + res.stderr
    assert res.returncode != 0
    assert "Invalid config" in out and key in out, out[-3000:]
    assert not (tmp_path / "results").exists(), "a job ran despite the bad config"


def test_exponents_without_a_dot_are_numbers(tmp_path):
    text = TEST_CONFIG.read_text()
    assert "rtol: 1e-5" in text and "t_end: 1e3" in text
    res = snakemake(tmp_path, "-n", "--quiet", "rules")
    assert _job_counts(res)["run_creep"] == 3  # rows s_d 0.26 and 0.30, the latter in two groups


# ------------------------------------------------------------------ static checks


def test_lint_only_conda_lints():
    """--lint: the only lint left is 'Specify a conda environment or container for each
    rule' on the benchmark shell rules -- by design: all rules share the project
    environment (environment-files/)."""
    res = snakemake(ROOT, "--lint", configfile=None, check=False)
    out = res.stdout + res.stderr
    lints = {ln.strip() for ln in out.splitlines() if ln.strip().startswith("* ")}
    assert lints <= {"* Specify a conda environment or container for each rule.:"}, lints


def test_snakefmt_is_clean():
    exe = Path(sys.executable).with_name("snakefmt")
    res = subprocess.run([str(exe), "--check", "Snakefile", "workflow/rules"], cwd=ROOT,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


def test_slurm_profile_dry_run(tmp_path):
    res = subprocess.run(
        [*SNAKEMAKE, "-s", str(SNAKEFILE), "--directory", str(tmp_path),
         "--configfile", str(TEST_CONFIG), "-n",
         "--profile", str(ROOT / "workflow" / "profiles" / "slurm")],
        capture_output=True, text=True, timeout=300,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "run_creep" in res.stdout + res.stderr


PAPER_CONFIG = ROOT / "config" / "config.yaml"


def _planned(workdir, *targets, configfile=PAPER_CONFIG):
    """A dry run from an empty results/: (job counts per rule, the points of its run jobs
    per protocol, each as often as a planned run job holds it)."""
    res = snakemake(workdir, "-n", *targets, configfile=configfile)
    out = res.stdout + res.stderr
    counts, rule = {}, None
    plan = sweeps.plan(wconfig.load(yaml.safe_load(configfile.read_text())))
    points = {}
    for ln in out.splitlines():
        ln = ln.strip()
        if ln.startswith(("rule ", "localrule ")):
            rule = ln.split()[1].rstrip(":")
            counts[rule] = counts.get(rule, 0) + 1
        elif ln.startswith("output:") and rule and rule.startswith("run_"):
            for path in ln[len("output:"):].split(","):
                batch = plan.batch_of_path(path.strip().removesuffix(" (update)"))
                points.setdefault(batch.protocol, []).extend(c for c, _ in batch.points)
    return counts, points


def _sweep_points(scene, protocol, configfile=PAPER_CONFIG):
    """The points of one scene's sweeps of ``protocol``, expanded from the config."""
    import itertools

    from hlcreep.workflow.protocols import PROTOCOLS

    plan = sweeps.plan(wconfig.load(yaml.safe_load(configfile.read_text())))
    p = PROTOCOLS[protocol]
    return sorted({c for sw in plan.scenes[scene]["sweeps"] if sw["protocol"] == protocol
                   for c in itertools.product(*(sw[a] for a in p.axis_names))})


@pytest.fixture(scope="module")
def paper_plan(tmp_path_factory):
    return _planned(tmp_path_factory.mktemp("paper-dry"))


def test_paper_config_dry_run_has_every_scene_and_runs_each_point_once(paper_plan):
    counts, points = paper_plan
    for scene in ("fig1a", "fig1b", "fig2a", "fig2b", "fig2c", "fig2d", "figS1a", "figS1b",
                  "figS2a", "figS2b", "figS2c", "figS2d", "figX_static_yield"):
        assert counts.get(f"figure_{scene}") == 1, scene
    plan = sweeps.plan(wconfig.load(yaml.safe_load(PAPER_CONFIG.read_text())))
    for protocol, table in plan.points.items():
        planned = points.get(protocol, [])
        assert len(planned) == len(set(planned)), f"a {protocol} point is run twice"
        assert set(planned) == set(table), protocol
    assert counts["warmup"] == 1
    # every product under results/ is built by exactly one job (one rule run per output)
    assert counts["all"] == 1 and counts["cube_creep"] == 1 and counts["fits"] == 1


def test_a_figure_plans_only_its_own_points_and_analyses(tmp_path):
    counts, points = _planned(tmp_path / "fig1a", "results/figures/fig1a.pdf")
    assert sorted(points) == ["creep"]
    assert sorted(points["creep"]) == _sweep_points("fig1a", "creep")  # its six curves
    assert set(counts) == {"warmup", "run_creep", "scene_cube_creep", "figure_fig1a"}, counts
    assert counts["scene_cube_creep"] == 1

    counts, points = _planned(tmp_path / "fig2a", "results/figures/fig2a.pdf")
    assert sorted(points) == ["creep"], "fig2a needs no start-up or static-yield run"
    assert sorted(points["creep"]) == _sweep_points("fig2a", "creep")
    assert not any("startup" in r or "static_yield" in r for r in counts), counts
    assert counts["figure_fig2a"] == 1 and counts["warmup"] == 1


def test_every_rule_that_solves_waits_for_the_warmup(tmp_path):
    """The rule graph: an edge from warmup to every run rule, every fit rule and every
    analysis that runs the solver, and to nothing that does not."""
    from hlcreep.workflow.analyses import ANALYSES
    from hlcreep.workflow.protocols import PROTOCOLS

    res = snakemake(tmp_path, "--rulegraph")
    labels, edges = {}, set()
    for ln in res.stdout.splitlines():
        ln = ln.strip()
        if "[label = " in ln:
            labels[ln.split("[", 1)[0]] = ln.split('label = "', 1)[1].split('"', 1)[0]
        elif "->" in ln:
            a, b = (x.strip() for x in ln.split("->"))
            edges.add((a, b))
    rules = set(labels.values())
    after_warmup = {labels[b] for a, b in edges if labels.get(a) == "warmup"}
    solving = {r for r in rules if r.startswith(("run_", "fit_"))
               or r in ANALYSES and ANALYSES[r].solves
               or r.startswith("scene_") and r[6:] in ANALYSES and ANALYSES[r[6:]].solves}
    assert {f"run_{p}" for p in PROTOCOLS} <= solving and "fit_sample_creep" in solving
    assert "figX_aging" in solving
    assert solving == after_warmup, (solving ^ after_warmup)


def test_shared_points_run_once(tmp_path):
    """fig1a and figS1a share three creep points of a row with fig2a and fig2d: the
    row is one batch of those and one of the two only fig2a and fig2d use."""
    counts, points = _planned(tmp_path, configfile=TEST_CONFIG)
    assert counts["run_creep"] == 3, counts  # s_d 0.26 (5 points), s_d 0.30 (3 + 2)
    assert len(points["creep"]) == len(set(points["creep"])) == 10
    assert counts["run_startup"] == 1
