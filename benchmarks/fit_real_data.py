"""Fits with rheometer-like noise: flow-curve coverage per noise model, and a joint fit.

Part 1, flow curves: the exact HL flow curve at alpha = 0.3, sigma_c = 100 Pa,
G0 tau = 50 Pa s, 26 log-spaced rates from 1e-3 to 1e2 1/s (5 decades; stresses
23-5000 Pa), one noise draw per seed, fitted from scratch by
``hlcreep.fit_flow_curve`` (levels estimated from the residuals):

* ``relative 3 %``: sigma (1 + 0.03 e), fitted with the default (relative) model;
* the same data fitted with ``noise_model="absolute"`` (the former default);
* ``absolute 2 Pa``: sigma + 2 Pa e, fitted with ``noise_model="absolute"``;
* ``mixed 1 % + 0.5 Pa`` and ``mixed 3 % + 1 Pa``: sigma (1 + s e1) + f e2
  (a rheometer's relative accuracy plus its torque floor), fitted with
  ``noise_model="mixed"`` (both levels estimated).

Criteria (for the default model and for the mixed one): the truth within two
standard errors in >= 90 % of the draws for every parameter, and the dynamic
yield stress sigma_y = Sigma_y(alpha) sigma_c biased by less than one standard
error (|mean(estimate) - truth| < median SE).  Profile-likelihood intervals
(chi2 rise 4, the analogue of +-2 SE) are reported beside them.

Part 2, a joint fit of one sample: three creep curves (sigma_ext = 44, 50, 56 Pa,
150 log-spaced points each from 1e-2 tau to 500 tau, gdot (1 + 0.03 e)) and a
flow curve (26 rates 1e-3-1e2 1/s, sigma (1 + 0.02 e1) + 0.2 Pa e2) of alpha = 0.3,
s_d = 33.6 Pa, sigma_c = 120 Pa, G0 = 1500 Pa, tau = 0.8 s, fitted with
``hlcreep.fit([creep, flow])`` (defaults) and the creep curves alone with
``hlcreep.fit_creep``.  Criteria: every parameter within 3 standard errors,
the errors of alpha and sigma_c no larger than the creep-only fit's, <= 30 s.

Usage: python benchmarks/fit_real_data.py [--seeds 50] [--joint-seeds 10] [--quick]
Writes results/benchmarks/fit_real_data.{md,png}.
"""

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from _common import OUTDIR  # noqa: E402  (sets sys.path)

FC_TRUTH = dict(alpha=0.3, sigma_c=100.0, G0_tau=50.0)
FC_RATES = np.geomspace(1e-3, 1e2, 26)
#: name -> (relative level, floor in Pa, noise model of the fit)
CASES = {
    "relative 3 %, default fit": (0.03, 0.0, None),
    "relative 3 %, absolute fit": (0.03, 0.0, "absolute"),
    "absolute 2 Pa, absolute fit": (2.0, None, "absolute"),
    "mixed 1 % + 0.5 Pa, mixed fit": (0.01, 0.5, "mixed"),
    "mixed 3 % + 1 Pa, mixed fit": (0.03, 1.0, "mixed"),
}
CRITERIA_CASES = ("relative 3 %, default fit", "mixed 1 % + 0.5 Pa, mixed fit",
                  "mixed 3 % + 1 Pa, mixed fit")
FC_NAMES = ("alpha", "sigma_c", "G0_tau", "sigma_y")
COVERAGE_MIN = 0.90

JOINT_TRUTH = dict(alpha=0.3, s_d=33.6, sigma_c=120.0, G0=1500.0, tau=0.8)
STRESSES = (44.0, 50.0, 56.0)
JOINT_TIME_MAX = 30.0


def _load():
    try:
        return os.getloadavg()[0]
    except OSError:
        return math.nan


