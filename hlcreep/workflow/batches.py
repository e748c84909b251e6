"""The run store: one netCDF file per batch (a row of a sweep), written and checked.

A batch file holds the batch's points along the row's last axis and the
protocol's sample dimension (``t``, ``gamma`` or ``gdot``), the variables the
store keeps (:attr:`hlcreep.workflow.protocols.Protocol.store`, float32 unless
listed as float64: the solver's own error is ~1e-4 relative, float32 rounds at
6e-8), the minimum and maximum of every other time series (``mass_min``,
``sigma_max``...: invariants stay checkable), the runs' attributes (constant
ones as global attributes, the others as variables over the row) and for every
point its ``point_key``: a hash of its parameters, options, store format and
code version.

* :func:`run_batch` solves the points whose key is not already in the batch's
  previous file or another file of its row (a changed sweep reruns only its new
  points, also where it moves points between the scene groups of a row), locally
  or on a dask.distributed cluster, and writes the file atomically under a lock.
* :func:`check_batch` validates a file against the plan: readable, the format,
  protocol and batch expected, every point's key and the stored variables.
* :func:`checked_batches` is what a cube runs first: a bad file is removed and
  its batch solved again before the cube reads it.
"""

from __future__ import annotations

import json
import re
import time
import traceback
from pathlib import Path

import numpy as np

from hlcreep.cubes import round_sample

from .protocols import PROTOCOLS
from .sweeps import point_key

STORE_FORMAT = "hlcreep-batch-1"

#: run attributes that describe one run: variables of the cube even where a sweep agrees on them
PER_POINT = ("stop_reason", "t_stop", "n_steps", "n_rejected", "err_est", "wall_time",
             "kernel_time", "h_min", "n_cells", "sigma_ext", "sigma_y", "gdot_steady",
             "sigma_steady", "mesh_refinements", "ell_min", "negativity", "err_est_gdot",
             "err_est_sigma")


# ----------------------------------------------------------------------------- one point
def compact(protocol, coords, opts, ds, store, key):
    """The stored record of one solved point."""
    p = PROTOCOLS[protocol]
    sd = p.sample_dim
    if sd not in ds.dims:  # e.g. start-up: the strain gamma becomes the dimension
        old = ds[sd].dims[0]
        ds = ds.set_coords(sd).swap_dims({old: sd}).reset_coords(old)
    # ds.variables[name] is the Variable itself; ds[name] would build a DataArray
    var = ds.variables
    sample = np.asarray(var[sd].values, dtype=np.float64)
    axes = p.axis_names
    variables, var_attrs = {}, {}
    for name in store["variables"]:
        if name not in var or var[name].dims != (sd,):
            if name not in store.get("required", store["variables"]):
                continue  # e.g. no error-estimate companion in a paper-scheme run
            raise KeyError(f"{protocol} run has no variable {name!r} over {sd!r} "
                           f"(has {sorted(map(str, ds.data_vars))}); fix runs.variables")
        dtype = np.float64 if (store["dtype"] == "float64" or name in store["float64"]) else np.float32
        variables[name] = np.asarray(var[name].values).astype(dtype)
        var_attrs[name] = _kept_attrs(var[name].attrs)
    summary = {}
    for name in store.get("summaries", ()):
        v = var.get(name)
        if v is None or v.dims != (sd,) or v.dtype.kind not in "fiu":
            continue
        vals = np.asarray(v.values, dtype=np.float64)
        ok = np.isfinite(vals)
        summary[f"{name}_min"] = float(vals[ok].min()) if ok.any() else np.nan
        summary[f"{name}_max"] = float(vals[ok].max()) if ok.any() else np.nan
        for stat_name, what in (("min", "minimum"), ("max", "maximum")):
            var_attrs[f"{name}_{stat_name}"] = {
                "units": v.attrs.get("units", "1"), "summary_of": name, "summary": what,
                "long_name": f"{what} over the run of {v.attrs.get('long_name', name)}"}
    scalars = {}
    for name in store.get("scalars", ()):
        v = var.get(name)
        if v is None or v.ndim != 0:
            continue  # e.g. no power law at a static-yield point with n_power = 0
        val = v.values.item() if v.dtype.kind != "O" else str(v.values.item())
        scalars[name] = val
        var_attrs[name] = {**_kept_attrs(v.attrs), "store_kind": "scalar"}
    indexed = {}
    for name in store.get("indexed", ()):
        v = var.get(name)
        if v is None or v.ndim != 1 or v.dims == (sd,):
            continue
        indexed[name] = (v.dims[0], np.asarray(v.values, dtype=np.float64))
        var_attrs[name] = {**_kept_attrs(v.attrs), "store_kind": "indexed"}
    array_attrs = set(store.get("array_attrs", ()))
    attrs = {}
    for k, v in ds.attrs.items():
        if k in axes:
            continue
        if isinstance(v, (bool, np.bool_)):
            v = int(v)
        if isinstance(v, np.generic):
            v = v.item()
        if k in array_attrs and isinstance(v, (list, tuple, np.ndarray)):
            v = json.dumps(np.asarray(v, dtype=float).ravel().tolist())
        if isinstance(v, (str, int, float)):
            attrs[k] = v
    return {"coords": tuple(coords), "key": key, "sample": sample, "variables": variables,
            "summary": summary, "scalars": scalars, "indexed": indexed, "attrs": attrs,
            "var_attrs": var_attrs}


