"""Write config/sample_flow_curve.csv: a SYNTHETIC flow curve of the sample of config/sample_creep.csv.

    python benchmarks/make_sample_flow_curve.py       # rewrites config/sample_flow_curve.csv

The exact HL flow curve at the sample's parameters (alpha = 0.3, sigma_c = 120 Pa,
G0 tau = 1500 Pa x 0.8 s = 1200 Pa s), 26 log-spaced rates from 1e-3 to 1e2 1/s,
with rheometer-like noise: sigma_model (1 + 0.02 e1) + 0.3 Pa e2 (2 % relative
accuracy plus an absolute floor), e1, e2 ~ N(0, 1) independent, seed 2019.  With
config/sample_creep.csv it is the joint-fit example of docs/fitting.md.
"""

import argparse
import os

import numpy as np

from hlcreep.fitting.synthetic import synthetic_flow_curve, write_curves_csv

TRUTH = dict(alpha=0.3, sigma_c=120.0, G0=1500.0, tau=0.8)
REL, FLOOR, SEED = 0.02, 0.3, 2019
HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT = os.path.join(HERE, "..", "config", "sample_flow_curve.csv")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default=DEFAULT)
    args = ap.parse_args(argv)
    gd = np.array([float(f"{x:.6g}") for x in np.geomspace(1e-3, 1e2, 26)])
    ds = synthetic_flow_curve(TRUTH, gd, noise=REL, floor=FLOOR, relative=True, seed=SEED)
    from hlcreep.stationary import yield_stress

    sy = yield_stress(TRUTH["alpha"]) * TRUTH["sigma_c"]
    header = [
        "hlcreep sample flow curve. SYNTHETIC: the exact HL flow curve, not measured.",
        "Generator: benchmarks/make_sample_flow_curve.py (seed 2019).",
        "Known parameters: alpha = 0.3, sigma_c = 120 Pa, G0 tau = 1200 Pa s (G0 = 1500 Pa, tau = 0.8 s; "
        f"sigma_y = {sy:.2f} Pa),",
        "  the sample of config/sample_creep.csv.",
        "Noise: sigma = sigma_model (1 + 0.02 e1) + 0.3 Pa e2, e1, e2 ~ N(0, 1) (2 % relative plus a floor).",
        "26 log-spaced rates from 1e-3 to 1e2 1/s.",
        "",
    ]
    write_curves_csv(ds, args.output, header)
    print(f"wrote {os.path.relpath(args.output)}")


if __name__ == "__main__":
    main()
