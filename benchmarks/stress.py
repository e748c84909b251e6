"""Numerical stability stress test of the default solver (and the paper scheme's guard).

Seeded random parameter points (creep: alpha in [0.05, 0.49], s_d log-uniform in
[0.02, 1.0], dsigma uniform in [-0.3, 1.5]; start-up: alpha, s_d as above, gdot
log-uniform in [1e-6, 10]) plus hand-picked edges (tiny s_d, alpha near 1/2,
start-up at gdot 1e-6 .. 10, extreme stresses).  Every run either

* finishes and passes all checks: mass and mean stress (creep) conserved to
  1e-9, p_min >= -1e-12, no NaN in any output, steps below the step guard
  (``max_steps``), the solver's error estimate within tolerance (err_est <= 1),
  and -- the true-error check -- agreement with a run at a 100x tighter
  tolerance (finer mesh too): same fate (steady / arrested / t_end), and the
  relative errors of tau_f (sigma_o in start-up) and of the strain at the
  last common time within ``ACC_FACTOR * rtol`` (1e-3 at the default rtol);
  the max relative deviation of gdot(t) (sigma(t)) is recorded, not judged;
* or raises an error whose message names the cause (domain wall, step limit,
  step underflow, non-finite, invalid input).

Anything else is a *silent failure*, counted per check; an exception of an
unexpected type or without a recognised cause is an *unclear failure*.  No run
can hang: every run has a step guard (``max_steps``), and its wall time is
recorded (``slow`` if above ``SLOW_S``).

Usage: python benchmarks/stress.py [--n 300] [--n-startup 60] [--seed 2018]
       [--no-accuracy] [--quick] [--jobs 2]
Outputs results/benchmarks/stress.{nc,md}.
"""

import argparse
import math
import os
import re
import time
import warnings
import traceback

import numpy as np

from hlcreep.error_estimate import COMPANION_DIVISOR

from _common import OUTDIR  # noqa: F401  (sets sys.path)

MASS_TOL = 1e-9
SIGMA_TOL = 1e-9
PMIN_TOL = -1e-12
MAX_STEPS = 200_000
ACC_FACTOR = 100.0  # true (global) error allowed per unit of rtol (local tolerance)
ACC_RTOL_FACTOR = 1e-2  # the accuracy reference runs at rtol * this
SLOW_S = 60.0
ACC_MAX_WALL = 1.0  # the (~100x dearer) true-error reference is run only for runs faster than this
T_END = 1.0e4
STRAIN_END = 5.0

CAUSES = [
    ("domain too small (wall)", re.compile(r"domain wall|domain is too small", re.I)),
    ("step limit", re.compile(r"step limit|max_steps", re.I)),
    ("step underflow", re.compile(r"underflow", re.I)),
    ("non-finite solution", re.compile(r"non-finite", re.I)),
]


def creep_points(n, seed):
    rng = np.random.default_rng(seed)
    pts = []
    for _ in range(n):
        pts.append(dict(protocol="creep", alpha=float(rng.uniform(0.05, 0.49)),
                        s_d=float(np.exp(rng.uniform(np.log(0.02), np.log(1.0)))),
                        dsigma=float(rng.uniform(-0.3, 1.5)), kind="random"))
    return pts


def startup_points(n, seed):
    rng = np.random.default_rng(seed + 1)
    pts = []
    for _ in range(n):
        pts.append(dict(protocol="startup", alpha=float(rng.uniform(0.05, 0.49)),
                        s_d=float(np.exp(rng.uniform(np.log(0.02), np.log(1.0)))),
                        gdot=float(10 ** rng.uniform(-6, 1)), kind="random"))
    return pts


