"""The command-line interface: runs, files, and one-line errors with non-zero exit."""

import subprocess
import sys

import pytest

import hlcreep
from hlcreep.cli import main


def test_cli_creep_writes_netcdf_and_plot(tmp_path, capsys):
    nc, png = tmp_path / "run.nc", tmp_path / "run.png"
    rc = main(["creep", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2", "-o", str(nc),
               "--plot", str(png)])
    assert rc == 0
    ds = hlcreep.open_results(nc)
    assert ds.attrs["stop_reason"] == "steady"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "done in" in capsys.readouterr().err


def test_cli_first_activation_plot(tmp_path):
    png = tmp_path / "fa.png"
    assert main(["first-activation", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2",
                 "--t-end", "100", "--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_cli_startup_and_yield_stress(tmp_path, capsys):
    assert main(["startup", "--alpha", "0.2", "--s-d", "0.26", "--gdot", "0.01",
                 "-o", str(tmp_path / "s.nc")]) == 0
    assert main(["yield-stress", "--alpha", "0.3"]) == 0
    out = capsys.readouterr().out.strip().splitlines()[-1]
    assert abs(float(out) - hlcreep.yield_stress(0.3)) < 1e-14


def test_cli_tol_and_threads_reach_the_run(tmp_path, capsys):
    """--tol is the run's accuracy (the same run as from Python), --threads its threads;
    the done line says whether tol was met."""
    nc = tmp_path / "t.nc"
    assert main(["creep", "--alpha", "0.3", "--s-d", "0.28", "--dsigma", "0.2", "--t-end", "25",
                 "--tol", "1e-4", "--threads", "1", "-o", str(nc)]) == 0
    assert "tol 0.0001 met, estimated error" in capsys.readouterr().err
    ds = hlcreep.open_results(nc)
    assert ds.attrs["tol"] == 1e-4 and ds.attrs["tol_met"] == 1 and ds.attrs["threads"] == 1
    ref = hlcreep.creep(0.3, 0.28, dsigma=0.2, t_end=25.0, tol=1e-4)
    assert ds.attrs["n_cells"] == ref.attrs["n_cells"]
    assert abs(float(ds.gdot[-1]) / float(ref.gdot[-1]) - 1.0) < 1e-6


def test_cli_tol_replaces_a_program_files_accuracy(tmp_path):
    prog = tmp_path / "prog.yaml"
    prog.write_text("alpha: 0.3\ninitial: {type: Gaussian, s_d: 0.28}\noptions: {rtol: 1e-4}\n"
                    "stages:\n  - {type: Stress, sigma: 0.42, t: 20}\n")
    nc = tmp_path / "p.nc"
    assert main(["run", str(prog), "--tol", "1e-2", "-o", str(nc)]) == 0
    assert hlcreep.open_results(nc).attrs["tol"] == 1e-2


@pytest.mark.parametrize("argv,word", [
    (["creep", "--alpha", "0.3", "--s-d", "0.2", "--dsigma", "0.2", "--tol", "1e-5",
      "--rtol", "1e-5"], "tol"),
    (["creep", "--alpha", "0.3", "--s-d", "0.2", "--dsigma", "0.2", "--tol", "1"], "tol"),
    (["creep", "--alpha", "0.3", "--s-d", "0.2", "--dsigma", "0.2", "--threads", "0"],
     "threads"),
    (["yield-stress", "--alpha", "0.6"], "alpha"),
    (["creep", "--alpha", "0.3", "--s-d", "-1", "--dsigma", "0.2"], "s_d"),
    (["creep", "--alpha", "0.3", "--s-d", "0.2", "--dsigma", "0.2", "--t-end", "0"], "t_end"),
    (["creep", "--alpha", "0.3", "--s-d", "0.2", "--dsigma", "0.2", "--N", "100"], "paper"),
])
def test_cli_bad_input_one_line_error(argv, word, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("hlcreep: error:") and word in err[-1]


def test_console_entry_point_runs():
    r = subprocess.run([sys.executable, "-m", "hlcreep", "yield-stress", "--alpha", "0.2"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and float(r.stdout) > 0.3


def test_cli_run_program_file_writes_a_continuable_netcdf_and_a_plot(tmp_path, capsys):
    prog = tmp_path / "prog.yaml"
    prog.write_text("alpha: 0.3\ninitial: {type: Stationary, gdot: 0.1}\nstages:\n"
                    "  - {type: Rest, t: 10}\n  - {type: Stress, sigma: 0.35, t: 1000, until: steady}\n")
    nc, png = tmp_path / "p.nc", tmp_path / "p.png"
    assert main(["run", str(prog), "-o", str(nc), "--plot", str(png)]) == 0
    ds = hlcreep.open_results(nc)
    assert ds.attrs["stage_ends"] == '["t_end", "steady"]'
    assert png.read_bytes()[:4] == b"\x89PNG"
    # the written run continues from its stored final state
    more = tmp_path / "more.yaml"
    more.write_text(f"alpha: 0.3\ninitial: {{file: {nc}}}\nstages:\n  - {{type: Rest, t: 5}}\n")
    assert main(["run", str(more)]) == 0


@pytest.mark.parametrize("argv", [
    ["relaxation", "--alpha", "0.3", "--s-d", "0.26", "--gdot", "0.1", "--strain", "1",
     "--t-relax", "10"],
    ["recovery", "--alpha", "0.3", "--s-d", "0.28", "--sigma", "0.4", "--t-load", "5",
     "--t-recover", "5"],
    ["aged-creep", "--alpha", "0.3", "--sigma", "0.35", "--gdot-pre", "0.1", "--t-w", "1",
     "--t-creep", "20"],
    ["oscillatory", "--alpha", "0.6", "--gamma0", "0.1", "--omega", "1", "--cycles", "2"],
])
def test_cli_presets_run_and_plot(argv, tmp_path):
    png = tmp_path / "x.png"
    assert main(argv + ["--plot", str(png)]) == 0
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("text,word", [
    ("alpha: 0.3\ninitial: {type: Gaussian, s_d: 0.2}\nstages:\n  - {type: Creep, t: 1}\n",
     "stage 0: unknown stage type 'Creep'"),
    ("alpha: 0.3\ninitial: {type: Box}\nstages: []\n", "initial type"),
    ("initial: {type: Gaussian, s_d: 0.2}\nstages: []\n", "alpha is missing"),
    ("alpha: 0.3\ninitial: {type: Gaussian, s_d: 0.2}\nstages:\n  - {type: Rest, t: -1}\n",
     "stage 0: t must be >= 0"),
])
def test_cli_bad_program_file_one_line_error(text, word, tmp_path, capsys):
    prog = tmp_path / "bad.yaml"
    prog.write_text(text)
    assert main(["run", str(prog)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("hlcreep: error:") and word in err[-1]
