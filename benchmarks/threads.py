"""One thread against two: the time of a run when its solves run side by side.

    python benchmarks/threads.py [--tols 1e-3,1e-5] [--repeat 3] [--paper 24]

The solves of an extrapolated attempt (three meshes, one or two looser step tolerances) are
independent of each other once the finest mesh's events and absorbing layer are
known (:func:`hlcreep.runner.with_comparisons`), so ``threads=2`` runs them on two
cores; a single run and its companion run one after the other.  Measured per point and tol, alternating between ``threads=1`` and
``threads=2`` in the same process so that both see the same machine load: the
median wall time of ``--repeat`` calls (error estimate and refinements included),
the attempts, and whether the two results are identical bit for bit (every data
variable and every attribute but the times).  Points: the creep cases of
benchmarks/tolerance.py (a-c, e-h) as that benchmark runs them, the first
``--paper`` creep points of the paper's range of benchmarks/tolerance_stress.py
(to t = 1e4, no stops, and again with the default steady and arrest stops), and the
default creep and start-up calls.

Writes results/benchmarks/threads.{md,json,png}.
"""

import argparse
import json
import os
import time
import warnings

import numpy as np

from _common import CASES, OUTDIR
from hlcreep.solution import differences
import tolerance as T
import tolerance_stress as TS


#: kinds of points and their names in the tables
KINDS = {"case": "benchmark cases", "paper": "paper range",
         "stops": "paper range, default stops"}


def timed(call, repeat):
    """(median wall time of ``repeat`` calls per thread count, last results)."""
    walls, out = {1: [], 2: []}, {}
    for _ in range(repeat):
        for threads in (1, 2):
            t0 = time.perf_counter()
            out[threads] = call(threads)
            walls[threads].append(time.perf_counter() - t0)
    return {k: float(np.median(v)) for k, v in walls.items()}, out


def points(n_paper):
    import hlcreep

    out = [("default creep (0.3, 0.28, dsigma 0.2)", None,
            lambda tol, th: hlcreep.creep(0.3, 0.28, dsigma=0.2, threads=th)),
           ("default start-up (0.2, 0.26, gdot 1e-2)", None,
            lambda tol, th: hlcreep.startup(0.2, 0.26, 1e-2, threads=th))]
    cases = {**CASES, **T.EXTRA}
    for name, case in cases.items():
        if case["protocol"] == "creep":
            out.append((f"case {name}: {case['label']}", "case",
                        lambda tol, th, case=case: T.run(case, tol=tol, threads=th)))
    creeps = [p for p in TS.points(n_paper, 0, which="paper") if p["protocol"] == "creep"]
    for p in creeps[:n_paper]:
        label = f"paper creep alpha={p['alpha']:.3f}, s_d={p['s_d']:.3f}, dsigma={p['dsigma']:.3f}"
        out.append((label, "paper", lambda tol, th, p=p: _with_threads(
            lambda: TS.run(p, tol, 600.0), th)))
    for p in creeps[:n_paper]:
        label = (f"paper creep alpha={p['alpha']:.3f}, s_d={p['s_d']:.3f}, "
                 f"dsigma={p['dsigma']:.3f}, default stops")
        out.append((label, "stops", lambda tol, th, p=p: hlcreep.creep(
            p["alpha"], p["s_d"], dsigma=p["dsigma"], t_end=TS.T_END, tol=tol, threads=th)))
    return out


def _with_threads(call, threads):
    from hlcreep.solver import using_threads

    with using_threads(threads):
        return call()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tols", default="1e-3,1e-5")
    ap.add_argument("--repeat", type=int, default=3, help="calls per thread count (median)")
    ap.add_argument("--paper", type=int, default=24, help="paper-range creep points")
    args = ap.parse_args(argv)
    tols = [float(x) for x in args.tols.split(",")]
    import hlcreep

    hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=1.0)  # compile / load the cache
    rows = []
    for label, kind, call in points(args.paper):
        for tol in (tols if kind else [None]):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                walls, out = timed(lambda th: call(tol, th), args.repeat)
            one, two = out[1], out[2]
            rec = dict(label=label, kind=kind or "default", tol=tol, wall_1=walls[1],
                       wall_2=walls[2], speedup=walls[1] / walls[2],
                       attempts=int(one.attrs.get("tol_attempts", 1)),
                       extrapolated=int("extrapolation_n_cells" in one.attrs),
                       identical=not differences(one, two))
            rows.append(rec)
            print(f"{label} tol {tol}: 1 thread {walls[1]:.3f} s, 2 threads {walls[2]:.3f} s "
                  f"(x{rec['speedup']:.2f}), {rec['attempts']} attempts, identical "
                  f"{rec['identical']}", flush=True)
    write(rows, tols, args)