def flow_case(name, seeds):
    import hlcreep
    from hlcreep.fitting.synthetic import synthetic_flow_curve

    rel, floor, model = CASES[name]
    sy_true = hlcreep.yield_stress(FC_TRUTH["alpha"]) * FC_TRUTH["sigma_c"]
    truth = dict(FC_TRUTH, sigma_y=sy_true)
    rows = []
    for seed in seeds:
        if floor is None:  # absolute noise of ``rel`` Pa
            data = synthetic_flow_curve(FC_TRUTH, FC_RATES, noise=rel, seed=1000 + seed)
        else:
            data = synthetic_flow_curve(FC_TRUTH, FC_RATES, noise=rel, floor=floor, relative=True,
                                        seed=1000 + seed)
        t0 = time.perf_counter()
        ds = hlcreep.fit_flow_curve(data, noise_model=model, profile=("alpha", "sigma_c", "G0_tau"))
        wall = time.perf_counter() - t0
        row = dict(seed=seed, wall=wall, success=ds.attrs["success"],
                   ident=int(ds.identifiable.values.all()), chi2=float(ds.chi2_red),
                   d_aic=float(ds.delta_aic) if "delta_aic" in ds else math.nan)
        for n in FC_NAMES:
            row[n] = float(ds[n])
            row[n + "_err"] = float(ds[n + "_err"])
            if f"{n}_lo" in ds:
                row[n + "_lo"], row[n + "_hi"] = float(ds[f"{n}_lo"]), float(ds[f"{n}_hi"])
        rows.append(row)
    out = {}
    for n in FC_NAMES:
        est = np.array([r[n] for r in rows])
        err = np.array([r[n + "_err"] for r in rows])
        # a fit with alpha >= 1/2 has no yield stress (sigma_y = 0, no error): it counts as
        # not covering, and is left out of the pull statistics
        pull = (est - truth[n]) / err
        fin = np.isfinite(pull)
        d = dict(truth=truth[n], coverage=float(np.mean(np.abs(np.where(fin, pull, np.inf)) <= 2)),
                 pull_mean=float(np.mean(pull[fin])), pull_sd=float(np.std(pull[fin], ddof=1)),
                 bias=float(np.mean(est[fin]) - truth[n]), median_se=float(np.median(err[fin])),
                 n_nan=int(np.sum(~fin)))
        if n + "_lo" in rows[0]:
            lo = np.array([r[n + "_lo"] for r in rows])
            hi = np.array([r[n + "_hi"] for r in rows])
            d["profile_coverage"] = float(np.mean((lo <= truth[n]) & (truth[n] <= hi)))
            d["profile_open"] = int(np.sum(~np.isfinite(lo) | ~np.isfinite(hi)))
        out[n] = d
    wall = np.array([r["wall"] for r in rows])
    return dict(rows=rows, summary=out, wall_median=float(np.median(wall)), wall_max=float(wall.max()),
                d_aic_median=float(np.nanmedian([r["d_aic"] for r in rows])),
                ident=sum(r["ident"] for r in rows), success=sum(r["success"] for r in rows))


def joint_case(seeds):
    import hlcreep
    from hlcreep.fitting.synthetic import synthetic_creep, synthetic_flow_curve

    t = np.geomspace(1e-2, 500.0, 150) * JOINT_TRUTH["tau"]
    clean = synthetic_creep(JOINT_TRUTH, STRESSES, t)
    rows = []
    for seed in seeds:
        rng = np.random.default_rng(seed)
        creep = clean[["gdot"]].copy(deep=True)
        creep["gdot"].values[...] = clean["gdot"].values * (1 + 0.03 * rng.standard_normal(clean["gdot"].shape))
        flow = synthetic_flow_curve(JOINT_TRUTH, FC_RATES, noise=0.02, floor=0.2, relative=True,
                                    seed=2000 + seed)
        t0 = time.perf_counter()
        c = hlcreep.fit_creep(creep)
        t_creep = time.perf_counter() - t0
        t0 = time.perf_counter()
        j = hlcreep.fit([creep, flow])
        t_joint = time.perf_counter() - t0
        row = dict(seed=seed, t_creep=t_creep, t_joint=t_joint, success=j.attrs["success"],
                   ident=int(j.identifiable.values.all()), d_aic=float(j.delta_aic))
        for n in JOINT_TRUTH:
            row[n] = float(j[n])
            row[n + "_err"] = float(j[n + "_err"])
            row[n + "_creep"] = float(c[n])
            row[n + "_creep_err"] = float(c[n + "_err"])
        rows.append(row)
        print(f"joint seed {seed}: {t_joint:.1f} s (creep only {t_creep:.1f} s); " + ", ".join(
            f"{n} {(row[n] - JOINT_TRUTH[n]) / row[n + '_err']:+.2f} se "
            f"(err {row[n + '_err'] / row[n + '_creep_err']:.2f}x)" for n in JOINT_TRUTH), flush=True)
    return rows


