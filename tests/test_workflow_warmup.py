"""The warm-up (hlcreep.workflow.warmup, ``hlcreep warmup``): its lines, its marker, the
cache it leaves for the next process, its key, and the dask.distributed workers."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from hlcreep.cli import main
from hlcreep.workflow import warmup

ROOT = Path(__file__).resolve().parents[1]


def test_cli_warmup_prints_a_line_per_path_and_writes_the_marker(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(warmup, "_WARM", set())  # run the paths even if this process has
    marker = tmp_path / "results" / ".warmup" / "kernels.done"
    assert main(["warmup", "--paths", "creep", "stationary", "--marker", str(marker)]) == 0
    out = capsys.readouterr().out.splitlines()
    lines = [ln for ln in out if ln.startswith("warmup ") and ln.split()[1] in warmup.PATHS]
    assert [ln.split()[1] for ln in lines] == ["stationary", "creep"]  # the table's order
    assert all(float(ln.split()[2]) >= 0 and ln.split()[3] == "s" and int(ln.split()[4]) >= 0
               and ln.endswith("functions compiled") for ln in lines)
    blob = json.loads(marker.read_text())
    assert blob["key"] == warmup.warmup_key()
    assert set(blob["paths"]) == {"stationary", "creep"}
    assert not [p for p in marker.parent.iterdir() if p != marker]  # no temporary left


def test_a_failed_warmup_writes_no_marker(tmp_path, capsys, monkeypatch):
    def broken():
        raise RuntimeError("kernel did not compile")

    monkeypatch.setattr(warmup, "_WARM", set())
    monkeypatch.setitem(warmup.PATHS, "creep",
                        warmup.KernelPath("creep", broken, "a path that fails"))
    marker = tmp_path / "kernels.done"
    assert main(["warmup", "--paths", "creep", "--marker", str(marker)]) == 1
    assert "kernel did not compile" in capsys.readouterr().err
    assert not marker.exists() and not list(tmp_path.iterdir())


def test_warmup_help_says_what_it_is_for(capsys):
    with pytest.raises(SystemExit):
        main(["warmup", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "once per machine" in text and "cluster worker" in text and "NUMBA_CACHE_DIR" in text
    for name in warmup.DEFAULT_PATHS:
        assert name in text


def test_unknown_paths_are_refused():
    with pytest.raises(ValueError, match="unknown warm-up path"):
        warmup.select_paths(["creep", "bogus"])
    assert warmup.select_paths(["fit", "creep"]) == ["creep", "fit"]
    assert "paper" in warmup.PATHS and "paper" not in warmup.DEFAULT_PATHS


_SOLVE_EACH_PROTOCOL = """
import sys, warnings, yaml
warnings.simplefilter("ignore")
from numba.core import event
from hlcreep.solver import using_threads
from hlcreep.workflow import config, sweeps
from hlcreep.workflow.protocols import PROTOCOLS
plan = sweeps.plan(config.load(yaml.safe_load(open(sys.argv[1]))))
n = 0
with event.install_recorder("numba:compile") as rec, using_threads(1):
    for name, table in plan.points.items():
        for coords, opts in sorted(table.items())[:1]:
            p = PROTOCOLS[name]
            p.solve(dict(zip(p.axis_names, coords)), dict(opts))
            print(name, sum(1 for _, ev in rec.buffer if ev.is_start) - n)
            n = sum(1 for _, ev in rec.buffer if ev.is_start)
print("compiled", n)
"""


def test_after_a_warmup_a_new_process_compiles_nothing_the_pipeline_runs():
    """What a warm-up compiles is on disk: a fresh interpreter solving one point of every
    protocol of the test config, with its options, compiles no function (on a cold cache,
    a kernel path the warm-up misses is compiled here and named)."""
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    warm = subprocess.run([sys.executable, "-m", "hlcreep", "warmup"], capture_output=True,
                          text=True, timeout=900, env=env, cwd=ROOT)
    assert warm.returncode == 0, warm.stderr[-2000:]
    run = subprocess.run([sys.executable, "-c", _SOLVE_EACH_PROTOCOL,
                          str(ROOT / "config" / "test.yaml")], capture_output=True, text=True,
                         timeout=900, env=env, cwd=ROOT)
    assert run.returncode == 0, run.stderr[-2000:]
    import yaml

    from hlcreep.workflow import config, sweeps

    plan = sweeps.plan(config.load(yaml.safe_load((ROOT / "config" / "test.yaml").read_text())))
    lines = run.stdout.splitlines()
    assert {ln.split()[0] for ln in lines[:-1]} == {p for p, t in plan.points.items() if t}
    assert lines[-1] == "compiled 0", run.stdout


def test_the_key_follows_the_kernel_sources_and_the_cache_dir(tmp_path, monkeypatch):
    key = warmup.warmup_key()
    assert key.startswith(__import__("hlcreep").__version__ + "-")
    assert warmup.warmup_key() == key  # deterministic
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    assert warmup.warmup_key() != key and warmup.cache_dir() == tmp_path
    monkeypatch.delenv("NUMBA_CACHE_DIR")
    # an edit of a kernel source: a copy of the kernels with one changed byte
    kernels = tmp_path / "hlcreep" / "kernels"
    kernels.mkdir(parents=True)
    for src in warmup.KERNELS_DIR.glob("*.py"):
        (kernels / src.name).write_bytes(src.read_bytes())
    monkeypatch.setattr(warmup, "KERNELS_DIR", kernels)
    monkeypatch.setattr(warmup, "PACKAGE_DIR", kernels.parent)
    assert warmup.warmup_key() == key
    first = sorted(kernels.glob("*.py"))[0]
    first.write_bytes(first.read_bytes() + b"\n# edited\n")
    assert warmup.warmup_key() != key


@pytest.mark.slow
def test_dask_workers_are_warmed_once_one_per_host_first(tmp_path):
    """Two workers on one host with an empty cache: the first compiles, the second loads
    what it wrote; a second call warms nobody."""
    from distributed import Client, LocalCluster

    env = {"NUMBA_CACHE_DIR": str(tmp_path / "cache"), "NUMBA_NUM_THREADS": "1"}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None, env=env) as cluster, \
            Client(cluster, set_as_default=False) as client:
        client.wait_for_workers(2)
        out = warmup.warm_workers(client, ["stationary"])
        assert sorted(out) == sorted(client.scheduler_info()["workers"])
        compiled = sorted(int(lines[0].split()[4]) for lines in out.values())
        assert compiled[0] == 0 and compiled[1] > 0, out
        assert warmup.warm_workers(client, ["stationary"]) == {}


def test_the_warmup_job_writes_its_marker_only_after_success(tmp_path, monkeypatch):
    from hlcreep.workflow.jobs import Jobs

    jobs = Jobs(ROOT, {"scenes": {}}, None, {})
    marker, log = tmp_path / "kernels.done", tmp_path / "warmup.log"
    monkeypatch.setattr(sys, "executable", "/bin/false")  # a child that fails
    with pytest.raises(RuntimeError, match="hlcreep warmup failed"):
        jobs.warmup(str(marker), str(log))
    assert not marker.exists() and not list(tmp_path.glob(".kernels.done*"))
    monkeypatch.undo()
    jobs.warmup(str(marker), str(log))
    blob = json.loads(marker.read_text())
    assert blob["key"] == warmup.warmup_key()
    assert sorted(blob["paths"]) == sorted(warmup.DEFAULT_PATHS)
    assert all(f"warmup {name} " in log.read_text() for name in warmup.DEFAULT_PATHS)
