"""Correctness of the default finite-volume Rosenbrock23 solver."""

import math

import numpy as np
import pytest

import hlcreep
from hlcreep import solver
from hlcreep.grid import Grid
from hlcreep.initial import Gaussian
from hlcreep.solver import KernelStage, StageOutputs


# ----------------------------------------------------------------------------- invariants
@pytest.mark.parametrize("alpha,s_d,dsigma", [(0.3, 0.28, 0.2), (0.4, 0.26, 0.1), (0.2, 0.5, 1.0)])
def test_creep_conserves_mass_and_stress_and_positivity(alpha, s_d, dsigma):
    ds = hlcreep.creep(alpha, s_d, dsigma=dsigma, t_end=1e4)
    sig = ds.attrs["sigma_ext"]
    assert np.abs(ds.mass.values - 1.0).max() <= 1e-10
    assert np.abs(ds.sigma.values / sig - 1.0).max() <= 1e-10
    assert ds.p_min.min() >= -1e-12
    assert np.all(np.isfinite(ds.gdot.values))


def test_imposed_stress_is_exactly_sigma_ext():
    # the discrete mean of the cell-averaged initial Gaussian is corrected to sigma_ext
    ds = hlcreep.creep(0.3, 0.1, sigma_ext=0.6, t_end=1.0, rtol=1e-3)
    assert abs(ds.sigma.values[0] - 0.6) < 1e-13


def test_grid_is_mirror_symmetric_with_required_faces():
    g = solver.default_grid(0.3, 1e-5, s_d=0.28, center=0.42, g_max=0.2)
    for f in (-g.L, -1.0, 0.0, 1.0, g.L):
        assert np.min(np.abs(g.faces - f)) == 0.0
    np.testing.assert_array_equal(g.faces, -g.faces[::-1])
    r = g.h[1:] / g.h[:-1]
    assert r.max() <= g.ratio * (1 + 1e-9) + 1e-12 or np.all(np.maximum(r, 1 / r) <= 1.5)


def test_graded_widths_grow_geometrically_to_their_caps_and_fill_the_segment():
    # the compiled width generator against the rule written out: w0 = h_end, then
    # min(w ratio, cap), cap = h_cap within `near` of the end and h_far beyond
    from hlcreep.grid import _graded_segment

    length, h_end, ratio, h_cap, near, h_far = 14.0, 2e-4, 1.15, 0.05, 3.0, 0.5
    w = _graded_segment(length, h_end, ratio, h_cap, near=near, h_far=h_far)[::-1]  # end -> start
    assert abs(w.sum() - length) <= 1e-12 * length
    rescale = w[0] / h_end
    assert abs(rescale - 1.0) <= h_far / length  # the last cell's overshoot, spread over all
    expected, total, x = [], 0.0, h_end
    while total < length:
        expected.append(x)
        total += x
        x = min(x * ratio, h_cap if total < near else h_far)
    np.testing.assert_allclose(w / rescale, expected, rtol=1e-14)
    assert np.sum(np.isclose(w / rescale, h_cap)) > 10  # the near field at its cap, then
    assert np.isclose(w.max() / rescale, h_far)


@pytest.mark.parametrize("mu,sd", [(0.3, 0.2), (0.0, 0.05), (-2.0, 0.5), (0.9, 0.01)])
def test_gaussian_cell_averages_are_the_exact_cdf_differences(mu, sd):
    from scipy.special import ndtr

    from hlcreep.initial import gaussian_cell_averages

    grid = solver.default_grid(0.3, 1e-4, s_d=0.3)
    P = gaussian_cell_averages(grid.faces, mu, sd)
    assert np.all(P >= 0.0) and abs(np.sum(grid.h * P) - 1.0) < 1e-14
    # reference: scipy's normal CDF, each tail differenced where it is small
    z = (grid.faces - mu) / sd
    zl, zr = z[:-1], z[1:]
    mass = np.where(zl + zr > 0, ndtr(-zl) - ndtr(-zr), ndtr(zr) - ndtr(zl))
    pos = mass > 1e-290
    np.testing.assert_allclose(P[pos] * grid.h[pos], mass[pos] / mass.sum(), rtol=1e-12)
    # the far tails keep their digits (upper tails differenced, not 1 - Phi)
    far = np.flatnonzero(grid.x > mu + 20 * sd)
    if far.size:
        assert P[far[0]] > 0.0


