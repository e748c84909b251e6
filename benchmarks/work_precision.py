"""Work-precision benchmark: the default solver against the paper's explicit scheme.

For each benchmark case (see ``_common.CASES``) and each method, wall time
(median of repeats; compilation excluded and reported separately) against the
error with respect to the converged reference (``reference.py``):

* ``paper``: the paper's explicit scheme (``scheme="paper"``, L = 5, default
  smoothing xi1 = 2 ds, xi2 = 1/(2 ds)) at N in {1024, 2048, 4096, 8192} with dt
  at its stability limit, ``dt = 0.9 ds^2 / (2 alpha Gamma_max)`` with Gamma_max
  the largest plastic rate of the reference run (halved and retried if the
  guard still trips);
* ``paper (published)``: the paper's own settings N = 8192, dt = 1e-5;
* ``fv``: the default solver (``scheme="fv"``, default mesh tied to rtol) at
  rtol = 1e-2 ... 1e-8;
* ``fv, mesh_scale=s``: the same solver with the mesh set apart from rtol
  (``mesh_scale`` in {2, 1.4, 1, 0.7, 0.5, 0.25}) at rtol = 1e-2 ... 1e-4: the
  mesh error dominates, so a finer mesh with a looser rtol is often cheaper for
  the same accuracy (all fv rows include the companion error estimate);
* ``fv mesh``: the default solver on the reference's coarser mesh levels 0 and
  1 at rtol = 1e-9 (pure mesh error).

An explicit run whose full horizon needs more than ``--paper-max-steps`` steps
is run to that many steps only; its cost is extrapolated linearly (the cost of
the explicit scheme is exactly linear in the number of steps), errors are
measured over the reached window, and the table says so (column ``run``).

Errors: relative error of tau_f and tau_m; max relative error of gdot(t) over
the log-spaced times (50 per decade, 1e-2 .. t reached); relative error of the
final strain; for start-up the overshoot sigma_o, its strain and the max
relative error of sigma(t).  ``est`` is the solver's own error estimate:
``err_est * rtol`` (err_est = the largest local error estimate in units of
the tolerance; the explicit scheme has none).

Usage: python benchmarks/work_precision.py [--quick] [--cases a,b,c,d]
Outputs results/benchmarks/work_precision.{nc,md,png,pdf}.
"""

import argparse
import json
import os
import time

import numpy as np
import xarray as xr

from _common import CASES, OUTDIR, case_times, features, run_case, timed
import reference as R

RTOLS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
MESH_SCALES = (2.0, 1.4, 1.0, 0.7, 0.5, 0.25)
MESH_RTOLS = (1e-2, 1e-3, 1e-4)
PAPER_N = (1024, 2048, 4096, 8192)


def log(msg):
    print(time.strftime("%H:%M:%S"), msg, flush=True)


def rel(a, b):
    return abs(a - b) / abs(b) if np.isfinite(a) and np.isfinite(b) else np.nan


def errors(ds, ref, name, case):
    """Errors of one run against the reference."""
    sfx = "_" + name
    tref = ref["t" + sfx].values
    f = features(ds)
    t = ds.t.values
    n = min(len(t), len(tref))
    if not np.allclose(t[:n], tref[:n], rtol=1e-12):
        raise RuntimeError("output times differ from the reference's")
    out = {}
    if case["protocol"] == "creep":
        # the 50-per-decade subset of the dense grid (the contract's default output)
        k = np.round(np.log10(t[:n]) * 50, 6)
        sub = np.isclose(k, np.round(k))
        g = ds.gdot.values[:n][sub]
        gr = ref["gdot" + sfx].values[:n][sub]
        out["err_series"] = float(np.nanmax(np.abs(g / gr - 1.0)))
        for key in ("tau_f", "tau_m"):
            out["err_" + key] = rel(f[key], float(ref[key + sfx])) if n == len(tref) or \
                (np.isfinite(f[key]) and f[key] < 0.9 * t[n - 1]) else np.nan
    else:
        s = ds.sigma.values[:n]
        sr = ref["sigma" + sfx].values[:n]
        out["err_series"] = float(np.nanmax(np.abs(s / sr - 1.0)))
        if n == len(tref) or (np.isfinite(f["strain_o"]) and f["strain_o"] < 0.9 * ds.gamma.values[n - 1]):
            out["err_sigma_o"] = rel(f["sigma_o"], float(ref["sigma_o" + sfx]))
            out["err_strain_o"] = rel(f["strain_o"], float(ref["strain_o" + sfx]))
    out["err_gamma_end"] = rel(float(ds.gamma.values[n - 1]), float(ref["gamma" + sfx].values[n - 1]))
    out["t_reached"] = float(t[n - 1])
    out.update({"value_" + k: v for k, v in f.items()})
    return out


