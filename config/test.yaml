# Tiny configuration for CI: every protocol and a representative set of scenes,
# a few dozen points, short runs. `snakemake --configfile config/test.yaml -j2`
defaults:
  creep:
    t_end: 1e3
    rtol: 1e-5
    ppd: 50
    scheme: fv
  startup:
    strain_end: 3.0
    rtol: 1e-5
    n_out: 1000
    scheme: fv
  first_activation:
    t_end: 1e3
    rtol: 1e-5
    ppd: 50
  flow_curve:
    gdot: {log10_start: -5.0, log10_stop: 0.0, log10_step: 0.5}
  static_yield:
    tol: 1e-3
    n_power: 0
  aged_creep:
    t_creep: 1e3
    rtol: 1e-5
    h_min: 1e-6
  recovery:
    t_recover: 1e2
    rtol: 1e-5
    h_min: 1e-6
  relaxation:
    t_relax: 1e2
    rtol: 1e-5
    h_min: 1e-6
  oscillatory:
    cycles: 2
    rtol: 1e-5

runs:
  batch_size: 64
  dtype: float32
  # solve in the job threads: starting worker processes (~3-6 s) would dominate
  # these few dozen points; the tests that need the pool set workers themselves
  workers: 0

analysis:
  min_points: 4

scenes:
  fig1a:
    sweeps:
      - protocol: creep
        alpha: [0.3]
        s_d: [0.30]
        dsigma: {start: 0.20, stop: 0.28, step: 0.04}
  fig2a:
    plot: {panel_alpha: 0.3}
    sweeps:
      - protocol: creep
        alpha: [0.3]
        s_d: [0.26, 0.30]
        dsigma: {start: 0.12, stop: 0.28, step: 0.04}
  fig2b:
    sweeps:
      - protocol: first_activation
        alpha: [0.3]
        s_d: [0.30]
        dsigma: [0.20]
  fig2d:
    sweeps:
      - protocol: creep
        alpha: [0.3]
        s_d: [0.26, 0.30]
        dsigma: {start: 0.12, stop: 0.28, step: 0.04}
      # s_d 0.26: the search alone (n_power 0, the default here)
      - protocol: static_yield
        alpha: [0.3]
        s_d: [0.26, 0.30]
  figX_power_law:
    sweeps:
      - protocol: static_yield
        alpha: [0.3]
        s_d: [0.30]
        n_power: 4
  figX_aging:
    sweeps:
      - protocol: aged_creep
        alpha: [0.3]
        sigma_ext: [0.42]
        t_w: [1.0, 100.0]
  figX_recovery:
    sweeps:
      - protocol: recovery
        alpha: [0.3]
        sigma_ext: [0.27, 0.47]
        t_load: [10.0]
  figX_relaxation:
    sweeps:
      - protocol: relaxation
        alpha: [0.3, 0.6]
        strain: [0.2, 2.0]
  figX_laos:
    sweeps:
      - protocol: oscillatory
        alpha: [0.3]
        gamma0: [0.1, 1.0]
        initial: {type: Gaussian, s_d: 0.28}
      - protocol: oscillatory
        alpha: [0.6]
        gamma0: [0.1, 1.0]
        initial: {type: Stationary, gdot: 0.0}
  figS1a:
    sweeps:
      - protocol: flow_curve
        alpha: [0.3]
      - protocol: creep
        alpha: [0.3]
        s_d: [0.30]
        dsigma: {start: 0.20, stop: 0.28, step: 0.04}
  figS2b:
    sweeps:
      - protocol: startup
        alpha: [0.2]
        s_d: [0.26]
        gdot: {log10_start: -2.0, log10_stop: -0.5, log10_step: 0.5}

fits:
  sample_creep:
    data: config/sample_creep.csv
    kind: creep
