"""Fits of measured data: noise models, joint fits, the Herschel–Bulkley comparison,
profile intervals and rheometer exports.

Flow curves are exact (no solver runs), so most tests here take milliseconds;
the joint fits use few free parameters and short creep curves.
"""

import math

import numpy as np
import pytest

import hlcreep
from hlcreep.cli import main
from hlcreep.fitting.joint import JointProblem, global_names, kind_of, sub_fixed_free
from hlcreep.fitting.noise import NoiseSpec, estimate, resolve, sd_of
from hlcreep.fitting.problems import CreepProblem, FlowCurveProblem
from hlcreep.fitting.synthetic import synthetic_creep, synthetic_flow_curve, write_curves_csv

FC_TRUTH = dict(alpha=0.3, sigma_c=100.0, G0_tau=50.0)
RATES = np.geomspace(1e-3, 1e2, 26)
TRUTH = dict(alpha=0.3, s_d=28.0, sigma_c=100.0, G0=1000.0, tau=2.0)
SIGMA_Y = hlcreep.yield_stress(0.3) * TRUTH["sigma_c"]


# ----------------------------------------------------------------------------- noise models
def test_noise_specs_and_their_errors():
    sp = resolve("flow_curve", ("sigma",))
    assert sp["sigma"].model == "relative" and not sp["sigma"].given
    assert resolve("startup", ("sigma",))["sigma"].model == "mixed"
    sp = resolve("flow_curve", ("sigma",), "mixed", (0.02, 0.5))["sigma"]
    assert (sp.rel, sp.abs, sp.given) == (0.02, 0.5, True)
    sp = resolve("flow_curve", ("sigma",), "mixed", {"sigma": {"absolute": 0.5}})["sigma"]
    assert sp.rel is None and sp.abs == 0.5 and not sp.given
    with pytest.raises(ValueError, match=r"noise of sigma \(mixed\) needs two levels"):
        resolve("flow_curve", ("sigma",), "mixed", 0.02)
    with pytest.raises(ValueError, match="noise_model of sigma: 'log' is not one of"):
        resolve("flow_curve", ("sigma",), "log")
    with pytest.raises(ValueError, match=r"noise of gdot must be finite and > 0"):
        resolve("creep", ("gdot",), None, -0.1)
    with pytest.raises(ValueError, match="noise: 'gamma' is not a fitted observable"):
        resolve("creep", ("gdot",), None, {"gamma": 0.1})


def test_mixed_standard_deviation_and_its_estimate():
    m = np.geomspace(10.0, 1e4, 4000)
    sp = NoiseSpec("mixed", 0.02, 0.5, given=True)
    assert np.allclose(sd_of(sp, m), np.sqrt((0.02 * m) ** 2 + 0.25))
    rng = np.random.default_rng(4)
    res = np.sqrt((0.02 * m) ** 2 + 0.5**2) * rng.standard_normal(m.size)
    rel, ab = estimate(NoiseSpec("mixed"), res, m, 1.0)
    # both components from 4000 residuals: a few per cent
    assert rel == pytest.approx(0.02, rel=0.05) and ab == pytest.approx(0.5, rel=0.1)
    # a given floor is kept, the relative part estimated
    rel2, ab2 = estimate(NoiseSpec("mixed", None, 0.5), res, m, 1.0)
    assert ab2 == 0.5 and rel2 == pytest.approx(0.02, rel=0.05)


def test_flow_curve_default_is_relative_and_recovers_the_truth():
    data = synthetic_flow_curve(FC_TRUTH, RATES, noise=0.03, relative=True, seed=11)
    ds = hlcreep.fit_flow_curve(data)
    assert "sigma: relative" in ds.attrs["noise_model"]
    assert ds.sigma_residual.attrs["units"] == "1" and ds.sigma_residual.attrs["noise_model"] == "relative"
    assert float(ds.noise_sigma) == pytest.approx(0.03, rel=0.35)
    assert float(ds.chi2_red) == pytest.approx(1.0, rel=1e-6)  # levels estimated
    for n in ("alpha", "sigma_c", "G0_tau"):
        assert abs(float(ds[n]) - FC_TRUTH[n]) < 3 * float(ds[f"{n}_err"]), n
    sy = hlcreep.yield_stress(0.3) * 100.0
    assert abs(float(ds.sigma_y) - sy) < 3 * float(ds.sigma_y_err)
    # the normalised residuals are ln(data/fit) / s_rel
    r = ds.sigma_residual.values / float(ds.noise_sigma)
    assert np.allclose(ds.sigma_residual_normalised.values, r)


