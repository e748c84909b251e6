"""The loading-program examples (the user guide's page of loading programs), run and plotted.

    python benchmarks/program_examples.py [--out docs]

Runs each example as the user guide shows it and writes its figure
(``program_<name>.png``) and one line of measured numbers per example.
"""

import argparse
import os
import time

import hlcreep as h
from hlcreep.plotting.programs import plot_lissajous, plot_program

EXAMPLES = {
    "relaxation": lambda: h.relaxation(0.3, 0.26, 0.1, 2.0, 1e3),
    "recovery": lambda: h.recovery(0.3, 0.28, 0.4, 50.0, 200.0),
    "aged_creep": lambda: h.aged_creep(0.3, 0.35, gdot_pre=0.1, t_w=10.0),
    "oscillatory": lambda: h.oscillatory(0.3, h.Gaussian(0.26), gamma0=1.0, omega=1.0, cycles=6),
    "custom": lambda: h.run(0.3, h.Stationary(0.1), [
        h.Rest(100.0),
        h.Stress(0.30, 200.0, until="arrest"),
        h.Stress(0.40, 300.0, until="steady"),
    ]),
}


def summary(name, ds):
    a = ds.attrs
    if name == "relaxation":
        return f"sigma {a['sigma_start']:.4f} -> residual {a['sigma_residual']:.4f}"
    if name == "recovery":
        return (f"gamma at unloading {a['gamma_load']:.4f}, final {a['gamma_final']:.4f}, "
                f"recovered {a['gamma_recovered']:.4f}")
    if name == "aged_creep":
        return (f"residual stress after t_w {a['sigma_residual']:.4f}; creep stage ends "
                f"{a['stage_ends']}")
    if name == "oscillatory":
        c = ds.isel(cycle=-1)
        return (f"G' {float(c.G_storage):.4f}, G'' {float(c.G_loss):.4f}, "
                f"I3/I1 {float(c.I3_I1):.4f}, periodic from cycle {a['periodic_from_cycle']}")
    return f"stages ended {a['stage_ends']}, elastic steps {list(a['stage_elastic_steps'])}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "docs"))
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    h.creep(0.3, 0.28, dsigma=0.2)  # compile / load the cache
    for name, make in EXAMPLES.items():
        t0 = time.perf_counter()
        ds = make()
        wall = time.perf_counter() - t0
        fig = plot_lissajous(ds) if name == "oscillatory" else plot_program(ds, title=name)
        path = os.path.join(args.out, f"program_{name}.png")
        fig.savefig(path, dpi=110, metadata={"Software": None})
        print(f"{name}: {wall:.2f} s, {ds.attrs['n_steps']} steps, {ds.attrs['n_cells']} cells; "
              f"{summary(name, ds)} -> {os.path.relpath(path)}")


if __name__ == "__main__":
    main()
