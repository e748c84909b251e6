"""
Start-up: the stress overshoot at a constant rate
=================================================

The quenched sample sheared at a constant rate from rest: the stress rises
elastically, overshoots and relaxes to the exact stationary stress of that
rate. :func:`hlcreep.overshoot` locates the maximum ``sigma_o`` and its strain
``gamma_o``, with their error estimates.
"""

import matplotlib.pyplot as plt

import hlcreep

fig, ax = plt.subplots(figsize=(6, 4))
for gdot in (1e-3, 1e-2, 1e-1):
    su = hlcreep.startup(0.2, 0.26, gdot, strain_end=2.0)
    o = hlcreep.overshoot(su)
    ax.plot(su.gamma, su.sigma, label=f"gdot = {gdot:g}")
    ax.plot(float(o["gamma_o"]), float(o["sigma_o"]), "k.")
    print(f"gdot {gdot:g}: sigma_o = {float(o['sigma_o']):.5f}, gamma_o = {float(o['gamma_o']):.4f}")
ax.axhline(hlcreep.yield_stress(0.2), color="grey", ls="--", lw=1, label="sigma_y")
ax.set(xlabel="strain", ylabel="stress / sigma_c", title="start-up, alpha = 0.2, s_d = 0.26")
ax.legend()
plt.show()
