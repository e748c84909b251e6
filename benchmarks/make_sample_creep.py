"""Write config/sample_creep.csv: SYNTHETIC creep curves from the HL model at known parameters.

    python benchmarks/make_sample_creep.py            # rewrites config/sample_creep.csv

Three creep curves (44, 50, 56 Pa), 150 log-spaced times each from 0.01 s to 400 s
(1/80 tau to 500 tau), gdot and gamma (elastic step included), each with independent
3 % multiplicative Gaussian noise, y = y_model (1 + 0.03 e), seed 2018.  The model
curves are computed at the times as written (6 significant digits), at rtol 1e-8.
The file is the sample of docs/fitting.md: `hlcreep fit creep config/sample_creep.csv`
must recover the parameters below within their error bars.
"""

import argparse
import os

import numpy as np

from hlcreep.fitting.synthetic import synthetic_creep, write_curves_csv

TRUTH = dict(alpha=0.3, s_d=33.6, sigma_c=120.0, G0=1500.0, tau=0.8)
STRESSES = (44.0, 50.0, 56.0)
NOISE = 0.03
SEED = 2018
HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "..", "config", "sample_creep.csv")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=DEFAULT)
    args = ap.parse_args(argv)
    # the times as the file writes them, so that the model is evaluated at exactly those
    t = np.array([float(f"{x:.6g}") for x in np.geomspace(0.01, 400.0, 150)])
    ds = synthetic_creep(TRUTH, STRESSES, t, noise=NOISE, seed=SEED)
    from hlcreep.stationary import yield_stress

    sy = yield_stress(TRUTH["alpha"]) * TRUTH["sigma_c"]
    header = [
        "hlcreep sample creep data. SYNTHETIC: generated from the HL model, not measured.",
        "Generator: benchmarks/make_sample_creep.py (seed 2018), hlcreep.creep at rtol 1e-8.",
        "Known parameters: alpha = 0.3 (alpha/sigma_c^2, dimensionless), s_d = 33.6 Pa "
        "(s_d/sigma_c = 0.28),",
        "  sigma_c = 120 Pa, G0 = 1500 Pa, tau = 0.8 s "
        f"(dynamic yield stress sigma_y = {sy:.2f} Pa).",
        "Noise: independent 3 % multiplicative Gaussian on gdot and on gamma, "
        "y = y_model (1 + 0.03 e), e ~ N(0, 1).",
        "gamma is the strain since the stress step, elastic step sigma_ext/G0 included.",
        "Three curves (sigma_ext = 44, 50, 56 Pa), 150 log-spaced times from 0.01 s to 400 s.",
        "",
    ]
    write_curves_csv(ds, args.output, header)
    print(f"wrote {os.path.relpath(args.output)}")


if __name__ == "__main__":
    main()