# ----------------------------------------------------------------------------- pure diffusion
def _diffusion_error(n_scale, fixed_dt=0.0, rtol=1e-9):
    """Pure diffusion dP/dt = D P'' of a Gaussian on a graded mesh, against the exact solution."""
    D, t_end, s0 = 0.01, 1.0, 0.1
    grid = Grid.graded(L=6.0, h_min=2e-3 / n_scale, ratio=1 + 0.2 / n_scale, h_in=0.04 / n_scale,
                       h_out=0.04 / n_scale)
    gauss = lambda s, var: np.exp(-0.5 * (s - 0.3) ** 2 / var) / np.sqrt(2 * np.pi * var)
    P0 = grid.cell_average(lambda s: gauss(s, s0**2))
    raw = solver.integrate(P0, grid, 0.3, [KernelStage("rate", 0.0, t_end)],
                           [StageOutputs([t_end], [False])], reinject=False, rtol=rtol, d_extra=D,
                           fixed_dt=fixed_dt, theta=np.zeros(grid.n_cells), gamma_floor=0.0,
                           wall_tol=1.0)
    exact = grid.cell_average(lambda s: gauss(s, s0**2 + 2 * D * t_end))
    return np.sqrt(np.sum(grid.h * (raw.P_final - exact) ** 2)), raw


def test_pure_diffusion_second_order_in_space():
    errs = [_diffusion_error(k)[0] for k in (1, 2, 4)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert errs[-1] < 5e-4
    assert np.all(orders >= 1.8), orders


def test_pure_diffusion_second_order_in_time():
    # constant steps on one mesh, against a tiny-step solution on the same mesh
    ref = _diffusion_error(1, fixed_dt=1.0 / 512, rtol=1.0)[1].P_final
    errs = np.array([np.abs(_diffusion_error(1, fixed_dt=dt, rtol=1.0)[1].P_final - ref).max()
                     for dt in (0.25, 0.125, 0.0625)])
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all(orders >= 1.8), (errs, orders)


def test_creep_second_order_in_time_fixed_steps():
    # the full nonlinear creep problem on one mesh, constant steps against a tiny-step reference
    grid = solver.default_grid(0.3, 1e-5, s_d=0.28, center=0.42, g_max=0.2)
    sig = hlcreep.yield_stress(0.3) + 0.2
    P0 = Gaussian(0.28, sig).cell_averages(grid)

    def g_at(dt):
        raw = solver.integrate(P0, grid, 0.3, [KernelStage("stress", sig, 4.0)],
                               [StageOutputs([4.0], [False])], rtol=1.0, fixed_dt=dt)
        return raw.column("gdot")[0]

    ref = g_at(0.4 / 64)
    errs = np.array([abs(g_at(dt) - ref) for dt in (0.4, 0.2, 0.1)])
    orders = np.log2(errs[:-1] / errs[1:])
    assert np.all(orders >= 1.8), (errs, orders)


# ----------------------------------------------------------------------------- steady states
def test_creep_steady_state_matches_exact_stationary_solution():
    alpha, dsigma = 0.3, 0.2
    ds = hlcreep.creep(alpha, 0.28, dsigma=dsigma, rtol=1e-7, t_end=1e4)
    assert ds.attrs["stop_reason"] == "steady"
    exact = hlcreep.stationary_state(alpha, ds.attrs["gdot_steady"])
    assert abs(ds.gdot.values[-1] / ds.attrs["gdot_steady"] - 1) <= 1e-4
    assert abs(ds.Gamma.values[-1] / exact["Gamma"] - 1) <= 1e-4


def test_startup_steady_state_matches_exact_stationary_solution():
    alpha, gdot = 0.2, 0.05
    ds = hlcreep.startup(alpha, 0.26, gdot, strain_end=40.0, rtol=1e-7)
    exact = hlcreep.stationary_state(alpha, gdot)
    assert abs(ds.sigma.values[-1] / exact["sigma"] - 1) <= 1e-4
    assert abs(ds.Gamma.values[-1] / exact["Gamma"] - 1) <= 1e-4
    # the overshoot is above the steady stress (aged sample, paper Fig. S2)
    assert ds.sigma.max() > exact["sigma"] + 0.05


def test_default_creep_is_fast_and_stops_on_steady_flow():
    hlcreep.creep(0.3, 0.28, dsigma=0.2)  # compile / load cache
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2)
    assert ds.attrs["stop_reason"] == "steady"
    assert ds.attrs["n_steps"] < 1000
    assert ds.attrs["kernel_time"] < 0.5  # generous bound for a loaded CI machine


