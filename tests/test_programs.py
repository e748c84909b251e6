"""Loading programs: each property checked against something independent of the
time stepping (an exact state, a frequency-domain solution, an invariant, the
same history cut differently)."""

import math

import numpy as np
import pytest
import xarray as xr

import hlcreep as h
from hlcreep.linear_response import complex_modulus

SIG = h.yield_stress(0.3) + 0.2


# ----------------------------------------------------------------------------- composition
def test_splitting_a_stage_in_two_equals_the_single_stage_within_its_estimate():
    whole = h.run(0.3, h.Gaussian(0.28, SIG), [h.Stress(SIG, 20.0)])
    first = h.run(0.3, h.Gaussian(0.28, SIG), [h.Stress(SIG, 5.0)])
    second = h.run(0.3, first, [h.Stress(SIG, 15.0)])
    # the continuation carries time and strain over and resumes on the stored mesh
    assert second.attrs["stage_start_times"][0] == pytest.approx(5.0)
    assert second.t.values[0] > 5.0 and second.attrs["t_final"] == pytest.approx(20.0)
    assert second.attrs["n_cells"] == first.attrs["n_cells"]
    for t in (8.0, 12.0, 20.0):
        g1 = float(whole.gdot.interp(t=t, method="cubic"))
        g2 = float(second.gdot.interp(t=t, method="cubic"))
        est = float(whole.gdot_err_est.interp(t=t))
        assert abs(g1 - g2) <= est, (t, g1, g2, est)
    assert abs(float(second.gamma[-1]) - float(whole.gamma.interp(t=20.0))) <= \
        1e-4 * float(whole.gamma.interp(t=20.0))


def _fixed_mesh():
    # every mesh key given: both programs run on exactly the same cells
    return dict(L=15.0, near=3.0, h_min=2e-4, ratio=1.2, h_in=0.02, h_out=0.05, h_far=0.5)


def test_a_stress_step_up_and_straight_back_down_is_the_identity():
    plain = h.run(0.3, h.Gaussian(0.28, SIG), [h.Stress(SIG, 20.0)], estimate_error=False,
                  **_fixed_mesh())
    there_and_back = h.run(0.3, h.Gaussian(0.28, SIG),
                           [h.Stress(SIG + 0.1, 0.0), h.Stress(SIG, 20.0)],
                           estimate_error=False, **_fixed_mesh())
    np.testing.assert_allclose(there_and_back.attrs["stage_elastic_steps"], [0.1, -0.1],
                               rtol=1e-12)
    after = there_and_back.where(there_and_back.stage == 1, drop=True)
    np.testing.assert_array_equal(after.t.values, plain.t.values)
    np.testing.assert_allclose(after.gdot.values, plain.gdot.values, rtol=1e-12, atol=0)
    np.testing.assert_allclose(after.gamma.values, plain.gamma.values, rtol=1e-12, atol=1e-15)


def test_an_elastic_step_shifts_P_with_mass_and_the_new_mean_exact():
    ds = h.run(0.3, h.Gaussian(0.2), [h.Rest(1.0), h.Stress(0.35, 0.5)], estimate_error=False)
    creep = ds.where(ds.stage == 1, drop=True)
    assert np.abs(creep.sigma.values - 0.35).max() < 1e-12
    assert np.abs(ds.mass.values - 1.0).max() < 1e-12
    rest_end = ds.where(ds.stage == 0, drop=True).sigma.values[-1]
    assert ds.attrs["stage_elastic_steps"][1] == pytest.approx(0.35 - rest_end, abs=1e-14)


def test_recovery_strain_counts_the_elastic_jumps_in_units_of_G0():
    G0 = 2.0
    rc = h.recovery(0.3, 0.28, 0.4, 50.0, 100.0, G0=G0, estimate_error=False)
    assert float(rc.gamma[0]) == pytest.approx(0.4 / G0, rel=1e-3)  # jump + 1e-2 tau of creep
    j = int(np.flatnonzero(np.diff(rc.stage.values))[0])  # last output of the loading
    jump = float(rc.gamma[j + 1] - rc.gamma[j])
    assert jump == pytest.approx(-0.4 / G0, rel=2e-3)  # release, plus 1e-2 tau of recovery
    assert rc.attrs["gamma_recovered"] > 0.4 / G0 * 0.9  # the elastic recoil and more
    assert np.abs(rc.where(rc.stage == 1, drop=True).sigma.values).max() < 1e-12


