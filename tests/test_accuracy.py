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
    """At the former default rtol = 1e-5 its gdot(t) was 14% off at the minimum."""
    run = h.creep(0.3, 0.22, dsigma=0.23, t_end=80.0, stop_on_steady=False)
    assert run.attrs["tol_met"] == 1 and run.attrs["tol_attempts"] >= 2
    assert run.attrs["err_est_total"] <= 1e-3
    assert run.attrs["n_cells"] > 3 * run.attrs["attempt_n_cells"][0]
    assert run.attrs["discarded_kernel_time"] > 0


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
    with pytest.warns(RuntimeWarning, match="tol = 0.0001 not met.*max_cells = 4000"):
        ds = h.creep(0.3, 0.22, dsigma=0.23, t_end=80.0, tol=1e-4, max_cells=4000)
    assert ds.attrs["tol_met"] == 0 and ds.attrs["tol_stopped_by"] == "max_cells"
    assert ds.attrs["err_est_total"] > 1e-4
    assert ds.attrs["n_cells"] <= 4000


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
