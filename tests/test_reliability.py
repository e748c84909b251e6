"""Reliability: no unbounded run, no silently wrong answer, no file clobbered.

The cost guard (a run predicted or found to exceed ``max_cells``, ``max_steps`` or
``max_wall`` stops with an error naming the limit and what drives the cost), the
reproductions that used to run for minutes or hours, the validation of every
numeric entry point, and the command line's checks of its output files before the
solve.  The reproductions run in a child process with a timeout, so that a
regression fails the test instead of hanging the suite.
"""

import json
import os
import stat
import subprocess
import sys
import textwrap
import time
import warnings

import numpy as np
import pytest

import hlcreep as h
from hlcreep import solver
from hlcreep.cli import main
from hlcreep.solver import BudgetError


def _bounded(call, timeout=120):
    """Run ``call`` (an expression over ``h`` = hlcreep) in a child process; returns
    (seconds, attrs or None, error type or None, error text)."""
    code = textwrap.dedent(f"""
        import json, time, warnings
        import hlcreep as h
        h.creep(0.3, 0.28, dsigma=0.2, t_end=1.0, estimate_error=False)  # kernels loaded
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        try:
            ds = {call}
            out = dict(attrs={{k: (v if isinstance(v, (int, float, str)) else str(v))
                              for k, v in ds.attrs.items()}}, error=None, text="")
        except Exception as exc:
            out = dict(attrs=None, error=type(exc).__name__, text=str(exc))
        out["seconds"] = time.perf_counter() - t0
        print("RESULT " + json.dumps(out, default=float))
    """)
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                       timeout=timeout)
    line = [x for x in r.stdout.splitlines() if x.startswith("RESULT ")]
    assert line, r.stderr[-2000:]
    out = json.loads(line[-1][len("RESULT "):])
    return out["seconds"], out["attrs"], out["error"], out["text"]


# ----------------------------------------------------------------------------- cost guard
@pytest.mark.slow
@pytest.mark.parametrize("call,budget,words", [
    # a Python mesh loop toward ~1e10 cells (minutes, then out of memory: 8.7 GB at 4 min)
    ("h.creep(0.3, 1e-9, dsigma=0.2)", "max_cells", ("s_d", "wider")),
    # > 6 min on a 108k-cell mesh that went negative; the central faces need 9e5 cells
    ("h.creep(0.3, 0.28, dsigma=100)", "max_cells", ("Péclet", "lower the imposed stress")),
    # 27 s, 184k steps, then "negative density": 1.3e7 cells needed
    ("h.creep(1e-6, 0.28, dsigma=0.2)", "max_cells", ("Péclet", "raise alpha")),
    # 1e5 cycles: 6e6 output times, then 1e6 steps (~5 min) before the step limit
    ("h.oscillatory(0.6, h.Stationary(0.0), gamma0=0.1, omega=1, cycles=1e5)", "max_steps",
     ("cycles",)),
])
def test_runs_beyond_the_budget_are_refused_at_once(call, budget, words):
    seconds, _, err, text = _bounded(call)
    assert err == "BudgetError", text
    assert text.startswith(f"over budget ({budget})") and all(w in text for w in words), text
    assert seconds < 5.0, (seconds, text)


@pytest.mark.slow
def test_startup_at_huge_rate_is_cheap_and_elastic():
    """gdot = 1e3 to strain 5 (t = 5e-3 tau): the domain followed the steady tail's 40
    decay lengths (L = 4e4, 593k cells, 120 s); P moves by the strain only, so L = 15.
    Nearly no site yields in 5e-3 tau: sigma stays within 0.03 below the elastic gamma
    (and above it by no more than the tolerance: the limited faces keep the mean only
    to the discretisation error)."""
    seconds, a, err, text = _bounded("h.startup(0.2, 0.26, 1e3)")
    assert err is None, text
    assert a["n_cells"] < 20_000 and a["L"] < 20.0 and a["tol_met"] == 1
    assert seconds < 30.0
    ds = h.startup(0.2, 0.26, 1e3, estimate_error=False)
    gap = ds.gamma.values - ds.sigma.values
    assert gap.min() > -3e-3 * ds.gamma.values.max() and gap.max() < 0.03