def edge_points():
    pts = []
    for s_d in (1e-3, 3e-3, 1e-2):
        for dsg in (0.05, 0.2, 1.0):
            pts.append(dict(protocol="creep", alpha=0.3, s_d=s_d, dsigma=dsg, kind="edge: tiny s_d"))
    for a in (0.49, 0.495, 0.499):
        for s_d, dsg in ((0.1, 0.02), (0.3, 0.2), (1.0, 1.5), (0.02, -0.01)):
            pts.append(dict(protocol="creep", alpha=a, s_d=s_d, dsigma=dsg, kind="edge: alpha near 1/2"))
    for a in (0.05, 0.3, 0.49):
        pts.append(dict(protocol="creep", alpha=a, s_d=1.0, dsigma=1.5, kind="edge: fast flow"))
        pts.append(dict(protocol="creep", alpha=a, s_d=0.02, dsigma=-0.3, kind="edge: deep arrest"))
        pts.append(dict(protocol="creep", alpha=a, s_d=0.02, dsigma=1.5, kind="edge: fast flow"))
    for a in (0.05, 0.2, 0.45):
        for e in range(-6, 2):
            for s_d in (0.02, 0.26):
                pts.append(dict(protocol="startup", alpha=a, s_d=s_d, gdot=10.0 ** e,
                                kind="edge: start-up gdot range"))
    return pts


def _call(p, rtol, max_steps=MAX_STEPS):
    import hlcreep

    if p["protocol"] == "creep":
        return hlcreep.creep(p["alpha"], p["s_d"], dsigma=p["dsigma"], t_end=T_END, rtol=rtol,
                             max_steps=max_steps)
    return hlcreep.startup(p["alpha"], p["s_d"], p["gdot"], strain_end=STRAIN_END, rtol=rtol,
                           max_steps=max_steps)


def classify_error(exc):
    msg = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, RuntimeError):
        for name, pat in CAUSES:
            if pat.search(str(exc)):
                return "failed: " + name, msg
    if isinstance(exc, ValueError) and str(exc):
        return "failed: invalid input", msg
    return "unclear failure", msg + " | " + traceback.format_exc(limit=3).replace("\n", " ")


def check_run(ds, p, rtol):
    """List of (check, observed value) that failed for a finished run."""
    bad = []
    for v in ds.data_vars:
        if v.endswith(("_companion", "_err_est")):
            continue  # NaN by design after the error-estimate companion run stopped
        if np.issubdtype(ds[v].dtype, np.floating) and not np.all(np.isfinite(ds[v].values)):
            bad.append(("NaN/inf in output", v))
    dm = float(np.max(np.abs(ds.mass.values - 1.0)))
    if not dm <= MASS_TOL:
        bad.append(("mass not conserved", f"{dm:.2e}"))
    if p["protocol"] == "creep":
        sig = ds.attrs["sigma_ext"]
        dsg = float(np.max(np.abs(ds.sigma.values - sig)))
        if not dsg <= SIGMA_TOL * max(1.0, abs(sig)):
            bad.append(("mean stress not conserved", f"{dsg:.2e}"))
    pm = float(np.min(ds.p_min.values))
    if not pm >= PMIN_TOL:
        bad.append(("negative P", f"{pm:.2e}"))
    if not ds.attrs["n_steps"] < MAX_STEPS:
        bad.append(("unbounded steps", ds.attrs["n_steps"]))
    if not ds.attrs["err_est"] <= 1.0:
        bad.append(("error estimate above tolerance", f"{ds.attrs['err_est']:.3g}"))
    return bad, dict(mass_err=dm, p_min=pm)


def true_error(ds, ref, p):
    """Deviations from the tighter run, on common output times.

    Returns (err_series, err_feature, err_strain): the max relative deviation of
    gdot (creep) or sigma (start-up), with a floor of 1e-6 max|ref| (an
    exponentially arrested gdot has a large relative error that no observable
    sees); the relative error of tau_f (creep, when both runs bracket it) or of
    the overshoot sigma_o (start-up); the relative error of the strain at the
    last common time.
    """
    from _common import features

    var = "gdot" if p["protocol"] == "creep" else "sigma"
    t, tr = ds.t.values, ref.t.values
    common, i, j = np.intersect1d(np.round(t, 12), np.round(tr, 12), return_indices=True)
    if common.size == 0:
        return np.nan, np.nan, np.nan
    y, yr = ds[var].values[i], ref[var].values[j]
    with np.errstate(divide="ignore", invalid="ignore"):
        floor = 1e-6 * np.nanmax(np.abs(yr))
        e_series = float(np.nanmax(np.abs(y - yr) / np.maximum(np.abs(yr), floor)))
    fa, fr = features(ds), features(ref)
    key = "tau_f" if p["protocol"] == "creep" else "sigma_o"
    e_feat = abs(fa[key] / fr[key] - 1.0) if np.isfinite(fa[key]) and np.isfinite(fr[key]) else np.nan
    ga, gr = ds.gamma.values[i[-1]], ref.gamma.values[j[-1]]
    e_strain = abs(ga / gr - 1.0) if gr != 0 else abs(ga)
    return e_series, e_feat, float(e_strain)


