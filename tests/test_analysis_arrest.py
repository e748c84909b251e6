"""Arrest decided by the asymptotics of the run, and features() in any unit of time.

Synthetic tails with known answers (pure power laws: the remaining strain is
exact) and a few real runs: a sub-threshold run decided long before its Gamma
floor, a run that follows the critical trajectory for five decades and then
fluidises (the rule must not fire on it), and the same runs in other units.
"""

import numpy as np
import pytest
import xarray as xr

import hlcreep
from hlcreep.analysis import decode_flag, features
from hlcreep.analysis.creep_features import arrest_rule_mask


def grid(ppd, t0, t1):
    return 10.0 ** (np.arange(round(np.log10(t0) * ppd), round(np.log10(t1) * ppd) + 1) / ppd)


def tail_run(c, nu, t_end, *, gamma0=0.01, tau=1.0, rate_scale=1.0, **attrs):
    """gdot = c (t/tau)^-nu / tau beyond t = tau, Gamma = gdot (the late-time identity
    of a thin absorbing layer), gamma = gamma0 + the exact integral from tau."""
    u = grid(50, 1.0, t_end)
    g = c * u ** -nu
    gam = gamma0 + c * (1 - u ** (1 - nu)) / (nu - 1)
    ds = xr.Dataset({"gdot": ("t", g / tau * rate_scale), "Gamma": ("t", g / tau),
                     "gamma": ("t", gam * rate_scale),
                     "dlngdot_dlnt": ("t", np.full(u.size, -float(nu)))},
                    coords={"t": u * tau})
    ds.attrs.update(dict(stop_reason="t_end", tau=tau, G0=1.0 / rate_scale, sigma_c=1.0), **attrs)
    return ds


def test_power_law_tail_gives_the_exact_final_strain():
    c, nu, t_end = 1e-4, 2.0, 1e3
    f = features(tail_run(c, nu, t_end))
    assert decode_flag(f.outcome).item() == "arrested"
    assert decode_flag(f.arrest_rule).item() == "converging_tail"
    want = 0.01 + c / (nu - 1)  # gamma0 + int_1^inf c t^-nu dt
    assert float(f.gamma_inf) == pytest.approx(want, rel=1e-12)
    assert float(f.gamma_inf_err) == 0.0  # nu constant over the last decade
    assert float(f.nu_end) == pytest.approx(nu)
    assert np.isposinf(float(f.tau_f)) and float(f.gdot_inf) == 0.0
    # the rule fires at the first sample whose past decade lies inside the data (t = 10):
    # the remainder c / t = 1e-5 is below 1e-4 there already
    assert float(f.t_arrest_rule) == pytest.approx(10.0)


def test_large_remaining_strain_is_undecided():
    # t^-1.5 with c = 0.1: remainder at t = 1e3 is 0.1 * 2 / sqrt(1e3) = 6e-3 > 1e-4
    f = features(tail_run(0.1, 1.5, 1e3))
    assert decode_flag(f.outcome).item() == "undecided"
    assert np.isnan(float(f.t_arrest_rule)) and np.isnan(float(f.gamma_inf))
    # the same tail run long enough is decided where 0.2 / sqrt(t) < 1e-4: t > 4e6
    long = features(tail_run(0.1, 1.5, 1e7))
    assert decode_flag(long.outcome).item() == "arrested"
    assert 4e6 < float(long.t_arrest_rule) <= 4e6 * 10 ** (1 / 50)
    # a strain tolerance is a parameter
    loose = features(tail_run(0.1, 1.5, 1e3), strain_tol=1e-2)
    assert decode_flag(loose.outcome).item() == "arrested"


