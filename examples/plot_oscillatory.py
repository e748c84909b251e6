"""
Large-amplitude oscillatory shear
=================================

:func:`hlcreep.oscillatory` under strain control: the stress-strain Lissajous
figure and, per cycle, the moduli G' and G'' and the third harmonic I3/I1.
"""

import matplotlib.pyplot as plt

import hlcreep

osc = hlcreep.oscillatory(0.3, hlcreep.Gaussian(0.26), gamma0=1.0, omega=1.0, cycles=4)

fig, ax = plt.subplots(figsize=(5, 4))
ax.plot(osc.gamma, osc.sigma, lw=1)
ax.set(xlabel="strain", ylabel="stress / sigma_c", title="LAOS, gamma0 = 1, omega = 1, alpha = 0.3")
print("G' per cycle:", osc.G_storage.values.round(4))
print("G'' per cycle:", osc.G_loss.values.round(4))
print("I3/I1 per cycle:", osc.I3_I1.values.round(4))
plt.show()