@pytest.mark.slow
@pytest.mark.parametrize("gdot", [1e-8, 1e-9])
def test_startup_at_tiny_rate_is_fast(gdot):
    """Measured 109 s (gdot = 1e-8) and > 7 min (1e-9): the first attempt's h_min could
    not resolve the absorbing layer (7.5e3 steps and 6.8e3 rejections, the companion
    1.1e5 steps), on cells with subnormal densities (8x slower arithmetic).  Now the
    layer is predicted, found once and reused, and subnormals are flushed."""
    seconds, a, err, text = _bounded(f"h.startup(0.2, 0.26, {gdot})")
    assert err is None, text
    assert a["tol_met"] == 1 and a["stop_reason"] == "t_end"
    assert seconds < 20.0, seconds
    assert a["total_kernel_time"] < 5.0


def test_wall_and_step_limits_stop_a_run_with_a_clear_error():
    t0 = time.perf_counter()
    with pytest.raises(BudgetError, match=r"over budget \(max_wall\).*raise max_wall") as e:
        h.creep(0.3, 0.28, dsigma=0.2, rtol=1e-8, estimate_error=False, max_wall=0.3)
    assert e.value.budget == "max_wall"
    with pytest.raises(BudgetError, match=r"max_steps = 1500 reached .*raise max_steps"):
        h.creep(0.3, 0.28, dsigma=0.2, rtol=1e-8, estimate_error=False, max_steps=1500)
    with pytest.raises(BudgetError, match=r"max_cells = 1000.*raise max_cells"):
        h.creep(0.3, 0.28, dsigma=0.2, rtol=1e-8, max_cells=1000)
    assert time.perf_counter() - t0 < 10.0


def test_a_refinement_beyond_the_budget_is_refused_before_it_starts(monkeypatch):
    """The layer refinement of a start-up at gdot = 1e-8 needs ~3000 cells: with a budget
    of 2500 the refinement is refused naming the layer, after one attempt only (on one
    thread; on two, the companion started beside the run is refused the same way)."""
    calls = []
    original = solver.integrate

    def counted(*a, **k):
        calls.append(a[1].n_cells)
        return original(*a, **k)

    monkeypatch.setattr(solver, "integrate", counted)
    refused = r"refinement after .*absorbing layer.*max_cells = 2500"
    with pytest.raises(BudgetError, match=refused):
        h.startup(0.2, 0.26, 1e-8, max_cells=2500, threads=1)
    assert len(calls) == 1
    with pytest.raises(BudgetError, match=refused):
        h.startup(0.2, 0.26, 1e-8, max_cells=2500, threads=2)


def test_cost_is_estimated_before_the_run_and_every_attempt_is_accounted():
    ds = h.creep(0.3, 0.28, dsigma=0.2)
    a = ds.attrs
    assert abs(a["estimated_cells"] / a["n_cells"] - 1.0) < 0.05
    assert a["estimated_steps"] > 0 and a["estimated_kernel_time"] > 0
    assert (a["max_cells"], a["max_steps"], a["max_wall"]) == (
        solver.DEFAULT_MAX_CELLS, solver.DEFAULT_MAX_STEPS, solver.DEFAULT_MAX_WALL)
    # layer refinement (start-up at gdot 1e-8) and tol attempts (tol 1e-4): the kernel
    # time of the run is the accepted run + its companion + everything discarded
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        runs = [h.startup(0.2, 0.26, 1e-8), h.creep(0.3, 0.1, dsigma=0.3)]
    assert runs[0].attrs["mesh_refinements"] >= 1 and runs[1].attrs["tol_attempts"] >= 2
    for ds in runs:
        a = ds.attrs
        assert a["discarded_kernel_time"] > 0
        parts = a["kernel_time"] + a["companion_kernel_time"] + a["discarded_kernel_time"]
        assert abs(parts - a["total_kernel_time"]) <= 1e-9 * a["total_kernel_time"]


def test_mesh_count_matches_the_mesh_built():
    from hlcreep.grid import Grid, MeshTooLarge, graded_cells

    rng = np.random.default_rng(7)
    for _ in range(60):
        h_in, h_out = 10 ** rng.uniform(-3.5, -1.3), 10 ** rng.uniform(-3, -1)
        p = dict(L=float(rng.choice([15.0, 40.0, 400.0])), h_min=min(h_in, h_out) * rng.uniform(1e-3, 1),
                 ratio=1.0 + rng.uniform(0.01, 0.5), h_in=h_in, h_out=h_out,
                 h_zero=None if rng.random() < 0.5 else h_in * rng.uniform(0.01, 0.5),
                 near=float(rng.uniform(2.0, 10.0)), h_far=0.5)
        n = Grid.graded(**p).n_cells
        assert abs(graded_cells(**p) / n - 1.0) < 0.06, (p, n, graded_cells(**p))
    t0 = time.perf_counter()
    with pytest.raises(MeshTooLarge, match=r"1.18e\+10 cells"):
        Grid.graded(h_min=1e-10, h_in=1.7e-10)
    assert time.perf_counter() - t0 < 0.1