_KEEP = ("units", "units_scale", "long_name", "description")


def _kept_attrs(attrs):
    """The attributes of a run variable the store keeps (flag tables are not kept: a
    padded store variable is a float, the analyses restore them)."""
    return {k: v for k, v in attrs.items() if k in _KEEP}


def solve_record(protocol, coords, opts, store, key):
    """Solve one point and return its record (the unit of work of every executor)."""
    p = PROTOCOLS[protocol]
    point = dict(zip(p.axis_names, coords))
    from hlcreep.solver import using_threads

    try:
        with using_threads(1):  # the executors keep the cores busy with points
            ds = p.solve(point, dict(opts))
        return compact(protocol, coords, opts, ds, store, key)
    except Exception as exc:
        raise RuntimeError(f"{protocol} point {point} (options {opts}) failed: "
                           f"{type(exc).__name__}: {exc}") from exc


# ----------------------------------------------------------------------------- batch files
def _split(values_per_point, always):
    """Constant values -> global, varying (or ``always``) -> per point."""
    keys = []
    for d in values_per_point:
        keys += [k for k in d if k not in keys]
    glob, per = {}, {}
    for k in keys:
        vals = [d.get(k) for d in values_per_point]
        first = vals[0]
        same = all(_same(v, first) for v in vals)
        if same and k not in always and first is not None:
            glob[k] = first
        else:
            per[k] = vals
    return glob, per


def _same(a, b):
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return type(a) is type(b) and a == b


def _per_point_array(vals):
    present = [v for v in vals if v is not None]
    if present and all(isinstance(v, str) for v in present):
        return np.array(["" if v is None else v for v in vals], dtype=object)
    if present and all(isinstance(v, int) and not isinstance(v, bool) for v in present) \
            and len(present) == len(vals) and all(abs(v) < 2**31 for v in present):
        return np.array(vals, dtype=np.int32)  # CF 1.8 has no 64-bit integers
    out = np.full(len(vals), np.nan)
    for i, v in enumerate(vals):
        if v is None:
            continue
        try:
            out[i] = float(v)
        except (TypeError, ValueError):
            return np.array(["" if v is None else str(v) for v in vals], dtype=object)
    return out


