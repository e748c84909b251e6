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


@pytest.mark.parametrize("argv,word", [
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
