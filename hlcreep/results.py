"""Metadata and netCDF I/O: the one place where hlcreep's files get their
CF attributes and are written.

* :data:`VARIABLES` is the table of every variable, coordinate and per-run
  quantity hlcreep writes: name -> (model units, long_name).  Model units name
  the scales of the HL model (``tau``, ``sigma_c``, ...).
* :func:`annotate` attaches those to an in-memory Dataset (model units kept).
* :func:`to_cf` turns a Dataset into its on-disk form, CF-1.8 with units
  UDUNITS accepts: a quantity in model units is dimensionless, so it is written
  with ``units = "1"`` and the scale in ``units_scale`` (``"1/tau"``,
  ``"sigma_c^2"``...); coordinates carry no ``_FillValue``; every variable has a
  ``long_name``; flag variables are integers whose ``flag_values`` have the
  variable's type; the global attributes carry ``Conventions``, ``title``,
  ``history``, ``source``, ``references`` and the package version.
* :func:`write_netcdf` writes atomically and refuses to replace what it should
  not: a symbolic link, a device, a directory or any other non-regular file is
  never replaced, and an existing regular file only with ``overwrite=True``.

netCDF attributes cannot hold dicts, None or bools: :func:`netcdf_safe` maps
those to str and int (dicts and lists as JSON).
"""

from __future__ import annotations

import datetime as _dt
import errno
import json
import os
import re
import secrets
import stat
import threading
from pathlib import Path

import numpy as np

from ._version import __version__

# HDF5 (under netCDF4) is not thread-safe, and the pipeline runs its jobs in
# threads of one process (it segfaulted in libhdf5 without this lock): every
# open, read and write of a netCDF file in hlcreep goes through this lock.
NETCDF_LOCK = threading.RLock()

CONVENTIONS = "CF-1.8"
REFERENCES = (
    "C. Liu, K. Martens, J.-L. Barrat, Mean-field scenario for the athermal creep "
    "dynamics of yield stress fluids, Phys. Rev. Lett. 120, 028004 (2018), "
    "doi:10.1103/PhysRevLett.120.028004"
)

#: name -> (units in the model's scales, long_name), for run variables, cube
#: coordinates and per-run quantities alike
VARIABLES = {
    # time series of a run
    "t": ("tau", "time since the protocol started"),
    # creep observables located on the solver's steps (run attributes; hlcreep.runner)
    "tau_m_steps": ("tau", "time of the first minimum of the strain rate, on the solver's steps"),
    "gdot_min_steps": ("1/tau", "minimum strain rate, on the solver's steps"),
    "tau_f_steps": ("tau", "fluidisation time, on the solver's steps"),
    "slope_f_steps": ("1", "maximum log-slope of the strain rate, on the solver's steps"),
    "gdot_f_steps": ("1/tau", "strain rate at the fluidisation time, on the solver's steps"),
    "gamma_f_steps": ("1", "strain at the fluidisation time, on the solver's steps"),
    "gdot": ("1/tau", "strain rate"),
    "gdot_q": ("1/tau", "strain rate of the never-activated sites (first-activation split, paper Eq. 4)"),
    "gamma": ("1", "accumulated strain, int_0^t gdot dt"),
    "Gamma": ("1/tau", "plastic activity rate, (1/tau) int_{|s|>sigma_c} P ds"),
    "Gamma_q": ("1/tau", "plastic activity rate of the never-activated sites"),
    "D": ("sigma_c^2/tau", "stress diffusion coefficient, alpha * Gamma"),
    "D_q": ("sigma_c^2/tau", "stress diffusion coefficient of the first-activation split"),
    "dlngdot_dlnt": ("1", "logarithmic slope d ln gdot / d ln t, from the right-hand side "
                     "(NaN where gdot is exactly 0)"),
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
    # sweep parameters (cube coordinates)
    "alpha": ("1", "mechanical coupling strength alpha"),
    "s_d": ("sigma_c", "standard deviation of the initial stress distribution s_d"),
    "dsigma": ("sigma_c", "applied stress above the dynamic yield stress, sigma_ext - sigma_y"),
    "strain": ("1", "imposed strain"),
    # per-run quantities
    "sigma_ext": ("sigma_c", "applied stress"),
    "sigma_y": ("sigma_c", "dynamic yield stress sigma_y(alpha)"),
    "sigma_steady": ("sigma_c", "exact stationary stress at the imposed rate"),
    "stop_reason": (None, "why the run stopped (t_end, steady, arrested)"),
    "t_stop": ("tau", "time at which the run stopped"),
    "gdot_steady": ("1/tau", "exact stationary strain rate at sigma_ext"),
    "n_steps": ("1", "accepted time steps"),
    "n_rejected": ("1", "rejected time steps"),
    "err_est": ("1", "largest local error estimate of the step controller, in units of the tolerance"),
    "wall_time": ("s", "wall time of the run (solver, error-estimate companion and set-up)"),
    "kernel_time": ("s", "wall time of the compiled time loop"),
    "h_min": ("sigma_c", "smallest cell width"),
    "h_in": ("sigma_c", "cell width inside the yield surface"),
    "h_out": ("sigma_c", "cell width beyond the yield surface"),
    "L": ("sigma_c", "half-width of the stress domain"),
    "n_cells": ("1", "number of cells"),
    "rtol": ("1", "relative tolerance of the solver"),
    "atol": ("1", "absolute tolerance of the solver"),
    "ell_min": ("sigma_c", "thinnest absorbing layer beyond sigma_c met during the run"),
    "negativity": ("1", "most negative density over the run, relative to the largest"),
    "err_est_gdot": ("1", "estimated relative error of gdot (companion run at 10 x rtol)"),
    "err_est_sigma": ("1", "estimated relative error of sigma (companion run at 10 x rtol)"),
    "was_run": (None, "point was run (False: padding of a sweep union that is not a full grid)"),
    "point_key": (None, "hash of the point's parameters, options and code version"),
}

