"""Honest error estimates: the solver's own estimate against the true error.

Reads results/benchmarks/work_precision.nc (true errors against the converged
reference) and writes results/benchmarks/estimates.md.  The solver's estimate
of the total (mesh + time) error comes from its companion run at 10 x rtol:
``attrs["err_est_gdot"]`` (``err_est_sigma`` for start-up) for the series and
``features(ds).tau_f_err_est`` (the overshoot of the companion for sigma_o).
The step controller's ``err_est * rtol`` (local, time only) is shown beside it.
The ratio true / estimate > 1 means the estimate understates the error; the
target is <= 3 at the default tolerance.

Usage: python benchmarks/estimates.py
"""

import os

import numpy as np
import xarray as xr

from _common import CASES, OUTDIR


def main():
    wp = xr.open_dataset(os.path.join(OUTDIR, "work_precision.nc")).load()
    fv = wp.where(wp.method == "fv", drop=True)
    lines = ["True error / solver estimate for the default solver, per case and rtol. "
             "`series`: max rel. error of gdot(t) (sigma(t) for start-up) over the run; "
             "`feature`: rel. error of tau_f (sigma_o for start-up). Estimates from the "
             "companion run at 10 x rtol; `local`: the step controller's err_est x rtol.", "",
             "| case | rtol | est (series) | true (series) | true/est | est (feature) | true (feature) "
             "| true/est | local est | true/local |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    ratios_default = []
    for name in CASES:
        sel = fv.where(fv.case == name, drop=True)
        if sel.sizes.get("run", 0) == 0:
            continue
        feat = "err_tau_f" if CASES[name]["protocol"] == "creep" else "err_sigma_o"
        for i in range(sel.sizes["run"]):
            r = sel.isel(run=i)
            est = float(r.est)
            estf = float(r.est_feature) if "est_feature" in r else np.nan
            loc = float(r.est_local) if "est_local" in r else np.nan
            ts = float(r.err_series)
            tf = float(r[feat]) if feat in r else np.nan
            lines.append(f"| {name} | {float(r.rtol):.0e} | {est:.1e} | {ts:.1e} | {ts / est:.3g} | "
                         f"{estf:.1e} | {tf:.1e} | {tf / estf:.3g} | {loc:.1e} | {ts / loc:.3g} |")
            if np.isclose(float(r.rtol), 1e-5):
                ratios_default.append((name, ts / est, tf / estf))
    lines += ["", "At the default rtol = 1e-5: " + "; ".join(
        f"case {n}: series {a:.3g}x, feature {b:.3g}x" for n, a, b in ratios_default) + ".", ""]
    md = "\n".join(lines)
    with open(os.path.join(OUTDIR, "estimates.md"), "w") as fh:
        fh.write(md)
    print(md)


if __name__ == "__main__":
    main()
