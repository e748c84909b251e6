"""The solver's global error estimate (companion run at 10 x rtol) must not understate
the true error by more than 3x, at the expert's rtol = 1e-5 (the references are
runs at rtol = 1e-7, 3x finer meshes) and under the default tol."""

import warnings

import numpy as np
import pytest

import hlcreep

CASES = [  # (alpha, s_d, dsigma, t_end): short creep, long creep regime, near sigma_y^S
    (0.3, 0.28, 0.20, 25.0),
    (0.3, 0.22, 0.23, 80.0),
    (0.4, 0.26, 0.20, 800.0),
]


@pytest.mark.parametrize("alpha,s_d,dsigma,t_end", CASES)
def test_estimate_covers_true_error_within_3x(alpha, s_d, dsigma, t_end):
    kw = dict(dsigma=dsigma, t_end=t_end, stop_on_steady=False, stop_on_arrest=False)
    run = hlcreep.creep(alpha, s_d, rtol=1e-5, **kw)
    ref = hlcreep.creep(alpha, s_d, rtol=1e-7, estimate_error=False, times=run.t.values, **kw)
    true_series = float(np.nanmax(np.abs(run.gdot.values / ref.gdot.values - 1)))
    assert true_series <= 3.0 * run.attrs["err_est_gdot"], (true_series, run.attrs["err_est_gdot"])
    f, fr = hlcreep.features(run), hlcreep.features(ref)
    true_tau_f = abs(float(f.tau_f) - float(fr.tau_f))
    assert true_tau_f <= 3.0 * float(f.tau_f_err_est), (true_tau_f, float(f.tau_f_err_est))
    # and it is an estimate, not a blanket bound: within 30x of the truth
    assert float(f.tau_f_err_est) <= 30.0 * true_tau_f


def test_startup_estimate_covers_true_error():
    run = hlcreep.startup(0.2, 0.26, 1e-2, strain_end=1.5, rtol=1e-5)
    ref = hlcreep.startup(0.2, 0.26, 1e-2, strain_end=1.5, rtol=1e-7, estimate_error=False,
                          times=run.t.values)
    true = float(np.nanmax(np.abs(run.sigma.values / ref.sigma.values - 1)))
    assert true <= 3.0 * run.attrs["err_est_sigma"]


def test_estimate_can_be_switched_off():
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=10.0, estimate_error=False)
    assert "gdot_err_est" not in ds and "err_est_gdot" not in ds.attrs


def test_tau_f_estimate_covers_stress_point():
    """Stress-test point creep(0.4363, 0.3464, dsigma=0.4058): tau_f error 1.5e-3 against
    a run at rtol 1e-7, estimate 1.09e-3 (the reported 7.3e-3 'silent failure' came from
    a plateau-noise tau_f of the benchmark's feature extractor, not from this estimate)."""
    kw = dict(dsigma=0.4058, t_end=1e4)
    run = hlcreep.creep(0.4363, 0.3464, rtol=1e-5, **kw)
    ref = hlcreep.creep(0.4363, 0.3464, rtol=1e-7, estimate_error=False, **kw)
    f, fr = hlcreep.features(run), hlcreep.features(ref)
    assert 1.0 < float(f.tau_f) < 2.0  # the inflection before the plateau, not plateau noise
    true = abs(float(f.tau_f) - float(fr.tau_f))
    est = float(f.tau_f_err_est)
    assert true <= 3.0 * est, (true, est)
    assert est <= 30.0 * true


def test_tau_f_estimate_small_s_d():
    """The companion mesh must be coarser everywhere, also where the widths are
    capped to resolve a narrow initial Gaussian or the tail (stress point: the
    capped companion understated the tau_f error 5x; uniformly coarsened, 0.7x)."""
    kw = dict(dsigma=0.5981, t_end=1e4)
    run = hlcreep.creep(0.3413, 0.1263, rtol=1e-5, **kw)
    ref = hlcreep.creep(0.3413, 0.1263, rtol=1e-7, estimate_error=False, **kw)
    true = abs(float(hlcreep.features(run).tau_f) - float(hlcreep.features(ref).tau_f))
    assert true <= 3.0 * float(hlcreep.features(run).tau_f_err_est)


def test_the_strain_of_a_sample_that_does_not_flow_is_judged_against_its_floor():
    """A narrow distribution far inside the thresholds hardly flows: its strain is
    ~1e-16 of round-off, and its relative estimate (0.3) refined the run to max_cells and
    flagged it at tol 1e-5; against STRAIN_FLOOR it is met at the first attempt."""
    from hlcreep import error_estimate

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = hlcreep.creep(0.3598, 0.0236, dsigma=0.479, t_end=1e4, tol=1e-5)
    assert float(np.abs(ds.gamma).max()) < error_estimate.STRAIN_FLOOR
    assert ds.attrs["tol_met"] == 1 and ds.attrs["tol_attempts"] == 1
    assert ds.attrs["err_est_gamma"] <= 1e-5


def test_a_rate_decaying_into_round_off_keeps_its_relative_estimate():
    """A creep rate that decays from 6e-12 into round-off flips sign at ~1e-30: the
    estimate took that for a sign-changing response and judged every error against
    the largest rate (1 % off at 1e-6 of it, estimated 1e-4); the sign change of values
    above the floors only counts."""
    from hlcreep.solver import output_times

    kw = dict(dsigma=0.03997, t_end=1e4, stop_on_steady=False, stop_on_arrest=False,
              times=output_times(1e4, 50))
    run = hlcreep.creep(0.24505, 0.10258, tol=1e-2, **kw)
    ref = hlcreep.creep(0.24505, 0.10258, tol=1e-4, **kw)
    g, r = run.gdot.values, ref.gdot.values
    assert np.nanmin(r) < 0.0 < np.nanmax(r)  # round-off of either sign at the tail
    true = float(np.nanmax(np.abs(g - r) / np.maximum(np.abs(r), 1e-6 * np.nanmax(np.abs(r)))))
    assert true <= 3e-2 and 1 / 3 <= true / run.attrs["err_est_gdot"] <= 3.0, \
        (true, run.attrs["err_est_gdot"])
