"""Tolerance proportionality: the error a run achieves against the tol it was given.

    python benchmarks/tolerance.py [--tols 1e-2,1e-3,1e-4,1e-5,1e-6] [--budget 120]

For the benchmark cases a-d and six further points of the paper's range, each
run at each tol is compared with a converged reference (three mesh levels at
rtol = 1e-9, Richardson-extrapolated: benchmarks/reference.py; the further
points' references go to results/benchmarks/reference_tol.nc).  Measured per
run: the true relative error of the response (gdot under stress, sigma under
rate), of the strain, and of the observables (tau_m, tau_f, gdot_min, gdot_inf
for creep; sigma_o, gamma_o for start-up), the run's own estimate
(``err_est_total``), its time (error estimate and refinements included), cells
and attempts.  A case is not run at tighter tols once a run took longer than
``--budget`` seconds.  Errors below the reference's own error bound are not
meaningful and are reported as "< ref".

Writes results/benchmarks/tolerance.{md,json,png}.
"""

import argparse
import json
import os
import time
import warnings

import numpy as np
import xarray as xr

from _common import CASES, OUTDIR
import reference as R

from hlcreep.workflow.warmup import warm_up

#: the further points (the paper's range: alpha 0.2-0.4, s_d 0.22-0.34, dsigma
#: 0.12-0.40; start-up gdot 1e-3-0.3); t_end brackets tau_f
EXTRA = {
    "e": dict(protocol="creep", alpha=0.2, s_d=0.26, dsigma=0.14, t_end=60.0,
              label="alpha=0.2, s_d=0.26, dsigma=0.14 (long creep regime)"),
    "f": dict(protocol="creep", alpha=0.4, s_d=0.30, dsigma=0.30, t_end=40.0,
              label="alpha=0.4, s_d=0.30, dsigma=0.30"),
    "g": dict(protocol="creep", alpha=0.3, s_d=0.34, dsigma=0.12, t_end=100.0,
              label="alpha=0.3, s_d=0.34, dsigma=0.12"),
    "h": dict(protocol="creep", alpha=0.2, s_d=0.22, dsigma=0.40, t_end=20.0,
              label="alpha=0.2, s_d=0.22, dsigma=0.40"),
    "i": dict(protocol="startup", alpha=0.3, s_d=0.30, gdot=0.1, strain_end=1.5,
              label="start-up alpha=0.3, s_d=0.30, gdot=0.1"),
    "j": dict(protocol="startup", alpha=0.4, s_d=0.22, gdot=1.0e-3, strain_end=1.5,
              label="start-up alpha=0.4, s_d=0.22, gdot=1e-3"),
}
EXTRA_PATH = os.path.join(OUTDIR, "reference_tol.nc")


def references(log=print):
    ref = R.load_or_compute(list(CASES), log=log)
    have = None
    if os.path.exists(EXTRA_PATH):
        with xr.open_dataset(EXTRA_PATH) as f:
            have = f.load()
    parts = [have] if have is not None else []
    for name, case in EXTRA.items():
        if have is not None and f"case_{name}" in have.attrs:
            continue
        log(f"computing reference for case {name}: {case['label']}")
        parts.append(R.compute_case(name, case, log=log)[0])
    extra = xr.merge(parts, combine_attrs="no_conflicts")
    tmp = EXTRA_PATH + ".part"
    extra.to_netcdf(tmp)
    os.replace(tmp, EXTRA_PATH)
    return xr.merge([ref, extra], combine_attrs="drop_conflicts")


def run(case, **kw):
    import hlcreep
    from _common import case_times

    times = case_times(case)
    if case["protocol"] == "creep":
        return hlcreep.creep(case["alpha"], case["s_d"], dsigma=case["dsigma"], t_end=case["t_end"],
                             times=times, stop_on_steady=False, stop_on_arrest=False, **kw)
    return hlcreep.startup(case["alpha"], case["s_d"], case["gdot"], strain_end=case["strain_end"],
                           times=times, **kw)


def _rel(y, r, floor=0.0):
    """Largest |y - r| relative to max(|r|, 1e-6 max |r|, floor)."""
    y, r = np.asarray(y, float), np.asarray(r, float)
    scale = np.maximum(np.maximum(np.abs(r), 1e-6 * np.nanmax(np.abs(r))), floor)
    return float(np.nanmax(np.abs(y - r) / scale))