def write(flow, joint, elapsed, load0, load1, md, png):
    import hlcreep

    L = ["# Fits with rheometer-like noise", "",
         f"`python benchmarks/fit_real_data.py` (hlcreep {hlcreep.__version__}): "
         f"{len(next(iter(flow.values()))['rows'])} draws per flow-curve case, {len(joint)} joint fits; "
         f"{elapsed:.0f} s in one process on one core; load average (1 min) {load0:.2f} at the start, "
         f"{load1:.2f} at the end (2 cores, shared).", "",
         "## Flow curves: coverage per noise model", "",
         f"Truth alpha = {FC_TRUTH['alpha']}, sigma_c = {FC_TRUTH['sigma_c']:g} Pa, G0_tau = "
         f"{FC_TRUTH['G0_tau']:g} Pa s (sigma_y = {hlcreep.yield_stress(0.3) * 100:.2f} Pa); 26 rates "
         "1e-3-1e2 1/s; noise sigma (1 + s e1) + f e2; levels estimated by the fit. Coverage: the truth "
         "within 2 standard errors; profile: within the profile-likelihood interval (chi2 rise 4).", "",
         "| data, fit | parameter | within 2 SE | profile interval | pull mean | pull s.d. | "
         "bias / median SE | median SE |",
         "|---|---|---|---|---|---|---|---|"]
    ok = True
    for name, res in flow.items():
        for n in FC_NAMES:
            s = res["summary"][n]
            prof = (f"{100 * s['profile_coverage']:.0f} %" + (f" ({s['profile_open']} open)" if s["profile_open"] else "")
                    if "profile_coverage" in s else "-")
            nan = f" ({s['n_nan']} fits with alpha >= 1/2: no yield stress)" if s["n_nan"] else ""
            L.append(f"| {name} | {n} | {100 * s['coverage']:.0f} %{nan} | {prof} | {s['pull_mean']:+.2f} | "
                     f"{s['pull_sd']:.2f} | {s['bias'] / s['median_se']:+.2f} | {s['median_se']:.3g} |")
            if name in CRITERIA_CASES:
                ok &= s["coverage"] >= COVERAGE_MIN
                if n == "sigma_y":
                    ok &= abs(s["bias"]) < s["median_se"]
    L += ["", "| data, fit | wall time median | max | all identifiable | converged | median delta AIC (HL - HB) |",
          "|---|---|---|---|---|---|"]
    for name, res in flow.items():
        n = len(res["rows"])
        L.append(f"| {name} | {1e3 * res['wall_median']:.0f} ms | {1e3 * res['wall_max']:.0f} ms | "
                 f"{res['ident']}/{n} | {res['success']}/{n} | {res['d_aic_median']:+.1f} |")
    L += ["", "(wall time per fit includes the profile intervals of alpha, sigma_c and G0_tau and the "
          "Herschel-Bulkley comparison.)", "",
          f"Criteria (coverage >= {100 * COVERAGE_MIN:.0f} % for every parameter and |sigma_y bias| < median SE, "
          f"cases {', '.join(CRITERIA_CASES)}): {'met' if ok else 'NOT met'}.", ""]
    if joint:
        L += ["## Joint fit: three creep curves and a flow curve", "",
              "| parameter | truth | median estimate | max abs pull | median SE joint / creep only | "
              "max SE ratio |", "|---|---|---|---|---|---|"]
        ok_j = True
        for n, tr in JOINT_TRUTH.items():
            pulls = np.array([(r[n] - tr) / r[n + "_err"] for r in joint])
            ratio = np.array([r[n + "_err"] / r[n + "_creep_err"] for r in joint])
            L.append(f"| {n} | {tr:g} | {np.median([r[n] for r in joint]):.4g} | {np.max(np.abs(pulls)):.2f} | "
                     f"{np.median(ratio):.3f} | {ratio.max():.3f} |")
            ok_j &= bool(np.all(np.abs(pulls) <= 3))
            if n in ("alpha", "sigma_c"):
                ok_j &= bool(np.all(ratio <= 1.0))
        tj = np.array([r["t_joint"] for r in joint])
        tc = np.array([r["t_creep"] for r in joint])
        ok_j &= float(tj.max()) <= JOINT_TIME_MAX
        L += ["", f"Wall time of the joint fit: median {np.median(tj):.1f} s, max {tj.max():.1f} s "
              f"(creep only: median {np.median(tc):.1f} s, max {tc.max():.1f} s); all identifiable in "
              f"{sum(r['ident'] for r in joint)}/{len(joint)}, converged in {sum(r['success'] for r in joint)}"
              f"/{len(joint)}; delta AIC (HL - HB on the steady points) median "
              f"{np.median([r['d_aic'] for r in joint]):+.1f}.", "",
              f"Criteria (every parameter within 3 SE in every fit, alpha's and sigma_c's errors no larger "
              f"than the creep-only fit's, <= {JOINT_TIME_MAX:g} s): {'met' if ok_j else 'NOT met'}.", ""]
        ok &= ok_j
    with open(md, "w") as fh:
        fh.write("\n".join(L))
    _plot(flow, joint, png)
    return ok


