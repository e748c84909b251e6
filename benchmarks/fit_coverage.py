"""Coverage, accuracy and speed of the five-parameter creep fit on synthetic data.

Synthetic data: three creep curves from the solver (rtol 1e-8, no early stop) at
known parameters, alpha = 0.3, s_d = 33.6 Pa (s_d/sigma_c = 0.28), sigma_c = 120 Pa,
G0 = 1500 Pa, tau = 0.8 s, at sigma_ext = 44, 50, 56 Pa (the sample's set-up), 150
log-spaced points each from 1e-2 tau to 500 tau, gdot with 3 % multiplicative
Gaussian noise, gdot (1 + 0.03 e), one noise draw per seed.  Each seed is fitted
from scratch (``hlcreep.fit_creep(data)``: all five parameters free, starting values
read off the data, restarts, automatic tolerance, noise estimated from the
residuals), in one process on one core.

Criteria: every parameter within 2 standard errors of the truth in >= 85 % of
the fits; median |error| <= 2 % for sigma_c, G0, tau and <= 0.01 absolute for alpha
and s_d/sigma_c; a fit <= 30 s.  Also the identifiability example: one creep
curve (44 Pa, up to 6 tau: it never leaves the creep regime), same noise.

Usage: python benchmarks/fit_coverage.py [--seeds 50] [--first-seed 0] [--quick]
Writes results/benchmarks/fit_coverage.{md,png,nc}.
"""

import os

# one core: no thread pools under numpy / numba (the machine is shared)
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from _common import OUTDIR  # noqa: E402  (sets sys.path)

TRUTH = dict(alpha=0.3, s_d=33.6, sigma_c=120.0, G0=1500.0, tau=0.8)
STRESSES = (44.0, 50.0, 56.0)
NOISE = 0.03
N_POINTS = 150
NAMES = ("alpha", "s_d_rel", "sigma_c", "G0", "tau")
#: criteria: coverage within 2 SE, and the median error (relative or absolute)
COVERAGE_MIN = 0.85
MEDIAN_MAX = {"alpha": ("abs", 0.01), "s_d_rel": ("abs", 0.01), "sigma_c": ("rel", 0.02),
              "G0": ("rel", 0.02), "tau": ("rel", 0.02)}
TIME_MAX = 30.0


def _load():
    try:
        return os.getloadavg()
    except OSError:
        return (math.nan,) * 3


def noise_free():
    from hlcreep.fitting.synthetic import synthetic_creep

    t = np.geomspace(1e-2, 500.0, N_POINTS) * TRUTH["tau"]
    return synthetic_creep(TRUTH, STRESSES, t)


def noisy(clean, seed):
    rng = np.random.default_rng(seed)
    ds = clean[["gdot"]].copy(deep=True)
    ds["gdot"].values[...] = clean["gdot"].values * (1.0 + NOISE * rng.standard_normal(clean["gdot"].shape))
    ds.attrs.update(noise=NOISE, seed=seed)
    return ds


def truth_of(name):
    return TRUTH["s_d"] / TRUTH["sigma_c"] if name == "s_d_rel" else TRUTH[name]


def run(seeds):
    import hlcreep

    clean = noise_free()
    rows = []
    for seed in seeds:
        data = noisy(clean, seed)
        t0 = time.perf_counter()
        cpu0 = time.process_time()
        ds = hlcreep.fit_creep(data)
        wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
        row = dict(seed=seed, wall=wall, cpu=cpu, n_eval=ds.attrs["n_evaluations"],
                   n_fev=ds.attrs["n_function_evaluations"], success=ds.attrs["success"],
                   tol=ds.attrs["solver_tolerance"], bias=ds.attrs["numerical_bias"],
                   noise=float(ds.noise_gdot), load=_load()[0],
                   identifiable=int(ds.identifiable.values.all()))
        for n in NAMES:
            row[n] = float(ds[n])
            row[n + "_err"] = float(ds[n + "_err"])
        rows.append(row)
        print(f"seed {seed:3d}: {wall:5.1f} s ({cpu:5.1f} s cpu), {row['n_eval']} runs, tol "
              f"{row['tol']:.0e}, " + ", ".join(
                  f"{n} {(row[n] - truth_of(n)) / row[n + '_err']:+.2f} se" for n in NAMES),
              flush=True)
    return rows


def identifiability_example():
    import hlcreep
    from hlcreep.fitting.synthetic import synthetic_creep

    t = np.geomspace(1e-2, 6.0, 100) * TRUTH["tau"]
    clean = synthetic_creep(TRUTH, [STRESSES[0]], t)
    data = synthetic_creep(TRUTH, [STRESSES[0]], t, noise=NOISE, seed=0)
    ds = hlcreep.fit_creep(data)
    # never leaves the creep regime: the noise-free rate falls throughout
    return ds, bool(np.all(np.diff(clean.gdot.values[0]) < 0))


