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
unexpected type or without a recognised cause is an *unclear failure* (counted
with the silent ones).  No run can hang: every run is bounded by the cost guard
(``max_steps``, and ``max_wall`` = ``SLOW_S`` of kernel time); a run that takes
longer than ``OVER_BUDGET_S`` without a clear error is *over budget*.

Beyond the random points and the edges, the test covers

* the budget: the reproductions that once ran for minutes or hours (a mesh loop
  toward 1e10 cells, creep at sigma_ext = 100, alpha = 1e-6, start-up at gdot
  1e-9 and 1e3, 1e5 oscillation cycles): each must give a result that passes
  the checks or a clear error (the cost guard's ``over budget`` names the limit);
* the API edges: bad input (strings and booleans as numbers, unsorted times,
  snapshots outside the run, zero counts, empty flow curves, the paper scheme
  where it does not apply) must be refused with a ValueError naming it;
* units: the same physical run with sigma_c, G0, tau != 1 must give every
  observable (tau_m, tau_f, mu, gdot_min, gdot_inf; sigma_o and its strain) the
  same in units of tau, sigma_c and sigma_c / G0;
* long runs (t_end up to 1e9, flowing and arrested): the invariants (mass, the
  imposed mean) in every output row and the final state, and the largest drift
  of either in one step; flowing runs must end at the exact stationary rate;
* the command line: bad invocations must exit with status 2 and one line
  ``hlcreep: error: ...`` (no traceback), before any file is written.

The summary table counts ok / flagged / failed with a clear error / silent /
over budget per group, and gives the largest invariant drift of any finished run.

Usage: python benchmarks/stress.py [--n 300] [--n-startup 60] [--seed 2018]
       [--no-accuracy] [--quick] [--jobs 2] [--only budget,api,units,long,cli]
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
#: a run that takes this long (wall) without a clear error is over budget
OVER_BUDGET_S = 2.0 * SLOW_S
ACC_MAX_WALL = 1.0  # the (~100x dearer) true-error reference is run only for runs faster than this
T_END = 1.0e4
STRAIN_END = 5.0
#: the same physical run in other units: observables to this relative accuracy,
#: the time of its stopping event (a step end) to the other
UNITS_RTOL, UNITS_T_STOP_RTOL = 1e-8, 1e-3
#: strains below this (units sigma_c / G0) are round-off of a zero strain
STRAIN_FLOOR = 1e-12
#: the largest drift of an invariant allowed in any output row or final state
DRIFT_TOL = 1e-9

CAUSES = [
    ("over budget", re.compile(r"^over budget \((max_cells|max_steps|max_wall)\)")),
    ("domain too small (wall)", re.compile(r"domain wall|domain is too small", re.I)),
    ("step limit", re.compile(r"step limit|max_steps", re.I)),
    ("step underflow", re.compile(r"underflow", re.I)),
    ("non-finite solution", re.compile(r"non-finite", re.I)),
    ("negative density", re.compile(r"negative density", re.I)),
    ("invariant drift", re.compile(r"invariant drift", re.I)),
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


def budget_points():
    """The reproductions that ran for minutes or hours before the cost guard (measured
    then): each must now finish and pass the checks, or stop with a clear error."""
    calls = [
        ("creep(0.3, 1e-9, dsigma=0.2)", "mesh loop toward 1e10 cells: 8.7 GB at 4 min"),
        ("creep(0.3, 0.28, dsigma=100)", "> 6 min"),
        ("creep(0.3, 0.28, dsigma=30)", "124 s, then negative density"),
        ("creep(1e-6, 0.28, dsigma=0.2)", "27 s, then negative density"),
        ("startup(0.2, 0.26, 1e-9)", "> 7 min"),
        ("startup(0.2, 0.26, 1e-8)", "109 s"),
        ("startup(0.2, 0.26, 1e3)", "> 7 min on 593k cells"),
        ("oscillatory(0.6, Stationary(0.0), gamma0=0.1, omega=1, cycles=1e5)",
         "6e6 outputs, then 1e6 steps (~5 min)"),
        ("creep(0.4, 0.26, dsigma=0.1, t_end=1e9, stop_on_arrest=False)",
         "1e6 steps short of t = 1.3e8"),
    ]
    return [dict(protocol="call", call=c, expect="result or clear error", kind="budget",
                 before=b) for c, b in calls]


def api_points():
    """Bad input at the API: each must be refused by a ValueError whose message has
    the given words (the parameter), before any work."""
    c = "creep(0.3, 0.28, dsigma=0.2"
    bad = [
        (f"{c}, times=[1, 50, 5, 5000])", "times must be strictly increasing"),
        (f"{c}, times=[1, 1, 2])", "repeats"),
        (f"{c}, times=['1', '2'])", "times must be real numbers"),
        (f"{c}, snapshots=[-1])", "snapshots must lie in"),
        (f"{c}, snapshots=[1e6])", "snapshots must lie in"),
        (f"{c}, per_decade=0)", "per_decade"),
        (f"{c}, atol='1e-9')", "atol"),
        (f"{c}, max_steps=True)", "max_steps"),
        (f"{c}, estimate_error='no')", "estimate_error"),
        (f"{c}, L=0.5)", "L must exceed"),
        ("creep('0.3', 0.28, dsigma=0.2)", "alpha"),
        ("creep(True, 0.28, dsigma=0.2)", "alpha"),
        ("startup(0.2, 0.26, 1e-2, n_out=0)", "n_out"),
        ("oscillatory(0.6, Stationary(0.0), gamma0=0.1, omega=1, cycles=1, points_per_cycle=0)",
         "points_per_cycle"),
        ("flow_curve(0.3, [])", "gdot must not be empty"),
        ("first_activation(0.3, 0.28, dsigma=0.2, scheme='paper')", "scheme='fv' only"),
        ("run(0.3, Gaussian(0.28, 0.42), [Stress('0.42', 10)])", "stage 0: sigma"),
        ("run(0.3, Gaussian(0.28, 0.42), [Rest(10), Stress(0.4, -1)])", "stage 1: t"),
    ]
    return [dict(protocol="call", call=cl, expect="ValueError", words=w, kind="API edge")
            for cl, w in bad]


def unit_points():
    """The same physical runs in units sigma_c = 2, G0 = 3, tau = 5."""
    pts = []
    for a, s_d, ds_ in ((0.3, 0.28, 0.2), (0.3, 0.22, 0.23), (0.4, 0.26, 0.1), (0.2, 0.1, 0.5)):
        pts.append(dict(protocol="units", sub="creep", alpha=a, s_d=s_d, dsigma=ds_,
                        kind="units"))
    for a, s_d, g in ((0.2, 0.26, 1e-2), (0.3, 0.05, 1e-3), (0.45, 0.5, 0.1)):
        pts.append(dict(protocol="units", sub="startup", alpha=a, s_d=s_d, gdot=g, kind="units"))
    return pts


def long_points():
    """Runs to t_end = 1e6 .. 1e9, flowing (no steady stop) and arrested (no arrest stop)."""
    pts = []
    for t_end in (1e6, 1e9):
        for a, s_d, ds_ in ((0.3, 0.28, 0.2), (0.05, 0.3, 1.0), (0.49, 0.3, 0.5)):
            pts.append(dict(protocol="long", alpha=a, s_d=s_d, dsigma=ds_, t_end=t_end,
                            fate="flowing", kind="long runs"))
        for a, s_d, ds_ in ((0.4, 0.26, 0.1), (0.3, 0.28, -0.1), (0.2, 0.05, 0.0)):
            pts.append(dict(protocol="long", alpha=a, s_d=s_d, dsigma=ds_, t_end=t_end,
                            fate="arrested", kind="long runs"))
    return pts


def cli_points():
    """Bad command lines: status 2, one line 'hlcreep: error: ...', no file written."""
    run = ["creep", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2"]
    bad = [
        (run + ["-o", "{tmp}/missing/run.nc"], "does not exist"),
        (run + ["-o", "{tmp}/exists.nc"], "--force"),
        (run + ["-o", "{tmp}", "--force"], "not a regular file"),
        (run + ["--plot", "{tmp}/run.jpg"], ".png, .pdf, .svg"),
        (["first-activation", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2", "--scheme",
          "paper"], "fv scheme only"),
        (["flow-curve", "--alpha", "0.3", "--n", "0"], "--n"),
        (["creep", "--alpha", "0.3", "--s-d", "-1", "--dsigma", "0.2"], "s_d"),
        (["creep", "--alpha", "nan", "--s-d", "0.28", "--dsigma", "0.2"], "alpha"),
        (["creep", "--alpha", "0.3", "--s-d", "1e-9", "--dsigma", "0.2"], "max_cells"),
        (["creep", "--alpha", "x", "--s-d", "0.28", "--dsigma", "0.2"], "invalid float"),
        (["startup", "--alpha", "0.2", "--s-d", "0.26"], "--gdot"),
    ]
    return [dict(protocol="cli", argv=a, words=w, kind="CLI") for a, w in bad]


def _call(p, rtol, max_steps=MAX_STEPS):
    import hlcreep

    if p["protocol"] == "creep":
        return hlcreep.creep(p["alpha"], p["s_d"], dsigma=p["dsigma"], t_end=T_END, rtol=rtol,
                             max_steps=max_steps, max_wall=SLOW_S)
    return hlcreep.startup(p["alpha"], p["s_d"], p["gdot"], strain_end=STRAIN_END, rtol=rtol,
                           max_steps=max_steps, max_wall=SLOW_S)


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
        if v.endswith(("_companion", "_err_est", "_steps")):
            # NaN by design after the error-estimate companion run stopped, and the
            # observables located on the steps where the run has none (no minimum)
            continue
        values = ds[v].values
        if v == "dlngdot_dlnt" and "gdot" in ds:
            # d ln gdot / d ln t of a rate that is exactly zero is undefined (NaN by
            # definition): a sample frozen from the start
            values = np.where(ds["gdot"].values == 0.0, 0.0, values)
        if np.issubdtype(ds[v].dtype, np.floating) and not np.all(np.isfinite(values)):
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
    return bad, dict(mass_err=dm, p_min=pm, drift=invariant_drift(ds))


def invariant_drift(ds):
    """The largest deviation of an invariant in a run: |mass - 1| over the rows and in
    the final state, and (imposed stress) |sigma - sigma_ext| / max(1, |sigma_ext|)."""
    vals = [float(np.max(np.abs(ds.mass.values - 1.0)))] if "mass" in ds else []
    for k in ("mass_error_final", "mean_error_final"):
        v = float(ds.attrs.get(k, np.nan))
        if np.isfinite(v):
            vals.append(v)
    if ds.attrs.get("protocol") == "creep" and "sigma" in ds:
        sig = float(ds.attrs["sigma_ext"])
        vals.append(float(np.max(np.abs(ds.sigma.values - sig))) / max(1.0, abs(sig)))
    return max(vals) if vals else np.nan


def _namespace():
    import hlcreep

    names = ("creep", "startup", "first_activation", "oscillatory", "run", "flow_curve",
             "Gaussian", "Stationary", "Stress", "Rest", "Rate")
    return {n: getattr(hlcreep, n) for n in names}


def _new_record(p):
    rec = dict(p)
    if "argv" in rec:
        rec["argv"] = " ".join(rec["argv"])
    rec.update(outcome="ok", detail="", wall=np.nan, n_steps=-1, n_cells=-1, stop_reason="",
               mass_err=np.nan, p_min=np.nan, drift=np.nan, err_est=np.nan, err_true=np.nan,
               err_feature=np.nan, err_strain=np.nan, stop_reason_ref="", t_stop=np.nan,
               err_own_est=np.nan)
    return rec


def _verdict(rec, bad, flagged=None, slow_s=None):
    """The outcome of a finished run from the checks that failed (``bad``: (check, value)
    pairs; a drift of the invariants in ``rec`` beyond DRIFT_TOL is one more), its wall
    time, and which checks the solver reported itself (``flagged``: check -> bool)."""
    if not rec["drift"] <= DRIFT_TOL:
        bad = bad + [("invariant drift", f"{rec['drift']:.2e}")]
    flagged = flagged or {}
    if bad:
        kind = "flagged" if all(flagged.get(k, False) for k, _ in bad) else "silent"
        rec["outcome"] = f"{kind}: " + bad[0][0]
        rec["detail"] = "; ".join(f"{k} ({v})" for k, v in bad)
    elif rec["wall"] > OVER_BUDGET_S:
        rec["outcome"] = "over budget"
    elif slow_s is not None and rec["wall"] > slow_s:
        rec["outcome"] = "slow"
    return rec


def run_call(p):
    """A budget reproduction or an API edge (``p["call"]`` evaluated over hlcreep)."""
    rec = _new_record(p)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ds = eval(p["call"], _namespace())  # noqa: S307 -- the benchmark's own strings
    except Exception as exc:  # noqa: BLE001 -- classified below
        rec["wall"] = time.perf_counter() - t0
        outcome, msg = classify_error(exc)
        rec["detail"] = msg[:300]
        if p["expect"] == "ValueError":
            ok = isinstance(exc, ValueError) and p["words"] in str(exc)
            rec["outcome"] = "failed: invalid input" if ok else "silent: wrong error"
        else:
            rec["outcome"] = outcome
        if rec["outcome"].startswith("failed") and rec["wall"] > OVER_BUDGET_S:
            rec["outcome"] = "over budget"  # a clear error, but not before the budget
        return rec
    rec["wall"] = time.perf_counter() - t0
    if p["expect"] == "ValueError":
        rec["outcome"], rec["detail"] = "silent: bad input accepted", p["call"]
        return rec
    a = ds.attrs
    rec.update(n_steps=int(a.get("n_steps", -1)), n_cells=int(a.get("n_cells", -1)),
               stop_reason=str(a.get("stop_reason", "")), t_stop=float(a.get("t_stop", np.nan)),
               err_est=float(a.get("err_est", np.nan)))
    bad, info = check_run(ds, {"protocol": a.get("protocol")}, a.get("rtol", np.nan))
    rec.update(info)
    return _verdict(rec, bad)


def _observables(ds, sub, sc, G0, tau):
    """The observables of a run in units of tau, sigma_c and sigma_c / G0."""
    import hlcreep

    if sub == "creep":
        f = hlcreep.features(ds)
        rate = sc / (G0 * tau)
        return {"tau_m": float(f.tau_m) / tau, "tau_f": float(f.tau_f) / tau,
                "mu": float(f.mu), "gdot_min": float(f.gdot_min) / rate,
                "gdot_inf": float(f.gdot_inf) / rate,
                "gamma_end": float(ds.gamma[-1]) * G0 / sc, "t_stop": ds.attrs["t_stop"] / tau}
    o = hlcreep.overshoot(ds)
    return {"sigma_o": float(o.sigma_o) / sc, "gamma_o": float(o.gamma_o) * G0 / sc,
            "sigma_end": float(ds.sigma[-1]) / sc}


def run_units(p):
    """The same physical run in units 1 and in sigma_c = 2, G0 = 3, tau = 5."""
    import hlcreep

    rec = _new_record(p)
    sc, G0, tau = 2.0, 3.0, 5.0
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if p["sub"] == "creep":
                one = hlcreep.creep(p["alpha"], p["s_d"], dsigma=p["dsigma"])
                other = hlcreep.creep(p["alpha"] * sc ** 2, p["s_d"] * sc, dsigma=p["dsigma"] * sc,
                                      sigma_c=sc, G0=G0, tau=tau)
            else:
                one = hlcreep.startup(p["alpha"], p["s_d"], p["gdot"])
                other = hlcreep.startup(p["alpha"] * sc ** 2, p["s_d"] * sc,
                                        p["gdot"] * sc / (G0 * tau), strain_end=5.0 * sc / G0,
                                        sigma_c=sc, G0=G0, tau=tau)
    except Exception as exc:  # noqa: BLE001
        rec["wall"] = time.perf_counter() - t0
        rec["outcome"], rec["detail"] = classify_error(exc)
        return rec
    rec["wall"] = time.perf_counter() - t0
    a_, b_ = _observables(one, p["sub"], 1.0, 1.0, 1.0), _observables(other, p["sub"], sc, G0, tau)
    bad = []
    for k in a_:
        x, y = a_[k], b_[k]
        # t_stop is where the steady event fired: a step end, moved by the last bits
        # of the inputs (sigma_c^2 alpha / sigma_c^2 != alpha) through the step
        # sequence (258.7949 vs 258.7998, measured; the observables agree to 1e-9)
        rel = UNITS_T_STOP_RTOL if k == "t_stop" else UNITS_RTOL
        if (np.isnan(x) != np.isnan(y)) or (np.isfinite(x) and not abs(y - x) <= rel * abs(x)):
            bad.append((f"{k} depends on the units", f"{x:.10g} vs {y:.10g}"))
    rec.update(n_steps=int(one.attrs["n_steps"]), n_cells=int(one.attrs["n_cells"]),
               stop_reason=one.attrs["stop_reason"],
               drift=max(invariant_drift(one), invariant_drift(other)))
    if bad:
        rec["outcome"] = "silent: units"
        rec["detail"] = "; ".join(f"{k} ({v})" for k, v in bad)
    return rec


def run_long(p):
    """A run to t_end = 1e6 .. 1e9 without the stop of its fate: invariants in every row
    and the final state within DRIFT_TOL; a flowing one ends at the exact rate."""
    import hlcreep

    rec = _new_record(p)
    t0 = time.perf_counter()
    stop = dict(stop_on_steady=False) if p["fate"] == "flowing" else dict(stop_on_arrest=False)
    try:
        ds = hlcreep.creep(p["alpha"], p["s_d"], dsigma=p["dsigma"], t_end=p["t_end"],
                           max_wall=SLOW_S, **stop)
    except Exception as exc:  # noqa: BLE001
        rec["wall"] = time.perf_counter() - t0
        rec["outcome"], rec["detail"] = classify_error(exc)
        return rec
    rec["wall"] = time.perf_counter() - t0
    a = ds.attrs
    bad, info = check_run(ds, {"protocol": "creep"}, a["rtol"])
    rec.update(info, n_steps=int(a["n_steps"]), n_cells=int(a["n_cells"]),
               stop_reason=a["stop_reason"], t_stop=float(a["t_stop"]), err_est=float(a["err_est"]),
               step_drift=max(float(a["mass_drift_step"]), float(a["mean_drift_step"])))
    if not a["t_final"] == p["t_end"]:
        bad.append(("stopped early", f"t_final {a['t_final']:.4g}"))
    if p["fate"] == "flowing":
        g, gs = float(ds.gdot[-1]), float(a["gdot_steady"])
        if not abs(g / gs - 1.0) <= 1e-2:
            bad.append(("wrong steady rate", f"{g:.6g} vs exact {gs:.6g}"))
    return _verdict(rec, bad)


def run_cli(p):
    """A bad command line: exit 2, one line 'hlcreep: error: ...' with the given words,
    no traceback, nothing written."""
    import subprocess
    import sys
    import tempfile

    rec = _new_record(p)
    with tempfile.TemporaryDirectory() as tmp:
        keep = os.path.join(tmp, "exists.nc")
        with open(keep, "wb") as fh:
            fh.write(b"keep")
        argv = [a.replace("{tmp}", tmp) for a in p["argv"]]
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "hlcreep", *argv], capture_output=True,
                           text=True, timeout=OVER_BUDGET_S)
        rec["wall"] = time.perf_counter() - t0
        lines = r.stderr.strip().splitlines()
        errors = [x for x in lines if x.startswith("hlcreep: error:")]
        untouched = sorted(os.listdir(tmp)) == ["exists.nc"] and open(keep, "rb").read() == b"keep"
    ok = (r.returncode == 2 and len(errors) == 1 and lines[-1] == errors[0]
          and p["words"] in errors[0] and "Traceback" not in r.stderr and untouched)
    # the message names the temporary directory: written as {tmp}, as in the command
    rec["detail"] = (lines[-1] if lines else "").replace(tmp, "{tmp}")[:300]
    rec["outcome"] = "failed: invalid input" if ok else \
        f"silent: CLI (status {r.returncode}, {len(errors)} error lines, files untouched: {untouched})"
    return rec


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
    if not np.isfinite(yr).any():
        return np.nan, np.nan, np.nan
    with np.errstate(divide="ignore", invalid="ignore"):
        floor = 1e-6 * np.nanmax(np.abs(yr))
        e_series = float(np.nanmax(np.abs(y - yr) / np.maximum(np.abs(yr), floor)))
    fa, fr = features(ds), features(ref)
    key = "tau_f" if p["protocol"] == "creep" else "sigma_o"
    e_feat = abs(fa[key] / fr[key] - 1.0) if np.isfinite(fa[key]) and np.isfinite(fr[key]) else np.nan
    ga, gr = ds.gamma.values[i[-1]], ref.gamma.values[j[-1]]
    # relative to the strain, floored at the run's absolute tolerance on P (the solver
    # does not control what lies below it): a sample frozen at once (alpha 0.398,
    # s_d 0.036, dsigma 0.134, arrested at t = 3.9) has gamma = +-5.6e-17 in both
    # runs, round-off of a zero strain, whose ratio made an "error" of 2e72; alpha
    # 0.21, s_d 0.041, dsigma 0.387 creeps 4.6e-15 from a tail at 7.5 s_d beyond
    # sigma_c, 1e-6 of atol, 2.4% apart between the meshes of rtol 1e-5 and 1e-7
    floor = max(STRAIN_FLOOR, float(ds.attrs.get("atol", 0.0)))
    e_strain = abs(ga - gr) / max(abs(gr), floor)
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
    special = {"call": run_call, "units": run_units, "long": run_long, "cli": run_cli}
    if p["protocol"] in special:
        rec = special[p["protocol"]](p)
        rec["rtol"] = rtol
        return rec
    rec = _new_record(p)
    rec["rtol"] = rtol
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            ds = _call(p, rtol)
        warned = any("went negative" in str(w.message) for w in caught)
    except Exception as exc:  # noqa: BLE001 -- classified, never swallowed silently
        rec["wall"] = time.perf_counter() - t0
        rec["outcome"], rec["detail"] = classify_error(exc)
        if rec["outcome"].startswith("failed") and rec["wall"] > OVER_BUDGET_S:
            rec["outcome"] = "over budget"  # a clear error, but not before the budget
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
    # what the solver said itself (RuntimeWarning + attrs["negativity"], or an error
    # estimate that covers the true error) is flagged, not silent
    return _verdict(rec, bad, flagged={"negative P": warned, "inaccurate (estimated)": True},
                    slow_s=SLOW_S)


def _run_point_star(args):
    from hlcreep.solver import using_threads

    with using_threads(1):  # the pool's processes keep the cores busy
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
            par = _label(p)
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


def _label(p):
    if "call" in p:
        return p["call"]
    if "argv" in p:
        return "hlcreep " + (p["argv"] if isinstance(p["argv"], str) else " ".join(p["argv"]))
    par = ", ".join(f"{q}={p[q]:.4g}" for q in ("alpha", "s_d", "dsigma", "gdot", "t_end")
                    if q in p)
    return par + (f" ({p['sub']})" if "sub" in p else "") + (f" ({p['fate']})" if "fate" in p else "")


#: the groups of the summary table, in order, and the outcome classes of its rows
GROUPS = ("creep random", "start-up random", "edges", "budget", "API edge", "units",
          "long runs", "CLI")
CLASSES = ("ok", "flagged", "failed: clear error", "silent", "over budget")


def group_of(r):
    if r["kind"] == "random":
        return "creep random" if r["protocol"] == "creep" else "start-up random"
    if r["kind"].startswith("edge"):
        return "edges"
    return r["kind"]


def class_of(r):
    o = r["outcome"]
    if o in ("ok", "slow"):
        return "ok"
    if o.startswith("flagged"):
        return "flagged"
    if o.startswith("failed"):
        return "failed: clear error"
    if o == "over budget":
        return "over budget"
    return "silent"  # silent: ..., unclear failure


def summary(recs, guard, args, wall):
    from collections import Counter

    n = len(recs)
    cnt = Counter(r["outcome"] for r in recs)
    by = Counter((class_of(r), group_of(r)) for r in recs)
    groups = [g for g in GROUPS if any(group_of(r) == g for r in recs)]
    silent = sum(by[("silent", g)] for g in groups)
    over = sum(by[("over budget", g)] for g in groups)
    drifts = [(r["drift"], r) for r in recs if np.isfinite(r.get("drift", np.nan))]
    worst_drift, worst_rec = max(drifts, key=lambda x: x[0]) if drifts else (np.nan, None)
    n_long = [r for r in recs if r["kind"] == "long runs" and np.isfinite(r.get("drift", np.nan))]
    long_drift = max((r["drift"] for r in n_long), default=np.nan)
    step_drift = max((r.get("step_drift", np.nan) for r in n_long), default=np.nan)
    lines = [f"Stress test (`python benchmarks/stress.py{' --quick' if args.quick else ''}"
             f"{f' --jobs {args.jobs}' if args.jobs > 1 else ''}`), seed {args.seed}, {n} runs, "
             f"default rtol, t_end = {T_END:g} (creep), strain_end = {STRAIN_END:g} (start-up), "
             f"step guard max_steps = {MAX_STEPS}, max_wall = {SLOW_S:g} s; true-error check "
             f"{'on' if not args.no_accuracy else 'off'} (reference at {ACC_RTOL_FACTOR:g} x rtol, "
             f"allowed {ACC_FACTOR:g} x rtol). Total {wall:.0f} s.", "",
             "| outcome | " + " | ".join(groups) + " | total |",
             "|---" * (len(groups) + 2) + "|"]
    for c in CLASSES:
        row = [by[(c, g)] for g in groups]
        lines.append(f"| {c} | " + " | ".join(str(v) for v in row) + f" | {sum(row)} |")
    lines += ["", f"**Silent failures: {silent}. Over budget without a clear error: {over}. "
                  f"Largest invariant drift: {worst_drift:.2g}** (mass and imposed mean stress, "
                  f"every output row and final state of every finished run; long runs to 1e9: "
                  f"{long_drift:.2g}; largest change in one step before its projection, long "
                  f"runs: {step_drift:.2g}). Slowest run {max(r['wall'] for r in recs):.1f} s.", "",
              "Outcomes in detail:", "", "| outcome | runs |", "|---|---|"]
    lines += [f"| {k} | {v} |" for k, v in sorted(cnt.items(), key=lambda kv: (kv[0] != "ok", kv[0]))]
    lines.append("")
    if worst_rec is not None:
        lines += [f"Largest drift in: {_label(worst_rec)} ({worst_rec['kind']}).", ""]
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
    special = [r for r in recs if r["kind"] in ("budget", "long runs", "units")]
    if special:
        lines += ["Budget reproductions, long runs and units (every one):", "",
                  "| group | run | outcome | wall [s] | cells | steps | drift | detail |",
                  "|---|---|---|---|---|---|---|---|"]
        for r in special:
            before = f" (before: {r['before']})" if r.get("before") else ""
            lines.append(f"| {r['kind']} | {_label(r)}{before} | {r['outcome']} | {r['wall']:.2f} | "
                         f"{r['n_cells']} | {r['n_steps']} | {r['drift']:.2g} | "
                         f"{str(r['detail'])[:160].replace('|', '/')} |")
        lines.append("")
    lines += ["Non-ok runs (reproducers; first 80):", "",
              "| group | run | outcome | detail |", "|---|---|---|---|"]
    k = 0
    for r in recs:
        if r["outcome"] == "ok" or r["kind"] in ("budget", "long runs", "units"):
            continue
        k += 1
        if k > 80:
            break
        lines.append(f"| {group_of(r)} | {_label(r)} | {r['outcome']} | "
                     f"{str(r['detail'])[:200].replace('|', '/')} |")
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
    ap.add_argument("--only", default=None,
                    help="comma-separated groups to run: random, edges, budget, api, units, long, "
                         "cli (default: all; --quick: random)")
    args = ap.parse_args()
    if args.quick:
        args.n, args.n_startup = 30, 10
    parts = dict(random=lambda: creep_points(args.n, args.seed)
                 + startup_points(args.n_startup, args.seed),
                 edges=edge_points, budget=budget_points, api=api_points, units=unit_points,
                 long=long_points, cli=cli_points)
    only = args.only.split(",") if args.only else (["random"] if args.quick else list(parts))
    unknown = set(only) - set(parts)
    if unknown:
        ap.error(f"--only: unknown group(s) {sorted(unknown)}; known: {sorted(parts)}")
    pts = [p for name in only for p in parts[name]()]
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
