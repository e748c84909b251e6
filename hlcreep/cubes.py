"""Combine the run store's batch files into one cube per protocol.

A cube is one Dataset over ``(*param_dims, sample_dim)``, e.g.
``(alpha, s_d, dsigma, t)`` for creep.  The union of several scenes' sweeps is in
general *not* a full grid: the cube spans the outer product of the coordinate
values that occur, every point that was not run is NaN, and the boolean
variable ``was_run`` says which points hold data.  Runs that stopped early
(steady flow, arrest) are padded with NaN to the common sample grid (the union
of all runs' samples, unified to ~12 digits).

Coordinates are the points' parameters as the pipeline names them, so that
``ds.sel(alpha=0.3, s_d=0.28, dsigma=0.2, method="nearest", tolerance=1e-9)``
selects exactly one run.  Quantities a whole sweep shares are global
attributes, the others variables over the parameter dims; the time series keep
the store's precision (float32 by default).
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._version import __version__
from .results import describe, load_results

__all__ = ["combine_batches", "cube_chunks", "open_cube", "round_sample"]

#: attributes of a batch file that describe the file, not the runs
_FILE_ATTRS = ("batch", "n_points", "history", "title", "store_format", "Conventions", "source",
               "references")


def round_sample(x):
    """Sample values rounded to 40 mantissa bits (~12 digits), to unify grids that
    differ by round-off; vectorised and deterministic."""
    x = np.asarray(x, dtype=np.float64)
    m, e = np.frexp(x)
    return np.ldexp(np.round(m * 2.0**40) / 2.0**40, e)


_round = round_sample


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return type(a) is type(b) and a == b


def combine_batches(batches, param_dims, sample_dim="t", *, provenance=None, title=None):
    """One cube from the batch files (:mod:`hlcreep.workflow.batches`) of one
    protocol: paths, or the Datasets already read."""
    batches = list(batches)
    if not batches:
        raise ValueError("combine_batches: no batch files")
    param_dims = tuple(param_dims)
    last = param_dims[-1]
    files = [b if isinstance(b, xr.Dataset) else load_results(b) for b in batches]
    paths = [b.encoding.get("source", f"batch {i}") if isinstance(b, xr.Dataset) else b
             for i, b in enumerate(batches)]

    coords = {d: set() for d in param_dims}
    samples, keys = [], set()
    series, scalars, var_attrs = {}, {}, {}
    for p, ds in zip(paths, files):
        for d in param_dims:
            if d not in ds.coords:
                raise KeyError(f"{p}: batch file has no coordinate {d!r}")
            coords[d].update(np.atleast_1d(ds[d].values).tolist())
        samples.append(np.asarray(ds[sample_dim].values, dtype=np.float64))
        for name, var in ds.data_vars.items():
            if var.dims == (last, sample_dim):
                series.setdefault(name, var.dtype)
            elif var.dims == (last,):
                scalars.setdefault(name, var.dtype)
            else:
                continue
            var_attrs.setdefault(name, dict(var.attrs))
        for k in ds["point_key"].values.tolist():
            if k in keys:
                raise ValueError(f"combine_batches: point {k} is in two batch files")
            keys.add(k)
    cvals = {d: np.array(sorted(coords[d]), dtype=np.float64) for d in param_dims}
    index = {d: {v: i for i, v in enumerate(cvals[d])} for d in param_dims}
    allr = np.concatenate([_round(s) for s in samples])
    union, first = np.unique(allr, return_index=True)
    sample = np.concatenate(samples)[first]
    shape = tuple(cvals[d].size for d in param_dims)

    data = {name: np.full(shape + (union.size,), np.nan, dtype=dt) for name, dt in series.items()}
    sdata = {}
    for name, dt in scalars.items():
        sdata[name] = (np.full(shape, "", dtype=object) if dt.kind in "OUS"
                       else np.full(shape, np.nan))
    # attributes: constant over the cube -> global, else a variable over the parameters
    attr_names = []
    for ds in files:
        attr_names += [a for a in ds.attrs if a not in attr_names and a not in _FILE_ATTRS]
    from .workflow.batches import PER_POINT

    glob, varying = {}, []
    for a in attr_names:
        vals = [ds.attrs.get(a) for ds in files]
        if a not in PER_POINT and all(v is not None and _same(v, vals[0]) for v in vals):
            glob[a] = vals[0]
        elif a not in scalars:
            varying.append(a)
    for a in varying:
        vals = [ds.attrs.get(a) for ds in files]
        numeric = all(isinstance(v, (int, float, np.number)) or v is None for v in vals)
        sdata.setdefault(a, np.full(shape, np.nan) if numeric else np.full(shape, "", dtype=object))
    was_run = np.zeros(shape, dtype=bool)

    for ds in files:
        fixed = tuple(index[d][float(ds[d].values)] for d in param_dims[:-1])
        li = np.array([index[last][v] for v in ds[last].values.tolist()], dtype=np.intp)
        si = np.searchsorted(union, _round(ds[sample_dim].values))
        sel = fixed + (li,)
        was_run[sel] = True
        for name in series:
            if name in ds:
                block = data[name][sel]  # (n_last, n_union) copy
                block[:, si] = ds[name].values
                data[name][sel] = block
        for name in scalars:
            if name in ds:
                sdata[name][sel] = ds[name].values
            elif ds.attrs.get(name) is not None:  # constant over that batch
                sdata[name][sel] = ds.attrs[name]
        for a in varying:
            v = ds.attrs.get(a)
            if v is not None:
                sdata[a][sel] = v

    cube = xr.Dataset(coords={**cvals, sample_dim: sample})
    for name, arr in data.items():
        cube[name] = (param_dims + (sample_dim,), arr, var_attrs.get(name, {}))
    for name, arr in sdata.items():
        if arr.dtype == object:
            arr = arr.astype(str)
        attrs = var_attrs.get(name)
        if attrs is None:
            units, long_name = describe(name)
            attrs = {"long_name": long_name or f"run attribute {name}"}
            if units:
                attrs["units"] = units
        cube[name if name not in cube else f"run_{name}"] = (param_dims, arr, attrs)
    cube["was_run"] = (param_dims, was_run, {"long_name": describe("was_run")[1]})
    cube.attrs.update(glob)
    cube.attrs.update(
        title=title or f"hlcreep cube over {', '.join(param_dims)}",
        hlcreep_version=__version__,
        n_runs=int(was_run.sum()),
        n_grid_points=int(was_run.size),
        full_grid=int(bool(was_run.all())),
    )
    cube.attrs.update(provenance or {})
    return cube


def cube_chunks(cube):
    """netCDF chunk sizes: one chunk per row (all but the last parameter fixed)."""
    out = {}
    for name, var in cube.variables.items():
        if var.ndim >= 2 and name not in cube.dims:
            out[name] = tuple(1 if i < var.ndim - 2 else n for i, n in enumerate(var.shape))
    return out


def open_cube(path, lazy=True):
    """Open a cube; ``lazy=True`` gives dask arrays chunked as stored."""
    from .results import open_results

    return open_results(path, chunks={} if lazy else None)