def summarise(rows):
    out = {}
    for n in NAMES:
        est = np.array([r[n] for r in rows])
        err = np.array([r[n + "_err"] for r in rows])
        tr = truth_of(n)
        pull = (est - tr) / err
        kind, limit = MEDIAN_MAX[n]
        dev = np.abs(est - tr) / (tr if kind == "rel" else 1.0)
        out[n] = dict(truth=tr, median=float(np.median(est)), median_dev=float(np.median(dev)),
                      kind=kind, limit=limit, coverage=float(np.mean(np.abs(pull) <= 2.0)),
                      cov1=float(np.mean(np.abs(pull) <= 1.0)),
                      pull_mean=float(np.mean(pull)), pull_std=float(np.std(pull, ddof=1)) if len(rows) > 1 else math.nan,
                      median_se=float(np.median(err / (tr if kind == "rel" else 1.0))))
    return out


def write(rows, summary, ident, elapsed, load0, load1, path_md, path_png, path_nc):
    import xarray as xr

    import hlcreep

    n = len(rows)
    wall = np.array([r["wall"] for r in rows])
    cpu = np.array([r["cpu"] for r in rows])
    nev = np.array([r["n_eval"] for r in rows])
    ok_cov = all(s["coverage"] >= COVERAGE_MIN for s in summary.values())
    ok_med = all(s["median_dev"] <= s["limit"] for s in summary.values())
    ok_time = float(wall.max()) <= TIME_MAX
    tols = ", ".join(f"{t:.0e} ({sum(r['tol'] == t for r in rows)})"
                     for t in sorted({r["tol"] for r in rows}))
    L = [
        "# Creep-fit coverage benchmark",
        "",
        f"`python benchmarks/fit_coverage.py` (hlcreep {hlcreep.__version__}): {n} seeds, "
        f"{elapsed:.0f} s in one process on one core; load average (1 min) {load0[0]:.2f} at the "
        f"start, {load1[0]:.2f} at the end (2 cores, shared).",
        "",
        f"Synthetic data: three creep curves (sigma_ext = {', '.join(f'{s:g}' for s in STRESSES)} Pa), "
        f"{N_POINTS} log-spaced points each from 1e-2 tau to 500 tau, gdot x (1 + {NOISE:g} e), "
        f"e ~ N(0, 1); truth alpha = {TRUTH['alpha']}, s_d = {TRUTH['s_d']} Pa "
        f"(s_d/sigma_c = {TRUTH['s_d'] / TRUTH['sigma_c']:.2f}), sigma_c = {TRUTH['sigma_c']:g} Pa, "
        f"G0 = {TRUTH['G0']:g} Pa, tau = {TRUTH['tau']:g} s. Each seed fitted from scratch: "
        "`hlcreep.fit_creep(data)` (five free parameters, starting values read off the data, "
        "restarts, automatic solver tolerance, noise estimated from the residuals).",
        "",
        "| parameter | truth | median estimate | median abs. error | criterion | within 2 SE | "
        "criterion | within 1 SE | median SE | pull mean | pull s.d. |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in summary.items():
        dev = f"{100 * s['median_dev']:.2f} %" if s["kind"] == "rel" else f"{s['median_dev']:.4f}"
        lim = f"<= {100 * s['limit']:g} %" if s["kind"] == "rel" else f"<= {s['limit']:g}"
        se = f"{100 * s['median_se']:.2f} %" if s["kind"] == "rel" else f"{s['median_se']:.4f}"
        label = "s_d/sigma_c" if name == "s_d_rel" else name
        L.append(f"| {label} | {s['truth']:.4g} | {s['median']:.4g} | {dev} | {lim} "
                 f"{'ok' if s['median_dev'] <= s['limit'] else 'FAIL'} | {100 * s['coverage']:.0f} % | "
                 f">= {100 * COVERAGE_MIN:.0f} % {'ok' if s['coverage'] >= COVERAGE_MIN else 'FAIL'} | "
                 f"{100 * s['cov1']:.0f} % | {se} | {s['pull_mean']:+.2f} | {s['pull_std']:.2f} |")
    L += [
        "",
        "(pull = (estimate - truth) / standard error; a correct error bar gives mean 0, s.d. 1, "
        "95 % within 2 SE, 68 % within 1 SE.)",
        "",
        f"All parameters identifiable in {sum(r['identifiable'] for r in rows)} of {n} fits; "
        f"converged (success) in {sum(r['success'] for r in rows)} of {n}; estimated noise "
        f"median {np.median([r['noise'] for r in rows]):.4f} (true {NOISE}); final solver "
        f"tolerance (fits): {tols}; "
        f"numerical bias (max |shift| / SE) median {np.median([r['bias'] for r in rows]):.3f}.",
        "",
        "**Speed** (five free parameters, three curves of 150 points, one core, load as above): "
        f"wall time median {np.median(wall):.1f} s, max {wall.max():.1f} s (criterion <= {TIME_MAX:g} s "
        f"{'ok' if ok_time else 'FAIL'}); CPU time median {np.median(cpu):.1f} s, max {cpu.max():.1f} s; "
        f"model runs (solver calls) median {np.median(nev):.0f}, max {nev.max()}; optimiser "
        f"function evaluations median {np.median([r['n_fev'] for r in rows]):.0f}.",
        "",
        f"Criteria: coverage {'met' if ok_cov else 'NOT met'}, median error {'met' if ok_med else 'NOT met'}, "
        f"speed {'met' if ok_time else 'NOT met'}.",
        "",
    ]
    ds_id, monotone = ident
    L += [
        "## Identifiability example",
        "",
        f"One creep curve at {STRESSES[0]:g} Pa, 100 points from 1e-2 tau to 6 tau (gdot falls "
        f"throughout: {'yes' if monotone else 'no'}, it never leaves the creep regime), 3 % noise, "
        "seed 0, `hlcreep.fit_creep(data)`:",
        "",
        "| parameter | truth | estimate | standard error | identifiable |",
        "|---|---|---|---|---|",
    ]
    for p in ds_id.param.values:
        p = str(p)
        L.append(f"| {p} | {TRUTH[p]:g} | {float(ds_id[p]):.4g} | {float(ds_id[p + '_err']):.3g} | "
                 f"{'yes' if int(ds_id.identifiable.sel(param=p)) else 'no'} |")
    cs = ds_id.correlation_scaled.values
    free = [str(p) for p in ds_id.param.values]
    worst = max(((abs(cs[i, j]), free[i], free[j]) for i in range(len(free))
                 for j in range(i + 1, len(free))), default=(math.nan, "", ""))
    L += ["", f"message: {ds_id.attrs['message']}; largest scale-free correlation "
              f"{worst[0]:.4f} ({worst[1]}, {worst[2]}); s_d/sigma_c = {float(ds_id.s_d_rel):.3g} +- "
              f"{float(ds_id.s_d_rel_err):.2g}.", ""]
    with open(path_md, "w") as fh:
        fh.write("\n".join(L))
    # per-seed table
    table = xr.Dataset(
        {k: ("seed", np.array([r[k] for r in rows], float),
             {"units": {"wall": "s", "cpu": "s"}.get(k, "1"), "long_name": k})
         for k in rows[0] if k != "seed"},
        coords={"seed": ("seed", np.array([r["seed"] for r in rows]), {"units": "1", "long_name": "noise seed"})})
    for n_ in NAMES:
        u = "Pa" if n_ in ("sigma_c", "G0") else "s" if n_ == "tau" else "1"
        table[n_].attrs["units"] = table[n_ + "_err"].attrs["units"] = u
    table.attrs.update(truth=str(TRUTH), noise=NOISE, hlcreep_version=hlcreep.__version__)
    hlcreep.write_netcdf(table, path_nc)
    _plot(rows, summary, wall, path_png)
    return ok_cov and ok_med and ok_time


def _plot(rows, summary, wall, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 3, figsize=(10, 6), layout="constrained")
    x = np.linspace(-4, 4, 200)
    for ax, name in zip(axes.flat, NAMES):
        pull = np.array([(r[name] - truth_of(name)) / r[name + "_err"] for r in rows])
        ax.hist(pull, bins=np.linspace(-4, 4, 17), density=True, color="tab:blue", alpha=0.6)
        ax.plot(x, np.exp(-x**2 / 2) / math.sqrt(2 * math.pi), "k-", lw=1)
        ax.axvspan(-2, 2, color="0.9", zorder=0)
        s = summary[name]
        ax.set_title(f"{'s_d/sigma_c' if name == 's_d_rel' else name}: {100 * s['coverage']:.0f} % "
                     f"within 2 SE", fontsize=9)
        ax.set_xlabel("(estimate - truth) / SE")
    ax = axes.flat[-1]
    ax.hist(wall, bins=15, color="tab:orange")
    ax.axvline(TIME_MAX, color="k", ls="--", lw=1)
    ax.set_xlabel("wall time per fit [s]")
    ax.set_title(f"speed: median {np.median(wall):.1f} s", fontsize=9)
    fig.suptitle(f"five-parameter creep fits, {len(rows)} seeds, 3 % noise", fontsize=10)
    fig.savefig(path, dpi=130, metadata={"Software": None})
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--first-seed", type=int, default=0)
    ap.add_argument("--quick", action="store_true", help="5 seeds")
    ap.add_argument("--outdir", default=OUTDIR)
    args = ap.parse_args(argv)
    n = 5 if args.quick else args.seeds
    os.makedirs(args.outdir, exist_ok=True)
    import hlcreep

    hlcreep.creep(0.3, 0.28, dsigma=0.2)  # compile / load the numba cache outside the timings
    load0 = _load()
    t0 = time.perf_counter()
    rows = run(range(args.first_seed, args.first_seed + n))
    ident = identifiability_example()
    elapsed = time.perf_counter() - t0
    load1 = _load()
    s = summarise(rows)
    stem = os.path.join(args.outdir, "fit_coverage" + ("_quick" if args.quick else ""))
    ok = write(rows, s, ident, elapsed, load0, load1, stem + ".md", stem + ".png", stem + ".nc")
    print(open(stem + ".md").read())
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