# ----------------------------------------------------------------------------- long runs
def test_arrested_run_reaches_1e9_in_few_steps():
    """Below sigma_y^S Gamma falls to 1e-40 and the rate with it; relative error control
    alone kept the steps at ~100 tau (1e6 steps did not reach t = 1.3e8)."""
    ds = h.creep(0.4, 0.26, dsigma=0.1, t_end=1e9, stop_on_arrest=False, estimate_error=False)
    assert ds.attrs["t_final"] == 1e9 and ds.attrs["n_steps"] < 10_000
    assert ds.attrs["mass_error_final"] < 1e-12 and ds.attrs["mean_error_final"] < 1e-12


def test_long_flow_rows_keep_the_invariants():
    """The rows of a steady flow to 1e9 are dense output inside steps of up to 1e8: they
    were 2.4e-8 off in mass and 9.6e-9 in stress while every step end was exact."""
    ds = h.creep(0.3, 0.28, dsigma=0.2, t_end=1e9, stop_on_steady=False, estimate_error=False)
    assert np.abs(ds.mass.values - 1.0).max() < 1e-12
    assert np.abs(ds.sigma.values - ds.attrs["sigma_ext"]).max() < 1e-12
    assert ds.attrs["mass_drift_step"] < solver.STEP_DRIFT_TOL
    assert ds.attrs["mean_drift_step"] < solver.STEP_DRIFT_TOL


@pytest.mark.parametrize("seed", [0, 1, 3, 5])
def test_a_fast_long_flow_keeps_its_invariants_under_round_off(seed, monkeypatch):
    """alpha 0.05, sigma 1.45 to t = 1e9 keeps ~100 cells at -6e-21 of max P: the
    projection onto the imposed mean refused any new negative value there, left the mean
    unprojected and failed the run or its companion (mean 3e-7 off at t = 1e9) for 7 of 12
    initial states perturbed by 1e-15 relative (these four among them), and for the
    unperturbed one once the cell averages changed in the last bits."""
    from hlcreep import initial

    exact = initial.gaussian_cell_averages
    rng = np.random.default_rng(seed)

    def perturbed(faces, mu, sd):
        P = exact(faces, mu, sd) * (1.0 + 1e-15 * rng.standard_normal(len(faces) - 1))
        return P / np.sum(P * np.diff(faces))

    monkeypatch.setattr(initial, "gaussian_cell_averages", perturbed)
    ds = h.creep(0.05, 0.3, dsigma=1.0, t_end=1e9, stop_on_steady=False)
    assert ds.attrs["t_final"] == 1e9
    assert ds.attrs["mass_error_final"] < 1e-12 and ds.attrs["mean_error_final"] < 1e-12
    assert ds.attrs["mean_drift_step"] < solver.STEP_DRIFT_TOL


# ----------------------------------------------------------------------------- API edges
def test_first_activation_refuses_the_paper_scheme_at_once():
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match="first_activation is implemented for scheme='fv' only"):
        h.first_activation(0.3, 0.28, dsigma=0.2, scheme="paper")
    assert time.perf_counter() - t0 < 0.5


@pytest.mark.parametrize("kwargs,match", [
    (dict(times=[5.0, 1.0]), r"times must be strictly increasing: times\[1\] = 1 is below"),
    (dict(times=[1.0, 1.0, 2.0]), r"times\[1\] = 1 repeats"),
    (dict(times=["1", "2"]), "times must be real numbers"),
    (dict(times=[True, 2.0]), "times must be real numbers"),
    (dict(snapshots=[-1.0]), "snapshots must lie in"),
    (dict(snapshots=[1e6]), "snapshots must lie in"),
    (dict(snapshots=[3.0, 2.0]), "snapshots must be strictly increasing"),
    (dict(per_decade=0), "per_decade must be >= 1"),
    (dict(per_decade=2.5), "per_decade must be an integer"),
    (dict(estimate_error="no"), "estimate_error must be True or False"),
    (dict(stop_on_steady=1), "stop_on_steady must be True or False"),
    (dict(atol="1e-9"), "atol must be a real number"),
    (dict(max_steps=True), "max_steps must be an integer"),
    (dict(max_wall=-1.0), "max_wall must be > 0"),
    (dict(ratio=2.0), r"ratio must be in \(1, 1.5\]"),
    (dict(L=0.5), "L must exceed sigma_c"),
])
def test_bad_creep_input_is_refused_naming_it(kwargs, match):
    with pytest.raises(ValueError, match=match):
        h.creep(0.3, 0.28, dsigma=0.2, **kwargs)


