"""
Creep recovery: the strain that comes back
==========================================

:func:`hlcreep.recovery`: creep for a loading time, then the stress removed.
The strain recovered is the elastic recoil ``sigma / G0`` plus a delayed part.
"""

import matplotlib.pyplot as plt

import hlcreep

rc = hlcreep.recovery(0.3, 0.28, 0.4, 50.0, 200.0)

fig, ax = plt.subplots(figsize=(6, 4))
ax.plot(rc.t, rc.gamma)
ax.axvline(float(rc.attrs["stage_end_times"][0]), color="grey", ls=":", lw=1, label="release")
ax.set(xlabel="t / tau", ylabel="strain", title="recovery after creep at sigma = 0.4 for 50 tau")
ax.legend()
g = rc.gamma.values
print(f"gamma at the release {g[rc.stage.values == 0][-1]:.4f}, at the end {g[-1]:.4f}")
plt.show()
