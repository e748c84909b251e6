"""Fits of the model to curves: recovery, the scaling Jacobian, identifiability, the CLI.

Synthetic data come from the model at known parameters (hlcreep.fitting.synthetic);
noise-free data leave only the numerical error (~1e-5 relative at the fit's
tolerance) in the residuals, so the parameters must come back to a small fraction
of the standard errors that the assumed noise implies.
"""

import os

import numpy as np
import pytest

import hlcreep
from hlcreep.cli import main
from hlcreep.fitting.problems import CreepProblem
from hlcreep.fitting.synthetic import (synthetic_creep, synthetic_flow_curve, synthetic_startup,
                                       write_curves_csv)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(ROOT, "config", "sample_creep.csv")
TRUTH = dict(alpha=0.3, s_d=28.0, sigma_c=100.0, G0=1000.0, tau=2.0)
SCALES = {k: TRUTH[k] for k in ("sigma_c", "G0", "tau")}
SIGMA_Y = hlcreep.yield_stress(0.3) * TRUTH["sigma_c"]
#: the sample's known parameters (header of config/sample_creep.csv)
SAMPLE_TRUTH = dict(alpha=0.3, s_d=33.6, sigma_c=120.0, G0=1500.0, tau=0.8)


@pytest.fixture(scope="module")
def creep_data():
    """Two noise-free creep curves (dsigma = 0.2, 0.25 sigma_c) that fluidise within the window."""
    return synthetic_creep(TRUTH, [SIGMA_Y + 20.0, SIGMA_Y + 25.0], np.geomspace(0.02, 400.0, 40))


def _within(ds, truth, n_se):
    return {n: abs(float(ds[n]) - truth[n]) / float(ds[f"{n}_err"]) for n in ds["param"].values
            if abs(float(ds[n]) - truth[n]) > n_se * float(ds[f"{n}_err"])}


def test_scaling_jacobian_matches_central_differences(creep_data):
    # G0 and tau columns come from the scaling (exact slope d ln gdot / d ln t), the others
    # from forward differences in the scale-free inputs: both must match plain central
    # differences of the predictions in theta
    pb = CreepProblem(creep_data, ("gdot", "gamma"), free=tuple(TRUTH), fixed={})
    th = pb.theta(TRUTH)
    tol = 1e-6
    J = pb.jacobian(th, tol)
    h = 1e-3
    for k, name in enumerate(pb.free):
        e = np.zeros(th.size)
        e[k] = h
        Jc = (pb.predictions(th + e, tol) - pb.predictions(th - e, tol)) / (2 * h)
        err = np.max(np.abs(J[:, k] - Jc)) / np.max(np.abs(Jc))
        assert err < 5e-3, (name, err)


def test_noiseless_two_parameter_creep_fit_recovers_them(creep_data):
    ds = hlcreep.fit_creep(creep_data, free=("alpha", "s_d"), fixed=SCALES,
                           x0={"alpha": 0.25, "s_d": 35.0}, noise=0.01)
    assert ds.attrs["success"] == 1
    assert abs(float(ds.alpha) - 0.3) < 2e-4 and abs(float(ds.s_d) / 28.0 - 1) < 5e-4
    # the tolerance ladder keeps the numerical bias below 0.1 standard errors
    assert not _within(ds, TRUTH, 0.2)
    assert ds.attrs["numerical_bias"] <= 0.1
    assert list(ds.identifiable.values) == [1, 1]
    assert float(ds.chi2_red) < 1e-2  # noise-free data, 1% noise assumed
    assert ds.attrs["n_evaluations"] > 0 and ds.attrs["wall_time"] > 0


