"""Combine per-run netCDF files into parameter cubes.

One file per run job (netCDF has no concurrent writers); this module gathers them
into one Dataset per protocol with named dimensions, e.g. ``(alpha, s_d, dsigma, t)``
for creep. The union of several scenes' sweeps is in general *not* a full grid: the
cube spans the outer product of the coordinate values that occur, every point that
was not run is NaN, and the boolean variable ``was_run`` says which points hold data.
Runs that stopped early (steady flow, arrest) are padded with NaN to the common
sample grid (the union of all runs' output times; every run uses the same
log-spaced grid ``t_k = 10**(k/ppd)``, so the union has no near-duplicates).

Cube coordinates are exact copies of the runs' parameters rounded as the pipeline's
file names are (4 decimals; 5 significant digits for rates), so that
``ds.sel(alpha=0.3, s_d=0.28, dsigma=0.2, method="nearest", tolerance=1e-9)`` works.
Attributes are netCDF-safe (str, int, float); provenance goes in global attrs.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import xarray as xr

from ._version import __version__

__all__ = [
    "COORD_ATTRS",
    "combine_runs",
    "write_cube",
    "open_cube",
    "round_param",
]

COORD_ATTRS = {
    "alpha": {"long_name": "mechanical coupling strength alpha", "units": "1"},
    "s_d": {
        "long_name": "standard deviation of the initial stress distribution s_d",
        "units": "sigma_c",
    },
    "dsigma": {
        "long_name": "applied stress above the dynamic yield stress, sigma_ext - sigma_y",
        "units": "sigma_c",
    },
    "gdot": {"long_name": "imposed strain rate", "units": "1/tau"},
    "t": {"long_name": "time", "units": "tau"},
    "gamma": {"long_name": "accumulated strain gdot*t (start-up)", "units": "1"},
}

#: run attributes that describe one run, not the cube: always stored as variables
PER_RUN_ATTRS = (
    "sigma_ext",
    "sigma_y",
    "stop_reason",
    "t_stop",
    "gdot_steady",
    "n_steps",
    "n_rejected",
    "err_est",
    "wall_time",
    "h_min",
    "n_cells",
)
PER_RUN_UNITS = {
    "sigma_ext": ("applied stress", "sigma_c"),
    "sigma_y": ("dynamic yield stress sigma_y(alpha)", "sigma_c"),
    "stop_reason": ("why the run stopped (t_end, steady, arrested)", None),
    "t_stop": ("time at which the run stopped", "tau"),
    "gdot_steady": ("exact stationary strain rate at sigma_ext", "1/tau"),
    "n_steps": ("accepted time steps", "1"),
    "n_rejected": ("rejected time steps", "1"),
    "err_est": ("solver error estimate", "1"),
    "wall_time": ("solver wall time", "s"),
    "h_min": ("smallest cell width", "sigma_c"),
    "n_cells": ("number of cells", "1"),
}


def round_param(name, value):
    """The rounding used for file names and cube coordinates."""
    value = float(value)
    if name == "gdot":
        return float(f"{value:.4e}")
    out = float(f"{value:.4f}")
    return 0.0 if out == 0 else out


def _round_sample(x):
    return np.array([float(f"{v:.12e}") for v in np.asarray(x, dtype=float)])


def _netcdf_safe(value):
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    if isinstance(value, (str, int, float)):
        return value
    if value is None:
        return "none"
    if isinstance(value, np.ndarray):
        return value
    return json.dumps(value, default=str, sort_keys=True)


def combine_runs(
    paths,
    param_dims,
    *,
    sample_dim="t",
    provenance=None,
    title=None,
):
    """Combine run files into one cube over ``(*param_dims, sample_dim)``.

    Parameters
    ----------
    paths : iterable of path-like
        One netCDF file per run; each carries its parameters as attributes named as
        ``param_dims`` and one-dimensional variables over ``sample_dim``.
    param_dims : sequence of str
        e.g. ``("alpha", "s_d", "dsigma")``.
    sample_dim : str
        the run's own dimension (``t`` for time series, ``gdot`` for flow curves).
    provenance : dict, optional
        extra global attributes (git commit, solver version, config hash...).

    Variables of other shapes (snapshots ``P(t_snap, s)``) are left out of the cube;
    they stay in the run files.
    """
    paths = [Path(p) for p in paths]
    if not paths:
        raise ValueError("combine_runs: no run files")
    param_dims = tuple(param_dims)
    runs = []
    for p in paths:
        with xr.open_dataset(p, engine="netcdf4") as ds:
            ds = ds.load()
        if sample_dim not in ds.dims:
            # e.g. start-up runs on the shared strain grid: make gamma the dimension
            if sample_dim not in ds.variables or ds[sample_dim].ndim != 1:
                raise KeyError(f"{p}: run file has no sample dimension {sample_dim!r}")
            old = ds[sample_dim].dims[0]
            ds = ds.set_coords(sample_dim).swap_dims({old: sample_dim}).reset_coords(old)
        key = []
        for dim in param_dims:
            if dim not in ds.attrs:
                raise KeyError(f"{p}: run file has no attribute {dim!r}")
            key.append(round_param(dim, ds.attrs[dim]))
        runs.append((tuple(key), ds, p))

    keys = [k for k, _, _ in runs]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"combine_runs: duplicate parameter points {dup}")

    coords = {d: np.array(sorted({k[i] for k in keys})) for i, d in enumerate(param_dims)}
    index = {d: {v: j for j, v in enumerate(coords[d])} for d in param_dims}
    samples = np.unique(
        np.concatenate([_round_sample(ds[sample_dim].values) for _, ds, _ in runs])
    )
    s_index = {v: j for j, v in enumerate(samples)}
    shape = tuple(len(coords[d]) for d in param_dims)

    # the variables: union over runs of the 1-D variables along sample_dim
    var_attrs, skipped = {}, set()
    for _, ds, _ in runs:
        for name, var in ds.data_vars.items():
            if name in param_dims:  # e.g. the constant gdot series of a start-up run
                continue
            if var.dims == (sample_dim,) and var.dtype.kind in "fiub":
                var_attrs.setdefault(name, dict(var.attrs))
            elif var.dims == ():
                var_attrs.setdefault(name, dict(var.attrs))
            else:
                skipped.add(name)
    data = {}
    for name in var_attrs:
        nd = runs[0][1][name].ndim if name in runs[0][1] else 1
        data[name] = np.full(shape + ((len(samples),) if nd else ()), np.nan)

    # attributes: constant -> global attrs, varying or per-run -> variables
    attr_names = []
    for _, ds, _ in runs:
        attr_names += [a for a in ds.attrs if a not in attr_names]
    per_run = []
    global_attrs = {}
    for a in attr_names:
        if a in param_dims:
            continue
        vals = [ds.attrs.get(a) for _, ds, _ in runs]
        same = all(_same(v, vals[0]) for v in vals)
        if a in PER_RUN_ATTRS or not same:
            per_run.append(a)
        else:
            global_attrs[a] = vals[0]
    attr_data = {}
    for a in per_run:
        vals = [ds.attrs.get(a) for _, ds, _ in runs]
        if all(isinstance(v, (int, float, np.number)) or v is None for v in vals):
            attr_data[a] = np.full(shape, np.nan)
        else:
            attr_data[a] = np.full(shape, "", dtype=object)
    was_run = np.zeros(shape, dtype=bool)

    for key, ds, _ in runs:
        ij = tuple(index[d][v] for d, v in zip(param_dims, key))
        was_run[ij] = True
        pos = np.array([s_index[v] for v in _round_sample(ds[sample_dim].values)], int)
        for name in var_attrs:
            if name not in ds:
                continue
            if ds[name].ndim:
                data[name][ij + (pos,)] = ds[name].values
            else:
                data[name][ij] = ds[name].values
        for a, arr in attr_data.items():
            v = ds.attrs.get(a)
            if v is None:
                continue
            arr[ij] = v if arr.dtype == object else float(v)

    cube = xr.Dataset(coords={**coords, sample_dim: samples})
    for name, arr in data.items():
        dims = param_dims + ((sample_dim,) if arr.ndim > len(param_dims) else ())
        cube[name] = (dims, arr, var_attrs[name])
    for a, arr in attr_data.items():
        if arr.dtype == object:
            arr = arr.astype(str)
        long_name, units = PER_RUN_UNITS.get(a, (f"run attribute {a}", None))
        attrs = {"long_name": long_name}
        if units:
            attrs["units"] = units
        name = a if a not in cube else f"run_{a}"
        cube[name] = (param_dims, arr, attrs)
    cube["was_run"] = (
        param_dims,
        was_run,
        {
            "long_name": "point was run (False: padding of a sweep union that is not a full grid)",
        },
    )
    for d in (*param_dims, sample_dim):
        cube[d].attrs.update(COORD_ATTRS.get(d, {}))
    cube.attrs.update({k: _netcdf_safe(v) for k, v in global_attrs.items()})
    cube.attrs.update(
        {
            "Conventions": "CF-1.8",
            "title": title or f"hlcreep cube over {', '.join(param_dims)}",
            "source": f"hlcreep {__version__}",
            "hlcreep_version": __version__,
            "n_runs": int(was_run.sum()),
            "n_grid_points": int(was_run.size),
            "full_grid": int(bool(was_run.all())),
            "skipped_variables": ",".join(sorted(skipped)),
        }
    )
    for k, v in (provenance or {}).items():
        cube.attrs[k] = _netcdf_safe(v)
    return cube


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    try:
        return bool(np.all(a == b)) and type(a) is type(b)
    except Exception:  # noqa: BLE001
        return False


def encoding(ds, complevel=4):
    """zlib compression, chunked along the parameter dims (one chunk per leading
    parameter combination, full extent along the last parameter dim and the sample dim)."""
    enc = {}
    for name, var in ds.variables.items():
        if var.dtype.kind in "OSU":
            continue
        e = {"zlib": True, "complevel": complevel}
        if var.ndim >= 2 and name not in ds.dims:
            e["chunksizes"] = tuple(
                1 if i < var.ndim - 2 else n for i, n in enumerate(var.shape)
            )
        enc[name] = e
    return enc


def write_cube(ds, path, complevel=4):
    """Write a cube atomically (temporary name in the same directory, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        ds.to_netcdf(tmp, engine="netcdf4", encoding=encoding(ds, complevel))
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def open_cube(path, lazy=True):
    """Open a cube; ``lazy=True`` gives dask arrays chunked as stored."""
    return xr.open_dataset(path, engine="netcdf4", chunks={} if lazy else None)