def _plot(flow, joint, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 4, figsize=(13, 6), layout="constrained")
    bins = np.linspace(-5, 5, 21)
    x = np.linspace(-5, 5, 200)
    for ax, n in zip(axes[0], FC_NAMES):
        for name, res in flow.items():
            tr = res["summary"][n]["truth"]
            pull = np.array([(r[n] - tr) / r[n + "_err"] for r in res["rows"]])
            ax.hist(np.clip(pull, -5, 5), bins=bins, density=True, histtype="step", lw=1.3, label=name)
        ax.plot(x, np.exp(-x**2 / 2) / math.sqrt(2 * math.pi), "k-", lw=0.8)
        ax.axvspan(-2, 2, color="0.92", zorder=0)
        ax.set_title(f"flow curve: {n}", fontsize=9)
        ax.set_xlabel("(estimate - truth) / SE")
    axes[0, 0].legend(fontsize=6, frameon=False)
    if joint:
        names = list(JOINT_TRUTH)
        for k, n in enumerate(names):
            ratio = [r[n + "_err"] / r[n + "_creep_err"] for r in joint]
            axes[1, 0].plot(np.full(len(ratio), k), ratio, "o", ms=3, alpha=0.6)
        axes[1, 0].axhline(1.0, color="k", lw=0.8)
        axes[1, 0].set_xticks(range(len(names)), names)
        axes[1, 0].set_ylabel("SE joint / SE creep only")
        axes[1, 0].set_title("joint fit: error bars", fontsize=9)
        for k, n in enumerate(names):
            pulls = [(r[n] - JOINT_TRUTH[n]) / r[n + "_err"] for r in joint]
            axes[1, 1].plot(np.full(len(pulls), k), pulls, "o", ms=3, alpha=0.6)
        axes[1, 1].axhspan(-3, 3, color="0.92", zorder=0)
        axes[1, 1].set_xticks(range(len(names)), names)
        axes[1, 1].set_ylabel("(estimate - truth) / SE")
        axes[1, 1].set_title("joint fit: pulls", fontsize=9)
        axes[1, 2].hist([r["t_joint"] for r in joint], bins=10, color="tab:orange", label="joint")
        axes[1, 2].hist([r["t_creep"] for r in joint], bins=10, color="tab:blue", alpha=0.6, label="creep only")
        axes[1, 2].axvline(JOINT_TIME_MAX, color="k", ls="--", lw=1)
        axes[1, 2].set_xlabel("wall time [s]")
        axes[1, 2].legend(fontsize=7, frameon=False)
    ax = axes[1, 3]
    for name, res in flow.items():
        ax.plot([r["seed"] for r in res["rows"]], [r["d_aic"] for r in res["rows"]], ".", label=name)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("seed")
    ax.set_ylabel("AIC(HL) - AIC(HB)")
    ax.set_title("flow curves: HL against Herschel-Bulkley", fontsize=9)
    fig.savefig(path, dpi=120, metadata={"Software": None})
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=50)
    ap.add_argument("--joint-seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="5 draws, 2 joint fits")
    ap.add_argument("--outdir", default=OUTDIR)
    args = ap.parse_args(argv)
    n, nj = (5, 2) if args.quick else (args.seeds, args.joint_seeds)
    os.makedirs(args.outdir, exist_ok=True)
    import hlcreep

    hlcreep.creep(0.3, 0.28, dsigma=0.2)  # compile / load the numba cache outside the timings
    load0 = _load()
    t0 = time.perf_counter()
    flow = {}
    for name in CASES:
        flow[name] = flow_case(name, range(n))
        s = flow[name]["summary"]
        print(f"{name}: " + ", ".join(f"{k} {100 * v['coverage']:.0f} %" for k, v in s.items()), flush=True)
    joint = joint_case(range(nj)) if nj else []
    elapsed = time.perf_counter() - t0
    stem = os.path.join(args.outdir, "fit_real_data" + ("_quick" if args.quick else ""))
    ok = write(flow, joint, elapsed, load0, _load(), stem + ".md", stem + ".png")
    print(open(stem + ".md").read())
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