# ----------------------------------------------------------------------------- exact states
@pytest.mark.parametrize("gdot", [0.1, 1e-2])
def test_the_flowing_steady_state_is_a_fixed_point(gdot):
    exact = h.stationary_state(0.3, gdot)
    errs = []
    for scale in (1.0, 0.1):
        ds = h.run(0.3, h.Stationary(gdot), [h.Rate(gdot, t=50.0)], mesh_scale=scale,
                   estimate_error=False)
        errs.append(max(np.abs(ds.sigma.values / exact["sigma"] - 1).max(),
                        np.abs(ds.Gamma.values / exact["Gamma"] - 1).max()))
    # the discrete steady state is the exact one up to the second-order mesh error
    assert errs[1] <= 1e-6, errs
    assert errs[0] / errs[1] > 30, errs


def test_the_discrete_rest_state_above_one_half_is_a_fixed_point():
    """The rest state of the frequency-domain module (solved on the mesh by banded LU,
    independently of the kernel) does not move under Rest; the exact continuum rest
    state is approached at second order in the mesh."""
    from hlcreep.linear_response import rest_state

    mesh = _fixed_mesh()
    probe = h.run(0.6, h.Stationary(0.0), [h.Rest(1.0)], estimate_error=False, **mesh)
    P, D, _ = rest_state(0.6, probe.s_face.values)
    ds = h.run(0.6, P, [h.Rest(50.0)], estimate_error=False, **mesh)
    assert np.abs(ds.D.values / D - 1).max() <= 1e-9
    assert np.abs(ds.sigma.values).max() <= 1e-12
    D_exact = (0.5 * (-1.0 + math.sqrt(1.0 + 4.0 * 0.1))) ** 2  # alpha = 1/2 + sqrt(D) + D
    errs = [abs(rest_state(0.6, h.run(0.6, h.Stationary(0.0), [h.Rest(1.0)], mesh_scale=sc,
                                      estimate_error=False).s_face.values)[1] / D_exact - 1)
            for sc in (1.0, 0.3)]
    assert errs[0] / errs[1] > 0.8 * (1 / 0.3) ** 2, errs


# ----------------------------------------------------------------------------- relaxation
def test_relaxation_below_one_half_leaves_a_residual_stress_and_arrests():
    r = h.relaxation(0.3, 0.26, 0.1, 2.0, 1.0e3, estimate_error=False)
    rest = r.where(r.stage == 1, drop=True)
    assert r.attrs["sigma_start"] > 0.3
    # converging to a plateau: the change per decade of rest time falls like 1/t
    # (Gamma ~ t^-2 below alpha = 1/2) and is < 1% of the stress by the last decade
    t_rest = rest.t.values - r.attrs["stage_start_times"][1]

    def change(a, b):
        return float(np.interp(a, t_rest, rest.sigma.values) - np.interp(b, t_rest, rest.sigma.values))

    assert change(10.0, 100.0) > 5 * change(100.0, 1000.0) > 0
    assert change(100.0, 1000.0) < 1e-2 * r.attrs["sigma_residual"]
    assert 0.1 < r.attrs["sigma_residual"] < r.attrs["sigma_start"]
    G = lambda t: float(np.interp(t, t_rest, rest.Gamma.values))  # noqa: E731
    assert G(1000.0) < 1e-5 * float(rest.Gamma[0])
    assert math.log10(G(1000.0) / G(100.0)) < -1.5  # Gamma -> 0 algebraically, ~ t^-2


def test_relaxation_above_one_half_goes_to_zero():
    r = h.relaxation(0.6, 0.26, 0.1, 2.0, 1.0e3, estimate_error=False)
    assert abs(r.attrs["sigma_residual"]) < 1e-8 * r.attrs["sigma_start"]
    assert float(r.Gamma[-1]) > 1e-3  # the rest state keeps its activity


# ----------------------------------------------------------------------------- oscillation
def _strain_oscillation(omega, **kw):
    cycles = max(3, math.ceil(30.0 * omega / (2 * math.pi)) + 2)  # fast transients gone
    return h.oscillatory(0.6, h.Stationary(0.0), gamma0=1e-3, omega=omega, cycles=cycles,
                         rtol=1e-8, mesh_scale=1.0, estimate_error=False, points_per_cycle=32,
                         **kw)


@pytest.mark.slow
@pytest.mark.parametrize("omega", [0.01, 0.1, 1.0, 10.0])
def test_small_oscillations_give_the_linear_response_of_the_rest_state(omega):
    ds = _strain_oscillation(omega)
    G = complex_modulus(0.6, omega, ds.s_face.values)[0]
    last = ds.isel(cycle=-1)
    G_t = complex(float(last.G_storage), float(last.G_loss))
    assert abs(G_t - G) <= 1e-3 * abs(G), (omega, G_t, G)
    assert float(last.I3_I1) < 1e-3  # linear: no third harmonic beyond the solver's noise
    assert ds.attrs["periodic_from_cycle"] >= 0 or ds.sizes["cycle"] <= 3