def test_bad_counts_elsewhere_are_refused():
    with pytest.raises(ValueError, match="n_out must be >= 1"):
        h.startup(0.2, 0.26, 1e-2, n_out=0)
    with pytest.raises(ValueError, match="points_per_cycle must be >= 1"):
        h.oscillatory(0.6, h.Stationary(0.0), gamma0=0.1, omega=1.0, cycles=1, points_per_cycle=0)
    with pytest.raises(ValueError, match="gdot must not be empty"):
        h.flow_curve(0.3, [])
    with pytest.raises(ValueError, match="gdot must be real numbers"):
        h.flow_curve(0.3, ["1e-3"])
    with pytest.raises(ValueError, match="reinject must be True or False"):
        h.run(0.3, h.Gaussian(0.28, 0.42), [h.Stress(0.42, 1.0)], reinject="yes")


def test_a_narrow_gaussian_beyond_sigma_c_is_resolved_by_the_near_field():
    """s_d 0.024 centred at sigma 1.6: in near-field cells of 0.1 its mass reached the
    domain wall by t = 2.4 (found by the stress test); cells of s_d / 6 hold it."""
    ds = h.creep(0.30888551639981765, 0.02430441715471324, dsigma=1.4034618622718056,
                 rtol=1e-5)
    assert ds.attrs["stop_reason"] == "steady"
    assert abs(ds.attrs["mass_error_final"]) < 1e-12


def test_outputs_after_a_steady_stop_are_counted():
    ds = h.creep(0.3, 0.28, dsigma=0.2, times=[1, 50, 500, 5000])
    assert ds.attrs["stop_reason"] == "steady" and list(ds.t.values) == [1.0, 50.0]
    assert ds.attrs["n_outputs_requested"] == 4 and ds.attrs["n_outputs_skipped"] == 2
    assert list(ds.attrs["stage_n_outputs_skipped"]) == [2]
    assert h.creep(0.3, 0.28, dsigma=0.2, times=[1, 50]).attrs["n_outputs_skipped"] == 0


def test_s_d_with_P0_sizes_the_mesh_and_is_recorded():
    def P0(s):
        return np.exp(-0.5 * (s / 0.02) ** 2) / (0.02 * np.sqrt(2 * np.pi))

    ds = h.creep(0.3, 0.02, P0=P0, sigma_ext=0.4, t_end=1.0, estimate_error=False)
    assert ds.attrs["s_d"] == 0.02 and ds.attrs["initial_condition"] == "user"
    assert ds.attrs["h_in"] <= 0.02 / 6 * (1 + 1e-12)
    # without s_d the mesh resolves 0.3 sigma_c and s_d is not claimed
    ds = h.creep(0.3, P0=P0, sigma_ext=0.4, t_end=1.0, estimate_error=False)
    assert np.isnan(ds.attrs["s_d"])


def test_box_shaped_initial_density_carries_its_mean():
    """A box's cell averages do not move with a shift below the quadrature's spacing, so
    the secant correction of the mean stalled and the box was refused as 'narrower
    than the cells'."""
    def box(s):
        return np.where(np.abs(s) < 0.25, 2.0, 0.0)

    ds = h.creep(0.3, P0=box, sigma_ext=0.3, t_end=10.0, estimate_error=False)
    assert np.abs(ds.sigma.values - 0.3).max() < 1e-12
    assert np.abs(ds.mass.values - 1.0).max() < 1e-12 and float(ds.p_min.min()) >= 0.0
    # a density really narrower than its cells is still refused
    with pytest.raises(ValueError, match="narrower than the cells"):
        h.creep(0.3, 1e-4, dsigma=1.0, t_end=1.0)


def test_default_duration_is_in_units_of_tau():
    ds = h.creep(0.3, 0.28, dsigma=0.2, tau=1e-3, stop_on_steady=False, estimate_error=False)
    assert ds.attrs["t_final"] == pytest.approx(10.0, rel=1e-12)


