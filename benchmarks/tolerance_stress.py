"""Tolerance proportionality over random points: the stress test's (far beyond the
paper's range) or the paper's range: the error a run at ``tol`` achieves, against
the same point at a far tighter tol.

    python benchmarks/tolerance_stress.py [--creep 24] [--startup 12] [--tols 1e-2,1e-3,1e-4]
    python benchmarks/tolerance_stress.py --points paper      # -> tolerance_paper.{md,json}

``--points stress`` (default): the first points of the stress test's random group
(its generator and seed, benchmarks/stress.py: alpha 0.05-0.49, s_d 0.02-1, dsigma
-0.3-1.5, start-up gdot 1e-6-10).  ``--points paper``: uniform draws (seed
``PAPER_SEED``) over the range the default tol is promised on (:data:`PAPER_RANGE`:
alpha 0.2-0.4, s_d 0.22-0.34, dsigma 0.12-0.40; start-up gdot 1e-3-0.3,
log-uniform), near sigma_y^S and the long creep regimes included.  Creep runs to
t = 1e4 and start-up to strain 5 on fixed output times.
Each is run at every tol and once at ``--ref-tol`` (default 1e-5), the reference;
a point whose reference does not meet its tol within ``--ref-wall`` seconds is
reported and left out.  Measured per run, as benchmarks/tolerance.py: the relative
error of the response series, the strain and the observables (tau_m, tau_f,
gdot_min, gdot_inf; sigma_o, gamma_o), the run's own estimate, whether it met tol
or was flagged (``tol_met = 0``: the honest outcome of a budget that ran out), or
raised a clear error.  Errors below 3x the reference's own estimate are not
resolved and count as met.

Writes results/benchmarks/tolerance_stress.{md,json} (tolerance_paper.{md,json} for
the paper's range; ``--out`` names them).
"""

import argparse
import json
import os
import time
import warnings

import numpy as np

from _common import OUTDIR
import stress
from tolerance import _rel
from hlcreep.error_estimate import FLOORS

T_END = stress.T_END
STRAIN_END = stress.STRAIN_END
CREEP_OBS = ("tau_m", "tau_f", "gdot_min", "gdot_inf")
STARTUP_OBS = ("sigma_o", "gamma_o")


#: the stress test's default seed (its --seed)
SEED = 2018

#: seed of the paper-range points
PAPER_SEED = 2019
#: the range of the paper's figures, where the default tol is promised: (low, high) of
#: alpha, s_d and dsigma (creep) or gdot (start-up, drawn log-uniform)
PAPER_RANGE = dict(alpha=(0.2, 0.4), s_d=(0.22, 0.34), dsigma=(0.12, 0.40), gdot=(1e-3, 0.3))


def paper_points(n_creep, n_startup, seed=PAPER_SEED):
    """Points drawn uniformly over :data:`PAPER_RANGE` (gdot log-uniform)."""
    rng = np.random.default_rng(seed)
    R = PAPER_RANGE

    def u(key):
        return float(rng.uniform(*R[key]))

    creep = [dict(protocol="creep", alpha=u("alpha"), s_d=u("s_d"), dsigma=u("dsigma"),
                  kind="paper") for _ in range(n_creep)]
    startup = [dict(protocol="startup", alpha=u("alpha"), s_d=u("s_d"),
                    gdot=float(10 ** rng.uniform(*np.log10(R["gdot"]))), kind="paper")
               for _ in range(n_startup)]
    return creep + startup


def points(n_creep, n_startup, seed=SEED, which="stress"):
    if which == "paper":
        return paper_points(n_creep, n_startup)
    return stress.creep_points(n_creep, seed) + stress.startup_points(n_startup, seed)


def times_of(p):
    import hlcreep.solver as S

    if p["protocol"] == "creep":
        return S.output_times(T_END, 50)
    return np.linspace(0.0, STRAIN_END / p["gdot"], 501)[1:]


def run(p, tol, max_wall):
    import hlcreep

    kw = dict(tol=tol, times=times_of(p), max_wall=max_wall)
    if p["protocol"] == "creep":
        return hlcreep.creep(p["alpha"], p["s_d"], dsigma=p["dsigma"], t_end=T_END,
                             stop_on_steady=False, stop_on_arrest=False, **kw)
    return hlcreep.startup(p["alpha"], p["s_d"], p["gdot"], strain_end=STRAIN_END, **kw)


def observables(ds, protocol):
    import hlcreep

    if protocol == "creep":
        f = hlcreep.features(ds)
        return {k: (float(f[k]), float(f[f"{k}_err_est"]) if f"{k}_err_est" in f else np.nan)
                for k in CREEP_OBS}
    o = hlcreep.overshoot(ds)
    return {k: (float(o[k]), float(o[f"{k}_err_est"]) if f"{k}_err_est" in o else np.nan)
            for k in STARTUP_OBS}