def test_nu_below_one_in_the_last_decade_or_rising_gamma_is_not_arrest():
    ds = tail_run(1e-4, 2.0, 1e3)
    m = ds.dlngdot_dlnt.values.copy()
    k = np.searchsorted(ds.t.values, 300.0)
    m[k] = -0.9  # one sample with nu < 1 inside the last decade
    f = features(ds.assign(dlngdot_dlnt=("t", m)))
    assert decode_flag(f.outcome).item() == "undecided"
    G = ds.Gamma.values.copy()
    G[k] = G[k - 1] * 1.001  # Gamma rises once inside the last decade
    f = features(ds.assign(Gamma=("t", G)))
    assert decode_flag(f.outcome).item() == "undecided"
    # the same perturbations more than a decade before the end do not matter
    ds2 = tail_run(1e-4, 2.0, 1e4)
    m2 = ds2.dlngdot_dlnt.values.copy()
    m2[np.searchsorted(ds2.t.values, 300.0)] = -0.9
    assert decode_flag(features(ds2.assign(dlngdot_dlnt=("t", m2))).outcome).item() == "arrested"


def test_gamma_floor_in_the_data():
    ds = tail_run(1e-4, 2.0, 1e5).assign(Gamma=lambda d: d.Gamma * 1e-6)  # 1e-15 at the end
    ds = ds.assign(dlngdot_dlnt=ds.dlngdot_dlnt * 0 - 0.5)  # nu < 1: only the floor decides
    f = features(ds)
    assert decode_flag(f.arrest_rule).item() == "gamma_floor"
    # where Gamma first falls below 1e-12 (1e-10 t^-2 < 1e-12 from t = 10)
    assert float(f.t_arrest_rule) == pytest.approx(10 ** (51 / 50), rel=1e-12)


def test_arrest_rule_in_any_unit_of_time_and_strain():
    base = features(tail_run(1e-4, 2.0, 1e3))
    for tau in (5.0, 1e-3, 1e3):
        for rate_scale in (1.0, 2.5):
            f = features(tail_run(1e-4, 2.0, 1e3, tau=tau, rate_scale=rate_scale))
            assert decode_flag(f.outcome).item() == "arrested"
            assert float(f.t_arrest_rule) / tau == pytest.approx(float(base.t_arrest_rule))
            assert float(f.gamma_inf) / rate_scale == pytest.approx(float(base.gamma_inf))


def test_mask_is_causal():
    """Each sample's verdict uses only the samples up to it: truncating changes nothing."""
    ds = tail_run(3e-3, 1.6, 1e6)
    args = (ds.t.values, ds.gdot.values, -ds.dlngdot_dlnt.values, ds.Gamma.values)
    floor, tail, rem = arrest_rule_mask(*args)
    k = ds.t.size // 2
    f2, t2, r2 = arrest_rule_mask(*(a[:k] for a in args))
    assert np.array_equal(tail[:k], t2) and np.array_equal(floor[:k], f2)
    assert np.allclose(rem[:k], r2)
    assert tail.any() and not tail[:10].any()


def test_bad_thresholds():
    ds = tail_run(1e-4, 2.0, 1e3)
    for kw in ({"t_min": 0.0}, {"mu_min_tau_m": -1.0}, {"strain_tol": 0.0},
               {"steady_hold": np.nan}):
        with pytest.raises(ValueError, match=next(iter(kw))):
            features(ds, **kw)


