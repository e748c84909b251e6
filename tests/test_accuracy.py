"""tol: the relative accuracy of a run's outputs, met and checked against references
much tighter than the run."""

import json
import warnings

import numpy as np
import pytest

import hlcreep as h


def _rel(y, ref):
    return float(np.nanmax(np.abs(y - ref) / np.maximum(np.abs(ref), 1e-6 * np.nanmax(np.abs(ref)))))


@pytest.mark.parametrize("tol", [1e-2, 1e-3])
def test_creep_at_tol_is_within_tol_and_its_estimate_is_honest(tol):
    kw = dict(dsigma=0.2, t_end=25.0, stop_on_steady=False)
    run = h.creep(0.3, 0.28, tol=tol, **kw)
    ref = h.creep(0.3, 0.28, tol=1e-5, times=run.t.values, estimate_error=False, **kw)
    assert run.attrs["tol"] == tol and run.attrs["tol_met"] == 1
    est = run.attrs["err_est_total"]
    assert est <= tol
    true = max(_rel(run.gdot.values, ref.gdot.values), _rel(run.gamma.values[1:], ref.gamma.values[1:]))
    assert true <= tol, (true, est)
    assert 0.1 <= true / est <= 3.0, (true, est)
    f, fr = h.features(run), h.features(ref)
    for name in ("tau_m", "tau_f", "gdot_min"):
        assert abs(float(f[name]) / float(fr[name]) - 1) <= tol, name


def test_startup_at_the_default_tol():
    run = h.startup(0.2, 0.26, 1e-2, strain_end=1.5)
    ref = h.startup(0.2, 0.26, 1e-2, strain_end=1.5, tol=1e-5, times=run.t.values,
                    estimate_error=False)
    assert run.attrs["tol"] == 1e-3 and run.attrs["tol_met"] == 1
    true = _rel(run.sigma.values, ref.sigma.values)
    assert true <= 1e-3
    assert 0.1 <= true / run.attrs["err_est_total"] <= 3.0
    o, orf = h.overshoot(run), h.overshoot(ref)
    assert abs(float(o.sigma_o) / float(orf.sigma_o) - 1) <= 1e-3


def test_a_long_creep_regime_is_refined_until_its_estimate_meets_tol():
    """At the former default rtol = 1e-5 its gdot(t) was 14% off at the minimum; the
    first attempt of tol (the mesh that meets it in a short creep) is not enough."""
    kw = dict(dsigma=0.23, t_end=80.0, stop_on_steady=False)
    run = h.creep(0.3, 0.22, **kw)
    assert run.attrs["tol_met"] == 1 and run.attrs["tol_attempts"] >= 2
    assert run.attrs["err_est_total"] <= 1e-3
    assert run.attrs["n_cells"] > run.attrs["attempt_n_cells"][0]
    assert run.attrs["discarded_kernel_time"] > 0
    ref = h.creep(0.3, 0.22, tol=1e-4, times=run.t.values, estimate_error=False, **kw)
    true = _rel(run.gdot.values, ref.gdot.values)
    assert true <= 1e-3 and 0.1 <= true / run.attrs["err_est_total"] <= 3.0, true


def test_a_failed_time_only_check_leaves_the_refinement_to_the_step_tolerance(monkeypatch):
    """The refinement's check at 10 x rtol on the same mesh may fail its own checks; the
    refinement then goes on without the split of the error, putting all of it on rtol
    (it was an unbound name).  Here the mesh error dominates, so that does not meet tol:
    flagged, with a warning, never a crash or a silent miss."""
    from hlcreep import accuracy, runner

    call = runner._Solve.__call__

    def failing(self, rtol, coarsen=1.0, snapshots=True, **kw):
        if coarsen == 1.0 and not snapshots:  # the time-only check, not the companion
            raise RuntimeError("the time-only check failed its own checks")
        return call(self, rtol, coarsen=coarsen, snapshots=snapshots, **kw)

    monkeypatch.setattr(runner._Solve, "__call__", failing)
    first_rtol = accuracy.first_guess(1e-3)[0]
    with pytest.warns(RuntimeWarning, match="tol = 0.001 not met"):
        run = h.creep(0.3, 0.22, dsigma=0.23, t_end=80.0, stop_on_steady=False)
    assert run.attrs["tol_attempts"] >= 2 and run.attrs["tol_met"] == 0
    assert run.attrs["err_est_total"] > 1e-3 / 1.5
    assert run.attrs["rtol"] < first_rtol


