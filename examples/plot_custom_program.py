"""
A custom loading program
========================

Any history is a list of stages run by :func:`hlcreep.run`: here steady flow at
``gdot = 0.1``, a rest of 100 tau, creep at 0.30 until the flow arrests, then a
step up to 0.40 until steady flow. Each output carries the index of its stage.
"""

import matplotlib.pyplot as plt

import hlcreep as h

ds = h.run(0.3, h.Stationary(0.1), [
    h.Rest(100.0),
    h.Stress(0.30, 200.0, until="arrest"),
    h.Stress(0.40, 300.0, until="steady"),
])
print("stage ends:", ds.attrs["stage_ends"])
print("elastic steps:", ds.attrs["stage_elastic_steps"])

fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
for k in range(3):
    part = ds.stage == k
    ax1.plot(ds.t[part], ds.sigma[part], label=f"stage {k}")
    ax2.semilogy(ds.t[part], ds.gdot[part].where(ds.gdot[part] > 0))
ax1.set(ylabel="stress / sigma_c")
ax1.legend()
ax2.set(xlabel="t / tau", ylabel="strain rate")
plt.show()
