"""xarray plumbing: input checks, per-run vectorisation, CF attributes.

Every public function of :mod:`hlcreep.analysis` is written as a 1-D kernel
acting on one run (core dim ``t``, or the swept dim for fits) and lifted to a
cube of any extra dims with :func:`xarray.apply_ufunc` (``vectorize=True``,
``dask="parallelized"`` so a dask-backed cube stays lazy).  This module holds
the lifting, the checks and the attribute bookkeeping.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import xarray as xr

T_DIM = "t"


def flag_attrs(meanings: Sequence[str]) -> dict:
    """CF flag attributes for an integer code variable."""
    return {
        "flag_values": np.arange(len(meanings), dtype=np.int32),
        "flag_meanings": " ".join(meanings),
    }


def decode_flag(da: xr.DataArray) -> xr.DataArray:
    """Turn an integer flag variable into its string meanings (for users)."""
    meanings = np.array(da.attrs["flag_meanings"].split() + [""], dtype=object)
    codes = np.asarray(da.values)
    out = meanings[np.where((codes >= 0) & (codes < len(meanings) - 1), codes, -1)]
    return da.copy(data=out)


def require_time(ds, name="t", what="dataset"):
    """A clear error when the time dimension is missing."""
    if name not in ds.dims:
        raise ValueError(
            f"{what} has no time dimension {name!r} (dims: {tuple(ds.dims)}); "
            f"hlcreep analysis needs the solver's output time axis named {name!r}"
        )


def require_vars(ds, names, what="dataset", hint=""):
    missing = [v for v in names if v not in ds.variables]
    if missing:
        raise ValueError(
            f"{what} lacks variable(s) {missing}; present: {sorted(map(str, ds.data_vars))}"
            + (f". {hint}" if hint else "")
        )


def time_values(ds, name=T_DIM):
    t = np.asarray(ds[name].values, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"coordinate {name!r} must be 1-D, got shape {t.shape}")
    if t.size > 1 and not np.all(np.diff(t[np.isfinite(t)]) > 0):
        raise ValueError(f"coordinate {name!r} must be strictly increasing")
    return t


def per_run(ds, name, default, dtype=float):
    """A per-run quantity that may be a variable (over parameter dims) or an attr.

    In a cube built by ``combine_by_coords`` a per-run attribute such as
    ``stop_reason`` must have been turned into a variable over the parameter
    dims; on a single run it is an attribute.  Variables win over attributes.
    """
    if name in ds.variables:
        da = ds[name]
        if T_DIM in da.dims:
            # combine_by_coords(data_vars="all") broadcasts per-run values over t:
            # accept that if the value is constant along t, take it at the first time
            first = da.isel({T_DIM: 0}, drop=True)
            v, f0 = np.asarray(da.transpose(T_DIM, ...).values), np.asarray(first.values)
            if v.dtype.kind in "fc":
                same = np.isnan(v) | (v == f0) | np.isnan(f0)
            else:
                same = (v == f0) | np.isin(v.astype(str), ["", "nan", "None"])
            if not np.all(same):
                raise ValueError(f"per-run variable {name!r} varies along {T_DIM!r}")
            return first
        return da
    if name in ds.attrs:
        val = ds.attrs[name]
        if dtype is str:
            return str(val)
        try:
            return float(val)
        except (TypeError, ValueError):
            return default
    return default


def lift(func, inputs, core_dims, n_out, out_dtypes, kwargs=None):
    """apply_ufunc with scalar outputs per run, vectorised over the other dims."""
    res = xr.apply_ufunc(
        func,
        *inputs,
        input_core_dims=core_dims,
        output_core_dims=[[] for _ in range(n_out)],
        vectorize=True,
        dask="parallelized",
        output_dtypes=list(out_dtypes),
        kwargs=kwargs or {},
    )
    return res if n_out > 1 else (res,)


def _as_da(x):
    return x if isinstance(x, xr.DataArray) else xr.DataArray(x)


def assemble(names, arrays, meta, attrs=None):
    """Build the output Dataset, attaching units/long_name/description."""
    out = xr.Dataset()
    for name, arr in zip(names, arrays):
        da = _as_da(arr)
        da.attrs = dict(meta.get(name, {}))
        da.name = name
        out[name] = da
    for name, da in out.data_vars.items():
        if "units" not in da.attrs or "long_name" not in da.attrs or "description" not in da.attrs:
            raise AssertionError(f"analysis output {name!r} lacks CF metadata")  # developer error
    if attrs:
        out.attrs.update(attrs)
    return out


def m(units, long_name, description, **extra):
    """Metadata record for one output variable."""
    d = {"units": units, "long_name": long_name, "description": description}
    d.update(extra)
    return d