def test_given_mixed_levels_make_chi2_a_test_of_the_model():
    data = synthetic_flow_curve(FC_TRUTH, RATES, noise=0.02, relative=True, floor=1.0, seed=3)
    ds = hlcreep.fit_flow_curve(data, noise_model="mixed", noise=(0.02, 1.0))
    assert ds.attrs["noise_estimated"] == 0
    # 23 degrees of freedom: chi2_red of the true noise lies in [0.4, 1.8] with ~99 % probability
    assert 0.4 < float(ds.chi2_red) < 1.8
    assert float(ds.noise_sigma) == 0.02 and float(ds.noise_sigma_floor) == 1.0
    m = ds.sigma_fit.values
    expect = (data.sigma.values - m) / np.sqrt((0.02 * m) ** 2 + 1.0)
    assert np.allclose(ds.sigma_residual_normalised.values, expect, rtol=1e-6)
    # the same data, told the noise is ten times larger: chi2_red a hundred times smaller
    big = hlcreep.fit_flow_curve(data, noise_model="mixed", noise=(0.2, 10.0))
    assert float(big.chi2_red) < 0.05 * float(ds.chi2_red)


def test_relative_model_refuses_non_positive_data():
    data = synthetic_flow_curve(FC_TRUTH, RATES)
    data["sigma"].values[3] = -1.0
    with pytest.raises(ValueError, match=r"sigma = -1 <= 0 \(point 4\).*noise_model='mixed'"):
        hlcreep.fit_flow_curve(data)


# ----------------------------------------------------------------------------- profiles
def test_profile_intervals_bracket_the_estimate_and_are_labelled():
    data = synthetic_flow_curve(FC_TRUTH, RATES, noise=0.03, relative=True, seed=5)
    ds = hlcreep.fit_flow_curve(data, profile=("alpha", "G0_tau"))
    for n in ("alpha", "G0_tau"):
        lo, hi, v, e = (float(ds[f"{n}_lo"]), float(ds[f"{n}_hi"]), float(ds[n]), float(ds[f"{n}_err"]))
        assert lo < v < hi
        assert ds[f"{n}_lo"].attrs["interval_method"] == "profile likelihood"
        # within a factor 2 of the linearised +-2 SE (equal for a linear model)
        assert 1.0 < (hi - v) / e < 4.0 and 1.0 < (v - lo) / e < 4.0
    assert "strongly correlated" in ds.alpha_lo.attrs["reason"]
    with pytest.raises(ValueError, match="profile: 's_d' is not a free parameter"):
        hlcreep.fit_flow_curve(data, profile=("s_d",))


# ----------------------------------------------------------------------------- comparison
def test_herschel_bulkley_comparison_prefers_the_model_that_made_the_data():
    hl = hlcreep.fit_flow_curve(synthetic_flow_curve(FC_TRUTH, RATES, noise=0.01, relative=True, seed=1))
    assert float(hl.delta_aic) < -2 and "HL favoured" in hl.attrs["model_comparison"]
    hb_sigma = 20.0 + 30.0 * RATES**0.45
    rng = np.random.default_rng(2)
    hb_data = synthetic_flow_curve(FC_TRUTH, RATES)
    hb_data["sigma"].values[:] = hb_sigma * (1 + 0.01 * rng.standard_normal(RATES.size))
    hb = hlcreep.fit_flow_curve(hb_data)
    assert float(hb.delta_aic) > 2
    assert float(hb.hb_n) == pytest.approx(0.45, abs=3 * float(hb.hb_n_err))
    assert float(hb.rms_hb) < float(hb.rms_hl)
    assert hb.steady_residual_hb.dims == ("steady",) and hb.aic_hb.attrs["units"] == "1"


# ----------------------------------------------------------------------------- joint fits
@pytest.fixture(scope="module")
def creep_pair():
    t = np.geomspace(0.02, 400.0, 30)
    return synthetic_creep(TRUTH, [SIGMA_Y + 20.0, SIGMA_Y + 25.0], t)[["gdot"]]