def paper_dt(N, case, ref, name, L=5.0, safety=0.9):
    ds_ = 2.0 * L / N
    D = case["alpha"] * float(ref.attrs["Gamma_max_" + name])
    return safety * ds_ ** 2 / (2.0 * D)


def run_paper(case, ref, name, N, dt, max_steps, repeats):
    """One explicit-scheme entry (full horizon or a fraction), with retries on the guard."""
    from hlcreep.paper_scheme import PaperSchemeError

    times_full = case_times(case)
    t_full = times_full[-1]
    for _attempt in range(4):
        n_full = int(np.ceil(t_full / dt))
        frac = min(1.0, max_steps / n_full)
        t_run = t_full if frac >= 1.0 else float(times_full[times_full <= frac * t_full][-1])
        times = times_full[times_full <= t_run]
        c = dict(case)
        if c["protocol"] == "creep":
            c["t_end"] = t_run
        else:
            c["strain_end"] = t_run * c["gdot"]
        try:
            est = n_full * frac * 12e-6 * N / 8192
            rep = repeats if est < 3.0 else 1
            ds, wall, walls = timed(lambda: run_case(c, scheme="paper", N=N, dt=dt, times=times), rep)
            break
        except PaperSchemeError as e:
            log(f"    paper N={N} dt={dt:.3g}: guard tripped ({str(e)[:80]}...), halving dt")
            dt *= 0.5
    else:
        raise RuntimeError("paper scheme unstable after retries")
    e = errors(ds, ref, name, case)
    n_done = int(ds.attrs["n_steps"])
    return dict(e, method="paper", N=N, dt=dt, rtol=np.nan, n_cells=N, n_steps=n_done,
                fraction=n_done / n_full, wall=wall, repeats=len(walls),
                wall_full=wall * n_full / n_done, kernel_time=float(ds.attrs["kernel_time"]),
                est=np.nan, est_feature=np.nan, est_local=np.nan,
                us_per_step=1e6 * float(ds.attrs["kernel_time"]) / n_done)


def solver_estimates(ds, case):
    """The solver's own error estimates (companion run at 10 x rtol): series and feature."""
    import hlcreep

    if case["protocol"] == "creep":
        series = float(ds.attrs.get("err_est_gdot", np.nan))
        f = hlcreep.features(ds)
        feat = float(f.tau_f_err_est / f.tau_f) if "tau_f_err_est" in f else np.nan
    else:
        series = float(ds.attrs.get("err_est_sigma", np.nan))
        if "sigma_companion" in ds:
            so = float(hlcreep.overshoot(ds).sigma_o)
            soc = float(hlcreep.overshoot(ds.assign(sigma=ds.sigma_companion)).sigma_o)
            feat = abs(so - soc) / 3.0 / abs(so)
        else:
            feat = np.nan
    return series, feat


def run_fv(case, ref, name, repeats, rtol, mesh_scale=None, **mesh):
    kw = dict(mesh) if mesh_scale is None else dict(mesh, mesh_scale=mesh_scale)
    ds, wall, walls = timed(lambda: run_case(case, rtol=rtol, **kw), repeats)
    e = errors(ds, ref, name, case)
    est_series, est_feature = solver_estimates(ds, case)
    method = "fv mesh" if mesh else ("fv" if mesh_scale is None else f"fv, mesh_scale={mesh_scale:g}")
    return dict(e, method=method, N=int(ds.attrs["n_cells"]), dt=np.nan,
                mesh_scale=float(ds.attrs["mesh_scale"]), rtol=rtol,
                n_cells=int(ds.attrs["n_cells"]), n_steps=int(ds.attrs["n_steps"]),
                fraction=1.0, wall=wall, repeats=len(walls), wall_full=wall,
                kernel_time=float(ds.attrs["kernel_time"]),
                est=est_series, est_feature=est_feature, est_local=float(ds.attrs["err_est"]) * rtol,
                us_per_step=np.nan)


