"""
First activation: the sites that have never yielded
===================================================

:func:`hlcreep.first_activation` runs a creep with the population of sites that
have never been activated split off (paper Eqs. 4–5). Their strain rate
``gdot_q`` follows the total rate until mid-fluidisation and then dies out, as
their fraction ``mass_q`` falls.
"""

import matplotlib.pyplot as plt

import hlcreep

fa = hlcreep.first_activation(0.3, 0.28, dsigma=0.2)

fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
ax1.loglog(fa.t, fa.gdot, label="gdot (all sites)")
ax1.loglog(fa.t, fa.gdot_q, label="gdot_q (never activated)")
ax1.set(ylabel="strain rate")
ax1.legend()
ax2.semilogx(fa.t, fa.mass_q)
ax2.set(xlabel="t / tau", ylabel="fraction never activated")
share = (fa.gdot_q / fa.gdot).interp(t=5.0)
print(f"at t = 5 the never-activated sites carry {float(share):.1%} of the strain rate")
plt.show()