#: name -> (units, meaning) of the attributes a run carries that :data:`VARIABLES`
#: does not name; with those two tables and the runs' own ``<name>_description``
#: attributes, :func:`describe_attribute` documents every attribute of a run (the
#: documentation's page of what a run returns is generated from it)
RUN_ATTRIBUTES = {
    # the model and the program
    "sigma_c": ("stress", "local yield threshold: the unit of stress of the run"),
    "G0": ("stress", "shear modulus"),
    "tau": ("time", "plastic time (sites beyond the threshold yield at rate 1/tau)"),
    "program": (None, "the loading program that ran, one JSON object per stage"),
    "initial_state": (None, "the initial state, as JSON"),
    "initial_condition": (None, "kind of the initial state (gaussian, stationary, density, ...)"),
    "protocol": (None, "the preset that built the program (creep, startup, ...), or program"),
    "scheme": (None, "fv (finite volumes) or paper (the paper's explicit scheme)"),
    "solver_version": (None, "version of the numerics; the pipeline reruns runs when it changes"),
    "method": (None, "the discretisation and integrator, in words"),
    "hlcreep_version": (None, "the package version that made the run"),
    "Conventions": (None, "the CF conventions the Dataset follows"),
    "gdot": ("1/tau", "imposed strain rate (start-up)"),
    "limiter": (None, "limiter of the advective faces under an imposed rate"),
    # accuracy and budget
    "tol": ("1", "requested relative accuracy of the outputs"),
    "tol_attempts": ("1", "attempts (mesh and step tolerance) made to meet tol"),
    "attempt_mesh_scales": ("1", "mesh scale of each attempt"),
    "attempt_n_cells": ("1", "cells of each attempt's mesh"),
    "mesh_scale": ("1", "cell widths as a multiple of the default mesh's (the last attempt)"),
    "grid_ratio": ("1", "growth factor of neighbouring cell widths toward the threshold"),
    "mesh_refinements": ("1", "repetitions with a smaller h_min for a thin absorbing layer"),
    "max_cells": ("1", "budget: the largest mesh"),
    "max_steps": ("1", "budget: steps of one kernel call"),
    "max_wall": ("s", "budget: kernel seconds of the whole run, summed over threads"),
    "threads": ("1", "solves of an extrapolated attempt run side by side"),
    "estimated_cells": ("1", "cells predicted before any work"),
    "estimated_steps": ("1", "steps predicted before any work"),
    "estimated_kernel_time": ("s", "kernel time predicted before any work"),
    "predicted_kernel_time": ("s", "paper scheme: kernel time predicted from a probe's cost "
                              "of a step, checked against max_wall before the run"),
    "companion_kernel_time": ("s", "kernel time of the error-estimate companion run"),
    "total_kernel_time": ("s", "kernel time of every attempt and companion"),
    "discarded_kernel_time": ("s", "kernel time of attempts discarded by a refinement"),
    "companion_rtol": ("1", "step tolerance of the companion run"),
    "companion_n_cells": ("1", "cells of the companion run's mesh"),
    "companion_stop_reason": (None, "why the companion run stopped"),
    "err_est_gamma": ("1", "estimated relative error of gamma (see err_est_gdot)"),
    "extrapolation_method": (None, "the extrapolation of a run below tol = 3e-4 (Richardson, Romberg)"),
    "extrapolation_n_cells": ("1", "cells of each mesh of the extrapolation"),
    "extrapolation_n_steps": ("1", "steps of each solve of the extrapolation"),
    "extrapolation_nested": ("1", "1: the coarser meshes merge the finest mesh's cells"),
    "extrapolation_rtol": ("1", "step tolerances of the extrapolation's solves"),
    "extrapolation_time_corrected": ("1", "1: the time error was removed by a further solve"),
    # outputs, stages and invariants
    "n_outputs_requested": ("1", "output times requested"),
    "stage_n_outputs_skipped": ("1", "per stage, requested output times not reached (see n_outputs_skipped)"),
    "stage_start_times": ("tau", "start time of each stage"),
    "stage_end_times": ("tau", "end time of each stage"),
    "stage_ends": (None, "how each stage ended (t_end: its duration, or the event), JSON"),
    "stage_n_steps": ("1", "accepted steps of each stage"),
    "stage_elastic_steps": ("sigma_c", "the elastic stress step each stage began with"),
    "t_final": ("tau", "time of the final state"),
    "gamma_final": ("1", "strain of the final state"),
    "mass_drift_step": ("1", "largest change of the mass in one step, before its projection"),
    "mean_drift_step": ("1", "largest relative change of the imposed mean stress in one step"),
    "mass_error_final": ("1", "mass error of the final state, abs(sum h P - 1)"),
    "mean_error_final": ("1", "relative error of the final state's mean stress"),
    "speculative_kernel_time": ("s", "kernel seconds of comparison runs redone after a refinement"),
    # the presets' own parameters and results
    "t_relax": ("tau", "relaxation: duration of the rest"),
    "sigma_start": ("sigma_c", "relaxation: the stress at the start of the rest"),
    "sigma_residual": ("sigma_c", "relaxation, aged creep: the stress left at the end of the rest"),
    "t_load": ("tau", "recovery: loading time"),
    "t_recover": ("tau", "recovery: time after the release"),
    "gamma_load": ("1", "recovery: strain at the end of the loading"),
    "gamma_recovered": ("1", "recovery: gamma_load - gamma_final"),
    "gdot_pre": ("1/tau", "aged creep: pre-shear rate"),
    "t_pre": ("tau", "aged creep: duration of a start-up pre-shear (NaN: the exact steady state)"),
    "t_w": ("tau", "aged creep: waiting time at rest"),
    "t_creep_start": ("tau", "aged creep: start of the creep stage"),
    "control": (None, "oscillation: strain or stress control"),
    "amplitude": (None, "oscillation: gamma0 (strain control) or sigma0 (stress control)"),
    "omega": ("1/tau", "oscillation: angular frequency"),
    "cycles": ("1", "oscillation: number of cycles"),
    "periodic_from_cycle": ("1", "oscillation: first cycle from which G* is periodic (-1: not reached)"),
    "periodic_tol": ("1", "oscillation: relative change of G* per cycle deemed periodic"),
    "stop_reason_q": (None, "first activation: why the never-activated population's run stopped"),
    "n_steps_q": ("1", "first activation: accepted steps of the never-activated population's run"),
    "N": ("1", "paper scheme: grid points on the periodic domain"),
    "dt": ("tau", "paper scheme: time step"),
    "xi1": ("sigma_c", "paper scheme: width of the smoothed delta, exp(-s^2 / xi1^2)"),
    "xi2": ("1/sigma_c", "paper scheme: steepness of the tanh-smoothed threshold theta"),
}


