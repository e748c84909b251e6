"""How the pipeline scales: planning time, overhead over the solver, store bytes per point.

    python benchmarks/pipeline_scale.py --plan 1000 10000 100000     # snakemake -n, repeated
    python benchmarks/pipeline_scale.py --run 2000 --jobs 2          # a sweep from empty
    python benchmarks/pipeline_scale.py --run 2000 --dask 2          # run stage on dask
    python benchmarks/pipeline_scale.py --locks                      # Snakemake's own lock
    python benchmarks/pipeline_scale.py --snakefile OTHER/Snakefile  # another checkout

The synthetic sweep is creep over alpha x s_d x dsigma at the default outputs
(t_end 1e4, 50 samples per decade), as one scene (fig2a), in a config every
version of the pipeline's schema accepts: ``--sweep paper`` (default) spans the
region of the paper's figures (alpha 0.05-0.41, s_d 0.10-0.34, dsigma
0.01-0.40, runs near sigma_y last to t_end), ``--sweep fast`` stays where runs
reach steady flow quickly (alpha 0.20-0.38, s_d 0.22-0.34, dsigma 0.25-0.64).  ``--run`` builds
``results/cubes/creep.nc`` from an empty directory (numba cache warmed first)
and reports

* wall: the ``snakemake`` invocation, planning included;
* solver: the sum over points of the runs' own ``wall_time`` (the protocol call:
  solver, error-estimate companion, set-up; in the cube);
* overhead: jobs x wall - solver, the core-seconds not spent solving, and its
  ratio to the solver time;
* store: bytes of ``results/runs/creep`` per point.

Every figure depends on the machine's load: the script prints ``uptime`` before
and after each measurement.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]

#: (n_alpha, n_s_d, n_dsigma) of the synthetic sweeps
SHAPES = {
    1000: (1, 25, 40),
    2000: (2, 25, 40),
    10000: (10, 25, 40),
    100000: (10, 100, 100),
}


#: (alpha range, s_d range, dsigma range) of the two synthetic sweeps: "paper" spans the
#: region of the paper's figures, down to stresses just above sigma_y whose runs
#: last to t_end; "fast" stays above them, where runs reach steady flow quickly
#: (median ~10 ms), the case in which overhead weighs most
REGIONS = {"paper": ((0.05, 0.41), (0.10, 0.34), (0.01, 0.40)),
           "fast": ((0.20, 0.38), (0.22, 0.34), (0.25, 0.64))}


def _values(lo, hi, n, centre=None):
    if n == 1:
        return [centre if centre is not None else round((lo + hi) / 2, 4)]
    return [round(lo + (hi - lo) / (n - 1) * i, 4) for i in range(n)]


def sweep_config(n, region="paper"):
    """A config with one creep sweep of ``n`` points (a key of SHAPES)."""
    na, ns, nd = SHAPES[n]
    (a0, a1), (s0, s1), (d0, d1) = REGIONS[region]
    alpha = [0.3] if na == 1 else ([0.3, 0.4] if na == 2 and region == "paper" else
                                   _values(a0, a1, na))
    s_d = _values(s0, s1, ns)
    dsigma = _values(d0, d1, nd)
    assert len(set(s_d)) == ns and len(set(dsigma)) == nd
    return {
        "defaults": {
            "creep": {"t_end": 1.0e4, "rtol": 1.0e-5, "ppd": 50, "scheme": "fv"},
            "startup": {"strain_end": 5.0, "rtol": 1.0e-5, "scheme": "fv"},
            "first_activation": {"t_end": 1.0e4, "rtol": 1.0e-5, "ppd": 50, "scheme": "fv"},
        },
        "analysis": {"min_points": 4},
        "scenes": {"fig2a": {"plot": {"panel_alpha": 0.3},
                             "sweeps": [{"protocol": "creep", "alpha": alpha, "s_d": s_d,
                                         "dsigma": dsigma}]}},
    }


def uptime():
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "uptime unavailable"


def _env(snakefile):
    env = dict(os.environ)
    # the package of the checkout the Snakefile belongs to, before any installed one
    env["PYTHONPATH"] = os.pathsep.join([str(Path(snakefile).parent), env.get("PYTHONPATH", "")])
    env.setdefault("NUMBA_NUM_THREADS", "1")
    return env


def snakemake(snakefile, workdir, configfile, *args, check=True):
    exe = Path(sys.executable).with_name("snakemake")
    profile = Path(snakefile).parent / "workflow" / "profiles" / "default"
    cmd = [str(exe), "-s", str(snakefile), "--directory", str(workdir), "--configfile",
           str(configfile), "--workflow-profile", str(profile), *args]
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, env=_env(snakefile))
    wall = time.perf_counter() - t0
    rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    if check and res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
    return wall, max(rss, before), res


def plan(snakefile, n, repeat=3):
    """Median wall time of ``snakemake -n --quiet`` on an empty directory, and the jobs."""
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "config.yaml"
        cfg.write_text(yaml.safe_dump(sweep_config(n)))
        times, rss, jobs = [], 0, None
        for _ in range(repeat):
            wd = Path(tmp) / "wd"
            shutil.rmtree(wd, ignore_errors=True)
            wd.mkdir()
            wall, r, res = snakemake(snakefile, wd, cfg, "-n", "--quiet", "rules")
            times.append(wall)
            rss = max(rss, r)
            for ln in (res.stdout + res.stderr).splitlines():
                parts = ln.split()
                if len(parts) == 2 and parts[0] == "total" and parts[1].isdigit():
                    jobs = int(parts[1])
        return {"points": n, "plan_s": statistics.median(times), "plan_all_s": times,
                "jobs": jobs, "max_rss_mb": rss / 1024}


def _warm(snakefile, tmp):
    """One tiny run, so that numba's cache is compiled before anything is timed."""
    cfg = sweep_config(1000)
    cfg["scenes"]["fig2a"]["sweeps"][0].update(s_d=[0.28], dsigma=[0.2, 0.3])
    path = Path(tmp) / "warm.yaml"
    path.write_text(yaml.safe_dump(cfg))
    snakemake(snakefile, Path(tmp) / "warm", path, "-j1", "results/cubes/creep.nc")


