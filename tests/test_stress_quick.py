"""Quick seeded subset of the stability stress test (benchmarks/stress.py).

Every run must be classified: ok (all invariants and the true-error check pass),
or a failure whose message names its cause; never an unclear exception, never
unbounded.  Known solver weaknesses are strict xfails with minimal reproducers,
so that fixing them shows up as XPASS (and the marker must then go).
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "benchmarks"))
import stress as S  # noqa: E402

SEED = 2018


@pytest.fixture(scope="module")
def quick_records():
    pts = S.creep_points(6, SEED) + S.startup_points(2, SEED) + [
        dict(protocol="creep", alpha=0.3, s_d=3e-3, dsigma=0.2, kind="edge: tiny s_d"),
        dict(protocol="creep", alpha=0.499, s_d=0.3, dsigma=0.2, kind="edge: alpha near 1/2"),
        dict(protocol="startup", alpha=0.2, s_d=0.26, gdot=10.0, kind="edge: start-up gdot range"),
        dict(protocol="startup", alpha=0.45, s_d=0.5, gdot=0.1, kind="start-up control"),
    ]
    return S.run_all(pts, log=None)


def test_every_run_is_classified_and_bounded(quick_records):
    known = {"ok", "slow"} | {"failed: " + c for c, _ in S.CAUSES} | {"failed: invalid input"}
    for r in quick_records:
        assert r["outcome"] != "unclear failure", r
        assert r["outcome"] in known or r["outcome"].startswith(("silent: ", "flagged: ")), r
        assert r["wall"] < S.SLOW_S, r
        if r["outcome"].startswith("failed"):
            assert r["detail"], r  # the message names the cause
        if r["outcome"] == "ok":
            assert r["mass_err"] <= S.MASS_TOL and r["p_min"] >= S.PMIN_TOL
            assert r["n_steps"] < S.MAX_STEPS


def test_quick_subset_has_ok_runs_in_both_protocols(quick_records):
    for proto in ("creep", "startup"):
        assert any(r["outcome"] == "ok" for r in quick_records if r["protocol"] == proto)


def test_invariants_are_checked_not_assumed():
    """The checker flags a corrupted result (guards against a harness that passes everything)."""
    import hlcreep

    p = dict(protocol="creep", alpha=0.3, s_d=0.28, dsigma=0.2)
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=10.0)
    assert S.check_run(ds, p, 1e-5)[0] == []
    bad = ds.copy(deep=True)
    bad["mass"][3] += 1e-6
    bad["p_min"][5] = -1e-6
    bad["gdot"][7] = np.nan
    names = {k for k, _ in S.check_run(bad, p, 1e-5)[0]}
    assert {"mass not conserved", "negative P", "NaN/inf in output"} <= names


def test_fast_creep_from_narrow_start_runs():
    # failed at t = 0 with "time step underflow" until the initial step got a floor
    r = S.run_point(dict(protocol="creep", alpha=0.3, s_d=0.045, dsigma=1.4, kind="repro"),
                    1e-5, accuracy=False)
    assert r["outcome"] == "ok", r


def test_startup_keeps_P_nonnegative():
    # was a strict xfail: p_min = -0.65 (central faces), -0.55 (upwind switch of main 8b5f1be);
    # the limited start-up faces keep P >= 0 (and cut the steps from 15668 to ~1800)
    r = S.run_point(dict(protocol="startup", alpha=0.1822, s_d=0.03112, gdot=1.077e-5, kind="repro"),
                    1e-5, accuracy=False)
    assert r["outcome"] == "ok", r


def test_paper_guard_triggers_exactly_at_the_limit():
    rows = S.paper_guard_check(log=lambda *a: None)
    assert all(g["ok"] for g in rows), rows


@pytest.mark.parametrize("p", [
    # tau_f "error" 7.3e-3 came from a noise minimum/maximum of gdot on the steady plateau
    dict(protocol="creep", alpha=0.4363, s_d=0.3464, dsigma=0.4058, kind="random"),
    # sigma_ext = -0.135 (|sigma_ext| > sigma_y: backward flow, gdot < 0): no tau_f at all
    dict(protocol="creep", alpha=0.445, s_d=0.484, dsigma=-0.2349, kind="random"),
])
def test_former_silent_failures_are_not_silent(p):
    """The two silent failures of the full stress run (seed 2018, creep points 61 and 291):
    the benchmark extractor took tau_m/tau_f from round-off wiggles on the plateau."""
    import hlcreep

    r = S.run_point(p, 1e-5)
    assert not r["outcome"].startswith("silent"), r
    ds = S._call(p, 1e-5)
    ref = S._call(p, 1e-7)
    _, e_feat, _ = S.true_error(ds, ref, p)
    if p["dsigma"] < 0:
        assert np.isnan(e_feat) and np.isnan(float(hlcreep.features(ds).tau_f))
    else:
        assert e_feat <= 3.0 * S.own_estimate(ds, p), (e_feat, S.own_estimate(ds, p))
