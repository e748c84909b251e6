"""Two revisions of hlcreep side by side: per-run times and the change of outputs.

    python benchmarks/compare_revisions.py --base <git revision> [--repeat 9]

checks the base revision out into a temporary git worktree, then runs the
benchmark cases a-d (benchmarks/_common.py) at the same explicit step tolerance
(``--rtol``, default 1e-5) with both the base and the working tree, alternating between them in fresh interpreters so that both see the same
machine load, and reports for each case the median and the best wall time of a
run (error estimate included) and of its kernel, and the largest relative
change of the outputs (gdot, gamma, Gamma, sigma at the common output times,
relative to the largest |value| of each series).  Writes
results/benchmarks/revisions.md and .json.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import CASES, OUTDIR, ROOT  # noqa: E402

VARS = ("gdot", "gamma", "Gamma", "sigma")

# One interpreter per (revision, repetition): imports the hlcreep of its tree,
# runs every case once to compile/load the cache, then times each case once.
_WORKER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
import hlcreep
cases = json.loads(sys.argv[2])
out = {}
for name, c in cases.items():
    kw = dict(alpha=c["alpha"], s_d=c["s_d"], **json.loads(sys.argv[3]))
    if c["protocol"] == "creep":
        f = lambda: hlcreep.creep(dsigma=c["dsigma"], t_end=c["t_end"], **kw)
    else:
        f = lambda: hlcreep.startup(gdot=c["gdot"], strain_end=c["strain_end"], **kw)
    f()
    t0 = time.perf_counter()
    ds = f()
    wall = time.perf_counter() - t0
    out[name] = dict(wall=wall, kernel=float(ds.attrs["kernel_time"]), n_steps=int(ds.attrs["n_steps"]),
                     n_cells=int(ds.attrs["n_cells"]), t=ds.t.values.tolist(),
                     **{v: ds[v].values.tolist() for v in %r if v in ds})
print(json.dumps(out))
""" % (VARS,)


def _run(tree, cases, options):
    env = dict(os.environ, NUMBA_NUM_THREADS="1")
    res = subprocess.run([sys.executable, "-c", _WORKER, tree, json.dumps(cases),
                          json.dumps(options)], env=env, capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def max_rel_change(a, b):
    """Largest |a - b| over the common output times, relative to max |a|, over VARS."""
    ta, tb = np.asarray(a["t"]), np.asarray(b["t"])
    common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    worst = 0.0
    for v in VARS:
        if v in a and v in b:
            x, y = np.asarray(a[v])[ia], np.asarray(b[v])[ib]
            scale = np.nanmax(np.abs(x))
            if scale > 0:
                worst = max(worst, float(np.nanmax(np.abs(x - y)) / scale))
    return worst, common.size, ta.size, tb.size


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git revision to compare the working tree with")
    ap.add_argument("--repeat", type=int, default=9, help="interpreters per revision (default 9)")
    ap.add_argument("--rtol", type=float, default=1e-5,
                    help="the explicit step tolerance both revisions run at (default 1e-5)")
    args = ap.parse_args(argv)
    cases = {k: {kk: vv for kk, vv in c.items() if kk != "label"} for k, c in CASES.items()}
    with tempfile.TemporaryDirectory() as tmp:
        base = os.path.join(tmp, "base")
        subprocess.run(["git", "-C", ROOT, "worktree", "add", "--detach", "-q", base, args.base],
                       check=True)
        try:
            runs = {"base": [], "head": []}
            for k in range(args.repeat):
                for rev, tree in (("base", base), ("head", ROOT)):
                    runs[rev].append(_run(tree, cases, {"rtol": args.rtol}))
                    print(f"[{k + 1}/{args.repeat}] {rev} done", flush=True)
        finally:
            subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", base], check=False)
    rows = []
    for name in cases:
        r = {}
        for rev in ("base", "head"):
            wall = np.array([x[name]["wall"] for x in runs[rev]]) * 1e3
            kern = np.array([x[name]["kernel"] for x in runs[rev]]) * 1e3
            r[rev] = dict(wall_med=float(np.median(wall)), wall_min=float(wall.min()),
                          kernel_med=float(np.median(kern)), kernel_min=float(kern.min()),
                          n_steps=runs[rev][0][name]["n_steps"], n_cells=runs[rev][0][name]["n_cells"])
        change, n_common, n_base, n_head = max_rel_change(runs["base"][0][name], runs["head"][0][name])
        rows.append(dict(case=name, change=change, n_common=n_common, n_base=n_base, n_head=n_head, **r))
    os.makedirs(OUTDIR, exist_ok=True)
    lines = [f"# Revisions side by side: base {args.base} vs working tree (rtol {args.rtol:g})", "",
             f"{args.repeat} fresh interpreters per revision, alternating; times in ms "
             "(median / best), error estimate included in the wall time.", "",
             "| case | cells | steps | base wall | head wall | base kernel | head kernel | "
             "max rel. change of outputs |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        b, h = r["base"], r["head"]
        lines.append(f"| {r['case']} | {b['n_cells']} / {h['n_cells']} | {b['n_steps']} / {h['n_steps']} | "
                     f"{b['wall_med']:.2f} / {b['wall_min']:.2f} | {h['wall_med']:.2f} / {h['wall_min']:.2f} | "
                     f"{b['kernel_med']:.2f} / {b['kernel_min']:.2f} | {h['kernel_med']:.2f} / {h['kernel_min']:.2f} | "
                     f"{r['change']:.1e} ({r['n_common']} times) |")
    text = "\n".join(lines) + "\n"
    with open(os.path.join(OUTDIR, "revisions.md"), "w") as fh:
        fh.write(text)
    with open(os.path.join(OUTDIR, "revisions.json"), "w") as fh:
        json.dump(rows, fh, indent=1)
    print(text)


if __name__ == "__main__":
    main()
