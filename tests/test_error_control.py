"""The tolerance controls the error of tau_f.

* Tightening rtol shrinks the tau_f error against a converged solution at
  roughly the scheme's order: the default mesh scales its widths with
  sqrt(rtol) and the scheme is second order in h and in t, so the error should
  fall about tenfold per decade of rtol.
* At the default tolerance tau_f is within 1e-3 (relative) of a converged
  solution at three or more (alpha, s_d, dsigma) points with a creep regime
  (a minimum of gdot at tau_m > 1 before fluidisation).

The converged solution is the Richardson extrapolation (order 2) of two mesh
levels at rtol = 1e-9 (benchmarks/reference.py levels 0 and 1); tau_f and
tau_m are extracted as in the benchmarks (exact log-slope, parabola refinement).
Points with a long creep regime (tau_m >= 10) currently miss the 1e-3 target
at the default tolerance (measured 1.3e-3 .. 9.4e-3): they are strict xfails
so that a fix of the default mesh shows up as XPASS.
"""

import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "benchmarks"))
from _common import features, run_case  # noqa: E402
import reference as R  # noqa: E402


def converged_tau_f(case):
    q = [features(run_case(case, rtol=1e-9, **R.mesh_level(k))) for k in (0, 1)]
    out = {}
    for key in ("tau_f", "tau_m"):
        out[key] = q[1][key] + (q[1][key] - q[0][key]) / 3.0
    return out


def creep_case(alpha, s_d, dsigma, t_end):
    return dict(protocol="creep", alpha=alpha, s_d=s_d, dsigma=dsigma, t_end=t_end)


CASE_A = creep_case(0.3, 0.28, 0.20, 25.0)


def test_tau_f_error_falls_with_rtol_at_the_schemes_order():
    import hlcreep

    ref = converged_tau_f(CASE_A)["tau_f"]
    rtols = (1e-5, 1e-6, 1e-7)
    runs = [run_case(CASE_A, rtol=r) for r in rtols]
    err = [abs(features(ds)["tau_f"] / ref - 1.0) for ds in runs]
    # measured: 1.3e-3, 1.4e-4, 1.4e-5 (order ~1 in rtol, i.e. 2 in h)
    for e0, e1 in zip(err, err[1:]):
        order = np.log10(e0 / e1)
        assert 0.6 < order < 1.6, (err, order)
    # and each run says so itself (measured true / estimated: 1.4, 0.51, 0.44)
    for e, ds in zip(err, runs):
        est = float(hlcreep.features(ds).tau_f_err_est) / ref
        assert 0.1 <= e / est <= 3.0, (e, est)


POINTS = [
    pytest.param(0.30, 0.28, 0.20, 25.0, id="a=0.3,sd=0.28,ds=0.20"),
    pytest.param(0.30, 0.30, 0.18, 40.0, id="a=0.3,sd=0.30,ds=0.18"),
    pytest.param(0.30, 0.26, 0.22, 40.0, id="a=0.3,sd=0.26,ds=0.22"),
    # long creep regimes: at the former default rtol = 1e-5 their tau_f was 1e-3 to 1e-2
    # off; the default tol = 1e-3 refines until its estimate meets it
    pytest.param(0.20, 0.26, 0.14, 60.0, id="a=0.2,sd=0.26,ds=0.14 (tau_m=6.8)"),
    pytest.param(0.30, 0.22, 0.23, 80.0, id="a=0.3,sd=0.22,ds=0.23 (tau_m=11.6)"),
]


@pytest.mark.parametrize("alpha,s_d,dsigma,t_end", POINTS)
def test_default_tolerance_tau_f_and_tau_m_within_1e_3(alpha, s_d, dsigma, t_end):
    case = creep_case(alpha, s_d, dsigma, t_end)
    ref = converged_tau_f(case)
    f = features(run_case(case))
    assert np.isfinite(ref["tau_m"]) and ref["tau_m"] > 1.0  # a creep regime
    assert abs(f["tau_f"] / ref["tau_f"] - 1.0) < 1e-3, (f["tau_f"], ref["tau_f"])
    assert abs(f["tau_m"] / ref["tau_m"] - 1.0) < 1e-3, (f["tau_m"], ref["tau_m"])


def test_mesh_scale_sets_the_mesh_apart_from_the_time_tolerance():
    """``mesh_scale`` refines the mesh at a fixed rtol: more cells, same step
    control, a smaller tau_f error (at rtol 1e-6 the mesh error dominates: 5e-4
    at mesh_scale 1), and the companion estimate follows the main run's mesh."""
    import hlcreep

    kw = dict(dsigma=0.2, t_end=25.0, stop_on_steady=False, rtol=1e-6)
    coarse = hlcreep.creep(0.3, 0.28, mesh_scale=1.0, **kw)
    fine = hlcreep.creep(0.3, 0.28, mesh_scale=0.3, **kw)
    ref = hlcreep.creep(0.3, 0.28, mesh_scale=0.1, **dict(kw, rtol=1e-8), estimate_error=False)
    assert fine.attrs["n_cells"] > 2 * coarse.attrs["n_cells"]
    assert fine.attrs["mesh_scale"] == 0.3 and coarse.attrs["mesh_scale"] == 1.0
    assert fine.attrs["companion_n_cells"] > coarse.attrs["companion_n_cells"]
    tf = {k: hlcreep.features(d)["tau_f"] for k, d in
          dict(coarse=coarse, fine=fine, ref=ref).items()}
    err = {k: abs(tf[k] / tf["ref"] - 1) for k in ("coarse", "fine")}
    assert err["fine"] < 0.3 * err["coarse"], err


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), 100.0])
def test_mesh_scale_rejects_bad_values(bad):
    import hlcreep

    with pytest.raises(ValueError, match="mesh_scale"):
        hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=1.0, mesh_scale=bad)


def test_mesh_scale_is_refused_by_the_paper_scheme():
    import hlcreep

    with pytest.raises(ValueError, match="mesh_scale"):
        hlcreep.startup(0.3, 0.28, 1e-2, strain_end=0.1, scheme="paper", mesh_scale=1.0)
