# hlcreep pipeline configuration: the paper (Liu, Martens, Barrat, PRL 120, 028004, 2018)
# plus the scenes beyond it: the static yield stress measured directly (figX_static_yield,
# figX_power_law), aging, recovery, relaxation and LAOS (figX_aging, figX_recovery,
# figX_relaxation, figX_laos), and a fit of the model to a data set (fits:).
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
# tol / rtol any of them asks for.
#
# Numerics: tol (the package default, 1e-3) is the accuracy asked of a run's outputs,
# met by global error control; rtol is the expert's step tolerance (no global control,
# the run's error estimate is still stored). A sweep setting one replaces the other;
# one point may not be asked for both. Measured on the 871 creep points of this config
# (2 cores, load 1.3-3): rtol 1e-5 14 core-s in all, tol 1e-3 274 core-s (the long
# creep regimes near sigma_y^S refine to 10^4-10^5 cells: one point 96 s); the 126
# start-up points 6.0 core-s at rtol 1e-5, 7.2 core-s at tol 1e-3. So creep (and its
# first activation) keeps rtol 1e-5 and start-up takes tol 1e-3.
defaults:
  creep:
    t_end: 1e4
    rtol: 1e-5
    ppd: 50
    scheme: fv
  startup:
    strain_end: 5.0
    tol: 1e-3
    n_out: 1000
    scheme: fv
  first_activation:
    t_end: 1e4
    rtol: 1e-5
    ppd: 50
  flow_curve:
    # the rates of the exact stationary flow curves sigma(gdot) (hlcreep.stationary)
    gdot: {log10_start: -6.0, log10_stop: 1.0, log10_step: 0.1}
  static_yield:
    # the direct sigma_y^S (hlcreep.static_yield_point): bisection to a bracket of width
    # <= tol, t_max per run; n_power stresses above it for the power law (0: none).
    # tol 1e-3 costs 0.4-0.6 s per (alpha, s_d), 1e-4 2.5-3 s (measured, load 1-2.5).
    tol: 1e-3
    t_max: 1e8
    n_power: 0
    x_lo: 1e-3
    x_hi: 0.1
  # the loading programs beyond the paper (hlcreep.analysis.histories): explicit numerics,
  # rtol 1e-5 and a fixed smallest cell h_min 1e-6 (the activity of rest, recovery and
  # relaxation dies: the layer is resolved from the start, not by a repeated run)
  aged_creep:
    gdot_pre: 0.1
    t_creep: 1e4
    rtol: 1e-5
    h_min: 1e-6
  recovery:
    s_d: 0.28
    t_recover: 1e3
    rtol: 1e-5
    h_min: 1e-6
  relaxation:
    s_d: 0.28
    gdot: 0.1
    t_relax: 1e3
    rtol: 1e-5
    h_min: 1e-6
  oscillatory:
    # no fixed h_min: the strain sweeps P across the finest cells twice a cycle
    omega: 0.1
    cycles: 4
    rtol: 1e-5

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
      # the direct sigma_y^S and the two-parameter power law above it (one decade,
      # 10 brackets = 5e-3 ... 1e-1 at tol 1e-3)
      - protocol: static_yield
        alpha: [0.3]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        n_power: 6
  fig2d:
    sweeps:
      - protocol: creep
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        dsigma: {start: 0.12, stop: 0.40, step: 0.02}
      # direct sigma_y^S (filled) and beta_s with sigma_y^S fixed (inset)
      - protocol: static_yield
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
        n_power: 6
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
      # which curves lie below the direct sigma_y^S (dashed)
      - protocol: static_yield
        alpha: [0.4]
        s_d: [0.26]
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
      - protocol: static_yield
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.22, stop: 0.34, step: 0.02}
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
      # the direct value down to s_d = 0.10 (the search alone)
      - protocol: static_yield
        alpha: [0.2, 0.3, 0.4]
        s_d: {start: 0.10, stop: 0.34, step: 0.02}
  figX_power_law:
    # Beyond the paper: the local exponent -d ln tau_f / d ln(sigma_ext - sigma_y^S) above the
    # direct sigma_y^S. tol TOL_PL: a bracket <= TOL_PL, so the power law runs from 10 brackets
    # (X_LO_PL) to 0.1. (Three decades, from 1e-4, need tol 1e-5: COST_DEEP; see
    # docs/pipeline.md.)
    sweeps:
      - protocol: static_yield
        alpha: [0.2, 0.3, 0.4]
        s_d: [0.22, 0.28, 0.34]
        tol: 1e-4
        n_power: 12
        x_lo: 1e-3
  # Beyond the paper: loading programs (docs/histories.md). The sweeps are those of
  # hlcreep.analysis.histories (aging_sweep, recovery_sweep, relaxation_sweep, laos_sweep).
  figX_aging:
    # steady pre-shear at gdot_pre = 0.1, rest t_w (0.1 ... 1e4, two per decade), creep at
    # sigma_ext = sigma_y(0.3) + 0.1, 0.2, 0.3
    sweeps:
      - protocol: aged_creep
        alpha: [0.3]
        sigma_ext: [0.32, 0.42, 0.52]
        t_w: [0.1, 0.3162, 1.0, 3.162, 10.0, 31.62, 100.0, 316.2, 1000.0, 3162.0, 10000.0]
  figX_recovery:
    # the quenched Gaussian s_d = 0.28 at sigma_y(0.3) + 0.05, 0.15, 0.25 for t_load, then
    # sigma = 0 for t_recover = 1e3
    sweeps:
      - protocol: recovery
        alpha: [0.3]
        sigma_ext: [0.27, 0.37, 0.47]
        t_load: [1.0, 3.162, 10.0, 31.62, 100.0, 316.2, 1000.0]
  figX_relaxation:
    # start-up at gdot = 0.1 to the pre-strain, rest for t_relax = 1e3
    sweeps:
      - protocol: relaxation
        alpha: [0.3, 0.6]
        strain: [0.1, 0.2, 0.5, 1.0, 2.0, 5.0]
  figX_laos:
    # gamma0 sin(omega t), omega = 0.1, 4 cycles: alpha = 0.3 from the quenched Gaussian,
    # alpha = 0.6 from its rest state
    sweeps:
      - protocol: oscillatory
        alpha: [0.3]
        gamma0: [0.01, 0.03, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 2.0]
        initial: {type: Gaussian, s_d: 0.28}
      - protocol: oscillatory
        alpha: [0.6]
        gamma0: [0.01, 0.03, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 2.0]
        initial: {type: Stationary, gdot: 0.0}

# Fits of the model to measured curves: results/fits/<name>.nc and .png. The sample is
# synthetic (benchmarks/make_sample_creep.py); a relative data path is taken from the
# repository. Optional keys: free, fixed, x0, observable, noise, tol, units, columns,
# elastic_step, title (docs/fitting.md).
fits:
  sample_creep:
    data: config/sample_creep.csv
    kind: creep
