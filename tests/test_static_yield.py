"""hlcreep.static_yield_stress: definitions and invariants on cheap searches (tol 2e-3).

The slow searches at tol 1e-4 and their convergence in rtol are in
benchmarks/static_yield.py; here every check is of the definition: the bracket
ends really arrest and fluidise at the search's own settings, the bracket is
consistent with every run made, the value is its midpoint, bad input is
refused naming the parameter.
"""

import numpy as np
import pytest

import hlcreep
from hlcreep.analysis import decode_flag, features
from hlcreep.static_yield import STATUS

TOL = 2e-3


@pytest.fixture(scope="module")
def search():
    return hlcreep.static_yield_stress(0.4, 0.26, tol=TOL)


def test_bracket_is_consistent_with_every_run(search):
    r = search
    assert decode_flag(r.status).item() == "ok"
    lo, hi, S = float(r.sigma_y_s_lo), float(r.sigma_y_s_hi), float(r.sigma_y_s)
    assert lo < hi and hi - lo <= TOL * (1 + 1e-12)
    assert S == pytest.approx(0.5 * (lo + hi), abs=1e-15)
    assert float(r.sigma_y_s_bracket) == pytest.approx(hi - lo)
    sy = hlcreep.yield_stress(0.4)
    assert float(r.sigma_y) == pytest.approx(sy, rel=1e-14)
    assert sy < lo and hi < 1.0  # sigma_y < sigma_y^S < sigma_c
    assert float(r.sigma_y_s_minus_sigma_y) == pytest.approx(S - sy)
    stage = decode_flag(r.run_stage).values
    out = decode_flag(r.run_outcome).values
    sig = r.run_sigma_ext.values
    for level, (a, b) in (("main", (lo, hi)),
                          ("companion", (float(r.sigma_y_s_companion_lo),
                                         float(r.sigma_y_s_companion_hi)))):
        sel = stage == level
        flows = sel & np.isin(out, ["fluidised", "fluidising"])
        stops = sel & (out == "arrested")
        # monotone in the stress: nothing arrested above a fluidised run, at one level
        assert sig[stops].max() < sig[flows].min()
        assert sig[stops].max() == a and sig[flows].min() == b
        assert np.all(np.isposinf(r.run_tau_f.values[stops]))
    assert int(r.n_runs) == r.sizes["run"] == len(sig)
    assert float(r.sigma_y_s_err_num) <= TOL
    # the estimate bounds the distance of the two levels
    d = abs(S - float(r.sigma_y_s_companion))
    assert 3 * float(r.sigma_y_s_err_num) >= d


def test_bracket_ends_arrest_and_fluidise_at_the_search_settings(search):
    r = search
    kw = dict(t_end=r.attrs["t_max"], rtol=r.attrs["rtol"], mesh_scale=r.attrs["mesh_scale"],
              estimate_error=False)
    lo = hlcreep.creep(0.4, 0.26, sigma_ext=float(r.sigma_y_s_lo), **kw)
    hi = hlcreep.creep(0.4, 0.26, sigma_ext=float(r.sigma_y_s_hi), **kw)
    assert decode_flag(features(lo).outcome).item() == "arrested"
    assert decode_flag(features(hi).outcome).item() == "fluidised"


def test_metadata(search):
    for name, v in search.variables.items():
        if name == "run":
            continue
        for a in ("units", "long_name", "description"):
            assert a in v.attrs, (name, a)
    for name in ("status", "run_stage", "run_outcome", "run_stop_reason"):
        v = search[name]
        assert v.dtype.kind == "i", name
        assert "flag_values" in v.attrs and "flag_meanings" in v.attrs
    assert search.status.attrs["flag_meanings"].split() == list(STATUS)
    for k in ("alpha", "s_d", "tol", "t_max", "rtol", "mesh_scale", "companion_rtol"):
        assert k in search.attrs


def test_tighter_tol_brackets_inside(search):
    """Halving tol at the same mesh gives a bracket that overlaps the first one."""
    r2 = hlcreep.static_yield_stress(0.4, 0.26, tol=TOL / 2,
                                     mesh_scale=search.attrs["mesh_scale"])
    assert float(r2.sigma_y_s_hi) - float(r2.sigma_y_s_lo) <= TOL / 2 * (1 + 1e-12)
    assert float(r2.sigma_y_s_lo) < float(search.sigma_y_s_hi)
    assert float(r2.sigma_y_s_hi) > float(search.sigma_y_s_lo)


def test_budget_exhausted_says_so():
    r = hlcreep.static_yield_stress(0.4, 0.26, tol=TOL, max_runs=5)
    assert decode_flag(r.status).item() == "max_runs"
    assert int(r.n_runs) <= 5


def test_non_bracketing_end_says_so_and_returns_what_it_measured():
    # a horizon far too short to decide runs near sigma_y^S: the lower end arrests (fast),
    # but everything between is undecided at t_max = 100
    r = hlcreep.static_yield_stress(0.4, 0.26, tol=TOL, t_max=100.0, max_runs=12)
    st = decode_flag(r.status).item()
    assert st in ("undecided_band", "max_runs")
    assert float(r.sigma_y_s_companion_hi) - float(r.sigma_y_s_companion_lo) > TOL
    assert (decode_flag(r.run_outcome).values == "undecided").any()


@pytest.mark.parametrize("kw, name", [
    (dict(alpha=0.5), "alpha"), (dict(alpha=0.7), "alpha"), (dict(alpha=-0.1), "alpha"),
    (dict(s_d=0.0), "s_d"), (dict(s_d=-0.2), "s_d"), (dict(s_d=np.nan), "s_d"),
    (dict(tol=0.0), "tol"), (dict(tol=-1e-4), "tol"), (dict(tol=1e-8), "tol"),
    (dict(t_max=10.0), "t_max"), (dict(t_max=0.0), "t_max"),
    (dict(rtol=1e-2, tol=1e-5), "rtol"), (dict(rtol=1.0), "rtol"),
    (dict(mesh_scale=3.0, tol=1e-5), "mesh_scale"),
    (dict(max_runs=2), "max_runs"),
])
def test_bad_input_names_the_parameter(kw, name):
    args = dict(alpha=0.4, s_d=0.26) | kw
    with pytest.raises(ValueError, match=name):
        hlcreep.static_yield_stress(args.pop("alpha"), args.pop("s_d"), **args)


def test_public_api():
    from hlcreep.static_yield import static_yield_stress

    assert hlcreep.static_yield_stress is static_yield_stress