def test_arrest_is_detected():
    # at its Gamma floor (strain_tol = 0), and earlier by the converging tail: the strain
    # still to come, gdot t / (nu - 1), below strain_tol = 1e-4
    floor = hlcreep.creep(0.4, 0.26, dsigma=0.05, t_end=1e6, strain_tol=0.0)
    assert floor.attrs["stop_reason"] == "arrested"
    assert floor.Gamma.values[-1] < 1e-10
    assert floor.gdot.values[-1] < 1e-3 * floor.gdot.values[0]
    tail = hlcreep.creep(0.4, 0.26, dsigma=0.05, t_end=1e6)
    assert tail.attrs["stop_reason"] == "arrested"
    assert tail.attrs["t_stop"] < floor.attrs["t_stop"]
    t, g = tail.t.values[-1], tail.gdot.values[-1]
    nu = -tail.dlngdot_dlnt.values[-1]
    assert nu > 1 and g * t / (nu - 1) < 1e-4
    assert abs(tail.gamma.values[-1] - floor.gamma.values[-1]) < 1e-4


def test_first_activation_tracks_full_solution_early_and_decays():
    ds = hlcreep.first_activation(0.3, 0.28, dsigma=0.2, t_end=1e3)
    early = ds.t.values < 0.5
    np.testing.assert_allclose(ds.gdot_q.values[early], ds.gdot.values[early], rtol=1e-2)
    mq = ds.mass_q.values[np.isfinite(ds.mass_q.values)]
    assert np.all(np.diff(mq) <= 1e-14)  # sites only leave P_q
    late = np.isfinite(ds.gdot_q.values)
    assert ds.gdot_q.values[late][-1] < 1e-2 * ds.gdot.values[late][-1]  # gdot_q -> 0


def test_snapshots_and_output_times():
    ts = np.array([0.5, 1.0, 2.0])
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=2.0, times=ts, snapshots=[1.0, 2.0])
    np.testing.assert_array_equal(ds.t.values, ts)
    assert ds.P.shape == (2, ds.sizes["s"])
    mass = (ds.P * np.diff(np.r_[-ds.attrs["L"], 0.5 * (ds.s.values[1:] + ds.s.values[:-1]),
                                  ds.attrs["L"]])).sum("s")
    np.testing.assert_allclose(mass, 1.0, rtol=1e-3)


def test_units_scale_consistently():
    a = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=50.0, rtol=1e-6)
    b = hlcreep.creep(0.3 * 4, 0.28 * 2, dsigma=0.4, t_end=150.0, sigma_c=2.0, G0=5.0, tau=3.0,
                      rtol=1e-6, times=a.t.values * 3.0)
    np.testing.assert_allclose(b.gdot.values, a.gdot.values * 2.0 / (5.0 * 3.0), rtol=1e-6)
    np.testing.assert_allclose(b.gamma.values, a.gamma.values * 2.0 / 5.0, rtol=1e-6)


# ----------------------------------------------------------------------------- paper scheme
def test_paper_scheme_agrees_within_its_discretisation_error():
    kw = dict(t_end=1.0, times=[0.25, 0.5, 1.0])
    fine = hlcreep.creep(0.3, 0.28, dsigma=0.2, rtol=1e-7, **kw).gdot.values
    coarse = []
    for N in (512, 1024):
        ds_ = 10.0 / N
        D0_bound = 0.3  # D <= alpha
        dt = 0.5 * ds_**2 / (2 * D0_bound)
        coarse.append(hlcreep.creep(0.3, 0.28, dsigma=0.2, scheme="paper", N=N, dt=dt, **kw).gdot.values)
    own_err = np.abs(coarse[1] - coarse[0])  # the paper scheme's own error estimate at N/2
    assert np.all(np.abs(coarse[1] - fine) <= own_err)
    assert np.all(np.abs(coarse[1] - fine) / fine < 0.05)