#: the HL model's unit scales; a units string built from these alone is dimensionless
_MODEL_UNIT = re.compile(r"^(?=.*(?:tau|sigma_c|G0))(?:tau|sigma_c|G0|\^n|[\s()*/^.\-0-9])+$")

#: name suffixes the pipeline and the error estimate add to a base variable
_SUFFIXES = {
    "_companion": "{} of the error-estimate companion run (10 x rtol, coarser mesh)",
    "_err_est": "estimated error of {} (|run - companion| / 4)",
    "_min": "minimum over the run of {}",
    "_max": "maximum over the run of {}",
}


def netcdf_safe(value):
    """Convert an attribute value to something netCDF accepts (str, int, float, arrays)."""
    if value is None:
        return ""
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.floating):
        return float(value)
    if isinstance(value, np.ndarray):
        return value
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, default=float)
    return value


def build_dataset(data_vars, coords):
    """``xr.Dataset(data_vars, coords=coords)`` for variables given as ``(dims, array)``
    and 1-D dimension coordinates given as arrays, built without the constructor's
    merge and alignment: every run's Dataset is built once from arrays that are
    consistent by construction, and the general constructor took 0.29 ms of a 3 ms
    creep run (measured).  The result is identical (tested); a dimension whose sizes
    disagree is refused as the constructor would."""
    import xarray as xr

    construct = getattr(xr.Dataset, "_construct_direct", None)
    if construct is None:  # not in this xarray: the general path
        return xr.Dataset(data_vars, coords=coords)
    from xarray.indexes import PandasIndex

    variables, indexes, dims = {}, {}, {}

    def size_of(dim, n, name):
        if dims.setdefault(dim, n) != n:
            raise ValueError(f"conflicting sizes for dimension {dim!r}: {dims[dim]} and "
                             f"{n} (variable {name!r})")

    for name, values in coords.items():
        index = PandasIndex(np.asarray(values), name)
        variables.update(index.create_variables())
        indexes[name] = index
        size_of(name, variables[name].size, name)
    for name, (vdims, values) in data_vars.items():
        var = xr.Variable(vdims, values)
        for dim, n in zip(var.dims, var.shape):
            size_of(dim, n, name)
        variables[name] = var
    return construct(variables, set(coords), dims=dims, indexes=indexes)