def assemble(protocol, batch, records, version):
    """The batch file's Dataset from its points' records (in batch order)."""
    import xarray as xr

    from hlcreep.results import describe

    p = PROTOCOLS[protocol]
    last, sd = p.axes[-1].name, p.sample_dim
    rounded = [round_sample(r["sample"]) for r in records]
    allr = np.concatenate(rounded)
    union, first = np.unique(allr, return_index=True)
    sample = np.concatenate([r["sample"] for r in records])[first]
    n, m = len(records), union.size
    data = {}
    var_attrs = {}
    for r in records:
        for k, v in r["var_attrs"].items():
            var_attrs.setdefault(k, v)
    names = []
    for r in records:
        names += [v for v in r["variables"] if v not in names]
    for name in names:
        dtype = next(r["variables"][name].dtype for r in records if name in r["variables"])
        arr = np.full((n, m), np.nan, dtype=dtype)
        for i, (r, rr) in enumerate(zip(records, rounded)):
            if name in r["variables"]:
                arr[i, np.searchsorted(union, rr)] = r["variables"][name]
        data[name] = ((last, sd), arr, var_attrs.get(name, {}))
    # a point reused from an older file carries that file's sample grid: columns no
    # point of this batch has are dropped (unless no point has any: a static-yield
    # search without its power law keeps its one empty sample)
    keep = np.zeros(m, bool)
    for _, arr, _ in data.values():
        keep |= np.isfinite(arr).any(axis=0)
    if keep.any() and not keep.all():
        sample = sample[keep]
        data = {k: (d, arr[:, keep], a) for k, (d, arr, a) in data.items()}
    summary_keys = []
    for r in records:
        summary_keys += [k for k in r["summary"] if k not in summary_keys]
    for k in summary_keys:
        vals = np.array([r["summary"].get(k, np.nan) for r in records], dtype=np.float64)
        data[k] = ((last,), vals, var_attrs.get(k, {}))
    # per-point values of the run (always variables, with their attributes)
    scalar_keys = []
    for r in records:
        scalar_keys += [k for k in r.get("scalars", {}) if k not in scalar_keys]
    for k in scalar_keys:
        data[k] = ((last,), _per_point_array([r["scalars"].get(k) for r in records]),
                   var_attrs.get(k, {}))
    # variables over a dimension of their own, aligned by index and padded with NaN
    indexed_keys = []
    for r in records:
        indexed_keys += [k for k in r.get("indexed", {}) if k not in indexed_keys]
    for k in indexed_keys:
        dim = next(r["indexed"][k][0] for r in records if k in r.get("indexed", {}))
        width = max(r["indexed"][k][1].size for r in records if k in r.get("indexed", {}))
        arr = np.full((n, width), np.nan)
        for i, r in enumerate(records):
            if k in r.get("indexed", {}):
                vals = r["indexed"][k][1]
                arr[i, :vals.size] = vals
        data[k] = ((last, dim), arr, var_attrs.get(k, {}))
    # constant over the row -> a global attribute (each variable costs ~1 ms to write
    # and ~1 kB); the cube turns the PER_POINT ones back into variables
    glob, per = _split([r["attrs"] for r in records], ())
    for k, vals in per.items():
        name = k if k not in data else f"run_{k}"
        units, long_name = describe(k)
        attrs = {"long_name": long_name or f"run attribute {k}"}
        if units:
            attrs["units"] = units
        data[name] = ((last,), _per_point_array(vals), attrs)
    data["point_key"] = ((last,), np.array([r["key"] for r in records], dtype=object),
                         {"long_name": "hash of the point's parameters, options, store format "
                                       "and code version"})
    coords = {last: np.array([r["coords"][-1] for r in records], dtype=np.float64),
              sd: sample}
    for i, a in enumerate(p.axes[:-1]):
        coords[a.name] = ((), np.float64(records[0]["coords"][i]))
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(glob)
    ds.attrs.update(protocol=protocol, batch=batch, store_format=STORE_FORMAT,
                    run_version=version, n_points=int(n))
    return ds


_KEPT_ATTRS = ("units", "units_scale", "long_name", "description", "summary_of", "summary",
               "store_kind")


def records_from_file(ds, protocol, wanted):
    """Records of the points of a batch file whose key is in ``wanted`` (key -> coords)."""
    p = PROTOCOLS[protocol]
    last, sd = p.axes[-1].name, p.sample_dim
    keys = [str(k) for k in ds["point_key"].values]
    out = {}
    stored = [v for v in ds.data_vars if ds[v].dims == (last, sd)]
    indexed = [v for v in ds.data_vars if ds[v].attrs.get("store_kind") == "indexed"]
    scalars = [v for v in ds.data_vars if ds[v].dims == (last,) and v != "point_key"]
    summaries = {v for v in scalars if "summary_of" in ds[v].attrs}
    point_scalars = {v for v in scalars if ds[v].attrs.get("store_kind") == "scalar"}
    glob = {k: v.item() if isinstance(v, np.generic) else v for k, v in ds.attrs.items()
            if k not in ("protocol", "batch", "store_format", "run_version", "n_points",
                         "history", "Conventions", "title", "source", "references")}
    sample = np.asarray(ds[sd].values, dtype=np.float64)
    arrays = {v: ds[v].values for v in stored + scalars + indexed}
    for i, k in enumerate(keys):
        if k not in wanted:
            continue
        attrs, summary, point = dict(glob), {}, {}
        for v in scalars:
            val = arrays[v][i]
            val = val.item() if isinstance(val, np.generic) else val
            if v in summaries:
                summary[v] = float(val)
            elif v in point_scalars:
                if isinstance(val, float) and np.isnan(val) or val == "":
                    continue  # not in this point (the batch's other points have it)
                point[v] = val
            else:
                if isinstance(val, float) and np.isnan(val):
                    continue
                attrs[v[4:] if v.startswith("run_") else v] = val
        out[k] = {
            "coords": wanted[k], "key": k, "sample": sample,
            "variables": {v: np.asarray(arrays[v][i]) for v in stored},
            "summary": summary, "scalars": point, "attrs": attrs,
            "indexed": {v: (ds[v].dims[1], np.asarray(arrays[v][i], dtype=np.float64))
                        for v in indexed},
            "var_attrs": {v: {a: ds[v].attrs[a] for a in _KEPT_ATTRS if a in ds[v].attrs}
                          for v in stored + list(summary) + list(point) + indexed},
        }
    return out


