"""
A small sweep: the fluidisation time against the applied stress
===============================================================

A loop over the applied stress gives tau_f(dsigma), the quantity of the paper's
Fig. 2a; :func:`hlcreep.fit_beta` fits its power law ``tau_f ~ dsigma^-beta``.
Points are independent: a script that runs them in a pool of processes should
wrap each in ``hlcreep.using_threads(1)``.
"""

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

import hlcreep

dsigmas = np.geomspace(0.22, 0.5, 6)
fig, ax = plt.subplots(figsize=(6, 4))
for s_d in (0.22, 0.28, 0.34):
    tau_f = []
    for dsigma in dsigmas:
        with hlcreep.using_threads(1):
            ds = hlcreep.creep(0.3, s_d, dsigma=float(dsigma))
        tau_f.append(float(hlcreep.features(ds)["tau_f"]))
    tau_f = xr.DataArray(tau_f, coords={"dsigma": dsigmas}, dims="dsigma")
    beta = hlcreep.fit_beta(tau_f)
    ax.loglog(dsigmas, tau_f, "o-", label=f"s_d = {s_d}: beta = {float(beta.beta):.2f}")
    print(f"s_d {s_d}: tau_f = {tau_f.values.round(3)}, "
          f"beta = {float(beta.beta):.3f} +- {float(beta.beta_err):.2g}")
ax.set(xlabel="dsigma = sigma_ext - sigma_y", ylabel="tau_f / tau", title="alpha = 0.3")
ax.legend()
plt.show()
