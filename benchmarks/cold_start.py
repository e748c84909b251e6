"""What a new user, a CI run or a cluster worker meets first: each public entry point
timed cold, from a warm cache in a new process, and warm.

    python benchmarks/cold_start.py [--entries creep,startup,...] [--repo PATH]
                                    [--label NAME] [--sequence]

For every entry point (a creep run; a start-up; a strain oscillation through ``run``;
a creep at tol 1e-5, which steps by Rodas4; the first-activation split; the static
yield stress; a fit of the sample creep curves; the paper's explicit scheme), three
times, each entry in processes of its own:

* cold: a new process with an empty numba cache (``NUMBA_CACHE_DIR`` set to a new
  empty folder), from ``import hlcreep`` to the end of the call: what the first call
  on a new machine costs, compilation included;
* warm cache: a second new process on the cache the first one filled: import, cache
  load and the call;
* warm: the same call again in that process.

``--sequence`` also runs every entry, in order, in one new process on one empty
cache: the cold cost of each further entry point after the ones before it.  The
process's CPU time is printed beside each wall time (on a shared machine the wall
time of a compilation follows the load; ``os.getloadavg`` is printed with the
table).  ``--repo`` times another checkout of hlcreep (e.g. an earlier revision in a
``git worktree``) with this script, for a before/after table on one machine.

Writes results/benchmarks/cold_start[_LABEL].{md,json}.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
OUTDIR = os.path.join(ROOT, "results", "benchmarks")

#: each entry point: the call, as Python source run after ``import hlcreep``
ENTRIES = {
    "creep": "hlcreep.creep(0.3, 0.28, dsigma=0.2)",
    "startup": "hlcreep.startup(0.2, 0.26, 1e-2)",
    "oscillation": ("hlcreep.run(0.3, hlcreep.Gaussian(0.28), "
                    "[hlcreep.OscillatoryStrain(0.1, 1.0, 2)])"),
    "creep_tol_1e-5": "hlcreep.creep(0.3, 0.28, dsigma=0.2, tol=1e-5)",
    "first_activation": "hlcreep.first_activation(0.3, 0.28, dsigma=0.2)",
    "static_yield_stress": "hlcreep.static_yield_stress(0.4, 0.26)",
    "fit_creep": ("hlcreep.fit_creep(hlcreep.read_curves("
                  "os.path.join(REPO, 'config', 'sample_creep.csv'), kind='creep'))"),
    "paper_scheme": "hlcreep.creep(0.3, 0.28, dsigma=0.2, scheme='paper', t_end=0.1)",
}

#: the child: times import + the calls, prints one JSON line
CHILD = r"""
import json, os, resource, sys, time, warnings
warnings.simplefilter("ignore")
REPO = sys.argv[1]
sys.path.insert(0, REPO)
calls = json.loads(sys.argv[2])
t0 = time.perf_counter()
import hlcreep
out = {"import": time.perf_counter() - t0, "calls": [], "version": hlcreep.__version__,
       "file": hlcreep.__file__}
for name, src in calls:
    t = time.perf_counter()
    c = resource.getrusage(resource.RUSAGE_SELF)
    eval(src)
    c2 = resource.getrusage(resource.RUSAGE_SELF)
    out["calls"].append([name, time.perf_counter() - t,
                         (c2.ru_utime + c2.ru_stime) - (c.ru_utime + c.ru_stime)])
