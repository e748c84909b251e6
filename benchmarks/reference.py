"""Converged references for the benchmark cases (results/benchmarks/reference.nc).

Each case is run with the default solver on three mesh levels at a tight time
tolerance (rtol = 1e-9): level k has every mesh width and ``ratio - 1`` halved
k times from a base mesh (h_min=2e-5, h_in=5e-4, h_out=5e-3, ratio=1.01,
h_far=0.5: the solver's default shape at mesh scale 0.05), so the number of cells
roughly doubles per level.  (The former base, h_in = 4e-3 with ratio 1.04, left
the reference of case c, near sigma_y^S, with a bound of 1.2e-2 on gdot(t).)  The scheme is
second order in h; the observed order ``p = log2(|Q0 - Q1| / |Q1 - Q2|)`` is
stored for each scalar, and the reference value is the Richardson extrapolation
``Q2 + (Q2 - Q1) / (2**2 - 1)`` (order 2 assumed, pointwise for gdot(t) and
sigma(t)) less the levels' common time error (from level 0 rerun at 10 x rtol:
``time_error``).  Creep cases step by Rodas4 (``integrator="rodas4"``), whose time error
is ~ rtol, so ~1e-9 here; with Rosenbrock23 it was 2.0e-5 on gdot(t) of case c at rtol
1e-9, and what its removal left (up to a fifth of it) was as large as the errors of the
runs at tol 1e-6 that the tolerance benchmark measures.  Start-ups keep Rosenbrock23
(their limited faces have no exact Jacobian for Rodas4).  ``|Q_ext - Q2|`` plus a fifth of the time error is stored as the
reference's own error bound; the benchmark's errors are meaningful only above it.

Usage: python benchmarks/reference.py [--force] [--cases a,b,c,d]
The file is reused when present (delete it or pass --force to recompute).
"""

import argparse
import json
import os
import time

import numpy as np
import xarray as xr

from _common import CASES, OUTDIR, ROOT, features, run_case  # noqa: F401
from hlcreep.extrapolation import RODAS4, ROS23, TIME_FACTOR

REF_RTOL = 1.0e-9
#: the levels share their time error (near sigma_y^S, case c: 2.0e-5 on gdot(t) at rtol
#: 1e-9, measured); it is read off level 0 at TIME_FACTOR x REF_RTOL and removed; what is
#: left of it was 1/5-1/80 of it (hlcreep.extrapolation), taken as 1/5 in the bound
TIME_REMAINDER = 0.2
BASE_MESH = dict(h_min=2.0e-5, h_in=5.0e-4, h_out=5.0e-3, ratio=1.01, h_far=0.5)
LEVELS = 3
PATH = os.path.join(OUTDIR, "reference.nc")


def mesh_level(k):
    m = BASE_MESH
    f = 0.5 ** k
    return dict(h_min=m["h_min"] * f, h_in=m["h_in"] * f, h_out=m["h_out"] * f,
                ratio=1.0 + (m["ratio"] - 1.0) * f, h_far=m["h_far"] * f)