def test_kind_is_read_off_attrs_or_layout(creep_pair):
    fc = synthetic_flow_curve(TRUTH, RATES)
    bare = fc.copy()
    bare.attrs = {}
    assert kind_of(bare, 0) == "flow_curve"
    cb = creep_pair.copy()
    cb.attrs = {}
    assert kind_of(cb, 1) == "creep"
    odd = fc.rename({"sigma": "stress"})
    odd.attrs = {}
    with pytest.raises(ValueError, match="data set 2: cannot tell its kind"):
        kind_of(odd, 2)


def test_joint_jacobian_is_the_chain_rule_of_the_parts(creep_pair):
    fc = synthetic_flow_curve(TRUTH, RATES)
    kinds = ["creep", "flow_curve"]
    names, maps = global_names(kinds, ())
    free = tuple(names)
    subs = []
    for k, d, mp in zip(kinds, (creep_pair, fc), maps):
        sf, sx = sub_fixed_free(k, mp, free, {})
        cls = CreepProblem if k == "creep" else FlowCurveProblem
        subs.append(cls(d, ("gdot",) if k == "creep" else ("sigma",), sf, sx,
                        log_space={"gdot": True, "sigma": True}))
    jp = JointProblem(subs, maps, names, free, {}, ["d0", "d1"])
    th = jp.theta(TRUTH)
    tol = 1e-6
    J = jp.jacobian(th, tol)
    h = 1e-3
    for k, name in enumerate(free):
        e = np.zeros(th.size)
        e[k] = h
        Jc = (jp.predictions(th + e, tol) - jp.predictions(th - e, tol)) / (2 * h)
        err = np.max(np.abs(J[:, k] - Jc)) / np.max(np.abs(Jc))
        assert err < 5e-3, (name, err)


def test_a_flow_curve_narrows_the_creep_errors(creep_pair):
    fc = synthetic_flow_curve(TRUTH, RATES)
    fixed = {"G0": TRUTH["G0"], "tau": TRUTH["tau"]}
    x0 = {"alpha": 0.28, "s_d": 30.0, "sigma_c": 95.0}
    c = hlcreep.fit_creep(creep_pair, free=("alpha", "s_d", "sigma_c"), fixed=fixed, x0=x0, noise=0.02,
                          n_starts=1)
    j = hlcreep.fit([creep_pair, fc], free=("alpha", "s_d", "sigma_c"), fixed=fixed, x0=x0,
                    noise=[0.02, 0.02], n_starts=1)
    assert j.attrs["kind"] == "joint" and j.attrs["success"] == 1
    for n in ("alpha", "s_d", "sigma_c"):
        # noise-free data: back to a small fraction of the error
        assert abs(float(j[n]) - TRUTH[n]) < 0.2 * float(j[f"{n}_err"]), n
    # the flow curve adds information on alpha and sigma_c: Fisher information adds, so at
    # the same (true) optimum the joint errors are smaller (measured: 5 % here; the
    # creep curves already fix alpha to 1 %)
    assert float(j.alpha_err) < float(c.alpha_err)
    assert float(j.sigma_c_err) < float(c.sigma_c_err)
    assert float(j.s_d_err) <= float(c.s_d_err)
    assert j.d0_gdot_fit.dims == ("d0_sigma_ext", "d0_t") and j.d1_sigma_fit.dims == ("d1_gdot",)
    assert "d0_gdot: relative" in j.attrs["noise_model"] and "d1_sigma: relative" in j.attrs["noise_model"]
    for name, var in j.variables.items():
        if name in ("param", "param2", "steady_origin"):
            continue
        assert var.attrs.get("units") is not None and var.attrs.get("long_name"), name


