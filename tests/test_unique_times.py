"""Every run's Dataset has one row per time: a stage boundary where two stages both
have an output (an oscillation or a zero-duration step after another stage) belongs to
the later stage, so ``sel`` and ``interp`` on ``t`` work on every program."""

import numpy as np
import pytest

import hlcreep
from hlcreep.solution import unique_time_rows


def test_unique_time_rows_keeps_the_later_stage():
    t = np.array([0.0, 1.0, 2.0, 2.0, 3.0, 3.0, 3.0, 4.0])
    out = np.ones(t.size, bool)
    out[1] = False
    sel = unique_time_rows(t, out)
    assert sel.tolist() == [True, False, False, True, False, False, True, True]
    assert out[1] is np.False_ or not out[1]  # the input is not changed
    assert out.sum() == 7


@pytest.mark.parametrize("stages", [
    [hlcreep.Rate(0.1, t=10), hlcreep.OscillatoryStrain(0.1, 1.0, 2)],
    [hlcreep.Stress(0.4, 5.0), hlcreep.Stress(0.2, 0.0), hlcreep.Stress(0.3, 5.0)],
    [hlcreep.Stress(0.4, 5.0), hlcreep.OscillatoryStress(0.05, 1.0, 2, mean=0.4)],
])
def test_programs_have_a_unique_time_index(stages):
    ds = hlcreep.run(0.3, hlcreep.Gaussian(0.28), stages, estimate_error=False)
    t = ds.t.values
    assert np.all(np.diff(t) > 0), t[np.r_[False, np.diff(t) <= 0]]
    # the boundary row is the later stage's, and selections by time work
    t_b = float(ds.attrs["stage_end_times"][0])
    row = ds.sel(t=t_b)
    assert int(row.stage) >= 1
    ds.interp(t=0.5 * (t[1] + t[2]))


def test_a_cycle_after_another_stage_keeps_its_samples():
    ds = hlcreep.run(0.3, hlcreep.Gaussian(0.28),
                     [hlcreep.Rate(0.1, t=10), hlcreep.OscillatoryStrain(0.1, 1.0, 2)],
                     estimate_error=False)
    alone = hlcreep.run(0.3, hlcreep.Gaussian(0.28), [hlcreep.OscillatoryStrain(0.1, 1.0, 2)],
                        estimate_error=False)
    assert int((ds.stage == 1).sum()) == int((alone.stage == 0).sum())