def run(snakefile, n, jobs, dask_workers=0, workers=None, keep=None, region="paper",
        features=False):
    """Build the creep cube (and the features) of an ``n``-point sweep from empty."""
    import xarray as xr

    tmp = keep or tempfile.mkdtemp(prefix="pipeline_scale_")
    Path(tmp).mkdir(parents=True, exist_ok=True)
    try:
        _warm(snakefile, tmp)
        cfg = sweep_config(n, region)
        cluster = None
        if dask_workers:
            from distributed import LocalCluster

            cluster = LocalCluster(n_workers=dask_workers, threads_per_worker=1, processes=True,
                                   dashboard_address=None)
            cfg["runs"] = {"dask_scheduler": cluster.scheduler_address}
        elif workers is not None:
            cfg["runs"] = {"workers": workers}
        path = Path(tmp) / f"sweep{n}.yaml"
        path.write_text(yaml.safe_dump(cfg))
        wd = Path(tmp) / f"run{n}"
        shutil.rmtree(wd, ignore_errors=True)
        load_before = uptime()
        try:
            targets = ["results/cubes/creep.nc"] + (
                ["results/analysis/creep_features.nc"] if features else [])
            wall, rss, res = snakemake(snakefile, wd, path, f"-j{jobs}", *targets)
        finally:
            if cluster is not None:
                cluster.close()
        load_after = uptime()
        with xr.open_dataset(wd / "results" / "cubes" / "creep.nc") as cube:
            was_run = cube["was_run"].values
            wall_time = cube["wall_time"].values[was_run]
            solver = float(np.nansum(wall_time))
            n_run = int(was_run.sum())
            stop = np.asarray(cube["stop_reason"].values[was_run]).astype(str)
            by_stop = {r: {"points": int((stop == r).sum()),
                           "solver_s": float(np.nansum(wall_time[stop == r]))}
                       for r in sorted(set(stop.tolist()))}
        store = wd / "results" / "runs" / "creep"
        files = [p for p in store.rglob("*.nc") if not p.name.startswith(".")]
        size = sum(p.stat().st_size for p in files)
        cube_log = wd / "results" / "logs" / "cubes" / "creep.log"
        cores = dask_workers or workers or jobs
        out = {
            "points": n, "jobs": jobs, "dask_workers": dask_workers, "workers": workers,
            "points_run": n_run,
            "wall_s": wall, "solver_s": solver,
            "overhead_core_s": cores * wall - solver,
            "overhead_ratio": (cores * wall - solver) / solver,
            "store_files": len(files), "store_bytes_per_point": size / n_run,
            "max_rss_mb": rss / 1024, "uptime_before": load_before, "uptime_after": load_after,
            "cube_log": cube_log.read_text().strip().splitlines()[-1] if cube_log.exists() else "",
            "region": region, "solver_by_stop_reason": by_stop,
            "solver_median_s": float(np.nanmedian(wall_time)),
        }
        feat_log = wd / "results" / "logs" / "analysis" / "creep_features.log"
        if features and feat_log.exists():
            out["features_log"] = feat_log.read_text().strip().splitlines()[-1]
        return out
    finally:
        if keep is None:
            shutil.rmtree(tmp, ignore_errors=True)


