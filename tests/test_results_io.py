"""The metadata and netCDF module: CF form of the files, and writers that replace
only what they may (no symlink, device, directory or existing file clobbered)."""

from __future__ import annotations

import os
import stat
import threading

import numpy as np
import pytest
import xarray as xr

from hlcreep import results


def _ds(value=1.0, n=20):
    t = np.geomspace(1e-2, 1e2, n)
    return results.annotate(xr.Dataset(
        {"gdot": ("t", np.full(n, value)), "gamma": ("t", value * t),
         "sigma": ("t", np.full(n, 0.3))},
        coords={"t": t}, attrs={"protocol": "creep", "alpha": 0.3, "steady": True}))


def _read(path):
    return results.load_results(path)


def test_build_dataset_is_the_constructor_result():
    # the direct construction of a run's Dataset against xarray's own constructor,
    # on the shapes a run has: time series, snapshots on (t_snap, s), cells and faces
    rng = np.random.default_rng(1)
    data = {"gdot": ("t", rng.random(7)), "stage": ("t", np.arange(7, dtype=np.int32)),
            "P": (("t_snap", "s"), rng.random((2, 5))), "P_final": ("cell", rng.random(5)),
            "s_face": ("face", np.linspace(-1.0, 1.0, 6))}
    coords = {"t": np.geomspace(1e-2, 1e2, 7), "t_snap": np.array([1.0, 10.0]),
              "s": np.linspace(-0.8, 0.8, 5)}
    fast = results.build_dataset(data, coords)
    xr.testing.assert_identical(fast, xr.Dataset(data, coords=coords))
    assert set(fast.xindexes) == {"t", "t_snap", "s"}
    assert fast.gdot.sel(t=fast.t[3]).item() == data["gdot"][1][3]
    with pytest.raises(ValueError, match="dimension 't'"):
        results.build_dataset({"gdot": ("t", np.zeros(6))}, {"t": np.arange(7.0)})


# ------------------------------------------------------------------ CF form

def test_cf_units_are_udunits_with_the_scale_beside():
    cf = results.to_cf(_ds())
    assert cf["gdot"].attrs["units"] == "1" and cf["gdot"].attrs["units_scale"] == "1/tau"
    assert cf["t"].attrs["units"] == "1" and cf["t"].attrs["units_scale"] == "tau"
    assert cf["gamma"].attrs["units"] == "1" and "units_scale" not in cf["gamma"].attrs
    assert results.cf_units("sigma_c^2/tau") == ("1", "sigma_c^2/tau")
    assert results.cf_units("sigma_c tau^n") == ("1", "sigma_c tau^n")
    assert results.cf_units("s") == ("s", None)
    # the in-memory Dataset keeps its model units
    ds = _ds()
    results.to_cf(ds)
    assert ds["gdot"].attrs["units"] == "1/tau"


def test_written_file_has_no_fill_value_on_coordinates_and_long_names_everywhere(tmp_path):
    ds = _ds()
    ds["mystery"] = ("t", np.zeros(ds.sizes["t"]))
    path = results.write_netcdf(ds, tmp_path / "run.nc")
    import netCDF4

    with netCDF4.Dataset(path) as nc:
        assert "_FillValue" not in nc["t"].ncattrs()
        for name, var in nc.variables.items():
            assert "long_name" in var.ncattrs(), name
        assert nc.Conventions == "CF-1.8"
        for key in ("title", "history", "source", "references", "hlcreep_version"):
            assert str(nc.getncattr(key)), key
        assert nc.steady == 1  # a bool attribute, stored as an integer


def test_history_grows_by_one_line_per_write(tmp_path):
    p1 = results.write_netcdf(_ds(), tmp_path / "a.nc", history="first")
    p2 = results.write_netcdf(_read(p1), tmp_path / "b.nc", history="second")
    lines = _read(p2).attrs["history"].splitlines()
    assert len(lines) == 2 and lines[0].endswith("second") and lines[1].endswith("first")


def test_flag_variables_become_integers_with_a_no_data_code():
    codes = np.array([0.0, 1.0, np.nan])
    ds = xr.Dataset({"reason": ("x", codes, {"flag_values": np.arange(2, dtype=np.int32),
                                             "flag_meanings": "ok bad", "units": "1"})})
    cf = results.to_cf(ds)
    r = cf["reason"]
    assert r.dtype == np.int32 and r.attrs["flag_values"].dtype == np.int32
    assert r.attrs["flag_meanings"].split() == ["ok", "bad", "no_data"]
    assert list(r.values) == [0, 1, 2]
    assert "units" not in r.attrs


def test_64_bit_integers_are_written_as_32_bit(tmp_path):
    ds = xr.Dataset({"n_steps": ("x", np.array([1, 2], dtype=np.int64))})
    import netCDF4

    with netCDF4.Dataset(results.write_netcdf(ds, tmp_path / "i.nc")) as nc:
        assert nc["n_steps"].dtype == np.int32


# ------------------------------------------------------------------ safe targets

