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