def own_estimate(ds, p):
    """The solver's own estimate of its relative error (companion run at 10 x rtol):
    the largest of the series estimates (the response and the strain) and the
    feature (tau_f / sigma_o) estimate."""
    import hlcreep

    strain = float(ds.attrs.get("err_est_gamma", np.nan))
    if p["protocol"] == "creep":
        series = float(ds.attrs.get("err_est_gdot", np.nan))
        feat = np.nan
        if "gdot_companion" in ds:
            f = hlcreep.features(ds)
            if "tau_f_err_est" in f and np.isfinite(float(f.tau_f)) and float(f.tau_f) > 0:
                feat = float(f.tau_f_err_est) / float(f.tau_f)
    else:
        series = float(ds.attrs.get("err_est_sigma", np.nan))
        feat = np.nan
        if "sigma_companion" in ds:
            so = float(hlcreep.overshoot(ds).sigma_o)
            soc = float(hlcreep.overshoot(ds.assign(sigma=ds.sigma_companion)).sigma_o)
            feat = abs(so - soc) / COMPANION_DIVISOR / abs(so) if np.isfinite(so) and so != 0 \
                else np.nan
    vals = [v for v in (series, strain, feat) if np.isfinite(v)]
    return max(vals) if vals else np.nan


def run_point(p, rtol, accuracy=True):
    rec = dict(p)
    rec.update(rtol=rtol, outcome="ok", detail="", wall=np.nan, n_steps=-1, n_cells=-1,
               stop_reason="", mass_err=np.nan, p_min=np.nan, err_est=np.nan, err_true=np.nan,
               err_feature=np.nan, err_strain=np.nan,
               stop_reason_ref="", t_stop=np.nan, err_own_est=np.nan)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ds = _call(p, rtol)
        warned = any("went negative" in str(w.message) for w in caught)
    except Exception as exc:  # noqa: BLE001 -- classified, never swallowed silently
        rec["wall"] = time.perf_counter() - t0
        rec["outcome"], rec["detail"] = classify_error(exc)
        return rec
    rec["wall"] = time.perf_counter() - t0
    rec.update(n_steps=int(ds.attrs["n_steps"]), n_cells=int(ds.attrs["n_cells"]),
               stop_reason=ds.attrs["stop_reason"], err_est=float(ds.attrs["err_est"]),
               t_stop=float(ds.attrs["t_stop"]))
    bad, info = check_run(ds, p, rtol)
    rec.update(info)
    if accuracy and rec["wall"] > ACC_MAX_WALL:
        rec["stop_reason_ref"] = "not checked (run slower than ACC_MAX_WALL)"
    elif accuracy:
        try:
            ref = _call(p, rtol * ACC_RTOL_FACTOR, max_steps=MAX_STEPS)
            rec["stop_reason_ref"] = ref.attrs["stop_reason"]
            rec["err_true"], rec["err_feature"], rec["err_strain"] = true_error(ds, ref, p)
            if ref.attrs["stop_reason"] != ds.attrs["stop_reason"]:
                bad.append(("wrong fate", f"{ds.attrs['stop_reason']} vs {ref.attrs['stop_reason']} "
                                          f"at rtol={rtol * ACC_RTOL_FACTOR:g}"))
            else:
                worst = np.nanmax([rec["err_feature"], rec["err_strain"], 0.0])
                rec["err_own_est"] = own_estimate(ds, p)
                if not worst <= ACC_FACTOR * rtol:
                    # reported by the solver itself if its own estimate covers it (within 3x)
                    covered = bool(worst <= 3.0 * rec["err_own_est"])
                    bad.append(("inaccurate (estimated)" if covered else "inaccurate",
                                f"tau_f/sigma_o err {rec['err_feature']:.2e}, strain err "
                                f"{rec['err_strain']:.2e} > {ACC_FACTOR:g} rtol, solver's own "
                                f"estimate {rec['err_own_est']:.2e}"))
        except Exception as exc:  # noqa: BLE001
            rec["stop_reason_ref"] = "error: " + classify_error(exc)[0]
    flagged = {"negative P": warned, "inaccurate (estimated)": True}
    if bad and all(flagged.get(k, False) for k, _ in bad):
        # the solver said so itself (RuntimeWarning + attrs["negativity"], or an
        # error estimate that covers the true error): not silent
        rec["outcome"] = "flagged: " + bad[0][0]
        rec["detail"] = "; ".join(f"{k} ({v})" for k, v in bad)
    elif bad:
        rec["outcome"] = "silent: " + bad[0][0]
        rec["detail"] = "; ".join(f"{k} ({v})" for k, v in bad)
    elif rec["wall"] > SLOW_S:
        rec["outcome"] = "slow"
    return rec