def describe(name):
    """(model units, long_name) of a variable name, also for suffixed names such as
    ``gdot_companion``; (None, None) when the table does not know it."""
    if name in VARIABLES:
        return VARIABLES[name]
    for suffix, fmt in _SUFFIXES.items():
        base = name[: -len(suffix)] if name.endswith(suffix) else None
        if base and base in VARIABLES:
            units, long_name = VARIABLES[base]  # an absolute error has its quantity's units
            return units, fmt.format(long_name)
    return None, None


def describe_attribute(name, attrs=None):
    """(units, meaning) of a run attribute: from :data:`VARIABLES` (with its
    suffixes), :data:`RUN_ATTRIBUTES`, or the run's own ``<name>_description`` in
    ``attrs`` (and ``steps_description`` / ``invariants_description`` for the
    attributes they describe together); (None, None) when none knows it."""
    attrs = {} if attrs is None else attrs
    units, meaning = describe(name)
    if meaning is None and name in RUN_ATTRIBUTES:
        units, meaning = RUN_ATTRIBUTES[name]
    own = attrs.get(f"{name}_description")
    if own:
        meaning = f"{meaning}: {own}" if meaning else own
    if meaning is None and re.fullmatch(r"\w+_steps(_companion)?", name) and "steps_description" in attrs:
        meaning = attrs["steps_description"]
    return units, meaning


