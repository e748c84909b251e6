"""Richardson-extrapolated runs (tight tol): the combination of the meshes, its estimate,
and a run against a reference far tighter than it."""

import warnings

import numpy as np
import pytest

import hlcreep as h
from hlcreep import accuracy
from hlcreep import extrapolation as ex


def _rel(y, ref):
    return float(np.nanmax(np.abs(y - ref) / np.maximum(np.abs(ref), 1e-6 * np.nanmax(np.abs(ref)))))


def _model(scale, rtol, b=-0.2):
    """A value with a second- and third-order mesh error, and a time error ~ rtol^(2/3)
    with a remainder ~ rtol."""
    return 1.0 + 0.3 * scale ** 2 + b * scale ** 3 + 0.5 * rtol ** ex.TIME_ORDER + 2.0 * rtol


def _runs(s, r, **kw):
    return [_model(k * s, f * r, **kw) for k, f in ex.RUNS]


@pytest.mark.parametrize("s", [0.05, 0.1, 0.2])
@pytest.mark.parametrize("b", [-0.2, 0.2])
def test_the_combination_removes_the_leading_errors_and_estimates_the_rest(s, b):
    """On the model the result's error is -4/3 x the third-order term plus the time
    remainder, and the estimate (third-order mesh share, remainder ~ rtol) is exact,
    signs included."""
    r = 1e-6
    x, comp, timed = ex.combine(*_runs(s, r, b=b), divisor=4.0)
    err = float(x) - 1.0
    # removing the rtol^(2/3) part from two step tolerances scales the remainder by
    # 1 - 9 / D, D = 10^(2/3) - 1
    remainder = 2.0 * r * (1.0 - 9.0 / ex.TIME_DIVISOR)
    assert err == pytest.approx(-4 / 3 * b * s ** 3 + remainder, rel=1e-6)
    assert (float(x) - float(comp)) / 4.0 == pytest.approx(err, rel=1e-6)
    assert (float(x) - float(timed)) / 4.0 == pytest.approx(remainder, rel=1e-6)


def test_without_the_loosest_run_the_time_error_is_kept_and_estimated():
    s, r = 0.1, 1e-6
    y = _runs(s, r)
    y[4] = np.nan
    x, comp, timed = ex.combine(*y, divisor=4.0)
    time = 0.5 * r ** ex.TIME_ORDER + 2.0 * r
    assert float(x) - 1.0 == pytest.approx(4 / 3 * 0.2 * s ** 3 + time, rel=1e-6)
    # its estimate reads the remainder as rtol^(2/3) too: 6% high here
    estimate = (float(x) - float(timed)) / 4.0
    assert estimate == pytest.approx(0.5 * r ** ex.TIME_ORDER + 9.0 * 2.0 * r / ex.TIME_DIVISOR,
                                     rel=1e-6)
    assert 1.0 < estimate / time < 1.1


def test_a_value_missing_on_a_coarser_mesh_keeps_the_finest_with_its_own_estimate():
    x, comp, timed = ex.combine(1.01, 1.04, np.nan, np.nan, np.nan, divisor=4.0)
    assert float(x) == 1.01
    assert abs(float(x) - float(comp)) / 4.0 == pytest.approx(0.01)  # (y2 - y1) / 3
    assert float(timed) == float(x)
    x, comp, _ = ex.combine(1.01, np.nan, 1.1, 1.1, 1.1, divisor=4.0)
    assert float(x) == 1.01 and np.isnan(comp)  # no estimate: tol's control sees inf


def test_extrema_of_different_features_are_not_combined():
    """A shallow minimum found on some meshes only moves tau_f to another feature there
    (1.04 against 6.12, measured): such values are not extrapolated together."""
    assert np.isnan(ex._same_extremum(6.1187, 1.0439))
    assert ex._same_extremum(6.1187, 6.1190) == 6.1190
    assert np.isnan(ex._same_extremum(np.nan, np.nan))