def test_paper_scheme_refuses_unstable_settings():
    with pytest.raises(ValueError, match="stability"):
        hlcreep.creep(0.3, 0.5, dsigma=0.5, scheme="paper", N=8192, dt=1e-3, t_end=0.01)


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("kwargs,name", [
    (dict(alpha=0.6, s_d=0.2, dsigma=0.1), "alpha"),
    (dict(alpha=-0.1, s_d=0.2, sigma_ext=0.3), "alpha"),
    (dict(alpha=float("nan"), s_d=0.2, sigma_ext=0.3), "alpha"),
    (dict(alpha=0.3, s_d=0.0, dsigma=0.1), "s_d"),
    (dict(alpha=0.3, s_d=-1.0, dsigma=0.1), "s_d"),
    (dict(alpha=0.3, s_d=float("inf"), dsigma=0.1), "s_d"),
    (dict(alpha=0.3, s_d=0.2, dsigma=float("nan")), "dsigma"),
    (dict(alpha=0.3, s_d=0.2, sigma_ext=float("inf")), "sigma_ext"),
    (dict(alpha=0.3, s_d=0.2, dsigma=0.1, t_end=0.0), "t_end"),
    (dict(alpha=0.3, s_d=0.2, dsigma=0.1, t_end=-5.0), "t_end"),
    (dict(alpha=0.3, s_d=0.2, dsigma=0.1, rtol=0.5), "rtol"),
    (dict(alpha=0.3, s_d=0.2, dsigma=0.1, rtol=0.0), "rtol"),
    (dict(alpha=0.3, s_d=0.2, dsigma=0.1, sigma_ext=0.3), "sigma_ext"),
    (dict(alpha=0.3, s_d=0.2), "sigma_ext"),
    (dict(alpha=0.3, s_d=0.2, dsigma=0.1, times=[1.0, float("nan")]), "times"),
    (dict(alpha=0.3, s_d=0.2, dsigma=0.1, bogus=1), "bogus"),
])
def test_bad_creep_input_is_refused_naming_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        hlcreep.creep(**kwargs)


@pytest.mark.parametrize("P0,match", [
    (lambda s: -np.exp(-s**2), "negative"),
    (lambda s: np.zeros_like(s), "zero mass"),
    (lambda s: np.full_like(s, np.nan), "NaN"),
])
def test_bad_initial_density_is_refused(P0, match):
    with pytest.raises(ValueError, match=match):
        hlcreep.creep(0.3, P0=P0, sigma_ext=0.4, t_end=1.0)


def test_user_density_asymmetric_preshear():
    # an asymmetric (pre-sheared) density: skewed toward +sigma_c
    P0 = lambda s: np.where(s > 0, np.exp(-s**2 / (2 * 0.3**2)), np.exp(-s**2 / (2 * 0.1**2)))
    ds = hlcreep.creep(0.3, P0=P0, sigma_ext=0.4, t_end=100.0)
    assert abs(ds.sigma.values[-1] - 0.4) < 1e-12
    assert ds.attrs["initial_condition"] == "user"


def test_startup_bad_input():
    with pytest.raises(ValueError, match="gdot"):
        hlcreep.startup(0.2, 0.26, -1.0)
    with pytest.raises(ValueError, match="gdot"):
        hlcreep.startup(0.2, 0.26, float("nan"))
    with pytest.raises(ValueError, match="strain_end"):
        hlcreep.startup(0.2, 0.26, 0.1, strain_end=0.0)


def test_wall_monitor_fails_loudly_when_domain_too_small():
    with pytest.raises(RuntimeError, match="domain"):
        hlcreep.creep(0.3, 0.28, sigma_ext=2.0, L=2.5, t_end=100.0)


# ----------------------------------------------------------------------------- results I/O
def test_netcdf_roundtrip_keeps_units_and_provenance(tmp_path):
    ds = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=10.0)
    path = hlcreep.write_netcdf(ds, tmp_path / "run.nc")
    back = hlcreep.open_results(path)
    for v in ("gdot", "gamma", "Gamma", "D", "t"):
        assert back[v].attrs["units"] and back[v].attrs["long_name"]
    for key in ("hlcreep_version", "scheme", "rtol", "n_cells", "L", "alpha", "s_d", "stop_reason",
                "n_steps", "err_est", "wall_time", "solver_version"):
        assert key in back.attrs, key
    np.testing.assert_array_equal(back.gdot.values, ds.gdot.values)
    assert not list(tmp_path.glob(".*.part"))


