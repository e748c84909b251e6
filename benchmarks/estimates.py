"""Honest error estimates: the solver's own estimate against the true error.

Reads results/benchmarks/work_precision.nc (true errors against the converged
reference) and writes results/benchmarks/estimates.md.  The solver's estimate
is ``err_est * rtol``: err_est (Dataset attribute) is the largest local error
estimate of an accepted step in units of the tolerance, so ``err_est * rtol``
is what the solver claims about its (per-step, time-only) error.  The ratio
true / estimate > 1 means the estimate understates the error; the issue asks
for <= 3 at the default tolerance.

Usage: python benchmarks/estimates.py
"""

import os

import numpy as np
import xarray as xr

from _common import CASES, OUTDIR


def main():
    wp = xr.open_dataset(os.path.join(OUTDIR, "work_precision.nc")).load()
    fv = wp.where(wp.method == "fv", drop=True)
    lines = ["True error / solver estimate (err_est x rtol) for the default solver, per case and rtol. "
             "`gdot`: max rel. error of gdot(t) (sigma(t) for start-up) over the run; "
             "`feature`: rel. error of tau_f (sigma_o for start-up).", "",
             "| case | rtol | estimate | true (series) | true/est | true (feature) | true/est |",
             "|---|---|---|---|---|---|---|"]
    ratios_default = []
    for name in CASES:
        sel = fv.where(fv.case == name, drop=True)
        if sel.sizes.get("run", 0) == 0:
            continue
        feat = "err_tau_f" if CASES[name]["protocol"] == "creep" else "err_sigma_o"
        for i in range(sel.sizes["run"]):
            r = sel.isel(run=i)
            est = float(r.est)
            ts = float(r.err_series)
            tf = float(r[feat]) if feat in r else np.nan
            lines.append(f"| {name} | {float(r.rtol):.0e} | {est:.1e} | {ts:.1e} | {ts / est:.3g} | "
                         f"{tf:.1e} | {tf / est:.3g} |")
            if np.isclose(float(r.rtol), 1e-5):
                ratios_default.append((name, ts / est, tf / est))
    lines += ["", "At the default rtol = 1e-5: " + "; ".join(
        f"case {n}: series {a:.3g}x, feature {b:.3g}x" for n, a, b in ratios_default) + ".", ""]
    md = "\n".join(lines)
    with open(os.path.join(OUTDIR, "estimates.md"), "w") as fh:
        fh.write(md)
    print(md)


if __name__ == "__main__":
    main()
