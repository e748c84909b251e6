"""
Creep: the strain rate of a quenched sample under constant stress
==================================================================

The paper's protocol: the quenched Gaussian of width ``s_d`` under a constant
stress ``sigma_y + dsigma``. The rate first decreases (the creep regime), passes
a minimum at ``tau_m`` and then rises to steady flow (fluidisation at
``tau_f``, the inflection on log-log axes). :func:`hlcreep.features` reads the
observables off the run, each with its estimated error.
"""

import matplotlib.pyplot as plt

import hlcreep

fig, ax = plt.subplots(figsize=(6, 4))
for dsigma in (0.15, 0.2, 0.3):
    ds = hlcreep.creep(0.3, 0.28, dsigma=dsigma)
    f = hlcreep.features(ds)
    line, = ax.loglog(ds.t, ds.gdot, label=f"dsigma = {dsigma}")
    ax.axvline(float(f["tau_f"]), color=line.get_color(), ls=":", lw=1)
    print(f"dsigma {dsigma}: tau_f = {float(f['tau_f']):.4g} "
          f"+- {float(f['tau_f_err_est']):.1g}, stopped: {ds.attrs['stop_reason']}")
ax.set(xlabel="t / tau", ylabel="strain rate gdot tau",
       title="creep, alpha = 0.3, s_d = 0.28 (dotted: tau_f)")
ax.legend()
plt.show()