def annotate(ds):
    """Attach units/long_name to every known variable and coordinate (in place), make
    the global attributes netCDF-safe and stamp the package version."""
    # ds.variables[name] is the Variable itself; ds[name] would build a DataArray each time
    for name, var in ds.variables.items():
        units, long_name = describe(name)
        if long_name is not None and "long_name" not in var.attrs:
            var.attrs["long_name"] = long_name
        if units is not None and "units" not in var.attrs:
            var.attrs["units"] = units
    ds.attrs = {k: netcdf_safe(v) for k, v in ds.attrs.items()}
    ds.attrs.setdefault("hlcreep_version", __version__)
    ds.attrs.setdefault("Conventions", CONVENTIONS)
    return ds


def cf_units(units):
    """(UDUNITS units, units_scale or None) for a units string: model units -> ("1", scale)."""
    if units is None:
        return None, None
    units = str(units).strip()
    if _MODEL_UNIT.match(units):
        return "1", units
    return units, None


def _flag_fix(var):
    """Flag variables as int32 with int32 flag_values; NaN (no data) becomes a
    ``no_data`` code, appended to the meanings when missing."""
    meanings = str(var.attrs["flag_meanings"]).split()
    values = np.asarray(var.attrs.get("flag_values", np.arange(len(meanings))), dtype=np.int32)
    data = np.asarray(var.values)
    if data.dtype.kind == "f":
        missing = ~np.isfinite(data)
        if missing.any():
            if "no_data" not in meanings:
                meanings.append("no_data")
                values = np.append(values, np.int32(values.max(initial=-1) + 1))
            code = values[meanings.index("no_data")]
            data = np.where(missing, code, data)
        var = var.copy(data=data.astype(np.int32))
    elif data.dtype != np.int32:
        var = var.copy(data=data.astype(np.int32))
    var.attrs["flag_values"] = values
    var.attrs["flag_meanings"] = " ".join(meanings)
    return var


def flags_as_int(ds):
    """Every flag variable of ``ds`` (it has ``flag_meanings``) as int32 with a no_data code."""
    for name in list(ds.variables):
        var = ds.variables[name]
        if "flag_meanings" in var.attrs:
            ds[name] = _flag_fix(var)
    return ds


def history_line(what):
    """One ``history`` entry: UTC time, package version, what was written."""
    now = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ")
    return f"{now} hlcreep {__version__}: {what}"


def to_cf(ds, *, history=None, title=None):
    """The on-disk form of ``ds`` (a new Dataset; ``ds`` is left as it is)."""
    out = ds.copy(deep=False)
    for name in list(out.variables):
        var = out.variables[name]
        attrs = dict(var.attrs)
        units, long_name = describe(name)
        attrs.setdefault("long_name", long_name or name.replace("_", " "))
        if "units" not in attrs and units is not None and "flag_meanings" not in attrs:
            attrs["units"] = units
        if "units" in attrs:
            u, scale = cf_units(attrs["units"])
            attrs["units"] = u
            if scale is not None:
                attrs["units_scale"] = scale
            elif attrs.get("units_scale") is None:
                attrs.pop("units_scale", None)
        if "flag_meanings" in attrs:
            attrs.pop("units", None)  # CF: flags are not quantities
            attrs.pop("units_scale", None)
        attrs = {k: netcdf_safe(v) for k, v in attrs.items()}
        var.attrs = attrs
    flags_as_int(out)
    for name in list(out.variables):
        var = out.variables[name]
        if var.dtype.kind in "iu" and var.dtype.itemsize == 8:  # CF 1.8: no 64-bit integers
            vals = np.asarray(var.values)
            if vals.size == 0 or (vals.min() >= -2**31 and vals.max() < 2**31):
                out[name] = var.copy(data=vals.astype(np.int32))
    attrs = {k: netcdf_safe(v) for k, v in ds.attrs.items()}
    attrs["Conventions"] = CONVENTIONS
    attrs.setdefault("title", title or f"hlcreep {attrs.get('protocol', 'result')}")
    attrs.setdefault("source", f"hlcreep {__version__}")
    attrs.setdefault("references", REFERENCES)
    attrs.setdefault("hlcreep_version", __version__)
    line = history_line(history or "written by hlcreep.results.write_netcdf")
    old = str(attrs.get("history", "")).strip()
    attrs["history"] = f"{line}\n{old}" if old else line
    out.attrs = attrs
    return out


