"""The solves of an extrapolated attempt side by side (``threads``): the same results bit
for bit as one after the other, failures raised as they would be, and the pipeline's runs
on one thread."""

import pytest

import hlcreep as h
from hlcreep import extrapolation as ex
from hlcreep import runner, solver
from hlcreep.solution import differences


def _same(a, b):
    assert differences(a, b) == []


NO_STOPS = dict(stop_on_steady=False, stop_on_arrest=False)
CASES = {
    # a single run and its companion (one after the other whatever the threads)
    "creep": lambda **kw: h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, stop_on_steady=False,
                                  **kw),
    # the five meshes and tolerances of an extrapolated run, all at once
    "extrapolated": lambda **kw: h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, tol=1e-4,
                                         **NO_STOPS, **kw),
    # the finest mesh refines for a thinning layer: the comparisons started beside it
    # are redone from its layer
    "sub-threshold": lambda **kw: h.creep(0.26, 0.234, dsigma=0.161, t_end=1e4, tol=1e-4,
                                          **NO_STOPS, **kw),
    # stopped by steady flow: the comparisons run for the finest mesh's duration, after it
    "events": lambda **kw: h.creep(0.3, 0.28, dsigma=0.2, tol=1e-4, **kw),
    "start-up": lambda **kw: h.startup(0.2, 0.26, 1e-2, strain_end=1.5, tol=1e-4, **kw),
}


@pytest.mark.parametrize("name", list(CASES))
def test_two_threads_give_the_results_of_one(name):
    one, two = CASES[name](threads=1), CASES[name](threads=2)
    assert one.attrs["threads"] == 1 and two.attrs["threads"] == 2
    _same(one, two)


def test_comparisons_run_ahead_are_redone_only_if_they_missed_the_finest_meshs_layer(
        monkeypatch):
    """Sub-threshold creep at tol 1e-4: the finest mesh refines for the absorbing layer
    and says so as it restarts; a comparison started before that (from no layer) is
    redone from the finest mesh's layer, one started after it is kept.  The redone time
    is reported apart and not charged to the budget (the run's kernel time is its
    runs', its comparisons' and its discarded attempts', as on one thread)."""
    calls, call = [], runner._Solve.__call__

    def spy(self, rtol, coarsen=1.0, **kw):
        raw = call(self, rtol, coarsen=coarsen, **kw)
        calls.append((coarsen, kw.get("layer_width")))
        return raw

    monkeypatch.setattr(runner._Solve, "__call__", spy)
    ds = CASES["sub-threshold"](threads=2)
    # (the spy sees the solves as they end: the finest mesh among them)
    assert [w for c, w in calls if c == 1.0] == [None], calls  # one attempt, from no layer
    comparisons = [(c, w) for c, w in calls if c != 1.0]
    widths = {w for c, w in comparisons if w is not None}
    assert len(widths) == 1, calls  # every kept comparison starts from one layer width
    kept = sorted(c for c, w in comparisons if w is not None)
    stale = sorted(c for c, w in comparisons if w is None)
    # one of each (Rodas4: 2s, 4s and 4s at 10 x rtol), from the finest mesh's layer
    assert kept == sorted(c for c, f in ex.RODAS4.runs[1:]), calls
    assert stale, calls  # the 2s mesh starts at once, before the finest mesh restarts
    a = ds.attrs
    assert a["speculative_kernel_time"] > 0
    parts = a["kernel_time"] + a["companion_kernel_time"] + a["discarded_kernel_time"]
    assert abs(parts - a["total_kernel_time"]) <= 1e-9 * a["total_kernel_time"]
    monkeypatch.undo()
    assert CASES["sub-threshold"](threads=1).attrs["speculative_kernel_time"] == 0.0


def test_a_failing_solve_raises_as_it_would_in_order():
    for threads in (1, 2):
        with pytest.raises(solver.BudgetError, match="max_steps"):
            h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, tol=1e-4, max_steps=40, **NO_STOPS,
                    threads=threads)


@pytest.mark.parametrize("bad", [0, -1, 1.5, "2", True])
def test_threads_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="threads"):
        h.creep(0.3, 0.28, dsigma=0.2, threads=bad)


def test_using_threads_sets_the_default_of_the_runs_in_its_context():
    assert solver.default_threads() == solver.DEFAULT_THREADS
    assert h.using_threads is solver.using_threads
    with h.using_threads(1):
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
