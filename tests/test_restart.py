"""A finished run can be continued: its final density, which the solver's own round-off
may leave a hair below zero in the far tails, is taken as it is; a density that is
really negative is still refused."""

import itertools
import warnings

import numpy as np
import pytest

import hlcreep


def test_the_default_creep_run_continues():
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2)
    assert float(ds.P_final.min()) < 0.0  # the case: tails overshoot by round-off
    r = hlcreep.run(0.3, ds, [hlcreep.Stress(0.0, 20.0)], estimate_error=False)
    assert float(r.t[0]) >= float(ds.attrs["t_final"])
    assert r.attrs["stop_reason"] == "t_end"


def test_every_creep_of_a_small_sweep_continues():
    refused = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for a, s, d in itertools.product((0.2, 0.3, 0.4), (0.22, 0.28, 0.34), (0.05, 0.2, 0.4)):
            ds = hlcreep.creep(a, s, dsigma=d, t_end=50.0, estimate_error=False)
            try:
                hlcreep.run(a, ds, [hlcreep.Stress(0.0, 5.0)], estimate_error=False)
            except ValueError as e:
                refused.append((a, s, d, str(e)))
    assert not refused, refused


def test_a_really_negative_final_state_is_refused():
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2, estimate_error=False)
    bad = ds.copy()
    P = bad.P_final.values.copy()
    P[len(P) // 2] = -1e-6 * P.max()
    bad["P_final"] = ("cell", P)
    with pytest.raises(ValueError, match="negative"):
        hlcreep.run(0.3, bad, [hlcreep.Stress(0.0, 5.0)], estimate_error=False)


def test_a_user_density_must_not_be_negative():
    P = np.ones(50)
    P[3] = -1e-300
    with pytest.raises(ValueError, match="negative"):
        hlcreep.run(0.3, lambda s: np.where(np.abs(s) < 0.5, 1.0, -1e-300),
                    [hlcreep.Stress(0.1, 1.0)], estimate_error=False)


def test_a_density_that_is_not_vectorised_is_refused_by_name():
    with pytest.raises(ValueError, match="one value per s"):
        hlcreep.run(0.3, lambda s: 1.0, [hlcreep.Stress(0.1, 1.0)], estimate_error=False)