def test_result_dataset_is_self_describing(tmp_path):
    data = synthetic_creep(TRUTH, [SIGMA_Y + 20.0, SIGMA_Y + 25.0], np.geomspace(0.02, 400.0, 40),
                           noise=0.02, seed=5)
    ds = hlcreep.fit_creep(data, free=("alpha", "s_d"), fixed=SCALES,
                           x0={"alpha": 0.3, "s_d": 28.0}, observable=("gdot", "gamma"), n_starts=1)
    for name, var in ds.variables.items():
        if name in ("param", "param2"):
            continue
        assert var.attrs.get("units") is not None and var.attrs.get("long_name"), name
    assert ds.alpha.attrs["units"] == "1" and ds.s_d.attrs["units"] == "Pa"
    assert ds.tau.attrs["units"] == "s" and ds.tau.attrs["status"] == "fixed"
    assert ds.gdot_fit.dims == ("sigma_ext", "t") and ds.gamma_residual.attrs["units"] == "1"
    assert ds.correlation.dims == ("param", "param2")
    for key in ("noise_model", "solver_tolerance", "hlcreep_version", "message", "parameters"):
        assert key in ds.attrs
    assert "relative" in ds.attrs["noise_model"]
    # noise estimated per observable from the residuals (2% on each, 80 points)
    assert float(ds.noise_gdot) == pytest.approx(0.02, rel=0.2)
    assert float(ds.noise_gamma) == pytest.approx(0.02, rel=0.2)
    path = hlcreep.write_netcdf(ds, tmp_path / "fit.nc")
    back = hlcreep.open_results(path)
    assert float(back.alpha) == pytest.approx(float(ds.alpha))
    assert back.identifiable.sel(param="s_d") == 1


def test_single_creep_curve_in_the_creep_regime_flags_what_it_cannot_fix():
    t = np.geomspace(0.02, 12.0, 60)  # up to 6 tau: before the minimum of gdot (~9 tau)
    data = synthetic_creep(TRUTH, [SIGMA_Y + 15.0], t)
    g = data.gdot.values[0]
    assert np.all(np.diff(g) < 0), "the curve must stay in the creep regime (gdot falling)"
    ds = hlcreep.fit_creep(data, x0=TRUTH, noise=0.03)
    flags = {str(n): int(v) for n, v in zip(ds.param.values, ds.identifiable.values)}
    # a decaying rate alone fixes neither the coupling nor the scales of stress and modulus
    for name in ("alpha", "sigma_c", "G0"):
        assert flags[name] == 0, flags
        assert float(ds[f"{name}_err"]) > float(ds[name])
    assert "not identifiable" in ds.attrs["message"]


def test_startup_two_parameter_fit_recovers_them():
    rates = [0.005, 0.02]  # G0 gdot tau / sigma_c = 0.1 and 0.4
    data = synthetic_startup(TRUTH, rates, [np.linspace(0.05, 2.0, 30) / g for g in rates])
    ds = hlcreep.fit_startup(data, free=("alpha", "s_d"), fixed=SCALES,
                             x0={"alpha": 0.25, "s_d": 20.0}, noise=0.5, noise_model="absolute",
                             n_starts=1)
    assert ds.attrs["success"] == 1
    assert abs(float(ds.alpha) - 0.3) < 1e-3 and abs(float(ds.s_d) / 28.0 - 1) < 2e-3
    assert not _within(ds, TRUTH, 0.2)
    assert ds.sigma_residual.attrs["units"] == "Pa" and "absolute" in ds.attrs["noise_model"]


def test_flow_curve_fit_reports_G0_tau_only():
    gd = np.geomspace(1e-4, 10.0, 25)
    data = synthetic_flow_curve(TRUTH, gd)
    ds = hlcreep.fit_flow_curve(data, noise=0.1)
    assert list(ds.param.values) == ["alpha", "sigma_c", "G0_tau"]
    assert float(ds.alpha) == pytest.approx(0.3, abs=1e-6)
    assert float(ds.sigma_c) == pytest.approx(100.0, rel=1e-6)
    assert float(ds.G0_tau) == pytest.approx(2000.0, rel=1e-6)
    assert "product G0*tau" in ds.attrs["determines"]
    assert ds.G0_tau.attrs["units"] == "Pa s"
    # with G0 fixed, tau is reported from the product
    ds2 = hlcreep.fit_flow_curve(data, fixed={"G0": 1000.0}, noise=0.1)
    assert float(ds2.tau) == pytest.approx(2.0, rel=1e-6) and "tau_err" in ds2
    with pytest.raises(ValueError, match="only the product G0\\*tau"):
        hlcreep.fit_flow_curve(data, free=("alpha", "sigma_c", "G0"))
    with pytest.raises(ValueError, match="does not depend on s_d"):
        hlcreep.fit_flow_curve(data, fixed={"s_d": 1.0})


