"""The Snakemake pipeline on config/test.yaml: end to end, rerun, bad config, kill/restart,
lint, SLURM dry run, report.

Each workflow runs in a temporary working directory with ``--directory`` (the Snakefile,
rules and hlcreep package stay in the checkout). Runs share the numba cache of the
checkout, so only the first test pays the compilation.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SNAKEFILE = ROOT / "Snakefile"
TEST_CONFIG = ROOT / "config" / "test.yaml"
PROFILE = ROOT / "workflow" / "profiles" / "default"


def _snakemake_exe():
    exe = Path(sys.executable).with_name("snakemake")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("snakemake")
    if found:
        return [found]
    pytest.skip("snakemake is not installed (pip install '.[workflow]')")


def snakemake(workdir, *args, configfile=TEST_CONFIG, check=True, timeout=600, env=None):
    cmd = [
        *_snakemake_exe(),
        "-s", str(SNAKEFILE),
        "--directory", str(workdir),
        "--workflow-profile", str(PROFILE),
    ]
    if configfile is not None:
        cmd += ["--configfile", str(configfile)]
    cmd += list(args)
    env = dict(os.environ if env is None else env)
    env.setdefault("NUMBA_NUM_THREADS", "1")
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, env=env)
    if check and res.returncode != 0:
        raise AssertionError(
            f"snakemake {' '.join(args)} failed ({res.returncode}):\n"
            f"{res.stdout[-4000:]}\n{res.stderr[-6000:]}"
        )
    return res


def _scenes():
    """The scene names the test config renders."""
    import yaml

    return sorted(yaml.safe_load(TEST_CONFIG.read_text())["scenes"])


@pytest.fixture(scope="module")
def done(tmp_path_factory):
    """config/test.yaml run end to end with -j2 in a fresh directory."""
    wd = tmp_path_factory.mktemp("e2e")
    t0 = time.perf_counter()
    res = snakemake(wd, "-j2")
    wd.joinpath("wall_time.txt").write_text(f"{time.perf_counter() - t0:.1f}\n")
    return wd, res


# ------------------------------------------------------------------ end to end


@pytest.mark.slow
def test_cubes_dims_units_provenance(done):
    import xarray as xr

    wd, _ = done
    expect = {
        "creep": ("alpha", "s_d", "dsigma", "t"),
        "startup": ("alpha", "s_d", "gdot", "gamma"),
        "first_activation": ("alpha", "s_d", "dsigma", "t"),
        "flow_curve": ("alpha", "gdot"),
    }
    for name, dims in expect.items():
        path = wd / "results" / "cubes" / f"{name}.nc"
        assert path.exists(), path
        with xr.open_dataset(path) as ds:
            assert set(ds.dims) == set(dims), (name, ds.dims)
            for d in dims:
                assert "units" in ds[d].attrs and "long_name" in ds[d].attrs, (name, d)
                assert np.all(np.diff(ds[d].values) > 0), (name, d)
            for v in ds.data_vars:
                if v != "was_run" and ds[v].dtype.kind == "f":
                    assert "long_name" in ds[v].attrs, (name, v)
            for key in ("hlcreep_version", "git_commit", "solver_version", "config_hash"):
                assert key in ds.attrs and str(ds.attrs[key]), (name, key)
            assert ds.attrs["Conventions"].startswith("CF")
            assert ds["was_run"].dtype == bool
            assert int(ds.attrs["n_runs"]) == int(ds["was_run"].sum())
            enc = ds[next(v for v in ds.data_vars if ds[v].ndim == len(dims))].encoding
            assert enc.get("zlib") is True
            if name == "creep":
                main = [v for v in ("gdot", "gamma", "Gamma", "D") if v in ds]
                assert len(main) == 4
                assert ds["gdot"].attrs["units"] == "1/tau"
                # users select exact points; a neighbour within tolerance is refused
                run = ds.gdot.sel(alpha=0.3, s_d=0.30, dsigma=0.20, method="nearest",
                                  tolerance=1e-9)
                assert np.isfinite(run).any()
                with pytest.raises(KeyError):
                    ds.gdot.sel(alpha=0.33, method="nearest", tolerance=1e-9)
                assert set(np.unique(ds["stop_reason"].values)) <= {
                    "t_end", "steady", "arrested", ""}
    # lazily with dask
    with xr.open_dataset(wd / "results" / "cubes" / "creep.nc", chunks={}) as ds:
        assert ds["gdot"].chunks is not None


@pytest.mark.slow
def test_analysis_products(done):
    import xarray as xr

    wd, _ = done
    with xr.open_dataset(wd / "results" / "analysis" / "creep_features.nc") as f:
        assert {"tau_f", "tau_m", "mu", "outcome", "was_run"} <= set(f.data_vars)
        assert set(f["tau_f"].dims) == {"alpha", "s_d", "dsigma"}
    with xr.open_dataset(wd / "results" / "analysis" / "fits.nc") as f:
        for v in ("beta", "beta_s", "sigma_y_s", "sigma_o_s", "sigma_y"):
            assert v in f, v
        assert set(f["beta"].dims) == {"alpha", "s_d"}
        assert np.isfinite(f["beta"].values).any()
    with xr.open_dataset(wd / "results" / "analysis" / "startup_features.nc") as f:
        assert "sigma_o" in f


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
def test_every_run_has_log_and_benchmark(done):
    wd, _ = done
    runs = sorted((wd / "results" / "runs").rglob("*.nc"))
    assert runs
    for nc in runs:
        rel = str(nc.relative_to(wd / "results" / "runs"))[: -len(".nc")]
        assert (wd / "results" / "logs" / "runs" / f"{rel}.log").exists(), rel
        assert (wd / "results" / "benchmarks" / "runs" / f"{rel}.tsv").exists(), rel
    assert not list((wd / "results").rglob(".*tmp*")), "temporary files left behind"


@pytest.mark.slow
def test_second_invocation_does_nothing(done):
    wd, _ = done
    res = snakemake(wd, "-n", "-j2")
    assert "Nothing to be done" in res.stdout + res.stderr, res.stdout + res.stderr


@pytest.mark.slow
def test_report_has_captions(done):
    wd, _ = done
    snakemake(wd, "--report", str(wd / "report.zip"))
    import zipfile

    with zipfile.ZipFile(wd / "report.zip") as z:
        text = "".join(
            z.read(n).decode("utf8", "replace") for n in z.namelist()
            if n.endswith((".html", ".js"))
        )
    assert "fig1a" in text and "creep curves" in text.lower()


@pytest.mark.slow
def test_solver_version_change_reruns_runs(done):
    """The run rules' params carry the solver version (hash of the numerical core):
    a new version reruns every run, and nothing else changes without it."""
    wd, _ = done
    env = dict(os.environ, HLCREEP_SOLVER_VERSION="a-new-solver")
    res = snakemake(wd, "-n", "--quiet", "rules", env=env)
    out = res.stdout + res.stderr
    assert "run_creep" in out and "run_startup" in out, out


# ------------------------------------------------------------------ bad config

BAD = {
    "negative s_d": ("s_d: [0.30]", "s_d: [-0.30]", "s_d"),
    "alpha at 1/2": ("alpha: [0.3]\n        s_d: [0.30]\n        dsigma: {start",
                     "alpha: [0.5]\n        s_d: [0.30]\n        dsigma: {start", "alpha"),
    "string number": ("rtol: 1.0e-5", "rtol: 1e-5", "rtol"),
    "unknown key": ("  min_points: 4", "  min_points: 4\n  bogus_option: 1", "bogus_option"),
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


# ------------------------------------------------------------------ kill and restart


@pytest.mark.slow
def test_kill_and_restart_leaves_no_truncated_netcdf(tmp_path, done):
    import xarray as xr

    cmd = [*_snakemake_exe(), "-s", str(SNAKEFILE), "--directory", str(tmp_path),
           "--workflow-profile", str(PROFILE), "--configfile", str(TEST_CONFIG), "-j2",
           "results/cubes/creep.nc"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline:
            if len(list((tmp_path / "results").rglob("*.nc"))) >= 3:
                break
            time.sleep(0.2)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the whole group: snakemake and its jobs
        proc.wait()
    # a SIGKILLed Snakemake leaves its lock: the documented restart is unlock + rerun
    snakemake(tmp_path, "--unlock")
    snakemake(tmp_path, "-j2", "results/cubes/creep.nc")
    files = sorted((tmp_path / "results").rglob("*.nc"))
    assert files
    for nc in files:
        with xr.open_dataset(nc) as ds:
            ds.load()
    assert not list((tmp_path / "results").rglob(".*tmp*"))
    assert "Nothing to be done" in snakemake(tmp_path, "-n", "results/cubes/creep.nc").stdout


# ------------------------------------------------------------------ static checks


def test_lint_only_conda_lints():
    """--lint: the only lint left is 'Specify a conda environment or container for each
    rule' -- by design: all rules share the project environment (environment-files/)."""
    res = snakemake(ROOT, "--lint", configfile=None, check=False)
    out = res.stdout + res.stderr
    lints = {ln.strip() for ln in out.splitlines() if ln.strip().startswith("* ")}
    assert lints <= {"* Specify a conda environment or container for each rule.:"}, lints