def locks(snakefile):
    """Does Snakemake's lock keep an invocation C off an output that invocation A is
    building, before and after a disjoint invocation B has finished?  A is held inside
    its cube job by the pipeline's output lock, taken here; C counts as let in when it
    is still running (waiting at that same lock) after 20 s."""
    sys.path.insert(0, str(Path(snakefile).parent))
    from hlcreep.workflow.locks import output_lock

    def let_in(proc):
        try:
            out, _ = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            return True, ""
        return False, out[-400:]

    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(snakefile).parent / "config" / "test.yaml"
        wd = Path(tmp) / "wd"
        snakemake(snakefile, wd, cfg, "-j2", "results/runs/creep/alpha0.3000/s_d0.2600.nc")
        exe = Path(sys.executable).with_name("snakemake")
        base = [str(exe), "-s", str(snakefile), "--directory", str(wd), "--configfile", str(cfg),
                "-j1"]
        popen = dict(stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                     env=_env(snakefile))
        cube = wd / "results" / "cubes" / "creep.nc"
        out, procs = {"snakemake": _snakemake_version()}, []
        with output_lock(cube):
            a = subprocess.Popen(base + ["results/cubes/creep.nc"], **popen)
            procs.append(a)
            log = wd / "results" / "logs" / "cubes" / "creep.log"
            for _ in range(1200):
                if log.exists():
                    break
                time.sleep(0.1)
            c0 = subprocess.Popen(base + ["results/cubes/creep.nc"], **popen)
            procs.append(c0)
            out["C_let_in_while_A_runs"], out["C_message"] = let_in(c0)
            subprocess.run(base + ["results/cubes/startup.nc"], capture_output=True, text=True,
                           env=_env(snakefile), check=True)
            locks_dir = wd / ".snakemake" / "locks"
            out["lock_files_after_B"] = (sorted(p.name for p in locks_dir.iterdir())
                                         if locks_dir.exists() else "directory removed")
            c1 = subprocess.Popen(base + ["results/cubes/creep.nc"], **popen)
            procs.append(c1)
            out["C_let_in_after_B"], _ = let_in(c1)
        for p in procs:
            try:
                p.communicate(timeout=300)
            except ValueError:
                p.wait(timeout=300)
        return out


def _snakemake_version():
    from importlib.metadata import version

    return version("snakemake")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--snakefile", default=str(ROOT / "Snakefile"))
    ap.add_argument("--plan", type=int, nargs="*", default=[], choices=sorted(SHAPES))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--run", type=int, nargs="*", default=[], choices=sorted(SHAPES))
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--dask", type=int, default=0, metavar="WORKERS",
                    help="run stage on a dask LocalCluster of this many single-thread workers")
    ap.add_argument("--workers", type=int, default=None,
                    help="runs.workers of the sweep's config (worker processes; 0: threads)")
    ap.add_argument("--sweep", choices=sorted(REGIONS), default="paper",
                    help="parameter region of the synthetic sweep")
    ap.add_argument("--features", action="store_true", help="build creep_features.nc too")
    ap.add_argument("--keep", help="work in this directory and keep it")
    ap.add_argument("--locks", action="store_true")
    ap.add_argument("--json", help="append the results to this file (one JSON per line)")
    args = ap.parse_args(argv)
    print(f"# {uptime()}", flush=True)
    results = []
    for n in args.plan:
        r = plan(args.snakefile, n, args.repeat)
        results.append({"kind": "plan", "snakefile": args.snakefile, **r})
        print(f"plan {n:>7} points: {r['plan_s']:6.2f} s (runs {', '.join(f'{t:.2f}' for t in r['plan_all_s'])}), "
              f"{r['jobs']} jobs, max RSS {r['max_rss_mb']:.0f} MB", flush=True)
    for n in args.run:
        r = run(args.snakefile, n, args.jobs, args.dask, args.workers, keep=args.keep,
                region=args.sweep, features=args.features)
        results.append({"kind": "run", "snakefile": args.snakefile, **r})
        how = (f", dask {args.dask} workers" if args.dask else
               f", runs.workers {args.workers}" if args.workers is not None else "")
        print(f"run  {n:>7} points, -j{args.jobs}{how}: "
              f"wall {r['wall_s']:.1f} s, solver {r['solver_s']:.1f} s, "
              f"overhead {r['overhead_core_s']:.1f} core-s = {100 * r['overhead_ratio']:.0f}% of the "
              f"solver, store {r['store_bytes_per_point'] / 1e3:.2f} kB/point in {r['store_files']} files",
              flush=True)
        print(f"     {r['uptime_before']}\n     {r['uptime_after']}\n     cube: {r['cube_log']}\n"
              f"     {args.sweep} sweep: median solver {1e3 * r['solver_median_s']:.1f} ms; by stop "
              f"reason {r['solver_by_stop_reason']}", flush=True)
        if "features_log" in r:
            print(f"     features: {r['features_log']}", flush=True)
    if args.locks:
        r = locks(args.snakefile)
        results.append({"kind": "locks", **r})
        print(f"locks: {r}", flush=True)
    print(f"# {uptime()}", flush=True)
    if args.json:
        with open(args.json, "a") as fh:
            for r in results:
                fh.write(json.dumps(r) + "\n")


if __name__ == "__main__":
    main()