def compile_overheads(case):
    """First-call cost minus a warm call, per scheme (numba compile or cache load)."""
    out = {}
    c = dict(case, t_end=1.0) if case["protocol"] == "creep" else dict(case, strain_end=0.01)
    times = case_times(c)
    for scheme, kw in (("fv", dict(rtol=1e-3)), ("paper", dict(scheme="paper", N=256, dt=1e-4))):
        t0 = time.perf_counter()
        run_case(c, times=times, **kw)
        first = time.perf_counter() - t0
        _, warm, _ = timed(lambda: run_case(c, times=times, **kw), 3)
        out[scheme] = first - warm
    return out


def speedups(rows):
    """At the tau_f (sigma_o) error of the paper's published settings: the cheapest fv
    run (any rtol, any mesh scale; its companion estimate included in the time) whose
    true error is at most that error, and the ratio of times.  ``by_estimate``: the
    cheapest fv run whose *own* error estimate is at most that error (what a user
    without a reference would pick), with its true error."""
    res = {}
    for name in CASES:
        key = "err_tau_f" if CASES[name]["protocol"] == "creep" else "err_sigma_o"
        pub = [r for r in rows if r["case"] == name and r["method"] == "paper (published)"]
        fv = [r for r in rows if r["case"] == name and r["method"].startswith("fv")
              and r["method"] != "fv mesh"]
        if not pub or not np.isfinite(pub[0].get(key, np.nan)):
            continue
        target = pub[0][key]
        entry = dict(target=target, paper_wall=pub[0]["wall_full"], paper_fraction=pub[0]["fraction"])
        for label, ok in (("", lambda r: np.isfinite(r.get(key, np.nan)) and r[key] <= target),
                          ("est_", lambda r: np.isfinite(r["est_feature"]) and r["est_feature"] <= target
                           and np.isfinite(r.get(key, np.nan)))):
            good = [r for r in fv if ok(r)]
            if not good:
                continue
            best = min(good, key=lambda r: r["wall"])
            entry.update({label + "fv_method": best["method"], label + "fv_rtol": best["rtol"],
                          label + "fv_cells": best["n_cells"], label + "fv_err": best[key],
                          label + "fv_est": best["est_feature"], label + "fv_wall": best["wall"],
                          label + "speedup": pub[0]["wall_full"] / best["wall"]})
        if "speedup" in entry:
            res[name] = entry
    return res


def fmt(x, f=".1e"):
    return "—" if x is None or not np.isfinite(x) else format(x, f)