def test_fit_argument_errors(creep_data):
    with pytest.raises(ValueError, match="'alpha' is both free and fixed"):
        hlcreep.fit_creep(creep_data, fixed={"alpha": 0.3})
    with pytest.raises(ValueError, match="G0, tau neither free nor fixed"):
        hlcreep.fit_creep(creep_data, free=("alpha", "s_d"), fixed={"sigma_c": 100.0})
    with pytest.raises(ValueError, match="'beta' is not a parameter"):
        hlcreep.fit_creep(creep_data, free=("beta",))
    with pytest.raises(ValueError, match="observable 'sigma'"):
        hlcreep.fit_creep(creep_data, observable="sigma")
    few = creep_data.isel(t=[0, 1], sigma_ext=[0])
    with pytest.raises(ValueError, match=r"column 'gdot' has 2 points, not more than the 5 free"):
        hlcreep.fit_creep(few)
    with pytest.raises(ValueError, match="tol must lie in"):
        hlcreep.fit_creep(creep_data, tol=0.5)


def test_fit_scene_writes_netcdf_and_png(tmp_path):
    data = synthetic_flow_curve(TRUTH, np.geomspace(1e-4, 10.0, 25), noise=0.1, seed=3)
    csv = write_curves_csv(data, tmp_path / "fc.csv", ["synthetic"])
    from hlcreep.fitting import fit_scene

    ds = fit_scene("fc", {"data": str(csv), "kind": "flow_curve"}, outdir=str(tmp_path / "fits"))
    assert (tmp_path / "fits" / "fc.nc").exists()
    assert (tmp_path / "fits" / "fc.png").read_bytes()[:4] == b"\x89PNG"
    assert ds.attrs["scene"] == "fc" and not list((tmp_path / "fits").glob(".*part*"))
    with pytest.raises(ValueError, match="unknown key"):
        fit_scene("fc", {"data": str(csv), "kind": "flow_curve", "colour": "red"})


def test_cli_fit_sample_recovers_its_known_parameters(tmp_path, capsys):
    nc, png = tmp_path / "fit.nc", tmp_path / "fit.png"
    assert main(["fit", "creep", SAMPLE, "-o", str(nc), "--plot", str(png)]) == 0
    ds = hlcreep.open_results(nc)
    assert ds.attrs["success"] == 1 and list(ds.identifiable.values) == [1] * 5
    assert not _within(ds, SAMPLE_TRUTH, 2.0)
    # the noise the file was made with (3% multiplicative), estimated from the residuals
    assert float(ds.noise_gdot) == pytest.approx(0.03, rel=0.1)
    assert png.read_bytes()[:4] == b"\x89PNG"
    out = capsys.readouterr().out
    assert "alpha" in out and "+-" in out


@pytest.mark.parametrize("argv,word", [
    (["fit", "creep", "no_such_file.csv"], "does not exist"),
    (["fit", "creep", SAMPLE, "--fix", "alpha=abc"], "--fix alpha"),
    (["fit", "creep", SAMPLE, "--free", "alpha", "--fix", "G0=1"], "neither free nor fixed"),
    (["fit", "startup", SAMPLE], "no measured column"),
])
def test_cli_fit_bad_input_one_line_error(argv, word, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("hlcreep: error:") and word in err[-1]