def read_batch(path):
    """A batch file as an in-memory Dataset, read with netCDF4 directly: the store
    holds only floats, ints and strings with NaN fills, which need none of
    xarray's decoding (3x faster than ``xarray.open_dataset(...).load()`` here,
    and a cube reads every batch file)."""
    import netCDF4
    import xarray as xr

    from hlcreep.results import NETCDF_LOCK

    with NETCDF_LOCK, netCDF4.Dataset(path) as nc:
        nc.set_auto_mask(False)
        variables, coords = {}, {}
        coord_names = set(nc.dimensions) | _coordinate_names(nc)
        for name, var in nc.variables.items():
            attrs = {k: var.getncattr(k) for k in var.ncattrs() if k != "_FillValue"}
            data = var[...]
            if data.dtype.kind == "O":
                data = data.astype(str)
            target = coords if name in coord_names else variables
            target[name] = (var.dimensions, data, attrs)
        attrs = {k: nc.getncattr(k) for k in nc.ncattrs()}
    ds = xr.Dataset(variables, coords=coords, attrs=attrs)
    return ds


def _coordinate_names(nc):
    names = set()
    for var in nc.variables.values():
        if "coordinates" in var.ncattrs():
            names.update(str(var.getncattr("coordinates")).split())
    return names


def expected_keys(plan, batch, version):
    store = plan.store_spec(batch.protocol)
    return [point_key(batch.protocol, c, o, store, version) for c, o in batch.points]


def check_batch(path, plan, batch, version):
    """None if the file at ``path`` is the batch as the plan asks for it, else why not."""
    return load_checked(path, plan, batch, version)[1]


def load_checked(path, plan, batch, version):
    """(Dataset or None, None or the reason the file is not the batch the plan asks for)."""
    try:
        ds = read_batch(path)
    except FileNotFoundError:
        return None, "missing"
    except Exception as exc:  # noqa: BLE001 - any failure to read is a bad file
        return None, f"unreadable ({type(exc).__name__}: {exc})"
    reason = _check(ds, plan, batch, version)
    return (ds if reason is None else None), reason


def _check(ds, plan, batch, version):
    p = PROTOCOLS[batch.protocol]
    last, sd = p.axes[-1].name, p.sample_dim
    a = ds.attrs
    if a.get("store_format") != STORE_FORMAT:
        return f"store format {a.get('store_format')!r}, expected {STORE_FORMAT!r}"
    if a.get("protocol") != batch.protocol or a.get("batch") != batch.name:
        return f"holds {a.get('protocol')}/{a.get('batch')}, expected {batch.protocol}/{batch.name}"
    if "point_key" not in ds:
        return "no point_key"
    keys = [str(k) for k in ds["point_key"].values]
    want = expected_keys(plan, batch, version)
    if keys != want:
        n_bad = len(set(want) ^ set(keys))
        return f"{n_bad} point key(s) differ from the plan (other parameters, options or code version)"
    coords = np.array([c[-1] for c, _ in batch.points])
    if ds.sizes.get(last) != coords.size or not np.allclose(ds[last].values, coords, rtol=0, atol=1e-12):
        return f"{last} coordinate differs from the plan"
    for v in plan.store_spec(batch.protocol)["required"]:
        if v not in ds or ds[v].dims != (last, sd):
            return f"no variable {v!r} over ({last}, {sd})"
    s = np.asarray(ds[sd].values, dtype=float)
    if s.size == 0 or not np.all(np.isfinite(s)) or np.any(np.diff(s) <= 0):
        return f"sample coordinate {sd!r} is not finite and increasing"
    return None


def _log(fh, t0, msg):
    if fh is not None:
        fh.write(f"[{time.perf_counter() - t0:8.3f} s] {msg}\n")
        fh.flush()


_ROW_TAIL = re.compile(r"(_g[0-9a-f]{6})?(_part\d{3})?$")