def richardson(q0, q1, q2, p=2.0):
    """Extrapolated value, observed order, and |ext - finest|."""
    ext = q2 + (q2 - q1) / (2.0 ** p - 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        p_obs = np.log2(np.abs(q0 - q1) / np.abs(q1 - q2))
    return ext, p_obs, np.abs(ext - q2)


#: the time integrator of a case's reference runs, by protocol
INTEGRATOR = {"creep": RODAS4, "startup": ROS23}


def time_error(q, q_loose, scheme):
    """The time error of a value at REF_RTOL from the same mesh at TIME_FACTOR x REF_RTOL:
    the global time error goes as rtol^order (2/3 with Rosenbrock23, 1 with Rodas4), and
    it does not depend on the mesh (hlcreep.extrapolation, whose divisors these are)."""
    return (q_loose - q) / scheme.time_divisor


def compute_case(name, case, log=print):
    scheme = INTEGRATOR[case["protocol"]]
    runs = []
    for k in range(LEVELS):
        t0 = time.perf_counter()
        ds = run_case(case, rtol=REF_RTOL, estimate_error=False, integrator=scheme.method,
                      **mesh_level(k))
        f = features(ds)
        runs.append((ds, f))
        log(f"  ref {name} level {k}: {ds.attrs['n_cells']} cells, {ds.attrs['n_steps']} steps, "
            f"{time.perf_counter() - t0:.2f} s, " + ", ".join(f"{k_}={v:.8g}" for k_, v in f.items()))
    loose = run_case(case, rtol=TIME_FACTOR * REF_RTOL, estimate_error=False,
                     integrator=scheme.method, **mesh_level(0))
    f_loose = features(loose)
    out = xr.Dataset()
    sfx = "_" + name
    series = "gdot" if case["protocol"] == "creep" else "sigma"
    tname = "t" + sfx
    t = runs[-1][0].t.values
    for ds, _ in runs:
        if ds.sizes["t"] != t.size:
            raise RuntimeError(f"reference {name}: a level stopped early")
    if loose.sizes["t"] != t.size:
        raise RuntimeError(f"reference {name}: the time-error run stopped early")
    y = [ds[series].values for ds, _ in runs]
    ext, _, err = richardson(*y)
    e_t = time_error(y[0], loose[series].values, scheme)
    out[series + sfx] = (tname, ext - e_t, {"long_name": f"reference {series}, Richardson-"
                                                         "extrapolated, time error removed"})
    out[series + "_fine" + sfx] = (tname, y[2], {"long_name": f"{series} on the finest level"})
    out[series + "_time_err" + sfx] = (tname, e_t, {"long_name": f"time error of {series} at "
                                                                   "the reference rtol"})
    out[series + "_err" + sfx] = (tname, err + TIME_REMAINDER * np.abs(e_t), {
        "long_name": "|extrapolated - finest| + TIME_REMAINDER |time error|"})
    gam = [ds.gamma.values for ds, _ in runs]
    out["gamma" + sfx] = (tname, richardson(*gam)[0]
                          - time_error(gam[0], loose.gamma.values, scheme))
    out["Gamma" + sfx] = (tname, runs[-1][0].Gamma.values)
    out = out.assign_coords({tname: t})
    scal = {}
    for key in runs[0][1]:
        q = [f[key] for _, f in runs]
        ext, p_obs, err = richardson(*q)
        e_t = time_error(q[0], f_loose[key], scheme)
        if np.isfinite(e_t):  # (a feature the looser run lacks keeps its time error)
            ext, err = ext - e_t, err + TIME_REMAINDER * abs(e_t)
        scal[key] = dict(value=float(ext), levels=[float(v) for v in q], order=float(p_obs),
                         err=float(err))
        out[key + sfx] = ((), float(ext), {"levels": json.dumps(q), "observed_order": float(p_obs),
                                           "err_bound": float(err)})
    out.attrs["case" + sfx] = json.dumps(case)
    out.attrs["integrator" + sfx] = scheme.method
    out.attrs["levels" + sfx] = json.dumps([dict(mesh_level(k), n_cells=int(ds.attrs["n_cells"]),
                                                  n_steps=int(ds.attrs["n_steps"]))
                                             for k, (ds, _) in enumerate(runs)])
    out.attrs["Gamma_max" + sfx] = float(np.nanmax(runs[-1][0].Gamma.values))
    return out, scal


def load_or_compute(cases=None, force=False, log=print):
    """The reference Dataset, computed for missing cases and stored."""
    cases = list(CASES) if cases is None else cases
    have = None
    if os.path.exists(PATH) and not force:
        with xr.open_dataset(PATH) as f:
            have = f.load()
    missing = [c for c in cases if have is None or f"case_{c}" not in have.attrs]
    if not missing:
        return have
    parts = [] if have is None else [have]
    for c in missing:
        log(f"computing reference for case {c}: {CASES[c]['label']}")
        part, _ = compute_case(c, CASES[c], log=log)
        parts.append(part)
    ref = xr.merge(parts, combine_attrs="no_conflicts")
    ref.attrs.update(ref_rtol=REF_RTOL, base_mesh=json.dumps(BASE_MESH), n_levels=LEVELS,
                     description="converged references for the hlcreep benchmarks "
                                 "(benchmarks/reference.py)")
    os.makedirs(OUTDIR, exist_ok=True)
    tmp = PATH + ".tmp"
    ref.to_netcdf(tmp)
    os.replace(tmp, PATH)
    return ref


def reference_table(ref):
    rows = ["| case | quantity | reference (Richardson) | level 0 | level 1 | level 2 | observed order | "
            "\\|ref - level 2\\| |", "|---|---|---|---|---|---|---|---|"]
    for c in CASES:
        if f"case_{c}" not in ref.attrs:
            continue
        for key in ("tau_m", "tau_f", "gamma_end", "sigma_o", "strain_o"):
            v = f"{key}_{c}"
            if v not in ref:
                continue
            a = ref[v].attrs
            lv = json.loads(a["levels"])
            rows.append(f"| {c} | {key} | {float(ref[v]):.9g} | {lv[0]:.9g} | {lv[1]:.9g} | "
                        f"{lv[2]:.9g} | {a['observed_order']:.2f} | {a['err_bound']:.1e} |")
    return "\n".join(rows)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--force", action="store_true")
    ap.add_argument("--cases", default=",".join(CASES))
    a = ap.parse_args()
    ref = load_or_compute(a.cases.split(","), force=a.force)
    print(reference_table(ref))
