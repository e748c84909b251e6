"""Rodas4, the time integrator of tight tolerances (hlcreep.kernels.rodas): its order with
constant steps on the full nonlinear system (the rate closure's rank-2 Jacobian, an
explicitly time-dependent forcing, the dense output, the strain), its invariants, and its
adaptive error against rtol."""

import numpy as np
import pytest

import hlcreep
from hlcreep import solver
from hlcreep.initial import Gaussian
from hlcreep.solver import KernelStage, StageOutputs

SIG = hlcreep.yield_stress(0.3) + 0.2


def _creep_grid():
    return solver.default_grid(0.3, 1e-5, s_d=0.28, center=0.42, g_max=0.2)


def _run(stage, times, dt, method="rodas4", rtol=1.0, grid=None):
    grid = _creep_grid() if grid is None else grid
    P0 = Gaussian(0.28, SIG).cell_averages(grid)
    outputs = [StageOutputs(times, np.zeros(len(times), bool))]
    return solver.integrate(P0, grid, 0.3, [stage], outputs, rtol=rtol, fixed_dt=dt, method=method)


def _orders(values_at, dts, ref_dt):
    ref = values_at(ref_dt)
    errs = np.array([np.max(np.abs(values_at(dt) - ref) / np.abs(ref)) for dt in dts])
    return errs, np.log2(errs[:-1] / errs[1:])


@pytest.mark.parametrize("name, stage", [
    ("creep", KernelStage("stress", SIG, 4.0)),
    # sigma(t) = SIG + 0.05 sin(1.3 t): the closure's g_e = sigma' and T = dg_e/dt Adv P
    ("oscillating stress", KernelStage("stress", SIG, 4.0, amplitude=0.05, omega=1.3)),
])
def test_rodas4_is_of_order_above_three_at_the_steps_and_in_between(name, stage):
    """gdot and gamma at a step end (t = 4) and at t = 2.3, inside a step for every dt
    (the continuous extension), against dt = 0.4 / 32.  Measured: orders 3.28-3.41 for
    creep at the step ends and 3.33-3.60 in between, 3.9-4.6 and 3.5-5.5 under the
    oscillating stress.  Creep falls short of 4 (Rodas4P, built against the order reduction
    of parabolic problems, gave the same 3.4 here with 2-3x larger errors), far above
    Rosenbrock23's 2: a wrong coefficient or Jacobian drops it to 2 or below."""
    from hlcreep.kernels import program as kp

    cols = [kp.DIAG_FIELDS.index("gdot"), kp.DIAG_FIELDS.index("gamma")]
    for t in (4.0, 2.3):
        errs, orders = _orders(lambda dt: _run(stage, [t], dt).diag[0, cols], (0.4, 0.2, 0.1),
                               0.4 / 32)
        assert np.all(orders >= 3.1), (name, t, errs, orders)


def test_rodas4_is_fourth_order_under_an_oscillating_imposed_rate():
    """Rate control with central faces (limiter "none": Rodas4 needs the exact Jacobian)
    and the explicit time dependence of the rate: sigma(t) at a step end (measured: orders
    4.0-4.4 over dt 0.4 .. 0.05)."""
    from hlcreep.kernels import program as kp

    stage = KernelStage("rate", 0.05, 4.0, amplitude=0.04, omega=1.1, limiter="none")
    col = kp.DIAG_FIELDS.index("sigma")
    errs, orders = _orders(lambda dt: _run(stage, [4.0], dt).diag[0, [col]], (0.4, 0.2, 0.1),
                           0.4 / 32)
    assert np.all(orders >= 3.1), (errs, orders)


def test_limited_faces_keep_rosenbrock23():
    """A stage with limited faces takes Rosenbrock23 whatever the method asked: the same
    result bit for bit."""
    stage = KernelStage("rate", 0.05, 2.0, limiter="vanleer", pos_tol=1e-9)
    a = _run(stage, [1.0, 2.0], 0.0, method="rodas4", rtol=1e-6)
    b = _run(stage, [1.0, 2.0], 0.0, method="ros23", rtol=1e-6)
    assert a.n_steps == b.n_steps and np.array_equal(a.diag, b.diag, equal_nan=True)


def test_rodas4_keeps_the_invariants_to_round_off():
    raw = _run(KernelStage("stress", SIG, 25.0), [1.0, 25.0], 0.0, rtol=1e-6)
    assert raw.mass_drift < 1e-12 and raw.mean_drift < 1e-12, (raw.mass_drift, raw.mean_drift)
    from hlcreep.kernels import program as kp

    i = kp.DIAG_FIELDS.index
    assert np.allclose(raw.diag[:, i("mass")], 1.0, rtol=0, atol=1e-13)
    assert np.allclose(raw.diag[:, i("sigma")], SIG, rtol=0, atol=1e-13)


def test_rodas4s_error_follows_rtol():
    """Adaptive steps on the creep of benchmark case a to t = 25: the error of gdot(t)
    stays below rtol and falls by at least 5 per decade of rtol (Rosenbrock23's by
    10^(2/3) = 4.6), in fewer steps than Rosenbrock23 takes at a looser rtol."""
    from hlcreep.kernels import program as kp

    grid = _creep_grid()
    times = np.geomspace(0.1, 25.0, 40)
    stage = KernelStage("stress", SIG, 25.0)
    g = kp.DIAG_FIELDS.index("gdot")
    ref = _run(stage, times, 0.0, rtol=1e-11, grid=grid).diag[:, g]
    runs = {r: _run(stage, times, 0.0, rtol=r, grid=grid) for r in (1e-5, 1e-6, 1e-7)}
    errs = np.array([np.max(np.abs(raw.diag[:, g] - ref) / ref) for raw in runs.values()])
    assert np.all(errs <= np.array(list(runs))), errs
    assert np.all(errs[:-1] / errs[1:] >= 5.0), errs
    ros = _run(stage, times, 0.0, method="ros23", rtol=1e-6, grid=grid)
    assert np.max(np.abs(ros.diag[:, g] - ref) / ref) > errs[0]
    assert runs[1e-7].n_steps < ros.n_steps


def test_an_unknown_method_is_refused():
    with pytest.raises(ValueError, match="method"):
        _run(KernelStage("stress", SIG, 1.0), [1.0], 0.0, method="rk4")


def test_the_expert_chooses_the_integrator_beside_rtol():
    kw = dict(dsigma=0.2, t_end=25.0, stop_on_steady=False, rtol=1e-7)
    rodas = hlcreep.creep(0.3, 0.28, integrator="rodas4", **kw)
    ros = hlcreep.creep(0.3, 0.28, **kw)
    assert "Rodas4" in rodas.attrs["method"] and "Rodas4" not in ros.attrs["method"]
    assert rodas.attrs["n_cells"] == ros.attrs["n_cells"]
    assert rodas.attrs["n_steps"] < ros.attrs["n_steps"] / 2
    # the companion follows it: the same mesh and 10 x rtol with either integrator
    assert rodas.attrs["companion_n_cells"] == ros.attrs["companion_n_cells"]


@pytest.mark.parametrize("kw, match", [
    (dict(tol=1e-5, integrator="rodas4"), "not both"),
    (dict(rtol=1e-6, integrator="rk45"), "integrator"),
    (dict(rtol=1e-6, integrator=4), "integrator"),
])
def test_a_bad_integrator_is_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        hlcreep.creep(0.3, 0.28, dsigma=0.2, **kw)