def test_a_stage_after_an_event_is_estimated_on_the_program_as_it_ran():
    """Creep until steady flow, then unloading to zero. The companion runs the steady
    stage for the main run's duration (runner.pinned_ends): detecting the event
    itself it stopped ~2 tau apart, and the strain gathered meanwhile made an
    'error' of 2.1e-2 that tol refined for 100 s toward 200,000 cells (measured)."""
    from hlcreep.runner import pinned_ends

    prog = [h.Stress(0.42, 1e3, until="steady"), h.Stress(0.0, 100.0)]
    run = h.run(0.3, h.Gaussian(0.28), prog)
    assert json.loads(run.attrs["stage_ends"])[0] == "steady"
    assert run.attrs["tol_met"] == 1 and run.attrs["tol_attempts"] <= 3
    assert run.attrs["err_est_gamma"] <= 1e-3
    # the reference runs the same program as it ran: the steady stage for its duration
    d = float(run.attrs["stage_end_times"][0])
    ref = h.run(0.3, h.Gaussian(0.28), [h.Stress(0.42, d), h.Stress(0.0, 100.0)], tol=1e-5)
    assert ref.attrs["tol_met"] == 1
    r = ref.sel(t=run.t.values, method="nearest", tolerance=1e-9 * float(run.t.max()))
    assert _rel(run.gamma.values[1:], r.gamma.values[1:]) <= 1e-3
    on = run.stage.values == 1
    recovered = run.gamma.values[on][0] - run.gamma.values[on][-1]
    recovered_ref = r.gamma.values[on][0] - r.gamma.values[on][-1]
    assert abs(recovered / recovered_ref - 1.0) <= 1e-3
    # only stages before the last are pinned, and only those an event ended
    class Raw:
        stages = [dict(t_start=0.0, t_end=5.0, end="steady"), dict(t_start=5.0, t_end=7.0, end="t_end"),
                  dict(t_start=7.0, t_end=9.5, end="arrested"), dict(t_start=9.5, t_end=20.0, end="steady")]
    assert pinned_ends(Raw) == {0: 5.0, 2: 2.5}


@pytest.mark.parametrize("kwargs, match", [
    (dict(tol=1e-3, rtol=1e-5), "give tol or the expert settings"),
    (dict(tol=1e-3, mesh_scale=0.5), "give tol or the expert settings"),
    (dict(tol=1e-3, h_in=0.01), "give tol or the expert settings"),
    (dict(tol=0.5), r"tol must be in \[1e-08, 0.1\]"),
    (dict(tol=0.0), "tol must be > 0"),
    (dict(tol="1e-3"), "tol must be a real number"),
])
def test_contradicting_or_bad_tolerances_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        h.creep(0.3, 0.28, dsigma=0.2, t_end=1.0, **kwargs)


def test_a_tol_beyond_the_budget_is_flagged_not_silent():
    """Near sigma_y^S the default tol needs an extrapolated refinement whose finest mesh
    has ~2,000 cells (on nested meshes; ~3,800 on the mesh policy's own coarser meshes, a
    single run ~25,000; measured), after a single run of 1,444 cells."""
    with pytest.warns(RuntimeWarning, match="tol = 0.001 not met.*max_cells = 1500"):
        ds = h.creep(0.4, 0.26, dsigma=0.2, t_end=800.0, stop_on_steady=False, max_cells=1500)
    assert ds.attrs["tol_met"] == 0 and ds.attrs["tol_stopped_by"] == "max_cells"
    assert ds.attrs["err_est_total"] > 1e-3 / 1.5
    assert ds.attrs["n_cells"] <= 1500


@pytest.mark.parametrize("tol", [1e-3, 1e-5])
def test_a_full_step_trace_leaves_the_observables_unchecked_and_flagged(monkeypatch, tol):
    """Without the step trace tau_f is read off the output times (8e-4 off near
    sigma_y^S at tol 1e-6 when the trace filled up, measured): never claimed met."""
    from hlcreep import solver

    monkeypatch.setattr(solver, "TRACE_CAP", 40)
    with pytest.warns(RuntimeWarning, match="step trace reached 40 steps"):
        ds = h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, tol=tol)
    assert ds.attrs["tol_met"] == 0 and ds.attrs["tol_stopped_by"] == "max_trace"
    assert ds.attrs["tol_attempts"] == 1
    assert ds.attrs["err_est_observables"] == np.inf == ds.attrs["err_est_total"]
    assert "tau_f_steps" not in ds.attrs


def test_tol_is_recorded_when_the_estimate_is_off():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ds = h.creep(0.3, 0.28, dsigma=0.2, t_end=10.0, estimate_error=False)
    assert ds.attrs["tol"] == 1e-3 and ds.attrs["tol_met"] == -1