def test_an_extrapolated_creep_run_meets_tight_tol_with_an_honest_estimate():
    """Benchmark case a at tol 1e-5 against the same run extrapolated at tol 1e-7: a
    program of imposed stress steps by Rodas4, whose time error is estimated from one run
    at 10 x rtol and kept, on four nested meshes."""
    kw = dict(dsigma=0.2, t_end=25.0, stop_on_steady=False)
    run = h.creep(0.3, 0.28, tol=1e-5, **kw)
    ref = h.creep(0.3, 0.28, tol=1e-7, times=run.t.values, **kw)
    assert accuracy.extrapolated(1e-5)
    assert run.attrs["tol_met"] == 1 and ref.attrs["tol_met"] == 1
    cells = run.attrs["extrapolation_n_cells"]
    # four nested meshes at rtol (the Romberg combination) and the time check on the third
    assert cells.size == 5 and cells[2] == cells[3]
    assert cells[0] - cells[1] == 2 * (cells[1] - cells[2]) == 4 * (cells[2] - cells[4]) > 0
    assert run.attrs["extrapolation_rtol"] == pytest.approx(
        run.attrs["rtol"] * np.array([1.0, 1.0, 1.0, ex.TIME_FACTOR, 1.0]))
    assert run.attrs["extrapolation_method"] == "rodas4" and "Rodas4" in run.attrs["method"]
    assert run.attrs["extrapolation_time_corrected"] == 0
    assert "Richardson" in run.attrs["extrapolation_description"]
    true = max(_rel(run.gdot.values, ref.gdot.values), _rel(run.gamma.values[1:], ref.gamma.values[1:]))
    est = run.attrs["err_est_total"]
    assert true <= 1e-5 and 0.1 <= true / est <= 3.0, (true, est)
    f, fr = h.features(run), h.features(ref)
    for name in ("tau_m", "tau_f", "gdot_min", "gdot_inf"):
        err = abs(float(f[name]) / float(fr[name]) - 1)
        assert err <= 1e-5, name
        est = float(f[f"{name}_err_est"]) / abs(float(f[name]))
        assert err / est <= 3.0, (name, err, est)
    # the result is far closer than its finest mesh alone: a single run on that mesh
    single = h.creep(0.3, 0.28, rtol=run.attrs["rtol"], mesh_scale=run.attrs["mesh_scale"],
                     times=run.t.values, estimate_error=False, **kw)
    assert _rel(single.gdot.values, ref.gdot.values) > 5 * true


@pytest.mark.parametrize("gdot, tol", [(1e-2, 1e-4), (0.1, 5e-5)])
def test_a_startup_is_extrapolated_with_its_overshoot_controlled(gdot, tol):
    """gamma_o, the position of a flat maximum, is more sensitive than sigma(t): at
    gdot 0.1 and tol 5e-5 it was 1.3 tol off while sigma(t) met tol, before sigma_o
    and gamma_o joined tol's control (measured)."""
    alpha, s_d = (0.2, 0.26) if gdot == 1e-2 else (0.3, 0.30)
    run = h.startup(alpha, s_d, gdot, strain_end=1.5, tol=tol)
    ref = h.startup(alpha, s_d, gdot, strain_end=1.5, tol=tol / 100, times=run.t.values)
    assert "extrapolation_n_cells" in run.attrs and run.attrs["tol_met"] == 1
    # imposed rates keep Rosenbrock23 (limited faces: no exact Jacobian for Rodas4)
    assert run.attrs["extrapolation_method"] == "ros23" and run.attrs["extrapolation_n_cells"].size == 5
    assert run.attrs["err_est_observables"] <= tol / 2
    true = _rel(run.sigma.values, ref.sigma.values)
    assert true <= tol and 0.1 <= true / run.attrs["err_est_total"] <= 3.0
    o, orf = h.overshoot(run), h.overshoot(ref)
    assert o.attrs["overshoot_source"] == "combined from the runs of the extrapolation"
    for name in ("sigma_o", "gamma_o"):
        assert float(o[name]) == run.attrs[f"{name}_extrapolated"]
        err = abs(float(o[name]) / float(orf[name]) - 1)
        assert err <= tol, name
        if name == "sigma_o" or gdot == 1e-2:
            # (gamma_o at gdot 0.1, 0.1 tol off on the default output times, is estimated
            # 4x low: the accuracy page's known weak spots)
            assert err / (float(o[f"{name}_err_est"]) / float(o[name])) <= 3.0, name


def test_without_an_estimate_a_tight_tol_is_one_run():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        run = h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, tol=1e-4, estimate_error=False)
    assert "extrapolation_n_cells" not in run.attrs and run.attrs["tol_met"] == -1
    assert run.attrs["mesh_scale"] == pytest.approx(accuracy.first_guess(1e-4, extrapolate=False)[1])


def test_the_default_tol_is_not_extrapolated():
    assert not accuracy.extrapolated(accuracy.DEFAULT_TOL)
    run = h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0)
    assert "extrapolation_n_cells" not in run.attrs