def reference_observables(ref, name, case):
    """Observables of the reference: tau_m and tau_f Richardson-extrapolated from the
    reference runs (located on their steps, as the runs' are), the others by the same
    analysis of the reference series as the runs'."""
    import hlcreep

    obs = _series_observables(ref, name, case)
    for k in ("tau_m", "tau_f"):
        if f"{k}_{name}" in ref and np.isfinite(obs.get(k, np.nan)):
            obs[k] = float(ref[f"{k}_{name}"])
    return obs


def _series_observables(ref, name, case):
    import hlcreep

    t = ref[f"t_{name}"].values
    if case["protocol"] == "creep":
        ds = xr.Dataset({"gdot": ("t", ref[f"gdot_{name}"].values),
                         "gamma": ("t", ref[f"gamma_{name}"].values)}, coords={"t": t})
        sig = hlcreep.yield_stress(case["alpha"]) + case["dsigma"]
        ds.attrs.update(stop_reason="t_end", gdot_steady=hlcreep.gdot_of_sigma(case["alpha"], sig),
                        tau=1.0, sigma_c=1.0, G0=1.0)
        f = hlcreep.features(ds)
        return {k: float(f[k]) for k in ("tau_m", "tau_f", "gdot_min", "gdot_inf")}
    ds = xr.Dataset({"sigma": ("t", ref[f"sigma_{name}"].values),
                     "gamma": ("t", ref[f"gamma_{name}"].values)}, coords={"t": t})
    o = hlcreep.overshoot(ds)
    return {k: float(o[k]) for k in ("sigma_o", "gamma_o")}


def measure(ds, ref, name, case, ref_obs):
    import hlcreep

    var = "gdot" if case["protocol"] == "creep" else "sigma"
    r = ref[f"{var}_{name}"].values
    rg = ref[f"gamma_{name}"].values
    out = dict(series=_rel(ds[var].values, r), strain=_rel(ds.gamma.values[1:], rg[1:]),
               ref_bound=float(np.nanmax(ref[f"{var}_err_{name}"].values / np.maximum(
                   np.abs(r), 1e-6 * np.nanmax(np.abs(r))))))
    obs = hlcreep.features(ds) if case["protocol"] == "creep" else hlcreep.overshoot(ds)
    for k, v in ref_obs.items():
        got = float(obs[k])
        if np.isfinite(v) and np.isfinite(got) and v != 0:
            out[k] = abs(got / v - 1)
            est = f"{k}_err_est"
            out[k + "_est"] = float(obs[est]) / abs(v) if est in obs else np.nan
        elif np.isnan(v) and np.isnan(got):
            out[k] = np.nan  # neither has it (e.g. gdot_inf before steady flow)
        else:
            out[k] = np.inf  # one has it, the other not
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tols", default="1e-2,1e-3,1e-4,1e-5,1e-6")
    ap.add_argument("--budget", type=float, default=120.0,
                    help="skip tighter tols of a case once a run took longer (s)")
    ap.add_argument("--cases", default=None, help="comma-separated subset")
    ap.add_argument("--threads", type=int, default=None,
                    help="threads of a run (default: hlcreep's, 2 on two cores or more)")
    args = ap.parse_args(argv)
    from hlcreep.solver import default_threads, using_threads

    with using_threads(args.threads or default_threads()):
        measure_all(args)


def measure_all(args):
    from hlcreep.solver import default_threads

    tols = [float(x) for x in args.tols.split(",")]
    cases = {**CASES, **EXTRA}
    if args.cases:
        cases = {k: cases[k] for k in args.cases.split(",")}
    ref = references()
    # compile, or load from the cache, every time loop the runs take (imposed stress by
    # Rosenbrock23 and by Rodas4, imposed rate), so that no run's time holds compilation
    warm_up(["creep-tol", "creep-tol-1e-5", "startup"])
    rows = []
    for name, case in cases.items():
        ref_obs = reference_observables(ref, name, case)
        skip = False
        for tol in tols:
            if skip:
                rows.append(dict(case=name, tol=tol, skipped=True))
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                t0 = time.perf_counter()
                ds = run(case, tol=tol)
                wall = time.perf_counter() - t0
            m = measure(ds, ref, name, case, ref_obs)
            a = ds.attrs
            rec = dict(case=name, tol=tol, wall=wall, est=float(a["err_est_total"]),
                       met=int(a["tol_met"]), attempts=int(a["tol_attempts"]),
                       cells=int(a["n_cells"]), steps=int(a["n_steps"]), rtol=float(a["rtol"]),
                       **m)
            keys = ["series", "strain"] + list(ref_obs)
            finite = [rec[k] for k in keys if np.isfinite(rec.get(k, np.nan))]
            rec["worst"] = max(finite) if finite else np.nan
            rows.append(rec)
            print(f"{name} tol {tol:g}: worst true {rec['worst']:.2e} (series {m['series']:.2e}, "
                  f"ref bound {m['ref_bound']:.1e}), est {rec['est']:.2e}, met {rec['met']}, "
                  f"{rec['cells']} cells, {rec['steps']} steps, {wall:.2f} s", flush=True)
            if wall > args.budget:
                skip = True
    write(rows, tols, cases, default_threads())


