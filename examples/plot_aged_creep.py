"""
Creep of an aged sample
=======================

:func:`hlcreep.aged_creep`: steady pre-shear at ``gdot_pre``, rest for a waiting
time ``t_w`` (the stress relaxes to a residual value), then creep at a
constant stress. Older samples creep longer before they fluidise.
"""

import matplotlib.pyplot as plt

import hlcreep

fig, ax = plt.subplots(figsize=(6, 4))
for t_w in (1.0, 10.0, 100.0):
    ac = hlcreep.aged_creep(0.3, 0.35, gdot_pre=0.1, t_w=t_w)
    creep = ac.stage == ac.stage.max()
    t0 = float(ac.attrs["stage_start_times"][-1])
    ax.loglog(ac.t[creep] - t0, ac.gdot[creep], label=f"t_w = {t_w:g}")
ax.set(xlabel="time since the stress step / tau", ylabel="strain rate",
       title="aged creep at sigma = 0.35, alpha = 0.3")
ax.legend()
plt.show()