def measure(ds, ref, protocol):
    """True errors of ``ds`` against ``ref`` (same output times), with the reference's own
    estimate (``ref_est``) and the run's estimates of the observables."""
    var = "gdot" if protocol == "creep" else "sigma"
    n = min(ds.sizes["t"], ref.sizes["t"])
    # relative errors as tol defines them (model units): a sample that hardly flows has
    # a rate of ~1e-23 decaying into round-off and a strain of round-off
    out = dict(series=_rel(ds[var].values[:n], ref[var].values[:n], FLOORS[var]),
               strain=_rel(ds.gamma.values[1:n], ref.gamma.values[1:n], FLOORS["gamma"]),
               ref_est=float(ref.attrs["err_est_total"]))
    mine, theirs = observables(ds, protocol), observables(ref, protocol)
    for k, (v, e) in mine.items():
        r = theirs[k][0]
        if np.isfinite(v) and np.isfinite(r) and r != 0:
            out[k] = abs(v / r - 1)
            out[k + "_est"] = e / abs(r)
        elif np.isfinite(v) != np.isfinite(r):
            out[k] = np.inf  # one has it, the other not
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--from-json", default=None,
                    help="rewrite the tables of a stored run (its .json) without running")
    ap.add_argument("--creep", type=int, default=24, help="creep points (default 24)")
    ap.add_argument("--startup", type=int, default=12, help="start-up points (default 12)")
    ap.add_argument("--tols", default="1e-2,1e-3,1e-4")
    ap.add_argument("--ref-tol", type=float, default=1e-5)
    ap.add_argument("--ref-wall", type=float, default=120.0,
                    help="kernel seconds a reference may take (default 120)")
    ap.add_argument("--wall", type=float, default=60.0,
                    help="kernel seconds a run may take (default 60)")
    ap.add_argument("--points", choices=("stress", "paper"), default="stress",
                    help="the stress test's random points (default) or the paper's range")
    ap.add_argument("--threads", type=int, default=None,
                    help="threads of a run (default: hlcreep's, 2 on two cores or more)")
    ap.add_argument("--out", default=None,
                    help="name of the written files under results/benchmarks/ (default "
                         "tolerance_stress, or tolerance_paper with --points paper)")
    args = ap.parse_args(argv)
    if args.from_json:
        with open(args.from_json) as fh:
            stored = json.load(fh)
        args = argparse.Namespace(**{"points": "stress", "threads": 1, **stored["args"],
                                     "out": args.out or stored["args"]["out"]})
        write(stored["rows"], stored["references"], [float(x) for x in args.tols.split(",")],
              args)
        return
    if args.out is None:
        args.out = "tolerance_paper" if args.points == "paper" else "tolerance_stress"
    from hlcreep.solver import default_threads, using_threads

    args.threads = args.threads or default_threads()
    with using_threads(args.threads):
        measure_all(args)


def measure_all(args):
    tols = [float(x) for x in args.tols.split(",")]
    import hlcreep

    hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=1.0)  # compile / load the cache
    rows, refs = [], []
    for i, p in enumerate(points(args.creep, args.startup, which=args.points)):
        label = ", ".join(f"{k}={p[k]:.4g}" for k in ("alpha", "s_d", "dsigma", "gdot") if k in p)
        label = f"{p['protocol']} {label}"
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            t0 = time.perf_counter()
            try:
                ref = run(p, args.ref_tol, args.ref_wall)
            except (ValueError, RuntimeError) as exc:
                refs.append(dict(point=i, label=label, status=f"error: {exc}"[:160]))
                print(f"[{i}] {label}: reference failed: {exc}", flush=True)
                continue
            ref_wall = time.perf_counter() - t0
        if ref.attrs["tol_met"] != 1:
            refs.append(dict(point=i, label=label, status="reference tol not met",
                             est=float(ref.attrs["err_est_total"]), wall=ref_wall))
            print(f"[{i}] {label}: reference did not meet {args.ref_tol:g} "
                  f"({ref.attrs['err_est_total']:.1e}, {ref_wall:.1f} s)", flush=True)
            continue
        refs.append(dict(point=i, label=label, status="ok", wall=ref_wall,
                         est=float(ref.attrs["err_est_total"])))
        for tol in tols:
            rec = dict(point=i, label=label, protocol=p["protocol"], tol=tol)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                try:
                    ds = run(p, tol, args.wall)
                except (ValueError, RuntimeError) as exc:
                    rec.update(outcome="error", error=str(exc)[:160], wall=time.perf_counter() - t0)
                    rows.append(rec)
                    print(f"[{i}] {label} tol {tol:g}: clear error: {exc}", flush=True)
                    continue
                rec["wall"] = time.perf_counter() - t0
            m = measure(ds, ref, p["protocol"])
            keys = ["series", "strain"] + [k for k in (CREEP_OBS + STARTUP_OBS) if k in m]
            worst = max(m[k] for k in keys)
            rec.update(m, worst=worst, est=float(ds.attrs["err_est_total"]),
                       outcome="met" if ds.attrs["tol_met"] == 1 else "flagged",
                       attempts=int(ds.attrs["tol_attempts"]),
                       extrapolated=int("extrapolation_n_cells" in ds.attrs))
            rows.append(rec)
            print(f"[{i}] {label} tol {tol:g}: {rec['outcome']}, worst {worst:.1e} "
                  f"(series {m['series']:.1e}), est {rec['est']:.1e}, ref est {m['ref_est']:.1e}, "
                  f"{rec['attempts']} attempts, {rec['wall']:.2f} s", flush=True)
    write(rows, refs, tols, args)