def test_stress_and_strain_oscillations_give_the_same_modulus():
    strain = _strain_oscillation(1.0)
    G = complex(float(strain.G_storage[-1]), float(strain.G_loss[-1]))
    stress = h.oscillatory(0.6, h.Stationary(0.0), sigma0=1e-3 * abs(G), omega=1.0,
                           cycles=strain.sizes["cycle"], rtol=1e-8, mesh_scale=1.0,
                           estimate_error=False, points_per_cycle=32)
    G_s = complex(float(stress.G_storage[-1]), float(stress.G_loss[-1]))
    assert abs(G_s - G) <= 1e-3 * abs(G)
    # under stress control the mean of P follows the imposed stress
    np.testing.assert_allclose(stress.sigma.values, 1e-3 * abs(G) * np.sin(stress.t.values),
                               atol=1e-6 * 1e-3 * abs(G) * 100)


@pytest.mark.parametrize("alpha, initial", [(0.6, h.Stationary(0.0)), (0.3, h.Gaussian(0.26))])
def test_large_amplitude_cycles_balance_work_dissipation_and_stored_energy(alpha, initial):
    ds = h.oscillatory(alpha, initial, gamma0=0.8, omega=1.0, cycles=6, estimate_error=False)
    balance = (ds.work - ds.dissipated - ds.elastic_change) / ds.work
    assert np.abs(balance.values).max() < 1e-3, balance.values
    assert 0 <= ds.attrs["periodic_from_cycle"] <= 5
    assert float(ds.I3_I1[-1]) > 1e-3  # LAOS: a visible third harmonic


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("stages, match", [
    ([{"type": "Shear", "t": 1.0}], r"stage 0: unknown stage type 'Shear'"),
    ([h.Stress(0.3, 1.0), h.Stress(0.3, -1.0)], r"stage 1: t must be >= 0"),
    ([h.OscillatoryStrain(0.1, 1.0, 0)], r"stage 0: cycles must be > 0"),
    ([h.OscillatoryStress(0.1, -1.0, 2)], r"stage 0: omega must be > 0"),
    ([h.Rate(0.0, strain=1.0)], r"stage 0: strain .* zero rate"),
    ([h.Rate(0.1)], r"stage 0: give exactly one of t and strain"),
    ([h.Stress(0.3, 1.0, until="forever")], r"stage 0: until"),
    ([h.Rest(1.0, until="steady")], r"stage 0: until='steady' is not possible"),
    ([h.Stress("0.3", 1.0)], r"stage 0: sigma must be a real number"),
    ([], r"stages must not be empty"),
])
def test_bad_programs_are_refused_naming_stage_and_field(stages, match):
    with pytest.raises(ValueError, match=match):
        h.run(0.3, h.Gaussian(0.2), stages)


def test_a_dataset_without_a_final_state_cannot_be_continued():
    ds = h.creep(0.3, 0.28, dsigma=0.2, t_end=1.0)
    with pytest.raises(ValueError, match="no stored final state"):
        h.run(0.3, ds.drop_vars(["P_final", "s_face"]), [h.Stress(SIG, 1.0)])
    with pytest.raises(ValueError, match="alpha"):
        h.run(0.4, ds, [h.Stress(SIG, 1.0)])


def test_a_step_the_mesh_cannot_represent_is_refused_before_any_step():
    # a Gaussian of width 1e-3 moved by 1.0 lands inside cells 40x wider than it
    with pytest.raises((ValueError, RuntimeError), match="cannot be represented|cannot carry"):
        h.run(0.3, h.Gaussian(0.001, 0.22), [h.Stress(1.22, 1.0)], estimate_error=False,
              rtol=1e-5)


def test_program_is_recorded_machine_readably():
    import json

    ds = h.aged_creep(0.3, 0.35, gdot_pre=0.1, t_w=10.0, estimate_error=False)
    prog = json.loads(ds.attrs["program"])
    assert [s["type"] for s in prog] == ["Rest", "Stress"]
    assert json.loads(ds.attrs["initial_state"]) == {"type": "Stationary", "gdot": 0.1}
    assert json.loads(ds.attrs["stage_ends"])[-1] == "steady"
    assert len(ds.attrs["stage_start_times"]) == 2
    assert ds.attrs["sigma_residual"] == pytest.approx(
        float(ds.sigma.where(ds.stage == 0, drop=True)[-1]))
    xr.testing.assert_equal(ds.stage, ds.stage.astype(np.int32))