def _run_point_star(args):
    return run_point(*args)


def run_all(points, rtol=None, accuracy=True, log=print, jobs=1):
    """Run every point (in ``jobs`` worker processes; results in the order of ``points``)."""
    import hlcreep.solver as S

    rtol = S.DEFAULT_RTOL if rtol is None else rtol
    recs = []
    t0 = time.perf_counter()
    if jobs > 1:
        import multiprocessing as mp

        pool = mp.get_context("spawn").Pool(jobs)
        results = pool.imap(_run_point_star, [(p, rtol, accuracy) for p in points])
    else:
        pool = None
        results = (run_point(p, rtol, accuracy) for p in points)
    for k, (p, r) in enumerate(zip(points, results)):
        recs.append(r)
        if log and (k % 25 == 0 or r["outcome"] != "ok"):
            par = ", ".join(f"{q}={p[q]:.4g}" for q in ("alpha", "s_d", "dsigma", "gdot") if q in p)
            log(f"[{k + 1}/{len(points)} {time.perf_counter() - t0:.0f}s] {p['protocol']} {par}: "
                f"{r['outcome']} {r['detail'][:160]}")
    if pool is not None:
        pool.close()
        pool.join()
    return recs


def paper_guard_check(log=print):
    """The explicit scheme refuses dt > ds^2/(2 D0) and accepts dt just below, at several
    (alpha, s_d, sigma_ext, N); and the mid-run guard stops exactly when D(t) exceeds it."""
    from hlcreep.initial import Gaussian
    from hlcreep.paper_scheme import PaperSchemeError, paper_grid, run_paper_scheme

    rows = []
    for alpha, s_d, sig, N in ((0.3, 0.28, 0.42, 512), (0.1, 0.3, 0.5, 1024), (0.45, 1.0, 1.2, 256),
                               (0.49, 0.2, 0.3, 2048), (0.2, 0.5, 0.0, 8192)):
        dens = Gaussian(s_d).density
        P0 = (lambda s, dens=dens, sig=sig: dens(s - sig))
        s, ds_, theta, _ = paper_grid(N, 5.0, 2 * 10.0 / N, N / 20.0, 1.0)
        P = P0(s)
        P = P / (ds_ * P.sum())
        D0 = alpha * ds_ * float(np.sum(theta * P))
        lim = ds_ ** 2 / (2 * D0)
        res = {}
        for name, f in (("below", 1 - 1e-9), ("above", 1 + 1e-9)):
            dt = lim * f
            try:
                run_paper_scheme(alpha, P0, t_end=dt, times=[dt], N=N, dt=dt)
                res[name] = "ran"
            except ValueError as e:
                res[name] = "refused" if "stability" in str(e) else f"other ValueError: {e}"
            except PaperSchemeError as e:  # blow-up after the step: not the pre-check
                res[name] = "ran (then: " + str(e)[:40] + ")"
        ok = res["below"].startswith("ran") and res["above"] == "refused"
        rows.append(dict(alpha=alpha, s_d=s_d, sigma_ext=sig, N=N, dt_limit=lim,
                         below=res["below"], above=res["above"], ok=ok))
        log(f"paper guard alpha={alpha} s_d={s_d} sigma={sig} N={N}: limit {lim:.6g}, "
            f"1-1e-9: {res['below']}, 1+1e-9: {res['above']} -> {'OK' if ok else 'WRONG'}")
    # mid-run: a fluidising creep run whose D grows past the limit of the chosen dt
    alpha, s_d, sig, N = 0.3, 0.28, 0.42, 1024
    dens = Gaussian(s_d).density
    P0 = (lambda s: dens(s - sig))
    s, ds_, theta, _ = paper_grid(N, 5.0, 2 * 10.0 / N, N / 20.0, 1.0)
    P = P0(s)
    P = P / (ds_ * P.sum())
    D0 = alpha * ds_ * float(np.sum(theta * P))
    dt = 0.5 * ds_ ** 2 / (2 * D0)  # stable at the start; D grows ~5x when the flow sets in
    times = np.linspace(dt, 30.0, 3000)
    mid = dict(alpha=alpha, s_d=s_d, sigma_ext=sig, N=N, dt_limit=dt, below="", above="")
    try:
        run_paper_scheme(alpha, P0, t_end=30.0, times=times, N=N, dt=dt)
        mid.update(above="no stop", ok=False)
    except PaperSchemeError as e:
        r = e.result
        Dlim = ds_ ** 2 / (2 * dt)
        D = r["D"][np.isfinite(r["D"])]
        # D(t) on outputs before the stop must be <= the limit (to one step's change)
        okD = bool(np.all(D <= Dlim * (1 + 1e-3)))
        m = re.search(r"D=([0-9.eE+-]+) > ds\^2/\(2 dt\) = ([0-9.eE+-]+)", str(e))
        ok = okD and m is not None and float(m.group(1)) > float(m.group(2))
        mid.update(below=f"stopped at t={e.t_reached:.4g}", above=str(e)[:120], ok=ok)
    rows.append(mid)
    log(f"paper mid-run guard: {mid['below']} {mid['above']} -> {'OK' if mid['ok'] else 'WRONG'}")
    return rows