def test_negative_stress_flows_backward_and_stops_steady():
    """The flow curve is odd: sigma_ext < -sigma_y flows at -gdot(|sigma_ext|), and the
    steady-stop rule applies to it as to the forward run (it ran to t_end before)."""
    import hlcreep

    fwd = hlcreep.creep(0.3, 0.28, dsigma=0.3)
    bwd = hlcreep.creep(0.3, 0.28, sigma_ext=-fwd.attrs["sigma_ext"])
    assert bwd.attrs["gdot_steady"] == -fwd.attrs["gdot_steady"] < 0
    assert bwd.attrs["stop_reason"] == "steady"
    assert abs(float(bwd.gdot[-1]) / bwd.attrs["gdot_steady"] - 1) < 1e-2


# Start-up cases that went negative with central faces (p_min / max P before the limiter):
# the trailing wiggles of an advected narrow Gaussian while D ~ 0 (-0.29), the jump
# Gamma/gdot at the re-injection s = 0 (-4e-5), the trailing edge leaving s = -1 (-1.5e-5).
@pytest.mark.parametrize("alpha, s_d, gdot", [(0.2, 0.02, 0.1), (0.3, 0.05, 1e-2), (0.2, 0.26, 1e-4)])
def test_startup_stays_nonnegative_at_high_peclet_number(alpha, s_d, gdot):
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # the negativity warning would raise
        ds = hlcreep.startup(alpha, s_d, gdot, estimate_error=False)
    assert ds.attrs["limiter"] == "vanleer"
    assert float(ds.p_min.min()) >= -1e-12
    assert ds.attrs["negativity"] >= -1e-12
    assert float(np.max(np.abs(ds.mass.values - 1.0))) < 1e-9


def test_startup_central_faces_are_still_available_and_go_negative():
    # the old scheme (central faces, Gamma relative-error control at any size) on the
    # re-injection case: reproduces the negativity the limiter removes
    with pytest.warns(RuntimeWarning, match="went negative"):
        ds = hlcreep.startup(0.3, 0.05, 1e-2, estimate_error=False, limiter="none",
                             gamma_atol=0.0, pos_tol=0.0)
    assert ds.attrs["negativity"] < -1e-6


def test_negative_steps_fail_with_a_named_cause():
    # a state the scheme cannot keep >= 0 (here a negative initial cell) must not run on
    # silently: the positivity guard rejects every step and the run fails naming it
    g = solver.default_grid(0.3, 1e-5, s_d=0.2)
    P0 = Gaussian(0.2).cell_averages(g)
    P0[np.argmin(np.abs(g.x - 0.5))] = -1e-6
    with pytest.raises(RuntimeError, match="negative density"):
        solver.integrate(P0, g, 0.3, [KernelStage("rate", 1e-2, 10.0, limiter="vanleer",
                                                  pos_tol=1e-12)],
                         [StageOutputs([10.0], [False])])


def test_limiter_names_are_validated():
    with pytest.raises(ValueError, match="limiter"):
        hlcreep.startup(0.3, 0.2, 1e-2, estimate_error=False, limiter="superbee")


def test_creep_that_goes_negative_is_repeated_on_a_finer_mesh():
    """Stress edge: a fast front from a narrow Gaussian at small alpha made the central
    creep faces go to min P / max P = -7.9e-3 on the old default mesh (h_out = 0.05, cell
    Péclet number 2.8 in the steady flow); the run is repeated with halved widths and
    ends positive, stress-conserving, without a warning.  The default mesh now caps the
    widths at the Péclet limit 2 D / gdot = 0.036 and needs no repetition."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        old = hlcreep.creep(0.05, 0.02, dsigma=1.5, t_end=20.0, estimate_error=False, rtol=1e-5,
                            h_out=0.05)
        new = hlcreep.creep(0.05, 0.02, dsigma=1.5, t_end=20.0, estimate_error=False, rtol=1e-5)
    assert old.attrs["mesh_refinements"] >= 1 and new.attrs["mesh_refinements"] == 0
    for ds in (old, new):
        assert ds.attrs["negativity"] >= -1e-12
        assert float(np.max(np.abs(ds.sigma.values - ds.attrs["sigma_ext"]))) < 1e-9


def test_initial_gaussian_narrower_than_its_cells_is_refused():
    # s_d = 1e-4 centred at 1.22, inside a 0.03-wide cell beyond sigma_c: no shift of
    # the cell averages reaches the imposed mean (it ran 5e-3 off before)
    with pytest.raises(ValueError, match="cannot carry the mean stress"):
        hlcreep.creep(0.3, 1e-4, dsigma=1.0, t_end=1.0)
