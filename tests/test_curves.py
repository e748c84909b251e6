"""Reading measured curves: layout, units, and errors that name the column and the row."""

import os

import numpy as np
import pandas as pd
import pytest

import hlcreep

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SAMPLE = os.path.join(ROOT, "config", "sample_creep.csv")


def _write(tmp_path, text, name="d.csv"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


def test_sample_file_layout_and_units():
    ds = hlcreep.read_curves(SAMPLE, kind="creep")
    assert ds["gdot"].dims == ("sigma_ext", "t") and ds["gamma"].dims == ("sigma_ext", "t")
    assert list(ds["sigma_ext"].values) == [44.0, 50.0, 56.0]
    assert ds.sizes["t"] == 150 and np.all(np.isfinite(ds["gdot"].values))
    assert np.all(np.diff(ds["t"].values) > 0)
    units = {n: ds[n].attrs["units"] for n in ("t", "sigma_ext", "gdot", "gamma")}
    assert units == {"t": "s", "sigma_ext": "Pa", "gdot": "1/s", "gamma": "1"}
    for name in ds.variables:
        assert ds[name].attrs["long_name"]
    assert ds.attrs["kind"] == "creep" and ds.attrs["source"] == "sample_creep.csv"


def test_curves_with_their_own_times_share_a_union_coordinate(tmp_path):
    text = ("time (min), stress (kPa), shear_rate (min-1)\n"
            "1, 2, 0.5\n2, 2, 0.4\n1.5, 3, 0.9\n3, 3, 1.0\n")
    ds = hlcreep.read_curves(_write(tmp_path, text), kind="creep")
    assert list(ds["t"].values) == [1.0, 1.5, 2.0, 3.0]
    g = ds["gdot"].values
    assert np.isnan(g[0, 1]) and g[0, 2] == 0.4 and g[1, 1] == 0.9 and np.isnan(g[1, 0])
    assert ds["gdot"].attrs["units"] == "1/min" and ds["sigma_ext"].attrs["units"] == "kPa"
    assert "gamma" not in ds


def test_units_argument_and_percent_strain(tmp_path):
    text = "t;sigma_ext;gamma\n0.1;10;1.5\n0.2;10;2.5\n"
    ds = hlcreep.read_curves(_write(tmp_path, text), kind="creep",
                             units={"t": "s", "sigma_ext": "Pa", "gamma": "%"})
    assert ds["gamma"].values[0, 1] == pytest.approx(0.025)
    assert ds["gamma"].attrs["units"] == "1"


def test_startup_and_flow_curve_layout(tmp_path):
    su = hlcreep.read_curves(_write(tmp_path, "t [s], gdot [1/s], sigma [Pa]\n"
                                              "0.5, 0.1, 3\n1.0, 0.1, 5\n0.5, 1, 9\n"), kind="startup")
    assert su["sigma"].dims == ("gdot", "t") and list(su["gdot"].values) == [0.1, 1.0]
    fc = hlcreep.read_curves(_write(tmp_path, "gdot [1/s], sigma [Pa]\n1, 30\n0.01, 20\n0.1, 25\n",
                                    "fc.csv"), kind="flow_curve")
    assert fc["sigma"].dims == ("gdot",) and list(fc["gdot"].values) == [0.01, 0.1, 1.0]
    assert list(fc["sigma"].values) == [20.0, 25.0, 30.0]


def test_dataframe_input_reports_rows():
    df = pd.DataFrame({"t [s]": [0.1, 0.2, 0.3], "sigma_ext [Pa]": [5.0] * 3,
                       "gdot [1/s]": [1.0, np.nan, 2.0]})
    with pytest.raises(ValueError, match=r"column 'gdot', row 2\b"):
        hlcreep.read_curves(df, kind="creep")


@pytest.mark.parametrize("text,kind,pattern", [
    # missing units
    ("t [s], sigma_ext [Pa], gdot\n0.1, 5, 1\n", "creep", r"column 'gdot' .*has no units"),
    # NaN / text
    ("t [s], sigma_ext [Pa], gdot [1/s]\n0.1, 5, 1\n0.2, 5, nan\n", "creep",
     r"column 'gdot', row 2 \(line 3 of d\.csv\).*not a finite number"),
    ("t [s], sigma_ext [Pa], gdot [1/s]\n0.1, 5, 1\n0.2, 5,\n", "creep",
     r"column 'gdot', row 2 \(line 3"),
    # duplicate and non-monotonic times (the comment line shifts the line number)
    ("# c\nt [s], sigma_ext [Pa], gdot [1/s]\n0.1, 5, 1\n0.2, 5, 1\n0.2, 5, 1\n", "creep",
     r"column 't', row 3 \(line 5 of d\.csv\): duplicate time"),
    ("t [s], sigma_ext [Pa], gdot [1/s]\n0.1, 5, 1\n0.3, 5, 1\n0.2, 5, 1\n", "creep",
     r"column 't', row 3 .*time decreases"),
    ("t [s], sigma_ext [Pa], gdot [1/s]\n-0.1, 5, 1\n0.3, 5, 1\n", "creep",
     r"column 't', row 1 .*>= 0"),
    # negative rate for positive stress
    ("t [s], sigma_ext [Pa], gdot [1/s]\n0.1, 5, 1\n0.2, 5, -0.5\n", "creep",
     r"column 'gdot', row 2 .*negative or zero rate at positive stress"),
    ("t [s], sigma_ext [Pa], gdot [1/s]\n0.1, -5, 1\n", "creep", r"column 'sigma_ext', row 1"),
    ("t [s], gdot [1/s], sigma [Pa]\n0.1, -1, 1\n", "startup", r"column 'gdot', row 1 .*negative"),
    # units that are not understood or do not match
    ("t [s], sigma_ext [psi], gdot [1/s]\n0.1, 5, 1\n", "creep", r"column 'sigma_ext'.*psi"),
    ("t [s], sigma_ext [Pa], gdot [1/min]\n0.1, 5, 1\n", "creep",
     r"column 'gdot'.*do not match the time units 's'"),
    ("t [fortnight], sigma_ext [Pa], gdot [1/s]\n0.1, 5, 1\n", "creep", r"column 't'.*fortnight"),
    # missing columns, duplicate rates of a flow curve
    ("t [s], gdot [1/s]\n0.1, 1\n", "creep", r"no column 'sigma_ext'"),
    ("t [s], sigma_ext [Pa]\n0.1, 1\n", "creep", r"no measured column.*gdot or gamma"),
    ("gdot [1/s], sigma [Pa]\n1, 3\n0.1, 2\n1, 4\n", "flow_curve",
     r"column 'gdot', row 3 .*duplicate shear rate \(also at row 1"),
])
def test_bad_data_name_column_and_row(tmp_path, text, kind, pattern):
    with pytest.raises(ValueError, match=pattern):
        hlcreep.read_curves(_write(tmp_path, text), kind=kind)


def test_bad_arguments(tmp_path):
    p = _write(tmp_path, "t [s], sigma_ext [Pa], gdot [1/s]\n0.1, 5, 1\n")
    with pytest.raises(ValueError, match="kind must be one of"):
        hlcreep.read_curves(p, kind="oscillatory")
    with pytest.raises(ValueError, match="does not exist"):
        hlcreep.read_curves(str(tmp_path / "nope.csv"), kind="creep")
    with pytest.raises(ValueError, match="units: 'G0' is not a column"):
        hlcreep.read_curves(p, kind="creep", units={"G0": "Pa"})