def markdown(rows, spd, comp, args):
    lines = [f"Work-precision benchmark (`python benchmarks/work_precision.py"
             f"{' --quick' if args.quick else ''}`), {time.strftime('%Y-%m-%d')}. "
             "Errors are relative, against the Richardson-extrapolated reference "
             "(`results/benchmarks/reference.nc`). Times: median of repeats (column k), "
             "compile excluded; fv runs (their companion included) on "
             f"{args.threads} thread(s). For partial explicit runs (`run` < 100%) the "
             "full-horizon time is extrapolated linearly from the measured fraction and the "
             "errors cover the reached window only.", ""]
    for name, case in CASES.items():
        rs = [r for r in rows if r["case"] == name]
        if not rs:
            continue
        creep = case["protocol"] == "creep"
        lines += [f"### case {name}: {case['label']}" +
                  (f", t_end = {case['t_end']:g}" if creep else f", strain_end = {case['strain_end']:g}"), ""]
        if creep:
            lines += ["| method | N / cells | dt or rtol | steps | run | k | wall [s] | full horizon [s] | "
                      "err tau_f | err tau_m | max err gdot | err gamma(t_end) | est | true/est (gdot) |",
                      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        else:
            lines += ["| method | N / cells | dt or rtol | steps | run | k | wall [s] | full horizon [s] | "
                      "err sigma_o | err strain_o | max err sigma | err gamma_end | est | true/est (sigma) |",
                      "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rs:
            par = f"dt={r['dt']:.3g}" if r["method"].startswith("paper") else f"rtol={r['rtol']:.0e}"
            k1, k2 = ("err_tau_f", "err_tau_m") if creep else ("err_sigma_o", "err_strain_o")
            ratio = r["err_series"] / r["est"] if np.isfinite(r["est"]) and r["est"] > 0 else np.nan
            lines.append(
                f"| {r['method']} | {r['n_cells']} | {par} | {r['n_steps']} | {100 * r['fraction']:.0f}% | "
                f"{r['repeats']} | {fmt(r['wall'], '.3g')} | {fmt(r['wall_full'], '.3g')} | "
                f"{fmt(r.get(k1))} | {fmt(r.get(k2))} | {fmt(r['err_series'])} | "
                f"{fmt(r['err_gamma_end'])} | {fmt(r['est'])} | {fmt(ratio, '.2g')} |")
        lines.append("")
    lines += ["### speed-up at the error of the paper's settings (N=8192, dt=1e-5)", "",
              "Cheapest fv run (time includes its companion error estimate) whose true error is "
              "at most the paper's; second block: cheapest whose *own estimate* is at most the "
              "paper's error (what a user without a reference would pick).", "",
              "| case | paper's error (tau_f / sigma_o) | paper time, full horizon [s] | selected by | "
              "fv run | cells | its true error | its estimate | its time [s] | speed-up |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for name, s in spd.items():
        for label, by in (("", "true error"), ("est_", "own estimate")):
            if label + "speedup" not in s:
                continue
            lines.append(
                f"| {name} | {s['target']:.2e} | {s['paper_wall']:.3g}"
                f"{' (extrapolated)' if s['paper_fraction'] < 1 else ''} | {by} | "
                f"{s[label + 'fv_method']}, rtol={s[label + 'fv_rtol']:.0e} | {s[label + 'fv_cells']} | "
                f"{s[label + 'fv_err']:.2e} | {fmt(s[label + 'fv_est'], '.2e')} | "
                f"{s[label + 'fv_wall']:.3g} | {s[label + 'speedup']:.3g} |")
    lines += ["", "Compilation / cache-load overhead of the first call (excluded above): " +
              ", ".join(f"{k}: {v:.2f} s" for k, v in comp.items()), ""]
    return "\n".join(lines)


def plot(rows, path_base):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [n for n in CASES if any(r["case"] == n for r in rows)]
    fig, axes = plt.subplots(2, len(names), figsize=(4.2 * len(names), 7.5), squeeze=False)
    styles = {"paper": ("C3", "o-"), "paper (published)": ("k", "*"), "fv": ("C0", "s-"),
              "fv mesh": ("C2", "^-")}
    cmap = plt.get_cmap("viridis")
    for i, sc in enumerate(MESH_SCALES):  # rtol sweeps at a fixed mesh: thin lines
        styles[f"fv, mesh_scale={sc:g}"] = (cmap(i / max(1, len(MESH_SCALES) - 1)), ".--")
    for j, name in enumerate(names):
        creep = CASES[name]["protocol"] == "creep"
        for i, (key, lab) in enumerate(((("err_tau_f", "rel. error of tau_f") if creep else
                                         ("err_sigma_o", "rel. error of sigma_o")),
                                        ("err_series", "max rel. error of " + ("gdot(t)" if creep else "sigma(t)")))):
            ax = axes[i, j]
            for m, (col, st) in styles.items():
                rs = [r for r in rows if r["case"] == name and r["method"] == m
                      and np.isfinite(r.get(key, np.nan)) and r.get(key, 0) > 0]
                if not rs:
                    continue
                x = [r[key] for r in rs]
                y = [r["wall_full"] for r in rs]
                ax.loglog(x, y, st, color=col, label=m, ms=10 if m == "paper (published)" else 5,
                          lw=0.8 if "mesh_scale" in m else 1.5)
                for r in rs:
                    if r["fraction"] < 1:
                        ax.loglog(r[key], r["wall_full"], "o", mfc="none", mec="k", ms=10)
            ax.set_xlabel(lab)
            ax.set_ylabel("wall time [s] (full horizon)")
            ax.set_title(f"case {name}", fontsize=9)
            ax.grid(True, which="both", alpha=0.3)
            if i == 0 and j == 0:
                ax.legend(fontsize=6)
    fig.suptitle("hlcreep work-precision (open circles: cost extrapolated from a partial run)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path_base + ".png", dpi=120)
    fig.savefig(path_base + ".pdf", metadata={"CreationDate": None})
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a ~2-minute version")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--paper-max-steps", type=float, default=None,
                    help="step budget per explicit run (default 4e6; quick 2e5)")
    ap.add_argument("--repeats", type=int, default=None)
    ap.add_argument("--threads", type=int, default=1,
                    help="threads of an fv run (default 1: the paper's scheme runs on one, "
                         "and the times compare one core with one core)")
    args = ap.parse_args()
    from hlcreep.solver import using_threads

    with using_threads(args.threads):
        measure(args)


def measure(args):
    cases = args.cases.split(",")
    max_steps = args.paper_max_steps or (2e5 if args.quick else 4e6)
    repeats = args.repeats or (3 if args.quick else 5)
    paper_N = (1024, 2048) if args.quick else PAPER_N
    rtols = (1e-2, 1e-4, 1e-6) if args.quick else RTOLS
    t_start = time.perf_counter()
    ref = R.load_or_compute(cases, log=log)
    comp = compile_overheads(CASES[cases[0]])
    log(f"compile/load overheads: {comp}")
    rows = []
    for name in cases:
        case = CASES[name]
        log(f"case {name}: {case['label']}")
        for rtol in rtols:
            r = run_fv(case, ref, name, repeats, rtol)
            rows.append(dict(r, case=name))
            log(f"  fv rtol={rtol:.0e}: {r['n_cells']} cells {r['n_steps']} steps {r['wall']:.4f} s "
                f"err_series={r['err_series']:.2e} " + " ".join(
                    f"{k}={r[k]:.2e}" for k in ("err_tau_f", "err_sigma_o") if k in r))
        for sc in (() if args.quick else MESH_SCALES):
            for rtol in MESH_RTOLS:
                r = run_fv(case, ref, name, repeats, rtol, mesh_scale=sc)
                rows.append(dict(r, case=name))
                log(f"  fv mesh_scale={sc:g} rtol={rtol:.0e}: {r['n_cells']} cells {r['n_steps']} steps "
                    f"{r['wall']:.4f} s err_series={r['err_series']:.2e} " + " ".join(
                        f"{k}={r[k]:.2e}" for k in ("err_tau_f", "err_sigma_o") if k in r))
        if not args.quick:
            for k in (0, 1):
                r = run_fv(case, ref, name, 1, R.REF_RTOL, **R.mesh_level(k))
                rows.append(dict(r, case=name, method="fv mesh"))
                log(f"  fv mesh level {k}: {r['n_cells']} cells {r['wall']:.3f} s err_series={r['err_series']:.2e}")
        for N in paper_N:
            r = run_paper(case, ref, name, N, paper_dt(N, case, ref, name), max_steps, repeats)
            rows.append(dict(r, case=name))
            log(f"  paper N={N} dt={r['dt']:.3g}: {r['n_steps']} steps ({100 * r['fraction']:.0f}%) "
                f"{r['wall']:.2f} s -> full {r['wall_full']:.1f} s, {r['us_per_step']:.2f} us/step, "
                f"err_series={r['err_series']:.2e} " + " ".join(
                    f"{k}={r[k]:.2e}" for k in ("err_tau_f", "err_sigma_o") if k in r))
        r = run_paper(case, ref, name, 8192, 1e-5, max_steps, repeats)
        rows.append(dict(r, case=name, method="paper (published)"))
        log(f"  paper published N=8192 dt=1e-5: {r['n_steps']} steps ({100 * r['fraction']:.0f}%) "
            f"{r['wall']:.2f} s -> full {r['wall_full']:.1f} s err_series={r['err_series']:.2e} " + " ".join(
                f"{k}={r[k]:.2e}" for k in ("err_tau_f", "err_sigma_o") if k in r))
    spd = speedups(rows)
    os.makedirs(OUTDIR, exist_ok=True)
    base = os.path.join(OUTDIR, "work_precision" + ("_quick" if args.quick else ""))
    keys = sorted({k for r in rows for k in r})
    data = {}
    for k in keys:
        vals = [r.get(k, np.nan) for r in rows]
        if all(isinstance(v, str) for v in vals):
            data[k] = ("run", np.array(vals, dtype=str))
        else:
            data[k] = ("run", np.array(vals, dtype=float))
    out = xr.Dataset(data)
    out.attrs.update(speedups=json.dumps(spd), compile_overhead=json.dumps(comp),
                     paper_max_steps=float(max_steps), repeats=repeats, quick=int(args.quick),
                     total_wall=time.perf_counter() - t_start)
    out.to_netcdf(base + ".nc")
    md = markdown(rows, spd, comp, args)
    with open(base + ".md", "w") as fh:
        fh.write(md)
    plot(rows, base)
    print(md)
    log(f"total {time.perf_counter() - t_start:.0f} s; wrote {base}.{{nc,md,png,pdf}}")


if __name__ == "__main__":
    main()