def write(rows, tols, args):
    os.makedirs(OUTDIR, exist_ok=True)
    base = os.path.join(OUTDIR, "threads")
    with open(base + ".json", "w") as fh:
        json.dump(dict(rows=rows, args=vars(args)), fh, indent=1, default=float)
    lines = ["# One thread against two", "",
             f"`python benchmarks/threads.py --tols {args.tols} --repeat {args.repeat} --paper "
             f"{args.paper}`, {time.strftime('%Y-%m-%d')}, {os.cpu_count()} cores: median wall "
             "time of a run (error estimate and refinements included), the two thread counts "
             "alternating. identical: every data variable and attribute but the times equal "
             "bit for bit.", "",
             f"All {len(rows)} runs identical: {all(r['identical'] for r in rows)}.", "",
             "## Summary", "",
             "| points | tol | runs | median time, 1 / 2 threads | max time, 1 / 2 threads | "
             "median speed-up | runs <= 0.2 s, 1 / 2 threads |",
             "|---|---|---|---|---|---|---|"]
    for kind in KINDS:
        for tol in tols:
            rs = [r for r in rows if r["kind"] == kind and r["tol"] == tol]
            if not rs:
                continue
            w1, w2 = np.array([r["wall_1"] for r in rs]), np.array([r["wall_2"] for r in rs])
            lines.append(f"| {KINDS[kind]} | {tol:g} | "
                         f"{len(rs)} | {np.median(w1):.3f} / {np.median(w2):.3f} s | "
                         f"{w1.max():.2f} / {w2.max():.2f} s | "
                         f"{np.median(w1 / w2):.2f} | {(w1 <= 0.2).sum()} / {(w2 <= 0.2).sum()} |")
    lines += ["", "## Every run", "",
              "| point | tol | 1 thread | 2 threads | speed-up | attempts | extrapolated | "
              "identical |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        tol = "default" if r["tol"] is None else f"{r['tol']:g}"
        lines.append(f"| {r['label']} | {tol} | {r['wall_1']:.4f} s | {r['wall_2']:.4f} s | "
                     f"{r['speedup']:.2f} | {r['attempts']} | {r['extrapolated']} | "
                     f"{r['identical']} |")
    with open(base + ".md", "w") as fh:
        fh.write("\n".join(lines) + "\n")
    plot(rows, tols, base + ".png")
    print(f"wrote {base}.{{md,json,png}}")


def plot(rows, tols, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    for tol, marker in zip(tols, "os^v"):
        for kind, color in zip(KINDS, ("C0", "C1", "C2")):
            rs = [r for r in rows if r["kind"] == kind and r["tol"] == tol]
            if rs:
                ax.loglog([r["wall_1"] for r in rs], [r["wall_2"] for r in rs], marker,
                          color=color, ms=4, ls="none", label=f"{KINDS[kind]}, tol {tol:g}")
    lo = min(r["wall_2"] for r in rows) / 2
    hi = max(r["wall_1"] for r in rows) * 2
    ax.plot([lo, hi], [lo, hi], "k-", lw=0.8, label="equal")
    ax.plot([lo, hi], [lo / 2, hi / 2], "k--", lw=0.8, label="2x faster")
    ax.axhline(0.2, color="0.6", lw=0.8, ls=":")
    ax.set_xlabel("wall time, 1 thread (s)")
    ax.set_ylabel("wall time, 2 threads (s)")
    ax.set_title("creep runs, error estimate and refinements included")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=150)


if __name__ == "__main__":
    main()
