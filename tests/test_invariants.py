"""Invariants of long runs and of the kernel cache."""

import numpy as np
import pytest

import hlcreep as h


def test_long_steady_flow_keeps_the_imposed_stress_and_the_exact_rate():
    """Steady flow to t = 1e9 with steps up to ~1e8: mass and the mean stay exact and
    the rate stays at the mesh's steady value (it drifted to 0.035 from 0.1316 when
    the stress closure assumed unit mass)."""
    ds = h.creep(0.3, 0.28, dsigma=0.2, t_end=1e9, stop_on_steady=False, estimate_error=False)
    short = h.creep(0.3, 0.28, dsigma=0.2, t_end=1e4, stop_on_steady=False, estimate_error=False)
    assert ds.attrs["t_final"] == 1e9
    P, f = ds.P_final.values, ds.s_face.values
    x, dx = 0.5 * (f[1:] + f[:-1]), np.diff(f)
    assert abs(np.sum(dx * P) - 1.0) < 1e-12
    assert abs(np.sum(dx * x * P) - ds.attrs["sigma_ext"]) < 1e-12
    # outputs interpolate inside steps of up to 1e8: round-off times dt stays < 1e-6
    assert np.abs(ds.sigma.values - ds.attrs["sigma_ext"]).max() < 1e-6
    assert abs(float(ds.gdot[-1]) / float(short.gdot[-1]) - 1.0) < 1e-7
    assert ds.attrs["n_steps"] < 400  # the exact Jacobian of the closure lets steps grow


def test_invariant_drift_fails_the_run():
    from hlcreep import solver
    from hlcreep.kernels import program as kp

    rs = np.zeros(1, dtype=kp.RUN_STATS)
    st = np.zeros(1, dtype=kp.STAGE_STATS)
    grid = solver.default_grid(0.3, 1e-5, s_d=0.2)
    P = h.Gaussian(0.2, 0.4).cell_averages(grid)
    stages = [solver.KernelStage("stress", 0.4, 1.0)]
    solver._check_invariants(P, grid, stages, rs[0], st, True)  # exact: passes
    with pytest.raises(RuntimeError, match="invariant drift: mass"):
        solver._check_invariants(P * (1 + 1e-6), grid, stages, rs[0], st, True)
    with pytest.raises(RuntimeError, match="mean stress"):
        solver._check_invariants(P, grid, [solver.KernelStage("stress", 0.41, 1.0)], rs[0], st, True)
    rs[0]["mean_drift"] = 1e-3
    with pytest.raises(RuntimeError, match="moved by 1.00e-03 in one step"):
        solver._check_invariants(P, grid, stages, rs[0], st, True)


def test_stale_kernel_caches_are_dropped_when_any_kernel_source_changes(tmp_path):
    from hlcreep.kernels import _drop_stale_cache

    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "b.py").write_text("y = 2\n")
    cache = tmp_path / "__pycache__"
    _drop_stale_cache(tmp_path)
    probe = cache / "a.f-1.py311.nbi"
    probe.write_text("compiled")
    _drop_stale_cache(tmp_path)  # sources unchanged: the cache stays
    assert probe.exists()
    (tmp_path / "b.py").write_text("y = 3\n")  # a callee edited
    _drop_stale_cache(tmp_path)
    assert not probe.exists()
    assert (cache / "kernels.sha256").exists()


def test_the_never_activated_population_keeps_its_own_first_moment_law():
    """P_q of the first-activation split (paper Eq. 4: advected by gdot_q = int_{|s|>1}
    s P_q, no re-injection) has no conserved mean: d/dt int s P_q = gdot_q (int P_q - 1).
    The kernel projected it onto the imposed stress whenever no round-off negative
    value blocked the shift, which broke that law by 88 % and put gdot_q 50 % above
    gdot at tau_f; the paper has them agree up to mid-fluidisation."""
    from hlcreep import runner
    from hlcreep.program import Stress

    a, s_d, dsigma = 0.3, 0.3, 0.2
    sig = h.yield_stress(a) + dsigma
    t = np.geomspace(1e-2, 30.0, 400)
    plan = runner.prepare(a, h.Gaussian(s_d, sig), [Stress(sig, 30.0)], rtol=1e-6, times=t,
                          reinject=False)
    q = runner.finish(plan, estimate_error=False, wall0=0.0)
    m1, g, m0 = q.sigma.values, q.gdot.values, q.mass.values
    residual = np.gradient(m1, q.t.values) - g * (m0 - 1.0)
    assert np.max(np.abs(residual[20:-20])) < 2e-3 * np.max(np.abs(g))
    fa = h.first_activation(a, s_d, dsigma=dsigma, t_end=1000.0)
    tau_f = float(h.features(h.creep(a, s_d, dsigma=dsigma, t_end=1000.0))["tau_f"])
    ratio = fa.gdot_q / fa.gdot
    assert float(np.abs(ratio.sel(t=slice(None, tau_f / 2)) - 1.0).max()) < 1e-3
    assert float(ratio.interp(t=3 * tau_f)) < 0.1  # then it dies out
