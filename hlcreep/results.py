"""Result Datasets: CF attributes, provenance, and atomic netCDF I/O.

netCDF attributes cannot hold dicts, None or bools: provenance goes in as
str, int and float (dicts as JSON strings).  Writes go to a temporary file in
the target directory, are flushed, and then renamed, so a killed job never
leaves a half-written file under the final name.
"""

import json
import os
import threading

import numpy as np

from ._version import __version__

# HDF5 (under netCDF4) is not thread-safe: the pipeline writes from two threads of
# one process (it segfaulted in libhdf5 without this lock).
NETCDF_LOCK = threading.Lock()

#: CF metadata of every variable a run can hold: name -> (units, long_name)
VARIABLES = {
    "t": ("tau", "time since the protocol started"),
    "gdot": ("1/tau", "strain rate"),
    "gdot_q": ("1/tau", "strain rate of the never-activated sites (first-activation split, paper Eq. 4)"),
    "gamma": ("1", "accumulated strain, int_0^t gdot dt"),
    "Gamma": ("1/tau", "plastic activity rate, (1/tau) int_{|s|>sigma_c} P ds"),
    "Gamma_q": ("1/tau", "plastic activity rate of the never-activated sites"),
    "D": ("sigma_c^2/tau", "stress diffusion coefficient, alpha * Gamma"),
    "D_q": ("sigma_c^2/tau", "stress diffusion coefficient of the first-activation split"),
    "dlngdot_dlnt": ("1", "logarithmic slope d ln gdot / d ln t, from the right-hand side"),
    "sigma": ("sigma_c", "macroscopic stress <s> = int s P ds"),
    "mass": ("1", "total probability int P ds"),
    "mass_q": ("1", "fraction of sites never activated, int P_q ds"),
    "s2": ("sigma_c^2", "second moment of the local stress, <s^2>"),
    "K": ("sigma_c^2", "int_{|s|>sigma_c} P (s^2 - 2 alpha) ds (supplement Eq. S2)"),
    "p_min": ("1/sigma_c", "minimum over cells of the probability density at the solver steps around t"),
    "P": ("1/sigma_c", "probability density of local stress (cell average)"),
    "s": ("sigma_c", "local stress (cell centre)"),
    "t_snap": ("tau", "snapshot time"),
    "stage": ("1", "index of the program stage the output belongs to"),
    "P_final": ("1/sigma_c", "probability density of local stress at the end of the run (cell "
                "average; with s_face the state a run continues from)"),
    "s_face": ("sigma_c", "cell faces of the final state's mesh"),
    "gdot_companion": ("1/tau", "strain rate of the companion run (error estimate)"),
    "gdot_err_est": ("1/tau", "estimated absolute error of gdot: |gdot - gdot_companion| / 4"),
    "dlngdot_dlnt_companion": ("1", "d ln gdot / d ln t of the companion run (error estimate)"),
    "sigma_companion": ("sigma_c", "stress of the companion run (error estimate)"),
    "sigma_err_est": ("sigma_c", "estimated absolute error of sigma: |sigma - sigma_companion| / 4"),
    "gamma_companion": ("1", "strain of the companion run (error estimate)"),
    "gamma_err_est": ("1", "estimated absolute error of gamma: |gamma - gamma_companion| / 4"),
}


def netcdf_safe(value):
    """Convert an attribute value to something netCDF accepts (str, int, float)."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, default=float)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    return value


def annotate(ds):
    """Attach CF units/long_name to every known variable and coordinate (in place)."""
    # ds.variables[name] is the Variable itself; ds[name] would build a DataArray each time
    for name, var in ds.variables.items():
        if name in VARIABLES and "units" not in var.attrs:
            units, long_name = VARIABLES[name]
            var.attrs.update(units=units, long_name=long_name)
    ds.attrs = {k: netcdf_safe(v) for k, v in ds.attrs.items()}
    ds.attrs.setdefault("hlcreep_version", __version__)
    ds.attrs.setdefault("Conventions", "CF-1.10")
    return ds


def write_netcdf(ds, path, *, compress=True):
    """Write ``ds`` to ``path`` atomically (temporary file + rename)."""
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    os.makedirs(directory, exist_ok=True)
    ds = annotate(ds.copy())
    encoding = {}
    if compress:
        for name, var in ds.data_vars.items():
            if var.dtype.kind in "fiu":
                encoding[name] = {"zlib": True, "complevel": 4}
    # One fixed temporary name per target, which must not look like a result (*.nc)
    # to anything that globs: the rerun of a killed job overwrites and renames the
    # half-written file the kill left behind instead of leaving it there for good.
    tmp = os.path.join(directory, f".{os.path.basename(path)}.part")
    try:
        with NETCDF_LOCK:
            ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def open_results(path, **kwargs):
    """Open a results file or cube (lazily with dask when ``chunks`` is given)."""
    import xarray as xr

    with NETCDF_LOCK:
        return xr.open_dataset(path, engine="netcdf4", **kwargs)