def test_every_observable_carries_an_estimate_and_the_fits_split_their_error_bars():
    run = h.creep(0.3, 0.22, dsigma=0.23, t_end=200.0)
    f = h.features(run)
    for name in ("tau_m", "tau_f", "gdot_min", "gdot_inf", "mu", "gamma_f"):
        est = float(f[f"{name}_err_est"])
        assert np.isfinite(est) and 0 <= est <= 1e-3 * abs(float(f[name])), name
    su = h.startup(0.2, 0.26, 1e-2, strain_end=1.5)
    o = h.overshoot(su)
    assert 0 < float(o.sigma_o_err_est) <= 1e-3 * float(o.sigma_o)
    assert np.isfinite(float(o.gamma_o_err_est))
    # a fit over estimated inputs: the numerical part beside the statistical one
    import xarray as xr

    ds_ = np.array([0.2, 0.24, 0.28, 0.32, 0.36])
    tau = xr.DataArray(8.0 * ds_ ** -1.5, dims="dsigma", coords={"dsigma": ds_}, name="tau_f")
    fit = h.fit_beta(tau, tau_f_err=0.01 * tau)
    assert fit.beta_err_num.attrs["error_kind"].startswith("numerical")
    assert fit.beta_err.attrs["error_kind"].startswith("statistical")
    assert float(fit.beta_err_num) < 1e-6  # a uniform relative shift leaves the exponent
    fit2 = h.fit_beta(tau, tau_f_err=0.01 * tau * ds_ / ds_.mean())
    assert float(fit2.beta_err_num) > 1e-3  # a shift that varies with dsigma does not


def _without_steps(ds):
    """The run as the samples alone show it."""
    from hlcreep.analysis.creep_features import STEP_LOCATED

    out = ds.copy()
    drop = {f"{n}_steps{c}" for n in STEP_LOCATED for c in ("", "_companion")}
    out.attrs = {k: v for k, v in ds.attrs.items() if k not in drop}
    return out


def test_tau_f_and_tau_m_do_not_depend_on_the_output_grid():
    """They are located on the solver's own steps: near sigma_y^S the slope peak is a
    few output samples wide (tau_f 382.2 at 50 per decade, 390.74 at 1000)."""
    kw = dict(dsigma=0.2, t_end=25.0, stop_on_steady=False, rtol=1e-5, mesh_scale=0.5)
    coarse = h.creep(0.3, 0.28, per_decade=8, **kw)
    dense = h.creep(0.3, 0.28, per_decade=1000, **kw)
    fc, fd = h.features(coarse), h.features(dense)
    for name in ("tau_m", "tau_f", "gdot_min", "slope_f"):
        # the same solution (dense output does not move the steps): the same values
        assert float(fc[name]) == pytest.approx(float(fd[name]), rel=1e-12), name
    # ... and right to within their estimate, against a much tighter run
    ref = h.creep(0.3, 0.28, tol=1e-6, estimate_error=False,
                  **{k: v for k, v in kw.items() if k not in ("rtol", "mesh_scale")})
    for name in ("tau_m", "tau_f"):
        true = abs(float(fc[name]) - ref.attrs[f"{name}_steps"])
        assert true <= 3.0 * float(fc[f"{name}_err_est"]), name
    # while the coarse samples alone are off by far more (so the test can fail)
    crude = h.features(_without_steps(coarse))
    assert abs(float(crude.tau_f) - ref.attrs["tau_f_steps"]) > 3 * float(fc.tau_f_err_est)
    assert "step trace" in fc.attrs["extrema_source"]


def test_step_located_observables_are_described_and_have_a_companion():
    run = h.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, stop_on_steady=False)
    from hlcreep.analysis.creep_features import STEP_ESTIMATED, STEP_LOCATED
    from hlcreep.results import describe

    names = [f"{k}_steps" for k in STEP_LOCATED] + [f"{k}_steps_companion" for k in STEP_ESTIMATED]
    for name in names:
        assert np.isfinite(run.attrs[name]), name
        assert all(describe(name)), name  # units and long name for the cubes
    assert "step trace" in run.attrs["steps_description"]
    f = h.features(run)
    est = float(f.tau_f_err_est)
    assert est == pytest.approx(abs(run.attrs["tau_f_steps"] - run.attrs["tau_f_steps_companion"]) / 4)
    assert 0 < run.attrs["err_est_observables"] <= run.attrs["err_est_total"]


def test_a_shallow_minimum_is_refined_for_its_position():
    """tau_m of a shallow minimum is set by the time error (1.3e-3 off on any mesh at
    rtol 1e-4, measured): the observables' estimate joins the series' in tol's control."""
    kw = dict(dsigma=0.4, t_end=20.0, stop_on_steady=False)
    run = h.creep(0.2, 0.22, **kw)
    ref = h.creep(0.2, 0.22, tol=1e-5, estimate_error=False, **kw)
    assert run.attrs["tol_met"] == 1
    for name in ("tau_m", "tau_f"):
        true = abs(run.attrs[f"{name}_steps"] / ref.attrs[f"{name}_steps"] - 1)
        assert true <= 1e-3, (name, true)
    # the same run at the former split (rtol = tol / 10, no observable control) misses
    loose = h.creep(0.2, 0.22, rtol=1e-4, mesh_scale=0.45, **kw)
    assert abs(loose.attrs["tau_m_steps"] / ref.attrs["tau_m_steps"] - 1) > 1e-3
