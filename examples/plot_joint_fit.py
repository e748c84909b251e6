"""
Joint fit of creep curves and a flow curve
==========================================

Three creep curves and a flow curve of one sample are fitted together with
:func:`hlcreep.fit`: alpha, s_d, sigma_c, G0 and tau are shared, and the flow
curve narrows the errors that the creep curves leave.  Beside the fit, a
Herschel–Bulkley fit of the steady points (the flow curve and the creep
plateaus) in the same noise model says, through the information criterion,
whether HL describes the sample.

The data are synthetic, in physical units, with rheometer-like noise: 3 %
relative on the creep rates, 2 % relative plus a 0.3 Pa floor on the stresses.
"""

import numpy as np

import hlcreep
from hlcreep.fitting.synthetic import synthetic_creep, synthetic_flow_curve
from hlcreep.plotting.fit import plot_joint

truth = dict(alpha=0.3, s_d=33.6, sigma_c=120.0, G0=1500.0, tau=0.8)

# %%
# Synthetic measurements
# ----------------------
# Creep at 44, 50 and 56 Pa (60 log-spaced times from 8 ms to 400 s) and a flow
# curve over five decades of rate.
t = np.geomspace(1e-2, 500.0, 60) * truth["tau"]
creep = synthetic_creep(truth, [44.0, 50.0, 56.0], t, noise=0.03, seed=1)[["gdot"]]
flow = synthetic_flow_curve(truth, np.geomspace(1e-3, 1e2, 26), noise=0.02, floor=0.3,
                            relative=True, seed=2)

# %%
# The fits
# --------
# The creep curves alone, then creep and flow curve together (default noise
# models: relative for the rates and for the flow curve's stresses).
alone = hlcreep.fit_creep(creep)
joint = hlcreep.fit([creep, flow])

print(f"{'':8s} {'truth':>8s} {'creep only':>20s} {'joint':>20s}")
for n in truth:
    print(f"{n:8s} {truth[n]:8.4g} {float(alone[n]):10.5g} ± {float(alone[n + '_err']):<8.2g}"
          f"{float(joint[n]):10.5g} ± {float(joint[n + '_err']):<8.2g}")
print(f"sigma_y = {float(joint.sigma_y):.4g} ± {float(joint.sigma_y_err):.2g} Pa")

# %%
# HL against Herschel–Bulkley
# ---------------------------
# On the steady points, in the same (relative) noise model; AIC differences
# below -2 favour HL.
print(joint.attrs["model_comparison"])
print(f"Herschel–Bulkley: sigma_y = {float(joint.hb_sigma_y):.4g} Pa, n = {float(joint.hb_n):.3f}")

# %%
# Data, fits and residuals
# ------------------------
# One column per data set (data and fit above, ln(data/fit) below, the grey band
# the estimated noise), and the comparison on the steady points.
fig = plot_joint(joint)
