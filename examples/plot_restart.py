"""
Restart from a Dataset
======================

A Dataset holds its run's final state (``P_final`` on the faces ``s_face``),
time and strain, so it is itself an initial state: :func:`hlcreep.run`
continues it exactly. Here a creep to t = 5 is continued to t = 30 and compared
with the same creep run in one go.
"""

import matplotlib.pyplot as plt
import numpy as np

import hlcreep

sigma = hlcreep.yield_stress(0.3) + 0.2
first = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=5.0)
rest = hlcreep.run(0.3, first, [hlcreep.Stress(sigma, 25.0)])
whole = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=30.0)

fig, ax = plt.subplots(figsize=(6, 4))
ax.loglog(whole.t, whole.gdot, color="lightgrey", lw=4, label="one run to t = 30")
ax.loglog(first.t, first.gdot, label="first run, to t = 5")
ax.loglog(rest.t, rest.gdot, "--", label="continued from its Dataset")
ax.set(xlabel="t / tau", ylabel="strain rate")
ax.legend()
t = float(rest.t[-1])
print(f"continued run starts at t = {float(rest.t[0]):.3g} and ends at t = {t:.3g}")
print("relative difference of the final rates:",
      f"{abs(float(rest.gdot[-1]) / float(whole.gdot.interp(t=t)) - 1):.1e}")
plt.show()
