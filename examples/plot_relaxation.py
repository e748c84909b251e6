"""
Stress relaxation after start-up
================================

:func:`hlcreep.relaxation`: start-up at a rate to a strain, then rest at fixed
strain. For alpha < 1/2 the plastic activity dies out before the stress has
relaxed, and a residual stress remains.
"""

import matplotlib.pyplot as plt

import hlcreep

r = hlcreep.relaxation(0.3, 0.26, 0.1, 2.0, 1e3)
rest = r.stage == 1
t0 = float(r.attrs["stage_start_times"][1])

fig, ax = plt.subplots(figsize=(6, 4))
ax.semilogx(r.t[rest] - t0, r.sigma[rest])
ax.axhline(float(r.attrs["sigma_residual"]), color="grey", ls="--", lw=1, label="residual stress")
ax.set(xlabel="time since the stop, t' / tau", ylabel="stress / sigma_c",
       title="relaxation after start-up to strain 2, alpha = 0.3")
ax.legend()
print(f"sigma {float(r.attrs['sigma_start']):.4f} -> {float(r.attrs['sigma_residual']):.4f}")
plt.show()
