"""Small oscillations at alpha = 0.6 against the linear response of the rest state.

    python benchmarks/linear_response.py

Runs strain-controlled oscillations (gamma0 = 1e-3, rtol 1e-8, the rest state as
initial state) over three decades of omega and compares the last cycle's G', G''
with the frequency-domain solution on the same mesh
(:func:`hlcreep.linear_response.complex_modulus`).  Writes
results/benchmarks/linear_response.{md,png}.
"""

import math
import os
import time

import numpy as np

import hlcreep as h
from hlcreep.linear_response import complex_modulus

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "results", "benchmarks")
OMEGAS = (0.01, 0.1, 1.0, 10.0)


def main():
    os.makedirs(OUT, exist_ok=True)
    rows = []
    for w in OMEGAS:
        cycles = max(3, math.ceil(30.0 * w / (2 * math.pi)) + 2)
        t0 = time.perf_counter()
        ds = h.oscillatory(0.6, h.Stationary(0.0), gamma0=1e-3, omega=w, cycles=cycles, rtol=1e-8,
                           mesh_scale=1.0, estimate_error=False, points_per_cycle=32)
        wall = time.perf_counter() - t0
        G = complex_modulus(0.6, w, ds.s_face.values)[0]
        c = ds.isel(cycle=-1)
        Gt = complex(float(c.G_storage), float(c.G_loss))
        rows.append((w, Gt, G, abs(Gt - G) / abs(G), cycles, ds.attrs["n_steps"], wall))
    lines = ["| omega | G' (run) | G'' (run) | G' (frequency domain) | G'' (frequency domain) | "
             "relative difference | cycles | steps | time |", "|---|---|---|---|---|---|---|---|---|"]
    for w, Gt, G, d, cyc, st, wall in rows:
        lines.append(f"| {w:g} | {Gt.real:.6f} | {Gt.imag:.6f} | {G.real:.6f} | {G.imag:.6f} | "
                     f"{d:.1e} | {cyc} | {st} | {wall:.2f} s |")
    text = "\n".join(lines) + "\n"
    with open(os.path.join(OUT, "linear_response.md"), "w") as fh:
        fh.write(text)
    print(text)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ws = np.geomspace(1e-3, 1e2, 200)
    probe = h.oscillatory(0.6, h.Stationary(0.0), gamma0=1e-3, omega=1.0, cycles=1,
                          estimate_error=False, rtol=1e-8, mesh_scale=1.0)
    Gs = complex_modulus(0.6, ws, probe.s_face.values)
    fig, ax = plt.subplots(figsize=(5, 3.6), constrained_layout=True)
    ax.loglog(ws, Gs.real, "C0-", label="G' (frequency domain)")
    ax.loglog(ws, Gs.imag, "C1-", label="G'' (frequency domain)")
    ax.loglog([r[0] for r in rows], [r[1].real for r in rows], "C0o", label="G' (time domain)")
    ax.loglog([r[0] for r in rows], [r[1].imag for r in rows], "C1s", label="G'' (time domain)")
    ax.set_xlabel(r"$\omega\ [1/\tau]$")
    ax.set_ylabel(r"$G', G''\ [G_0]$")
    ax.set_title(r"$\alpha$ = 0.6, rest state, $\gamma_0$ = 1e-3", fontsize=9)
    ax.legend(fontsize=7)
    fig.savefig(os.path.join(OUT, "linear_response.png"), dpi=130)


if __name__ == "__main__":
    main()