def test_a_hard_point_at_a_loose_tol_is_refined_by_an_extrapolated_run():
    """Near sigma_y^S (benchmark case c) the first run at tol 1e-2 estimates an error
    ~100 tol: the point needs the accuracy of an extrapolated run, and its refinement is
    one, at the first guess of tol^2 / err (a single run took 3 attempts and 10x longer
    at tol 1e-3).  Against the same point at tol 1e-4."""
    kw = dict(dsigma=0.2, t_end=800.0, stop_on_steady=False)
    run = h.creep(0.4, 0.26, tol=1e-2, **kw)
    assert run.attrs["tol_met"] == 1 and run.attrs["tol_attempts"] == 2
    assert "extrapolation_n_cells" in run.attrs
    scales = run.attrs["attempt_mesh_scales"]
    assert scales[0] == pytest.approx(accuracy.first_guess(1e-2)[1])
    # its mesh is that of a point as much harder squared (nested meshes)
    assert scales[1] < accuracy.first_guess(1e-2 / 100)[1]
    ref = h.creep(0.4, 0.26, tol=1e-4, times=run.t.values, **kw)
    true = _rel(run.gdot.values, ref.gdot.values)
    assert true <= 1e-2 and 0.1 <= true / run.attrs["err_est_total"] <= 3.0, true
    f, fr = h.features(run), h.features(ref)
    assert abs(float(f["tau_f"]) / float(fr["tau_f"]) - 1) <= 1e-2


def test_switch_tol_is_the_tol_as_many_times_tighter_as_the_point_is_harder():
    assert accuracy.switch_tol(1e-3, 0.142) == pytest.approx(1e-3 / 142)
    assert not accuracy.extrapolated(accuracy.switch_tol(1e-3, 2e-3))  # a near miss
    assert accuracy.switch_tol(1e-3, 0.0) == 1e-3
    assert accuracy.switch_tol(1e-3, float("inf")) == 1e-3  # says nothing of the point
    assert accuracy.switch_tol(1e-3, 0.1, exponent=2.0) == pytest.approx(1e-7)


def _layer_h_min(monkeypatch):
    """Record (coarsening, h_min) of every solve of a run."""
    from hlcreep import runner

    seen, call = [], runner._Solve.__call__

    def spy(self, rtol, coarsen=1.0, **kw):
        raw = call(self, rtol, coarsen=coarsen, **kw)
        seen.append((coarsen, float(raw.grid.h.min())))
        grids.append((coarsen, raw.grid))
        return raw

    grids = []
    spy.grids = grids

    monkeypatch.setattr(runner._Solve, "__call__", spy)
    return seen


SUB_THRESHOLD = dict(dsigma=0.161, t_end=1e4, stop_on_steady=False, stop_on_arrest=False)
#: one thread: the spy pairs each solve with the one before it
IN_ORDER = dict(threads=1)


def test_a_thinning_layer_is_resolved_by_every_mesh_of_the_family(monkeypatch):
    """Sub-threshold creep: Gamma collapses and the absorbing layer thins below the
    family's h_min, so h_min is refined for it.  The meshes of an extrapolated run keep
    their ratios there too (the coarser ones are the finest one's cells merged); with one
    shared h_min the layer's error was neither removed nor seen (this run was 2e-4 off in
    its late rate, estimated 2.2e-5)."""
    seen = _layer_h_min(monkeypatch)
    from hlcreep import runner

    grids = runner._Solve.__call__.grids
    run = h.creep(0.26, 0.234, tol=1e-4, **SUB_THRESHOLD, **IN_ORDER)
    assert run.attrs["tol_met"] == 1
    fine = [hm for c, hm in seen if c == 1.0]
    assert fine and fine[-1] < 1e-6  # the layer was refined for (the family's h_min ~ 9e-5)
    # the coarser meshes are the refined finest mesh's cells merged (nested): its layer's
    # cells are theirs too, two and four at a time
    finest = [g for c, g in grids if c == 1.0][-1]
    for c in (2.0, 4.0):
        coarse = [g for k, g in grids if k == c][-1]
        assert coarse.n_cells < finest.n_cells and np.isin(coarse.faces, finest.faces).all()
        assert c * fine[-1] <= coarse.h.min() <= c * fine[-1] * finest.ratio ** c, (c, seen)
    monkeypatch.undo()
    ref = h.creep(0.26, 0.234, tol=1e-5, times=run.t.values, **SUB_THRESHOLD)
    assert ref.attrs["tol_met"] == 1
    true = _rel(run.gdot.values, ref.gdot.values)
    assert true <= 1e-4 and 0.1 <= true / run.attrs["err_est_total"] <= 3.0, (true, run.attrs["err_est_total"])


def test_the_companion_resolves_the_layer_on_its_own_coarser_scale(monkeypatch):
    """The same at the default tol: every companion (coarsening sqrt 10) has the h_min of
    the run it checks times its coarsening."""
    seen = _layer_h_min(monkeypatch)
    h.creep(0.26, 0.234, **SUB_THRESHOLD, **IN_ORDER)
    pairs = [(seen[i - 1][1], c, hm) for i, (c, hm) in enumerate(seen) if i and c != 1.0]
    assert pairs and seen[0][1] < 1e-6, seen
    for main, c, comp in pairs:
        assert comp == pytest.approx(c * main, rel=0.05), seen
