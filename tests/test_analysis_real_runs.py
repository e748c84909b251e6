"""hlcreep.analysis on real solver runs (a few seconds in all, after numba's cache is warm)."""

import numpy as np
import pytest
import xarray as xr

from hlcreep import protocols
from hlcreep.analysis import (
    decode_flag,
    features,
    first_activation_features,
    fit_beta,
    lambda_mapping,
    overshoot,
)

pytestmark = pytest.mark.slow

FLUID = dict(alpha=0.3, s_d=0.28, dsigma=0.2, t_end=1e4)


@pytest.fixture(scope="module")
def fluid():
    return protocols.creep(**FLUID)


def test_fluidised_run(fluid):
    f = features(fluid)
    assert fluid.attrs["stop_reason"] == "steady"
    assert decode_flag(f.outcome).item() == "fluidised"
    assert 1 < float(f.tau_m) < float(f.tau_f) < 100
    assert float(f.gdot_min) < float(f.gdot_f) < float(f.gdot_inf)
    assert abs(float(f.gdot_inf) / fluid.attrs["gdot_steady"] - 1) < 1e-2
    # tau_m ~ 2 < 10: a minimum but no decade of creep -> no mu, with the reason
    assert np.isnan(float(f.mu))
    assert decode_flag(f.mu_reason).item() == "creep_regime_shorter_than_one_decade"
    # the 7-point derivative of ln gdot agrees with the solver's exact slope
    g = features(fluid, use_exact_slope=False)
    assert float(g.tau_f) == pytest.approx(float(f.tau_f), rel=1e-4)


def test_tau_f_grid_refinement_real(fluid):
    fine = protocols.creep(**FLUID, per_decade=100)
    f1, f2 = features(fluid), features(fine)
    assert abs(float(f2.tau_f) / float(f1.tau_f) - 1) < 1e-4
    assert abs(float(f2.tau_m) / float(f1.tau_m) - 1) < 1e-4


def test_arrested_run():
    ds = protocols.creep(alpha=0.4, s_d=0.2, dsigma=0.05, t_end=1e5)
    f = features(ds)
    assert ds.attrs["stop_reason"] == "arrested"
    assert decode_flag(f.outcome).item() == "arrested"
    assert decode_flag(f.arrest_rule).item() == "solver_gamma_floor"
    assert np.isposinf(float(f.tau_f)) and float(f.gdot_inf) == 0.0
    # without the solver's verdict: Gamma below the floor and falling in the data
    ds = protocols.creep(alpha=0.4, s_d=0.2, dsigma=0.05, t_end=3e3, stop_on_arrest=False)
    assert ds.attrs["stop_reason"] == "t_end"
    f = features(ds)
    assert decode_flag(f.outcome).item() == "arrested" and np.isposinf(float(f.tau_f))
    assert decode_flag(f.arrest_rule).item() == "gamma_floor"
    # cut at t = 10: nu > 1 for less than a decade (nu(1) < 1): undecided, no tau_f
    no_verdict = ds.assign_attrs(stop_reason="t_end")
    early = features(no_verdict.sel(t=slice(None, 10.0)))
    assert decode_flag(early.outcome).item() == "undecided" and np.isnan(float(early.tau_f))
    # cut at t = 20 (Gamma still above the floor): the converging tail decides
    later = features(no_verdict.sel(t=slice(None, 20.0)))
    assert decode_flag(later.outcome).item() == "arrested"
    assert decode_flag(later.arrest_rule).item() == "converging_tail"
    assert float(later.gamma_inf) == pytest.approx(float(f.gamma_inf), abs=float(later.gamma_inf_err) + 1e-12)


def test_lambda_mapping_eq_s2(fluid):
    lm = lambda_mapping(fluid)
    assert lm["lambda"].dims == ("t",)
    s_d0 = float(lm.s_d_t[0])
    assert s_d0 == pytest.approx(FLUID["s_d"], rel=1e-2)
    lam = lm["lambda"].values
    assert np.all((lam > 0) & (lam <= 1))
    # the residual is the solver's global error, 10-50 rtol, and it falls with rtol
    # (measured 2.2e-4, 3.6e-5, 4.1e-6, 1.3e-6 for rtol 1e-5..1e-8, the mesh following
    # rtol; 1.0e-4 for the default tol = 1e-3, whose rtol is 3e-5)
    r5 = float(lm.S2_max_rel_residual)
    r7 = float(lambda_mapping(protocols.creep(**FLUID, rtol=1e-7)).S2_max_rel_residual)
    assert r5 < 50 * fluid.attrs["rtol"]
    assert r7 < 50 * 1e-7 and r7 < r5 / 10
    # and it stays below the solver's own estimate of its error for the same run
    if "err_est_gdot" in fluid.attrs:
        assert r5 < fluid.attrs["err_est_gdot"]


