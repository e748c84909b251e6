# hlcreep pipeline configuration: the paper (Liu, Martens, Barrat, PRL 120, 028004, 2018)
# plus one scene beyond it (figX_static_yield).
#
# Config as data: every scene (figure) names the sweeps it needs. A sweep is a
# protocol plus parameter lists; a list is either explicit numbers or a range
#   {start, stop, step}                     linear, both ends included
#   {log10_start, log10_stop, log10_step}   log-spaced, both ends included
# Parameter points shared by several scenes are run once (the union of all sweeps).
# The schema (workflow/schemas/config.schema.yaml, generated from the protocol and
# scene tables in hlcreep/workflow/) lists every key; unknown keys are refused.

# Solver defaults per protocol (hlcreep/workflow/protocols.py has the same values
# for keys left out). A sweep may override any of them; a point used by several
# sweeps runs with the largest t_end / strain_end / ppd / n_out and the smallest
# rtol any of them asks for.
defaults:
  creep:
    t_end: 1e4
    rtol: 1e-5
    ppd: 50
    scheme: fv
  startup:
    strain_end: 5.0
    rtol: 1e-5
    n_out: 1000
    scheme: fv
  first_activation:
    t_end: 1e4
    rtol: 1e-5
    ppd: 50
  flow_curve:
    # the rates of the exact stationary flow curves sigma(gdot) (hlcreep.stationary)
    gdot: {log10_start: -6.0, log10_stop: 1.0, log10_step: 0.1}

# The run stage: one job per row of a sweep (all parameters fixed but the last),
# at most batch_size points per job; the store keeps float32 time series. The
# points are solved by as many worker processes as Snakemake has cores (-j);
# `workers: 0` solves them in the job threads instead, `dask_scheduler: ADDRESS`
# on a dask.distributed cluster.
runs:
  batch_size: 64
  dtype: float32

analysis:
  # fits of tau_f need at least this many fluidised points per (alpha, s_d)
  min_points: 4

scenes:
  fig1a:
    # The paper does not give alpha for Fig. 1; we use alpha = 0.3 (as Fig. 2a).
    sweeps:
      - protocol: creep
        alpha: [0.3]
        s_d: [0.28]
        dsigma: {start: 0.18, stop: 0.28, step: 0.02}
  fig1b:
    sweeps:
      - protocol: creep
        alpha: [0.3]
        s_d: {start: 0.28, stop: 0.36, step: 0.02}
        dsigma: [0.18]
  fig2a:
    # main panel alpha = 0.3; the beta inset needs alpha = 0.2, 0.3, 0.4
    plot: {panel_alpha: 0.3}
    sweeps:
      - protocol: creep
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        dsigma: {start: 0.12, stop: 0.40, step: 0.02}
  fig2b:
    # one point with a well developed creep regime
    sweeps:
      - protocol: first_activation
        alpha: [0.3]
        s_d: [0.28]
        dsigma: [0.18]
      - protocol: creep
        alpha: [0.3]
        s_d: [0.28]
        dsigma: [0.18]
  fig2c:
    plot: {panel_alpha: 0.3}
    sweeps:
      - protocol: creep
        alpha: [0.3]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        dsigma: {start: 0.12, stop: 0.40, step: 0.02}
  fig2d:
    sweeps:
      - protocol: creep
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        dsigma: {start: 0.12, stop: 0.40, step: 0.02}
  figS1a:
    # exact flow curves (dashed) and the steady states reached by creep runs (squares);
    # the squares are every fluidised creep run of the sweep below.
    sweeps:
      - protocol: flow_curve
        alpha: [0.2, 0.3, 0.4]
      - protocol: creep
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        dsigma: {start: 0.12, stop: 0.40, step: 0.02}
  figS1b:
    sweeps:
      - protocol: creep
        alpha: [0.4]
        s_d: [0.26]
        dsigma: {start: 0.10, stop: 0.28, step: 0.02}
  figS2a:
    sweeps:
      - protocol: startup
        alpha: [0.2]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        gdot: [1.0e-2]
  figS2b:
    sweeps:
      - protocol: startup
        alpha: [0.2]
        s_d: [0.26]
        gdot: {log10_start: -3.0, log10_stop: -0.5, log10_step: 0.5}
  figS2c:
    plot: {panel_alpha: 0.2}
    sweeps:
      - protocol: startup
        alpha: [0.2]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        gdot: {log10_start: -3.0, log10_stop: -0.5, log10_step: 0.5}
  figS2d:
    sweeps:
      - protocol: startup
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        gdot: {log10_start: -3.0, log10_stop: -0.5, log10_step: 0.5}
      - protocol: creep
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        dsigma: {start: 0.12, stop: 0.40, step: 0.02}
  figX_static_yield:
    # Beyond the paper: s_d down to 0.10 and dsigma down to 0.02 (the paper stopped
    # at s_d >= 0.22, dsigma >= 0.12). Coarser dsigma steps where sigma_y^S is far above.
    sweeps:
      - protocol: creep
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.10, stop: 0.34, step: 0.02}
        dsigma: {start: 0.02, stop: 0.40, step: 0.02}
      - protocol: creep
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.10, stop: 0.20, step: 0.02}
        dsigma: {start: 0.44, stop: 0.60, step: 0.04}
