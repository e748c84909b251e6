"""How strongly a creep point magnifies errors: the sensitivity of tau_f to the stress.

    python benchmarks/conditioning.py [--tol 1e-5] [--step 1e-4] [--cases a,b,c]

A numerical error acts on a creep run as a small change of the model would, and the
time of fluidisation responds to it as it does to the imposed stress.  The relative
condition number

    kappa = d ln tau_f / d ln sigma_ext

(central difference in dsigma, ``--step``, each run at ``--tol``) says how many
times a relative perturbation is magnified in tau_f, and so how much more accurate
than tol the solution itself has to be there.  Run over the creep points of
benchmarks/tolerance.py (cases a-c and points e-h).

Writes results/benchmarks/conditioning.md.
"""

import argparse
import os
import time

import numpy as np

from _common import CASES, OUTDIR
from tolerance import EXTRA, run


def tau_f(case, dsigma, tol):
    import hlcreep

    return float(hlcreep.features(run(dict(case, dsigma=dsigma), tol=tol))["tau_f"])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tol", type=float, default=1e-5)
    ap.add_argument("--step", type=float, default=1e-4, help="dsigma step of the difference")
    ap.add_argument("--cases", default=None, help="comma-separated subset (default: every creep point)")
    args = ap.parse_args(argv)
    import hlcreep

    cases = {k: c for k, c in {**CASES, **EXTRA}.items() if c["protocol"] == "creep"}
    if args.cases:
        cases = {k: cases[k] for k in args.cases.split(",")}
    lines = ["# Conditioning of tau_f", "",
             f"`python benchmarks/conditioning.py --tol {args.tol:g} --step {args.step:g}`: "
             "kappa = d ln tau_f / d ln sigma_ext by a central difference in dsigma.", "",
             "| case | alpha | s_d | dsigma | tau_f | kappa | time |", "|---|---|---|---|---|---|---|"]
    for name, case in cases.items():
        t0 = time.perf_counter()
        lo, mid, hi = (tau_f(case, case["dsigma"] + d, args.tol) for d in (-args.step, 0.0, args.step))
        sigma = hlcreep.yield_stress(case["alpha"]) + case["dsigma"]
        kappa = (np.log(hi) - np.log(lo)) / (2.0 * args.step) * sigma
        lines.append(f"| {name} | {case['alpha']:g} | {case['s_d']:g} | {case['dsigma']:g} | "
                     f"{mid:.4g} | {kappa:.3g} | {time.perf_counter() - t0:.1f} s |")
        print(lines[-1], flush=True)
    os.makedirs(OUTDIR, exist_ok=True)
    with open(os.path.join(OUTDIR, "conditioning.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