def test_slurm_profile_dry_run(tmp_path):
    pytest.importorskip("snakemake_executor_plugin_slurm")
    res = subprocess.run(
        [*_snakemake_exe(), "-s", str(SNAKEFILE), "--directory", str(tmp_path),
         "--configfile", str(TEST_CONFIG), "-n",
         "--profile", str(ROOT / "workflow" / "profiles" / "slurm")],
        capture_output=True, text=True, timeout=300,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "run_creep" in res.stdout + res.stderr


def test_paper_config_dry_run_has_every_scene(tmp_path):
    res = snakemake(tmp_path, "-n", "--quiet", "rules", configfile=ROOT / "config" / "config.yaml")
    out = res.stdout + res.stderr
    for scene in ("fig1a", "fig1b", "fig2a", "fig2b", "fig2c", "fig2d", "figS1a", "figS1b",
                  "figS2a", "figS2b", "figS2c", "figS2d", "figX_static_yield"):
        assert f"figure_{scene}" in out, scene


def test_shared_points_run_once(tmp_path):
    """fig1a and figS1a share their creep points: one job each."""
    res = snakemake(tmp_path, "-n", "--quiet", "rules")
    counts = {}
    for ln in (res.stdout + res.stderr).splitlines():
        parts = ln.split()
        if len(parts) == 2 and parts[1].isdigit():
            counts[parts[0]] = int(parts[1])
    # union of fig1a (3 points) within fig2a/fig2d (2 x 5), figS1a = fig1a
    assert counts["run_creep"] == 10, counts
    assert counts["run_startup"] == 4