_COMPRESS_MIN = 512


def encoding_for(ds, *, compress=True, complevel=4, chunks=None):
    """netCDF encoding: zlib + shuffle for numeric data, no ``_FillValue`` on
    coordinates (CF), optional chunk sizes per variable."""
    enc = {}
    for name, var in ds.variables.items():
        e = {}
        if name in ds.dims or name in ds.coords:
            e["_FillValue"] = None
        # a compressed variable costs ~3 kB of HDF5 chunk index, a contiguous one
        # ~0.7 kB: small per-run vectors are stored contiguous
        if compress and var.dtype.kind in "fiu" and var.ndim and var.size >= _COMPRESS_MIN:
            e.update(zlib=True, complevel=complevel, shuffle=True)
        if chunks and name in chunks:
            e["chunksizes"] = chunks[name]
        if e:
            enc[name] = e
    return enc


# ----------------------------------------------------------------------------- safe targets
def check_target(path, *, overwrite=False):
    """The resolved target of a write, or an error if it must not be replaced.

    A new path is fine; an existing regular file only with ``overwrite``; a
    symbolic link, a directory, a device, a FIFO or a socket never (replacing
    the directory entry would destroy what it stood for).  The directory is
    resolved (symbolic links in it are followed), the last component is not.
    """
    path = Path(os.fspath(path))
    directory = Path(os.path.realpath(path.parent if str(path.parent) else "."))
    target = directory / path.name
    if not path.name or path.name in (".", ".."):
        raise IsADirectoryError(f"{path}: not a file name")
    try:
        st = os.lstat(target)
    except FileNotFoundError:
        return target
    mode = st.st_mode
    if stat.S_ISLNK(mode):
        raise FileExistsError(f"{path} is a symbolic link; refusing to replace it (remove it first)")
    if stat.S_ISDIR(mode):
        raise IsADirectoryError(f"{path} is a directory; refusing to replace it")
    if not stat.S_ISREG(mode):
        kind = ("character device" if stat.S_ISCHR(mode) else "block device" if stat.S_ISBLK(mode)
                else "FIFO" if stat.S_ISFIFO(mode) else "socket" if stat.S_ISSOCK(mode)
                else "special file")
        raise FileExistsError(f"{path} is a {kind}, not a regular file; refusing to replace it")
    if not overwrite:
        raise FileExistsError(f"{path} exists; pass overwrite=True (command line: --force) to replace it")
    return target


_TMP = re.compile(r"^\.(?P<name>.+)\.(?P<pid>\d+)\.[0-9a-f]{8}\.tmp(\.[A-Za-z0-9]+)?$")


def temp_name(target):
    """A temporary name beside ``target``, unique per writer (pid + random), hidden
    and not ending in .nc, so that nothing that globs for results picks it up."""
    target = Path(target)
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_stale_temps(target):
    """Remove temporary files of ``target`` left by writers that were killed (their
    pid no longer runs on this machine).  Returns the paths removed."""
    target = Path(target)
    removed = []
    try:
        entries = os.listdir(target.parent)
    except FileNotFoundError:
        return removed
    for entry in entries:
        m = _TMP.match(entry)
        if m and m["name"] == target.name and not _pid_alive(int(m["pid"])):
            try:
                os.unlink(target.parent / entry)
                removed.append(target.parent / entry)
            except FileNotFoundError:
                pass
    return removed


def _fsync_dir(directory):
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def publish(tmp, target, *, overwrite):
    """Move the finished ``tmp`` to ``target`` atomically.

    Without ``overwrite`` the move cannot clobber a file that appeared meanwhile
    (a hard link fails if the name exists); with it the target is checked again
    right before the rename.
    """
    tmp, target = Path(tmp), Path(target)
    if not overwrite:
        try:
            os.link(tmp, target)
        except FileExistsError:
            raise FileExistsError(f"{target} appeared while it was being written; not replaced") from None
        except OSError as exc:  # file systems without hard links
            if exc.errno not in (errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV,
                                 errno.EMLINK, errno.ENOSYS):
                raise
            check_target(target, overwrite=False)
            os.replace(tmp, target)
        else:
            os.unlink(tmp)
    else:
        check_target(target, overwrite=True)
        os.replace(tmp, target)
    _fsync_dir(target.parent)