def _resolved(r, key):
    """The error is above what the reference resolves (3x its own estimate)."""
    return r[key] > 3.0 * r["ref_est"]


def write(rows, refs, tols, args):
    os.makedirs(OUTDIR, exist_ok=True)
    with open(os.path.join(OUTDIR, args.out + ".json"), "w") as fh:
        json.dump(dict(rows=rows, references=refs, args=vars(args)), fh, indent=1, default=float)
    ok_refs = sum(r["status"] == "ok" for r in refs)
    where = ("random points of the paper's range" if args.points == "paper"
             else "the stress test's random points")
    lines = [f"# Tolerance proportionality over {where}: tol {args.tols}", "",
             f"`python benchmarks/tolerance_stress.py --points {args.points} --creep "
             f"{args.creep} --startup {args.startup} --tols {args.tols} --ref-tol "
             f"{args.ref_tol:g}`: {len(refs)} "
             f"points, {ok_refs} with a "
             f"reference at tol {args.ref_tol:g}. worst = the largest relative error over the "
             "response series, the strain and the observables; an error below 3x the "
             "reference's own estimate counts as within tol (not resolved). Times on "
             f"{args.threads} thread(s).", "",
             "| tol | runs | met / flagged / clear error | within tol | within 3 tol | "
             "median worst/tol | max worst/tol | flagged runs within 3 tol | median true/est "
             "(series) | true/est in [1/10, 3] (resolved, series and observables) | "
             "median time | max time |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for tol in tols:
        rs = [r for r in rows if r["tol"] == tol]
        if not rs:
            continue
        done = [r for r in rs if r["outcome"] != "error"]
        met = [r for r in done if r["outcome"] == "met"]
        flagged = [r for r in done if r["outcome"] == "flagged"]
        w = np.array([r["worst"] / tol if r["worst"] > 3 * r["ref_est"] else 0.0 for r in met])
        wf = np.array([r["worst"] / tol for r in flagged])
        ratios = []
        for r in done:
            if _resolved(r, "series") and r["est"] > 0:
                ratios.append(r["series"] / r["est"])
            for k in CREEP_OBS + STARTUP_OBS:
                e = r.get(k + "_est", np.nan)
                if k in r and np.isfinite(r[k]) and np.isfinite(e) and e > 0 and _resolved(r, k):
                    ratios.append(r[k] / e)
        ratios = np.array(ratios)
        te = np.array([r["series"] / r["est"] for r in done if _resolved(r, "series") and r["est"] > 0])
        tm = np.array([r["wall"] for r in done])
        inside = np.mean((ratios >= 0.1) & (ratios <= 3.0)) * 100 if ratios.size else np.nan
        flagged_ok = f"{np.mean(wf <= 3) * 100:.0f}% of {len(flagged)}" if wf.size else "none flagged"
        lines.append(
            f"| {tol:g} | {len(rs)} | {len(met)} / {len(flagged)} / {len(rs) - len(done)} | "
            f"{np.mean(w <= 1) * 100:.0f}% | {np.mean(w <= 3) * 100:.0f}% | "
            f"{np.median(w):.2f} | {w.max() if w.size else np.nan:.2f} | "
            f"{flagged_ok} | "
            f"{np.median(te) if te.size else np.nan:.2f} | {inside:.0f}% of {ratios.size} | "
            f"{np.median(tm) * 1e3:.0f} ms | {tm.max():.2f} s |")
    lines += ["", "Within tol and within 3 tol count the runs that met tol (flagged runs "
              "report their miss).", "", "| point | tol | outcome | worst | series | strain | "
              "observables | est | ref est | attempts | extrapolated | time |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r["outcome"] == "error":
            lines.append(f"| {r['label']} | {r['tol']:g} | clear error: {r['error']} | | | | | | "
                         "| | | |")
            continue
        obs = ", ".join(f"{k} {r[k]:.1e}" for k in CREEP_OBS + STARTUP_OBS if k in r)
        lines.append(f"| {r['label']} | {r['tol']:g} | {r['outcome']} | {r['worst']:.1e} | "
                     f"{r['series']:.1e} | {r['strain']:.1e} | {obs} | {r['est']:.1e} | "
                     f"{r['ref_est']:.1e} | {r['attempts']} | {r['extrapolated']} | "
                     f"{r['wall']:.2f} s |")
    bad = [r for r in refs if r["status"] != "ok"]
    if bad:
        lines += ["", "Points without a reference: " + "; ".join(
            f"{r['label']} ({r['status']})" for r in bad)]
    text = "\n".join(lines) + "\n"
    with open(os.path.join(OUTDIR, args.out + ".md"), "w") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