def test_per_dataset_widths(creep_pair):
    young = synthetic_creep(dict(TRUTH, s_d=24.0), [SIGMA_Y + 20.0, SIGMA_Y + 25.0],
                            np.geomspace(0.02, 400.0, 30))[["gdot"]]
    fixed = {"sigma_c": 100.0, "G0": 1000.0, "tau": 2.0}
    j = hlcreep.fit([creep_pair, young], per_dataset=("s_d",), free=("alpha", "s_d_0", "s_d_1"),
                    fixed=fixed, x0={"alpha": 0.28, "s_d_0": 25.0, "s_d_1": 25.0}, noise=0.02, n_starts=1,
                    compare=False)
    assert list(j.param.values) == ["alpha", "s_d_0", "s_d_1"]
    # noise-free data: each width back to a small fraction of its error
    for n, v in (("alpha", 0.3), ("s_d_0", 28.0), ("s_d_1", 24.0)):
        assert abs(float(j[n]) - v) < 0.2 * float(j[f"{n}_err"]), n
    assert float(j.s_d_1_rel) == pytest.approx(0.24, abs=0.2 * float(j.s_d_1_rel_err))
    with pytest.raises(ValueError, match="per_dataset: 'alpha' cannot differ"):
        hlcreep.fit([creep_pair, young], per_dataset=("alpha",))