out["total"] = time.perf_counter() - t0
print("RESULT " + json.dumps(out))
"""


def child(repo, calls, cache_dir):
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir, HLCREEP_QUIET="1")
    proc = subprocess.run([sys.executable, "-c", CHILD, repo, json.dumps(calls)], env=env,
                          capture_output=True, text=True, cwd=repo)
    for line in proc.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[7:])
    raise RuntimeError(f"child failed ({proc.returncode}):\n{proc.stderr[-3000:]}")


def time_entry(repo, name, log=print):
    with tempfile.TemporaryDirectory(prefix="hlcreep-cold-") as cache:
        cold = child(repo, [[name, ENTRIES[name]]], cache)
        warm = child(repo, [[name, ENTRIES[name]], [name, ENTRIES[name]]], cache)
    row = {"entry": name,
           "cold": cold["import"] + cold["calls"][0][1], "cold_cpu": cold["calls"][0][2],
           "warm_cache": warm["import"] + warm["calls"][0][1], "warm": warm["calls"][1][1]}
    log(f"  {name:20s} cold {row['cold']:6.1f} s (cpu {row['cold_cpu']:.1f} s)  warm cache "
        f"{row['warm_cache']:.2f} s  warm "
        f"{row['warm'] * 1e3:.0f} ms")
    return row


def time_sequence(repo, names, log=print):
    with tempfile.TemporaryDirectory(prefix="hlcreep-cold-") as cache:
        res = child(repo, [[n, ENTRIES[n]] for n in names], cache)
    rows = [{"entry": n, "after_previous": t, "cpu": c} for n, t, c in res["calls"]]
    for r in rows:
        log(f"  {r['entry']:20s} {r['after_previous']:6.1f} s (cpu {r['cpu']:.1f} s)")
    return {"rows": rows, "total": res["total"]}


def table(rows, seq, label, repo, load):
    out = [f"# Cold start ({label})", "",
           f"`python benchmarks/cold_start.py` on `{os.path.basename(os.path.abspath(repo))}`; "
           f"load average at the start {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f} "
           f"(2 cores). Cold: a new process with an empty numba cache, import and the call; "
           "warm cache: a new process on that cache; warm: the call again in that process.", "",
           "| entry point | cold | cold CPU | warm cache, new process | warm |",
           "|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['entry']} | {r['cold']:.1f} s | {r['cold_cpu']:.1f} s | "
                   f"{r['warm_cache']:.2f} s | {r['warm'] * 1e3:.0f} ms |")
    if seq:
        out += ["", f"In one new process on one empty cache, in this order "
                f"({seq['total']:.1f} s in all):", "",
                "| entry point | its call, after the ones above | CPU |", "|---|---|---|"]
        out += [f"| {r['entry']} | {r['after_previous']:.1f} s | {r['cpu']:.1f} s |"
                for r in seq["rows"]]
    return "\n".join(out) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--entries", default=",".join(ENTRIES),
                    help=f"comma-separated subset of {','.join(ENTRIES)}")
    ap.add_argument("--repo", default=ROOT, help="the hlcreep checkout to time")
    ap.add_argument("--label", default="", help="suffix of the output files")
    ap.add_argument("--sequence", action="store_true",
                    help="also every entry in order in one process on one empty cache")
    args = ap.parse_args()
    names = [n for n in args.entries.split(",") if n]
    unknown = sorted(set(names) - set(ENTRIES))
    if unknown:
        ap.error(f"unknown entries {unknown}; choose from {sorted(ENTRIES)}")
    repo = os.path.abspath(args.repo)
    load = os.getloadavg()
    print(f"timing {repo} (load {load[0]:.2f})")
    t = time.perf_counter()
    rows = [time_entry(repo, n) for n in names]
    seq = None
    if args.sequence:
        print("in one process, one empty cache:")
        seq = time_sequence(repo, names)
    label = args.label or "this checkout"
    md = table(rows, seq, label, repo, load)
    os.makedirs(OUTDIR, exist_ok=True)
    stem = os.path.join(OUTDIR, "cold_start" + (f"_{args.label}" if args.label else ""))
    with open(stem + ".md", "w") as f:
        f.write(md)
    with open(stem + ".json", "w") as f:
        json.dump({"repo": repo, "load": load, "rows": rows, "sequence": seq}, f, indent=1)
    print(md)
    print(f"wrote {stem}.md/.json ({time.perf_counter() - t:.0f} s)")


if __name__ == "__main__":
    main()
