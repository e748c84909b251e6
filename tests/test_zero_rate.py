"""A rate that is zero by symmetry (zero stress on a symmetric state) has no relative
accuracy: the step control and the estimate take its round-off as their floor instead
of shrinking the step without end."""

import warnings

import numpy as np
import pytest

import hlcreep
from hlcreep.kernels.rosenbrock import RATE_ROUNDOFF, rate_roundoff


def test_the_floor_is_the_cancelled_part_only():
    c = np.array([-2.0, -1.5, 1.5, 2.0])
    sym = np.array([1e-4, 2e-4, 2e-4, 1e-4])
    gc = float(c @ sym)
    assert abs(gc) < 1e-19  # zero by symmetry, to round-off
    assert rate_roundoff(c, sym, gc, 6e-4, 1.0) == pytest.approx(
        RATE_ROUNDOFF * (float(np.abs(c * sym).sum()) - abs(gc)), rel=1e-12)
    # one side flows (|c.P| of the order of Gamma): no floor, the control stays relative
    one = np.array([1e-9, 2e-9, 2e-4, 1e-4])
    assert rate_roundoff(c, one, float(c @ one), 3e-4, 1.0) == 0.0


def test_zero_stress_on_a_symmetric_state_takes_the_steps_of_a_tiny_stress():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        zero = hlcreep.creep(0.3, 0.28, sigma_ext=0.0, t_end=10.0)
        tiny = hlcreep.creep(0.3, 0.28, sigma_ext=1e-8, t_end=10.0)
    # before the floor: 837,026 steps and tol_met = 0
    assert zero.attrs["n_steps"] <= 2 * tiny.attrs["n_steps"]
    assert zero.attrs["tol_met"] == 1
    assert float(np.abs(zero.gdot).max()) < 1e-15  # the rate stays zero to round-off


def test_a_recovery_without_loading_time_runs():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds = hlcreep.recovery(0.3, 0.28, 0.4, 0.0, 10.0)
    assert ds.attrs["stop_reason"] == "t_end" and ds.attrs["tol_met"] == 1
    assert ds.attrs["n_steps"] < 1000