def test_joint_fit_refuses_mismatched_units_and_bad_entries(creep_pair):
    fc = synthetic_flow_curve(TRUTH, RATES, stress_units="kPa")
    with pytest.raises(ValueError, match=r"data set 1: stress units 'kPa' differ from data set 0's 'Pa'"):
        hlcreep.fit([creep_pair, fc])
    fc = synthetic_flow_curve(TRUTH, RATES)
    with pytest.raises(ValueError, match="noise: a list needs one entry per data set"):
        hlcreep.fit([creep_pair, fc], noise=[0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match="free: 'G0_tau' is not a parameter of this joint fit"):
        hlcreep.fit([creep_pair, fc], free=("G0_tau",))
    with pytest.raises(ValueError, match="data set 1: expected an xarray Dataset"):
        hlcreep.fit([creep_pair, 3.0])


def test_cli_joint_fit_of_two_flow_curve_files(tmp_path, capsys):
    a = write_curves_csv(synthetic_flow_curve(FC_TRUTH, RATES, noise=0.02, relative=True, seed=1),
                         tmp_path / "a.csv")
    b = write_curves_csv(synthetic_flow_curve(FC_TRUTH, RATES[::2] * 1.3, noise=0.02, relative=True, seed=2),
                         tmp_path / "b.csv")
    nc, png = tmp_path / "j.nc", tmp_path / "j.png"
    assert main(["fit", str(a), str(b), "-o", str(nc), "--plot", str(png), "--noise-model", "mixed"]) == 0
    ds = hlcreep.open_results(nc)
    assert ds.attrs["kind"] == "joint" and list(ds.param.values) == ["alpha", "sigma_c", "G0_tau"]
    assert "mixed" in ds.attrs["noise_model"] and "d1_noise_sigma_floor" in ds
    assert png.read_bytes()[:4] == b"\x89PNG"
    out = capsys.readouterr().out
    assert "model comparison" in out and "sigma_y" in out
    assert main(["fit", str(a), "--noise", "0.1,x"]) == 2
    assert "--noise: '0.1,x' is not a number" in capsys.readouterr().err


# ----------------------------------------------------------------------------- exports
TRIOS = """Filename\tsample.tri
Instrument name\tDHR-3
Operator\tlab

[step]
Creep - 1
Step time\tStress\tStrain\tShear rate\tTemperature
min\tMPa\t%\t1/s\t°C
0.001\t5.0e-5\t0.20\t0.0020\t25.0
0.002\t5.0e-5\t0.31\t0.0018\t25.0
0.004\t5.0e-5\t0.52\t0.0016\t25.0

[step]
Creep - 2
Step time\tStress\tStrain\tShear rate\tTemperature
s\tPa\t%\t1/s\t°C
0.06\t60.0\t0.30\t0.0040\t25.0
0.12\t60.0\t0.52\t0.0035\t25.0

[step]
Flow ramp - 3
Shear rate\tStress\tViscosity
1/s\tPa\tPa.s
0.01\t30.0\t3000
0.1\t40.0\t400
1.0\t80.0\t80
"""

ANTON_PAAR = """Project:;demo
Test:;flow curve
Result:;flow curve 1
Interval and data points:;1;3
Interval data:;Point No.;Shear Rate;Shear Stress;Viscosity
;;[1/s];[Pa];[Pa·s]
;1;0,01;30,5;3050
;2;0,1;40,25;402,5
;3;1;80;80
"""


def test_trios_export_steps_units_and_kinds(tmp_path):
    p = tmp_path / "creep.txt"
    p.write_text(TRIOS, encoding="utf-8")
    creep = hlcreep.read_curves(p, kind="creep")
    assert list(creep.sigma_ext.values) == [50.0, 60.0]  # 5e-5 MPa = 50 Pa
    assert creep.t.attrs["units"] == "s" and creep.gamma.attrs["units"] == "1"
    g = creep.gamma.values
    assert g[0, np.searchsorted(creep.t.values, 0.06)] == pytest.approx(0.0020)  # 0.20 %, 0.001 min
    assert g[1, np.searchsorted(creep.t.values, 0.06)] == pytest.approx(0.0030)
    assert "TRIOS" in creep.attrs["export_format"]
    flow = hlcreep.read_curves(p, kind="flow_curve")
    assert list(flow.sigma.values) == [30.0, 40.0, 80.0]
    with pytest.raises(ValueError, match=r"no startup table \(tables: .Creep - 1. \(line 7\)"):
        hlcreep.read_curves(p, kind="startup")
    from hlcreep.exports import kinds_in

    assert kinds_in(p) == ["creep", "flow_curve"]


def test_anton_paar_export_with_decimal_commas(tmp_path):
    p = tmp_path / "fc.csv"
    p.write_text(ANTON_PAAR, encoding="utf-8")
    ds = hlcreep.read_curves(p, kind="flow_curve")
    assert list(ds.gdot.values) == [0.01, 0.1, 1.0] and list(ds.sigma.values) == [30.5, 40.25, 80.0]
    assert ds.sigma.attrs["units"] == "Pa" and "Anton Paar" in ds.attrs["export_format"]


@pytest.mark.parametrize("text,where", [
    # a short unit row is padded with empty units (trailing tabs get lost): the rate then has none
    (TRIOS.replace("min\tMPa\t%\t1/s\t°C", "min\tMPa\t%"), r"line 8, column 'Shear rate': rate units ''"),
    (TRIOS.replace("min\tMPa\t%\t1/s\t°C", "min\tMPa\t%\t1/s\t°C\tPa"), r"line 8: the unit row has 6 fields"),
    (TRIOS.replace("0.002\t5.0e-5\t0.31", "0.002\tabc\t0.31"), r"line 10, column 'Stress': 'abc' is not a number"),
    (TRIOS.replace("min\tMPa", "fortnight\tMPa"), r"line 8, column 'Step time': time units 'fortnight'"),
    (TRIOS.replace("0.004\t5.0e-5\t0.52\t0.0016\t25.0", "0.004\t5.0e-5"), r"line 11: 2 fields"),
    (ANTON_PAAR.replace(";;[1/s];[Pa];[Pa·s]", ";;1/s;Pa;Pa s"), r"line 6: expected a unit row"),
])
def test_bad_exports_are_refused_naming_the_line(tmp_path, text, where):
    p = tmp_path / "bad.txt"
    p.write_text(text, encoding="utf-8")
    kind = "flow_curve" if "Interval" in text else "creep"
    with pytest.raises(ValueError, match=where) as exc:
        hlcreep.read_curves(p, kind=kind)
    assert "bad.txt" in str(exc.value)


def test_startup_default_mixed_noise_recovers_the_truth():
    from hlcreep.fitting.synthetic import synthetic_startup

    rates = [0.005, 0.02]  # G0 gdot tau / sigma_c = 0.1 and 0.4
    data = synthetic_startup(TRUTH, rates, [np.linspace(0.05, 2.0, 30) / g for g in rates],
                             noise=0.02, floor=0.2, relative=True, seed=7)
    ds = hlcreep.fit_startup(data, free=("alpha", "s_d"), fixed={k: TRUTH[k] for k in ("sigma_c", "G0", "tau")},
                             x0={"alpha": 0.25, "s_d": 20.0}, n_starts=1)
    assert ds.attrs["success"] == 1 and "sigma: mixed" in ds.attrs["noise_model"]
    for n in ("alpha", "s_d"):
        assert abs(float(ds[n]) - TRUTH[n]) < 3 * float(ds[f"{n}_err"]), n
    assert "noise_sigma_floor" in ds and ds.sigma_residual_normalised.attrs["noise_model"] == "mixed"