def write_netcdf(ds, path, *, overwrite=False, compress=True, history=None, title=None,
                 chunks=None, cf=True):
    """Write a Dataset to a netCDF file atomically, in its CF-1.8 form.

    The target is checked before anything is written: a new path, or an existing
    regular file with ``overwrite=True`` (a symbolic link, a directory, a device or
    any other non-regular file is never replaced). The data go to a temporary file beside it (unique per writer), are
    flushed to disk and renamed; on any failure the temporary file is removed, so a
    killed or failed writer never leaves a half-written file under the final name.

    Parameters
    ----------
    ds : xarray.Dataset
        A run, a cube or an analysis.
    path : str or path-like
        The file to write.
    overwrite : bool, default False
        Replace an existing regular file.
    compress : bool, default True
        zlib-compress the variables.
    history : str, optional
        What was written: one line added to the ``history`` attribute.
    title : str, optional
        The ``title`` attribute.
    chunks : dict, optional
        netCDF chunk sizes per dimension.
    cf : bool, default True
        Write the CF form (quantities in model units as ``units = "1"`` with the
        scale in ``units_scale``, integer flags, no ``_FillValue`` on coordinates,
        ``Conventions``, ``history``, ``source``, ``references``); False writes the
        Dataset as it is.

    Returns
    -------
    str
        The path written.

    Raises
    ------
    FileExistsError
        ``path`` exists and ``overwrite`` is False, or is a symbolic link or
        another non-regular file.
    IsADirectoryError
        ``path`` is a directory or names none.

    Examples
    --------
    >>> import os, tempfile, hlcreep
    >>> ds = hlcreep.creep(0.3, 0.28, dsigma=0.2)
    >>> path = hlcreep.write_netcdf(ds, os.path.join(tempfile.mkdtemp(), "run.nc"))
    >>> back = hlcreep.open_results(path)
    >>> back.attrs["Conventions"], back.gdot.attrs["units_scale"]
    ('CF-1.8', '1/tau')
    >>> float(abs(back.gdot - ds.gdot).max())
    0.0
    """
    target = check_target(path, overwrite=overwrite)
    target.parent.mkdir(parents=True, exist_ok=True)
    if cf:
        ds = to_cf(annotate(ds.copy(deep=False)), history=history, title=title)
    enc = encoding_for(ds, compress=compress, chunks=chunks)
    remove_stale_temps(target)
    tmp = temp_name(target)
    try:
        with NETCDF_LOCK:
            ds.to_netcdf(tmp, engine="netcdf4", encoding=enc)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        publish(tmp, target, overwrite=overwrite)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return str(target)


def open_results(path, **kwargs):
    """Open a results file or cube written by hlcreep.

    Parameters
    ----------
    path : str or path-like
        A netCDF file: a run, a cube of the pipeline (``results/cubes/*.nc``) or
        an analysis.
    **kwargs
        Passed to :func:`xarray.open_dataset`; ``chunks={}`` opens it lazily with
        dask.

    Returns
    -------
    xarray.Dataset
        The file's contents (opened under the package's netCDF lock, since HDF5
        is not thread-safe).

    Examples
    --------
    See :func:`write_netcdf`.
    """
    import xarray as xr

    with NETCDF_LOCK:
        return xr.open_dataset(path, engine="netcdf4", **kwargs)


def load_results(path):
    """Read a whole results file into memory and close it."""
    import xarray as xr

    with NETCDF_LOCK, xr.open_dataset(path, engine="netcdf4") as ds:
        return ds.load()


__all__ = [
    "CONVENTIONS", "NETCDF_LOCK", "VARIABLES", "annotate", "check_target", "cf_units",
    "describe", "encoding_for", "flags_as_int", "history_line", "load_results", "netcdf_safe",
    "open_results", "publish", "remove_stale_temps", "temp_name", "to_cf", "write_netcdf",
]