def test_same_physical_creep_in_other_units_gives_the_same_observables():
    """sigma_c = 2, G0 = 3, tau = 5: every observable in units of tau and sigma_c equal."""
    a = h.creep(0.3, 0.28, dsigma=0.2)
    sc, G0, tau = 2.0, 3.0, 5.0
    b = h.creep(0.3 * sc ** 2, 0.28 * sc, dsigma=0.2 * sc, sigma_c=sc, G0=G0, tau=tau)
    assert np.allclose(b.t.values / tau, a.t.values, rtol=1e-12)
    assert np.allclose(b.gdot.values * G0 * tau / sc, a.gdot.values, rtol=1e-10)
    fa, fb = h.features(a), h.features(b)
    assert float(fb.tau_f) / tau == pytest.approx(float(fa.tau_f), rel=1e-10)
    assert float(fb.tau_m) / tau == pytest.approx(float(fa.tau_m), rel=1e-10)


# ----------------------------------------------------------------------------- CLI
CREEP = ["creep", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2"]


def _err(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    return err


@pytest.mark.parametrize("extra,word", [
    (["-o", "{tmp}/nodir/x.nc"], "does not exist"),
    (["--plot", "{tmp}/x.jpg"], "must end in one of .png, .pdf, .svg"),
    (["--plot", "{tmp}/nodir/x.png"], "does not exist"),
])
def test_cli_bad_output_paths_are_reported_before_the_solve(extra, word, tmp_path, capsys):
    argv = CREEP + [x.format(tmp=tmp_path) for x in extra]
    assert main(argv) == 2
    err = _err(capsys)
    assert len(err) == 1 and err[0].startswith("hlcreep: error:") and word in err[0], err
    assert not (tmp_path / "nodir").exists()


def test_cli_refuses_to_replace_files_without_force(tmp_path, capsys):
    nc = tmp_path / "run.nc"
    nc.write_bytes(b"keep")
    assert main(CREEP + ["--t-end", "5", "-o", str(nc)]) == 2
    assert "pass --force" in _err(capsys)[-1] and nc.read_bytes() == b"keep"
    # a symlink to it: refused too, and with --force the target is replaced, the link kept
    link = tmp_path / "link.nc"
    link.symlink_to(nc)
    assert main(CREEP + ["--t-end", "5", "-o", str(link)]) == 2
    assert main(CREEP + ["--t-end", "5", "-o", str(link), "--force"]) == 0
    assert link.is_symlink() and h.open_results(nc).attrs["protocol"] == "creep"
    # something that is not a regular file is never replaced, even with --force
    fifo = tmp_path / "pipe.nc"
    os.mkfifo(fifo)
    for target in (fifo, tmp_path):
        assert main(CREEP + ["-o", str(target), "--force"]) == 2
        assert "not a regular file" in _err(capsys)[-1]
    assert stat.S_ISFIFO(os.stat(fifo).st_mode)


def test_cli_first_activation_paper_scheme_is_refused(capsys):
    assert main(["first-activation", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2",
                 "--scheme", "paper"]) == 2
    err = _err(capsys)
    assert len(err) == 1 and "first-activation is implemented for the fv scheme" in err[0]


@pytest.mark.parametrize("argv,word", [
    (["flow-curve", "--alpha", "0.3", "--n", "0"], "--n must be >= 1"),
    (["flow-curve", "--alpha", "0.3", "--gdot-min", "1", "--gdot-max", "0.1"], "--gdot-min"),
    (["creep", "--alpha", "x", "--s-d", "0.28", "--dsigma", "0.2"], "invalid float value"),
    (["creep", "--alpha", "0.3", "--s-d", "0.28"], "--dsigma --sigma-ext is required"),
    (["bogus"], "invalid choice"),
])
def test_cli_bad_invocations_give_one_line(argv, word, capsys):
    with pytest.raises(SystemExit) as e:
        rc = main(argv)
        raise SystemExit(rc)
    assert e.value.code == 2
    err = _err(capsys)
    assert len(err) == 1 and err[0].startswith("hlcreep: error:") and word in err[0], err


def test_cli_default_t_end_follows_tau(tmp_path):
    nc = tmp_path / "r.nc"
    assert main(CREEP + ["--tau", "1e-3", "-o", str(nc)]) == 0
    ds = h.open_results(nc)
    assert ds.attrs["t_final"] <= 10.0 * (1 + 1e-12)


def test_cli_every_option_has_a_help_text():
    import argparse

    from hlcreep.cli import _parser

    ap = _parser()
    sub = next(a for a in ap._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {' / '.join(act.option_strings)}" for name, p in sub.choices.items()
               for act in p._actions
               if act.option_strings and not isinstance(act, argparse._HelpAction)
               and not act.help]
    assert missing == []