def reuse_candidates(output):
    """The files whose points a batch may reuse: its own previous file, then the other
    files of its row (other scene groups or parts: a config change that moves a point
    between the batches of a row does not solve it again), those that exist."""
    output = Path(output)
    row = _ROW_TAIL.sub("", output.stem)
    same_row = re.compile(re.escape(row) + _ROW_TAIL.pattern)
    siblings = sorted(p for p in output.parent.glob(f"{row}*.nc")
                      if p != output and same_row.fullmatch(p.stem))
    return [p for p in [output, *siblings] if p.exists()]


def run_batch(plan, protocol, name, output, log_path=None, *, version, scheduler=None, workers=0,
              reuse=True):
    """Solve batch ``name`` of ``protocol`` and write it to ``output`` (atomically, locked).

    Points already in the previous file under the same key are reused (unless
    ``reuse`` is false: then every point is solved again); the rest
    are solved in this thread, in a pool of ``workers`` processes, or on the
    dask.distributed scheduler at ``scheduler`` (:mod:`hlcreep.workflow.executors`).
    Returns (solved, reused) counts.
    """
    from hlcreep.results import write_netcdf

    from .executors import solve_points
    from .locks import output_lock

    t0 = time.perf_counter()
    batch = plan.batch(protocol, name)
    store = plan.store_spec(protocol)
    keys = expected_keys(plan, batch, version)
    fh = open(log_path, "w", buffering=1) if log_path else None
    try:
        where = (f"dask {scheduler}" if scheduler else f"{workers} worker processes" if workers
                 else "this thread")
        _log(fh, t0, f"{protocol} batch {name}: {len(keys)} points, store {store}, "
                     f"version {version}, executor {where}")
        with output_lock(output):
            reused = {}
            wanted = {k: c for k, (c, _) in zip(keys, batch.points)}
            for path in (reuse_candidates(output) if reuse else []):
                todo_keys = {k: c for k, c in wanted.items() if k not in reused}
                if not todo_keys:
                    break
                try:
                    old = read_batch(path)
                    if old.attrs.get("store_format") == STORE_FORMAT and "point_key" in old:
                        found = records_from_file(old, protocol, todo_keys)
                        reused.update(found)
                        if found and str(path) != str(output):
                            _log(fh, t0, f"reusing {len(found)} point(s) of {path}")
                except Exception as exc:  # noqa: BLE001 - an unreadable old file is recomputed
                    _log(fh, t0, f"previous file {path} unreadable, not reused: {exc}")
            todo = [(c, o, k) for (c, o), k in zip(batch.points, keys) if k not in reused]
            _log(fh, t0, f"reusing {len(reused)} stored point(s), solving {len(todo)}")
            solved = solve_points(protocol, todo, store, scheduler=scheduler, workers=workers)
            for r in solved:
                a = r["attrs"]
                _log(fh, t0, f"solved {r['coords']}: stop_reason={a.get('stop_reason', '-')} "
                             f"n_steps={a.get('n_steps', '-')} wall_time={a.get('wall_time', '-')}")
            by_key = {**reused, **{r["key"]: r for r in solved}}
            records = [by_key[k] for k in keys]
            ds = assemble(protocol, name, records, version)
            write_netcdf(ds, output, overwrite=True, title=f"hlcreep {protocol} runs, batch {name}",
                         history=f"{protocol} batch {name}: {len(solved)} solved, "
                                 f"{len(reused)} reused")
        _log(fh, t0, f"wrote {output}")
        return len(solved), len(reused)
    except BaseException:
        _log(fh, t0, "FAILED\n" + traceback.format_exc())
        raise
    finally:
        if fh is not None:
            fh.close()


def checked_batches(plan, protocol, paths, version, log=None):
    """Validate every batch file of a cube; remove a bad one and solve its batch
    again (the same job, run here).  Returns the files' Datasets, all valid."""
    import os

    out = []
    for path in paths:
        batch = plan.batch_of_path(path)
        ds, reason = load_checked(path, plan, batch, version)
        if reason is not None:
            if log is not None:
                log.write(f"bad run file {path}: {reason}; removed, its batch is solved again\n")
            if reason != "missing":
                os.unlink(path)
            run_batch(plan, protocol, batch.name, path, version=version)
            ds, reason = load_checked(path, plan, batch, version)
            if reason is not None:
                raise RuntimeError(f"{path}: still bad after a rerun: {reason}")
        out.append(ds)
    return out