# ----------------------------------------------------------------------- real runs
@pytest.mark.slow
def test_subthreshold_run_decided_by_its_tail():
    """alpha 0.4, s_d 0.26, dsigma 0.18 (sigma_y^S - sigma_y = 0.1962): gdot ~ t^-2."""
    # strain_tol=0: the solver stops at its Gamma floor only, so the analysis decides
    long = hlcreep.creep(0.4, 0.26, dsigma=0.18, t_end=1e8, estimate_error=False,
                         rtol=1e-5, strain_tol=0.0)
    fl = features(long)
    assert long.attrs["stop_reason"] == "arrested"
    assert decode_flag(fl.arrest_rule).item() == "solver_gamma_floor"
    assert float(fl.nu_end) == pytest.approx(2.0, abs=0.05)
    # the converging tail decides three decades before the solver's Gamma floor
    assert float(fl.t_arrest_rule) < 1e-2 * long.attrs["t_stop"]
    short = hlcreep.creep(0.4, 0.26, dsigma=0.18, t_end=2e3, estimate_error=False, rtol=1e-5,
                          strain_tol=0.0)
    fs = features(short)
    assert short.attrs["stop_reason"] == "t_end"
    assert decode_flag(fs.outcome).item() == "arrested"
    assert decode_flag(fs.arrest_rule).item() == "converging_tail"
    assert np.isposinf(float(fs.tau_f))
    # its extrapolated final strain agrees with the strain of the run to the floor
    assert abs(float(fs.gamma_inf) - float(long.gamma[np.isfinite(long.gamma)][-1])) \
        <= float(fs.gamma_inf_err)
    # the solver's own arrest event applies the same rule while it runs
    event = hlcreep.creep(0.4, 0.26, dsigma=0.18, t_end=1e8, estimate_error=False, rtol=1e-5)
    fe = features(event)
    assert event.attrs["stop_reason"] == "arrested"
    assert event.attrs["t_stop"] < 1e-2 * long.attrs["t_stop"]
    assert decode_flag(fe.outcome).item() == "arrested"
    assert abs(float(fe.gamma_inf) - float(long.gamma[np.isfinite(long.gamma)][-1])) \
        <= 1e-4  # the strain still to come when it stopped was below strain_tol


@pytest.mark.slow
def test_critical_trajectory_is_not_called_arrested():
    """dsigma 0.19616 lies 1.6e-5 above sigma_y^S - sigma_y = 0.196144 (the direct search,
    docs/static_yield.md): the run decays with nu ~ 1.25 from t = 100 to 1.8e6 and then
    fluidises (tau_f = 1.1e7 at these numerics, measured). Neither the solver nor the
    rule may call it arrested."""
    # numerics that move sigma_y^S by less than 1.6e-5
    ds = hlcreep.creep(0.4, 0.26, dsigma=0.19616, t_end=1e8, estimate_error=False, rtol=1e-6,
                       mesh_scale=0.3)
    f = features(ds)
    assert decode_flag(f.outcome).item() == "fluidised"
    assert np.isnan(float(f.t_arrest_rule))
    assert 1e6 < float(f.tau_f) < 1e8
    nu = -ds.dlngdot_dlnt.sel(t=slice(100.0, 1e5)).values
    assert np.all((nu > 1.0) & (nu < 1.4))  # it really followed a converging-looking tail


def test_features_do_not_depend_on_the_unit_of_time():
    """tau_m/tau, tau_f/tau and mu of the same physical run for tau = 1, 5, 1e-3, 1e3
    (alpha 0.3, s_d 0.22, dsigma 0.23: tau_m = 11.5 tau, so mu is reported)."""
    ref = None
    for tau in (1.0, 5.0, 1e-3, 1e3):
        ds = hlcreep.creep(0.3, 0.22, dsigma=0.23, tau=tau, t_end=1e4 * tau)
        f = features(ds)
        got = np.array([float(f.tau_m) / tau, float(f.tau_f) / tau, float(f.mu),
                        float(f.tau_f_err_est) / tau])
        assert decode_flag(f.mu_reason).item() == "ok"
        assert decode_flag(f.outcome).item() == "fluidised"
        if ref is None:
            ref = got
            assert 10 < ref[0] < ref[1]
        else:
            np.testing.assert_allclose(got[:3], ref[:3], rtol=1e-9)
            # the estimate is a difference of two close tau_f: compare it on tau_f's scale
            assert abs(got[3] - ref[3]) <= 1e-9 * ref[1]


def test_a_sample_frozen_from_the_start_is_arrested():
    """s_d 0.02 puts no site beyond sigma_c in double precision: Gamma is exactly 0,
    never 'falling'. The run ran to t_end with gdot = 0 and features said no_data."""
    import hlcreep as h
    from hlcreep.analysis import decode_flag

    ds = h.creep(0.3457, 0.02036, dsigma=-0.008459, t_end=1e4)
    assert ds.attrs["stop_reason"] == "arrested" and ds.attrs["t_final"] < 10.0
    assert np.all(ds.gdot.values == 0.0) and np.all(ds.Gamma.values == 0.0)
    f = h.features(ds)
    assert decode_flag(f.outcome).item() == "arrested"