def summary(recs, guard, args, wall):
    from collections import Counter

    n = len(recs)
    cnt = Counter(r["outcome"] for r in recs)
    silent = sum(v for k, v in cnt.items() if k.startswith("silent"))
    unclear = cnt.get("unclear failure", 0)
    lines = [f"Stress test (`python benchmarks/stress.py{' --quick' if args.quick else ''}`), "
             f"seed {args.seed}, {n} runs, default rtol, t_end = {T_END:g} (creep), strain_end = "
             f"{STRAIN_END:g} (start-up), step guard max_steps = {MAX_STEPS}; true-error check "
             f"{'on' if not args.no_accuracy else 'off'} (reference at {ACC_RTOL_FACTOR:g} x rtol, "
             f"allowed {ACC_FACTOR:g} x rtol). Total {wall:.0f} s.", "",
             "| outcome | creep random | start-up random | edges | total |", "|---|---|---|---|---|"]
    for k in sorted(cnt, key=lambda k: (not k == "ok", k)):
        c1 = sum(1 for r in recs if r["outcome"] == k and r["kind"] == "random" and r["protocol"] == "creep")
        c2 = sum(1 for r in recs if r["outcome"] == k and r["kind"] == "random" and r["protocol"] == "startup")
        c3 = sum(1 for r in recs if r["outcome"] == k and r["kind"] != "random")
        lines.append(f"| {k} | {c1} | {c2} | {c3} | {cnt[k]} |")
    flagged = sum(v for k, v in cnt.items() if k.startswith("flagged"))
    lines += ["", f"**Silent failures: {silent}. Unclear failures: {unclear}. Hangs: 0.** "
                  f"Flagged by the solver itself (RuntimeWarning on negative P, or an error "
                  f"estimate covering the true error): {flagged} "
                  f"(every run bounded by max_steps; slowest run {max(r['wall'] for r in recs):.1f} s).", ""]
    # which checks failed (a run may fail several)
    checks = Counter()
    for r in recs:
        if r["outcome"].startswith("silent"):
            for part in r["detail"].split("; "):
                checks[part.split(" (")[0]] += 1
    if checks:
        lines += ["Failed checks among silent failures (a run can fail several):", "",
                  "| check | runs |", "|---|---|"] + [f"| {k} | {v} |" for k, v in checks.most_common()] + [""]
    nref = sum(1 for r in recs if str(r.get("stop_reason_ref", "")).startswith("error"))
    lines += [f"True-error check skipped for {sum(1 for r in recs if str(r.get('stop_reason_ref', '')).startswith('not checked'))} "
              f"runs slower than {ACC_MAX_WALL:g} s; the tighter reference itself failed for {nref} runs "
              "(their accuracy is unjudged).", ""]
    lines += ["True error / rtol over finished runs (against the run at 0.01 rtol):", "",
              "| quantity | runs | median | 90% | 99% | max |", "|---|---|---|---|---|---|"]
    for key, lab in (("err_feature", "tau_f (creep) / sigma_o (start-up)"),
                     ("err_strain", "strain at the last common time"),
                     ("err_true", "max rel. dev. of gdot(t) / sigma(t) (floor 1e-6 max)")):
        et = np.array([r[key] / r["rtol"] for r in recs if np.isfinite(r.get(key, np.nan))])
        if et.size:
            q = np.percentile(et, [50, 90, 99, 100])
            lines.append(f"| {lab} | {et.size} | {q[0]:.3g} | {q[1]:.3g} | {q[2]:.3g} | {q[3]:.3g} |")
    lines.append("")
    lines += ["Non-ok runs (reproducers; first 60):", "",
              "| protocol | kind | alpha | s_d | dsigma / gdot | outcome | detail |", "|---|---|---|---|---|---|---|"]
    k = 0
    for r in recs:
        if r["outcome"] == "ok":
            continue
        k += 1
        if k > 60:
            break
        x = r.get("dsigma", r.get("gdot"))
        lines.append(f"| {r['protocol']} | {r['kind']} | {r['alpha']:.4g} | {r['s_d']:.4g} | {x:.4g} | "
                     f"{r['outcome']} | {r['detail'][:200].replace('|', '/')} |")
    lines += ["", "Paper scheme stability guard (dt = limit x (1 -+ 1e-9), limit = ds^2/(2 alpha Gamma(P0))):", "",
              "| alpha | s_d | sigma_ext | N | dt limit | just below | just above | as specified |",
              "|---|---|---|---|---|---|---|---|"]
    for g in guard:
        lines.append(f"| {g['alpha']} | {g['s_d']} | {g['sigma_ext']} | {g['N']} | {g['dt_limit']:.6g} | "
                     f"{g['below'][:60]} | {g['above'][:70]} | {'yes' if g['ok'] else 'NO'} |")
    return "\n".join(lines) + "\n"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=300)
    ap.add_argument("--n-startup", type=int, default=60)
    ap.add_argument("--seed", type=int, default=2018)
    ap.add_argument("--no-accuracy", action="store_true")
    ap.add_argument("--quick", action="store_true", help="30 creep + 10 start-up points, no edges")
    ap.add_argument("--jobs", type=int, default=1, help="worker processes (wall times per run "
                    "then share the machine)")
    args = ap.parse_args()
    if args.quick:
        args.n, args.n_startup = 30, 10
    pts = creep_points(args.n, args.seed) + startup_points(args.n_startup, args.seed)
    if not args.quick:
        pts += edge_points()
    t0 = time.perf_counter()
    recs = run_all(pts, accuracy=not args.no_accuracy, jobs=args.jobs)
    guard = paper_guard_check()
    wall = time.perf_counter() - t0
    md = summary(recs, guard, args, wall)
    os.makedirs(OUTDIR, exist_ok=True)
    base = os.path.join(OUTDIR, "stress" + ("_quick" if args.quick else ""))
    import xarray as xr

    keys = sorted({k for r in recs for k in r})
    data = {}
    for k in keys:
        vals = [r.get(k, math.nan) for r in recs]
        if any(isinstance(v, str) for v in vals):
            data[k] = ("run", np.array([str(v) for v in vals]))
        else:
            data[k] = ("run", np.array(vals, dtype=float))
    xr.Dataset(data, attrs=dict(seed=args.seed, max_steps=MAX_STEPS, t_end=T_END)).to_netcdf(base + ".nc")
    with open(base + ".md", "w") as fh:
        fh.write(md)
    print(md)


if __name__ == "__main__":
    main()