def test_first_activation_real():
    fa = protocols.first_activation(**FLUID)
    r = first_activation_features(fa)
    assert decode_flag(r.track_flag).item() == "ok"
    assert float(r.tau_m) < float(r.t_track)
    assert 0 < float(r.activated_at_tau_m) < float(r.activated_at_tau_f) < float(r.activated_final)


def test_startup_overshoot_real():
    s = protocols.startup(alpha=0.2, s_d=0.26, gdot=1e-2)
    o = overshoot(s)
    assert decode_flag(o.overshoot_reason).item() == "ok"
    assert float(o.sigma_o) > float(s.sigma[-1])
    fine = overshoot(protocols.startup(alpha=0.2, s_d=0.26, gdot=1e-2, n_out=2000))
    assert float(fine.sigma_o) == pytest.approx(float(o.sigma_o), rel=1e-8)
    assert float(fine.gamma_o) == pytest.approx(float(o.gamma_o), rel=1e-5)


def test_real_cube_with_padding_and_beta():
    from hlcreep.analysis.creep_features import STEP_ESTIMATED, STEP_LOCATED

    runs = []
    for d in (0.16, 0.2, 0.24, 0.28):
        ds = protocols.creep(alpha=0.3, s_d=0.28, dsigma=d, t_end=1e4)
        # per-run values as variables (a concatenation keeps only the first run's attrs)
        steps = {k: ds.attrs[k] for k in [f"{n}_steps" for n in STEP_LOCATED]
                 + [f"{n}_steps_companion" for n in STEP_ESTIMATED]}
        ds = ds[["gdot", "dlngdot_dlnt", "gamma"]].assign(
            stop_reason=ds.attrs["stop_reason"], gdot_steady=ds.attrs["gdot_steady"], **steps)
        runs.append(ds.expand_dims(dsigma=[d]))
    cube = xr.concat(runs, dim="dsigma", join="outer")  # pads the early-stopped tails
    assert cube.gdot.isnull().any()
    f = features(cube)
    for i, ds in enumerate(runs):
        one = features(ds.isel(dsigma=0))
        assert float(f.tau_f[i]) == pytest.approx(float(one.tau_f), rel=1e-12)
    assert (decode_flag(f.outcome) == "fluidised").all()
    b = fit_beta(f.tau_f)
    assert decode_flag(b.beta_reason).item() == "ok"
    assert float(b.beta) > 0 and float(b.beta_eff) >= float(b.beta) * 0.5


def test_no_tau_f_when_gdot_only_relaxes_onto_its_plateau():
    """Stress-test reproducer: at alpha=0.445, s_d=0.484 the initial state flows faster
    than the steady state, gdot falls monotonically from 0.035 to gdot_steady = 2.06e-3
    and never rises; tau_f was taken from the slope's round-off maximum (1.1e-7) on the
    plateau (tau_f = 1222).  The same run at negative stress (dsigma = -0.2349,
    sigma_ext = -0.1347: |sigma_ext| > sigma_y, mirror flow) has gdot < 0: no tau_f either."""
    ds = protocols.creep(0.445, 0.484, sigma_ext=0.1346615497, t_end=1e4, estimate_error=False)
    f = features(ds)
    assert decode_flag(f.outcome).item() == "fluidised"
    assert np.isnan(float(f.tau_f)) and np.isnan(float(f.tau_m))
    assert decode_flag(f.tau_f_flag).item() == "no_rising_inflection"
    neg = protocols.creep(0.445, 0.484, dsigma=-0.2349, t_end=1e4, estimate_error=False)
    assert neg.attrs["sigma_ext"] < -neg.attrs["sigma_y"] < 0
    assert np.isnan(float(features(neg).tau_f))