def test_refuses_to_replace_an_existing_file_unless_told(tmp_path):
    target = tmp_path / "run.nc"
    results.write_netcdf(_ds(1.0), target)
    before = target.read_bytes()
    with pytest.raises(FileExistsError, match="overwrite"):
        results.write_netcdf(_ds(2.0), target)
    assert target.read_bytes() == before
    results.write_netcdf(_ds(2.0), target, overwrite=True)
    assert float(_read(target).gdot[0]) == 2.0


@pytest.mark.parametrize("overwrite", [False, True])
def test_refuses_a_symlink_and_leaves_it_and_its_target(tmp_path, overwrite):
    real = tmp_path / "real.nc"
    results.write_netcdf(_ds(1.0), real)
    link = tmp_path / "link.nc"
    link.symlink_to(real)
    before = real.read_bytes()
    with pytest.raises(FileExistsError, match="symbolic link"):
        results.write_netcdf(_ds(2.0), link, overwrite=overwrite)
    assert link.is_symlink() and real.read_bytes() == before


def test_refuses_a_directory(tmp_path):
    (tmp_path / "d.nc").mkdir()
    with pytest.raises(IsADirectoryError):
        results.write_netcdf(_ds(), tmp_path / "d.nc", overwrite=True)
    assert (tmp_path / "d.nc").is_dir()


def test_refuses_a_fifo(tmp_path):
    fifo = tmp_path / "pipe.nc"
    os.mkfifo(fifo)
    with pytest.raises(FileExistsError, match="FIFO"):
        results.write_netcdf(_ds(), fifo, overwrite=True)
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)


def test_refuses_a_device_node(tmp_path):
    dev = tmp_path / "full.nc"
    try:
        os.mknod(dev, 0o600 | stat.S_IFCHR, os.makedev(1, 7))  # the /dev/full device
    except PermissionError:
        dev = "/dev/full"  # not allowed to make one: the system's own (refused before use)
    with pytest.raises(FileExistsError, match="character device"):
        results.write_netcdf(_ds(), dev, overwrite=True)
    assert stat.S_ISCHR(os.lstat(dev).st_mode)


def test_a_bad_target_is_refused_before_anything_is_computed(tmp_path):
    (tmp_path / "d.nc").mkdir()
    with pytest.raises(IsADirectoryError):
        results.check_target(tmp_path / "d.nc", overwrite=True)
    assert results.check_target(tmp_path / "new.nc") == tmp_path.resolve() / "new.nc"


def test_a_symlinked_directory_is_resolved(tmp_path):
    real = tmp_path / "real"
    real.mkdir()
    (tmp_path / "alias").symlink_to(real)
    path = results.write_netcdf(_ds(), tmp_path / "alias" / "run.nc")
    assert os.path.realpath(path) == str(real.resolve() / "run.nc")
    assert (real / "run.nc").is_file()


# ------------------------------------------------------------------ temporary files

def test_temporary_names_are_unique_per_writer(tmp_path):
    names = {results.temp_name(tmp_path / "x.nc") for _ in range(50)}
    assert len(names) == 50
    assert all(f".{os.getpid()}." in n.name and n.name.startswith(".x.nc.") for n in names)


def test_concurrent_writers_of_one_target_do_not_collide(tmp_path):
    target = tmp_path / "run.nc"
    errors = []

    def write(v):
        try:
            results.write_netcdf(_ds(v, n=2000), target, overwrite=True)
        except Exception as exc:  # noqa: BLE001
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(float(v),)) for v in range(6)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert not errors, errors
    assert float(_read(target).gdot[0]) in {float(v) for v in range(6)}
    assert not list(tmp_path.glob(".*tmp*"))


def test_a_failed_write_leaves_no_temporary_file_and_the_old_file(tmp_path, monkeypatch):
    target = tmp_path / "run.nc"
    results.write_netcdf(_ds(1.0), target)
    before = target.read_bytes()

    def broken(self, path, **kw):
        open(path, "wb").write(b"partial")
        raise OSError("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", broken)
    with pytest.raises(OSError, match="disk full"):
        results.write_netcdf(_ds(2.0), target, overwrite=True)
    assert target.read_bytes() == before
    assert not list(tmp_path.glob(".*tmp*"))


def test_temporary_files_of_killed_writers_are_removed(tmp_path):
    target = tmp_path / "run.nc"
    dead = 2**22 + 12345  # above pid_max on Linux by default: no such process
    stale = tmp_path / f".run.nc.{dead}.0123abcd.tmp"
    stale.write_bytes(b"half")
    mine = tmp_path / f".run.nc.{os.getpid()}.0123abcd.tmp"  # a live writer's: kept
    mine.write_bytes(b"half")
    results.write_netcdf(_ds(), target)
    assert not stale.exists() and mine.exists()
    figure = tmp_path / f".fig.pdf.{dead}.0123abcd.tmp.pdf"  # the figures keep their extension
    figure.write_bytes(b"half")
    assert results.remove_stale_temps(tmp_path / "fig.pdf") == [figure]


def test_netcdf_roundtrip_keeps_float64_by_default(tmp_path):
    ds = _ds(0.1234567890123)
    back = _read(results.write_netcdf(ds, tmp_path / "r.nc"))
    np.testing.assert_array_equal(back.gdot.values, ds.gdot.values)