def write(rows, tols, cases, threads):
    os.makedirs(OUTDIR, exist_ok=True)
    with open(os.path.join(OUTDIR, "tolerance.json"), "w") as fh:
        json.dump(rows, fh, indent=1, default=float)
    done = [r for r in rows if not r.get("skipped")]
    lines = ["# Tolerance proportionality", "",
             "True error against converged references (`python benchmarks/tolerance.py`); "
             "worst = the largest relative error over the response series, the strain and the "
             f"observables of a run; est = the run's own err_est_total. Times on {threads} "
             "thread(s), the error estimate and refinements included.", "",
             "| tol | runs | median worst/tol | max worst/tol | within tol | median true/est | "
             "range true/est (series) | median time | max time |",
             "|---|---|---|---|---|---|---|---|---|"]
    for tol in tols:
        rs = [r for r in done if r["tol"] == tol]
        if not rs:
            continue
        w = np.array([r["worst"] / tol for r in rs])
        te = np.array([r["series"] / r["est"] for r in rs])
        tm = np.array([r["wall"] for r in rs])
        n_skip = sum(1 for r in rows if r.get("skipped") and r["tol"] == tol)
        lines.append(f"| {tol:g} | {len(rs)}{f' (+{n_skip} not run)' if n_skip else ''} | "
                     f"{np.median(w):.2f} | {w.max():.2f} | {np.mean(w <= 1) * 100:.0f}% | "
                     f"{np.median(te):.2f} | {te.min():.2f}-{te.max():.2f} | "
                     f"{np.median(tm) * 1e3:.0f} ms | {tm.max():.2f} s |")
    lines += ["", "| case | tol | worst true | series | strain | observables | est | met | cells | "
              "steps | time |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("skipped"):
            lines.append(f"| {r['case']} | {r['tol']:g} | not run (cost) | | | | | | | | |")
            continue
        obs = ", ".join(f"{k} {r[k]:.1e}" for k in ("tau_m", "tau_f", "gdot_min", "gdot_inf",
                                                    "sigma_o", "gamma_o") if k in r)
        lines.append(f"| {r['case']} | {r['tol']:g} | {r['worst']:.1e} | {r['series']:.1e} | "
                     f"{r['strain']:.1e} | {obs} | {r['est']:.1e} | {r['met']} | {r['cells']} | "
                     f"{r['steps']} | {r['wall']:.2f} s |")
    lines += ["", "Cases: " + "; ".join(f"{k}: {c['label']}" for k, c in cases.items())]
    text = "\n".join(lines) + "\n"
    with open(os.path.join(OUTDIR, "tolerance.md"), "w") as fh:
        fh.write(text)
    print(text)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.8), constrained_layout=True)
    for name in cases:
        rs = [r for r in done if r["case"] == name]
        if not rs:
            continue
        t = [r["tol"] for r in rs]
        a1.loglog(t, [r["worst"] for r in rs], "o-", ms=3, label=name)
        a2.loglog([r["wall"] for r in rs], [r["worst"] for r in rs], "o-", ms=3, label=name)
    lim = np.array([min(tols), max(tols)])
    a1.loglog(lim, lim, "k--", lw=1, label="error = tol")
    a1.set_xlabel("requested tol")
    a1.set_ylabel("achieved error (worst over outputs)")
    a2.set_xlabel("time per run [s] (estimate and refinements included)")
    a1.legend(fontsize=7, ncol=2)
    fig.savefig(os.path.join(OUTDIR, "tolerance.png"), dpi=130)


if __name__ == "__main__":
    main()
