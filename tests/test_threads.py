"""An attempt's solves side by side (``threads``): the same results bit for bit as one
after the other, failures raised as they would be, and the pipeline's runs on one thread."""

import numpy as np
import pytest

import hlcreep as h
from hlcreep import runner, solver

#: attributes that measure time (the only ones the threads may change)
TIMING = {"wall_time", "kernel_time", "companion_kernel_time", "total_kernel_time",
          "discarded_kernel_time", "speculative_kernel_time", "threads"}


def _same(a, b):
    assert set(a.data_vars) == set(b.data_vars)
    for v in a.data_vars:
        assert np.array_equal(a[v].values, b[v].values, equal_nan=True), v
    assert set(a.attrs) == set(b.attrs)
    for k in set(a.attrs) - TIMING:
        x, y = np.asarray(a.attrs[k]), np.asarray(b.attrs[k])
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k


CASES = {
    # a single run and its companion, all at once (no stage needs pinning)
    "creep": lambda **kw: h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, stop_on_steady=False,
                                  **kw),
    # the main run refines for a thinning layer: the speculative companion is redone
    "sub-threshold": lambda **kw: h.creep(0.26, 0.234, dsigma=0.161, t_end=1e4,
                                          stop_on_steady=False, stop_on_arrest=False, **kw),
    # five meshes and tolerances of an extrapolated run
    "extrapolated": lambda **kw: h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, tol=1e-4,
                                         stop_on_steady=False, stop_on_arrest=False, **kw),
    # a stage ended by steady flow before another: the comparisons wait for the run
    "events": lambda **kw: h.run(0.3, h.Gaussian(0.28), [h.Stress(0.42, 1e3, until="steady"),
                                                         h.Stress(0.0, 20.0)], **kw),
    "start-up": lambda **kw: h.startup(0.2, 0.26, 1e-2, strain_end=1.5, **kw),
}


@pytest.mark.parametrize("name", list(CASES))
def test_two_threads_give_the_results_of_one(name):
    one, two = CASES[name](threads=1), CASES[name](threads=2)
    assert one.attrs["threads"] == 1 and two.attrs["threads"] == 2
    _same(one, two)


def test_the_speculative_companion_is_discarded_when_the_run_finds_a_thinner_layer(
        monkeypatch):
    """Sub-threshold creep at the default tol: the companion started before the run knew of
    the layer is repeated from the run's layer; its time is reported apart and not charged
    to the budget (the run's kernel time is its runs', its companions' and its discarded
    attempts', as on one thread)."""
    calls, call = [], runner._Solve.__call__

    def spy(self, rtol, coarsen=1.0, **kw):
        raw = call(self, rtol, coarsen=coarsen, **kw)
        calls.append(coarsen)
        return raw

    monkeypatch.setattr(runner._Solve, "__call__", spy)
    ds = CASES["sub-threshold"](threads=2)
    first_attempt = calls[:3]
    assert sorted(first_attempt) == [1.0, 10 ** 0.5, 10 ** 0.5], calls
    a = ds.attrs
    assert a["speculative_kernel_time"] > 0
    parts = a["kernel_time"] + a["companion_kernel_time"] + a["discarded_kernel_time"]
    assert abs(parts - a["total_kernel_time"]) <= 1e-9 * a["total_kernel_time"]
    assert CASES["sub-threshold"](threads=1).attrs["speculative_kernel_time"] == 0.0


def test_a_failing_comparison_raises_as_it_would_in_order():
    for threads in (1, 2):
        with pytest.raises(solver.BudgetError, match="max_steps"):
            h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, stop_on_steady=False, max_steps=40,
                    threads=threads)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2", True])
def test_threads_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="threads"):
        h.creep(0.3, 0.28, dsigma=0.2, threads=bad)


def test_using_threads_sets_the_default_of_the_runs_in_its_context():
    assert solver.default_threads() == solver.DEFAULT_THREADS
    with solver.using_threads(1):
        assert h.creep(0.3, 0.28, dsigma=0.2).attrs["threads"] == 1
        assert h.creep(0.3, 0.28, dsigma=0.2, threads=2).attrs["threads"] == 2
    assert solver.default_threads() == solver.DEFAULT_THREADS
    with pytest.raises(ValueError, match="threads"):
        with solver.using_threads(0):
            pass


def test_the_pipelines_points_are_solved_on_one_thread(monkeypatch):
    """The executors keep the cores busy with points: a point's run adds no threads."""
    from hlcreep.workflow import batches

    monkeypatch.setattr(batches, "compact", lambda protocol, coords, opts, ds, store, key:
                        ds.attrs["threads"])
    proto = batches.PROTOCOLS["creep"]
    point = dict(alpha=0.3, s_d=0.28, dsigma=0.2)
    coords = [point[a] for a in proto.axis_names]
    assert batches.solve_record("creep", coords, dict(proto.defaults), None, "k") == 1
