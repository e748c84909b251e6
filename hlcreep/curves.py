"""Measured rheological curves in: CSV / text exports in long format -> xarray Datasets.

One row per measured point; the imposed quantity (creep: the stress, start-up:
the rate) is a column, so several curves share one file::

    # any number of comment lines
    t [s], sigma_ext [Pa], gdot [1/s], gamma [1]
    0.02, 42.0, 0.0123, 0.0431
    ...

Units are written in the header (``name [unit]`` or ``name (unit)``) or passed
as ``units={"t": "s", ...}``; a column without units is refused.  What each
kind needs and returns:

=============  ==========================  ==============================  ======================
kind           columns                     Dataset                         noise model of the fit
=============  ==========================  ==============================  ======================
``creep``      t, sigma_ext, gdot / gamma  gdot, gamma over (sigma_ext, t)  relative (gdot, gamma)
``startup``    t, gdot, sigma              sigma over (gdot, t)             absolute (sigma)
``flow_curve`` gdot, sigma                 sigma over (gdot,)               absolute (sigma)
=============  ==========================  ==============================  ======================

Curves of one file need not share their times: the time coordinate is the union
of all times and a curve is NaN where it has no point.  Bad data raise a
ValueError that names the column and the row (the 1-based data row, and the
line of the file when read from one): missing or unknown units, values that are
not numbers, negative times, times that do not increase strictly within a
curve, rates (or strains) that are not positive at positive stress, duplicate
rates of a flow curve.  The fits refuse data with no more points than free
parameters.
"""

from __future__ import annotations

import io
import os
import re

import numpy as np

from ._version import __version__

KINDS = ("creep", "startup", "flow_curve")

#: the columns of each kind: (name, role); role "imposed" groups the rows into curves
_COLUMNS = {
    "creep": (("t", "time"), ("sigma_ext", "stress"), ("gdot", "rate"), ("gamma", "strain")),
    "startup": (("t", "time"), ("gdot", "rate"), ("sigma", "stress")),
    "flow_curve": (("gdot", "rate"), ("sigma", "stress")),
}
_IMPOSED = {"creep": "sigma_ext", "startup": "gdot", "flow_curve": None}
#: measured columns; creep needs at least one of gdot and gamma
_MEASURED = {"creep": ("gdot", "gamma"), "startup": ("sigma",), "flow_curve": ("sigma",)}

#: header names understood besides the canonical ones (lower case, units stripped)
_ALIASES = {
    "creep": {"time": "t", "stress": "sigma_ext", "sigma": "sigma_ext", "applied_stress": "sigma_ext",
              "shear_rate": "gdot", "strain_rate": "gdot", "rate": "gdot", "strain": "gamma",
              "shear_strain": "gamma"},
    "startup": {"time": "t", "shear_rate": "gdot", "strain_rate": "gdot", "rate": "gdot",
                "stress": "sigma", "shear_stress": "sigma"},
    "flow_curve": {"shear_rate": "gdot", "strain_rate": "gdot", "rate": "gdot", "stress": "sigma",
                   "shear_stress": "sigma"},
}

_LONG_NAMES = {
    "t": "time since the stress step (creep) or the start of shear (start-up)",
    "sigma_ext": "imposed shear stress",
    "gdot": "shear rate",
    "gamma": "shear strain since the stress step (elastic step included)",
    "sigma": "shear stress",
}
_LONG_NAMES_KIND = {("startup", "gdot"): "imposed shear rate",
                    ("flow_curve", "gdot"): "imposed shear rate",
                    ("flow_curve", "sigma"): "steady shear stress"}

# Units: UDUNITS spellings that the results carry; a factor converts the accepted
# spellings of strain (per cent) to "1".
_TIME_UNITS = ("s", "ms", "min", "h")
_STRESS_UNITS = ("Pa", "mPa", "kPa", "MPa", "GPa", "1")
_STRAIN_UNITS = {"1": 1.0, "": None, "%": 0.01}


def _split_header(name):
    """``'gdot [1/s]'`` -> ``('gdot', '1/s')``; ``'t (s)'`` -> ``('t', 's')``; no units -> None."""
    m = re.fullmatch(r"\s*(.*?)\s*[\[(]\s*(.*?)\s*[\])]\s*", str(name))
    if m:
        return m.group(1), m.group(2)
    return str(name).strip(), None


def _time_unit(unit, column):
    if unit in _TIME_UNITS:
        return unit
    raise ValueError(f"column {column!r}: time units {unit!r} not understood; use one of "
                     f"{', '.join(_TIME_UNITS)}")


def _rate_unit(unit, column):
    """'1/s', 's-1', 's^-1', '/s' -> the time unit 's'."""
    m = re.fullmatch(r"(?:1\s*/\s*|/\s*)(\w+)|(\w+)\s*\^?\s*-1", unit.strip())
    tu = (m.group(1) or m.group(2)) if m else None
    if tu not in _TIME_UNITS:
        raise ValueError(f"column {column!r}: rate units {unit!r} not understood; use 1/s, s-1 "
                         f"(or with {', '.join(_TIME_UNITS[1:])})")
    return tu


def _stress_unit(unit, column):
    if unit in _STRESS_UNITS:
        return unit
    raise ValueError(f"column {column!r}: stress units {unit!r} not understood; use one of "
                     f"{', '.join(_STRESS_UNITS)}")


def _strain_factor(unit, column):
    if unit in ("1", "%"):
        return _STRAIN_UNITS[unit]
    raise ValueError(f"column {column!r}: strain units {unit!r} not understood; use 1 (or %)")


class _Table:
    """Columns as float arrays plus the text and location of every row (for messages)."""

    def __init__(self, columns, raw, where):
        self.columns = columns  # canonical name -> float array (NaN where not a number)
        self.raw = raw  # canonical name -> original values (for messages)
        self.where = where  # list of "row i (line j)" strings

    def bad(self, column, i, what):
        v = self.raw[column][i]
        return ValueError(f"column {column!r}, {self.where[i]}: {what} (value {v!r})")


def _read_text(path, sep):
    """Lines of a text export -> (header, data lines, their line numbers).

    Comment lines (``#``) and blank lines are skipped; the first other line is the
    header.  The line numbers are kept so that errors can point into the file."""
    with open(path, encoding="utf-8-sig") as fh:
        lines = fh.read().splitlines()
    body, numbers = [], []
    for k, line in enumerate(lines, start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        body.append(line)
        numbers.append(k)
    if not body:
        raise ValueError(f"{path}: no header line (only comments or blank lines)")
    import pandas as pd

    if sep is None:
        # the header decides: a comma, semicolon or tab in it is the separator, else spaces
        sep = next((c for c in (",", ";", "\t") if c in body[0]), r"\s+")
    text = "\n".join(body)
    frame = pd.read_csv(io.StringIO(text), sep=sep, engine="python", skipinitialspace=True,
                        dtype=str, keep_default_na=False)
    frame.columns = [str(c).strip() for c in frame.columns]
    return frame, numbers[1:]


def _canonical_columns(frame, kind, columns, units, where_file):
    """Map the frame's headers to hlcreep names; collect each column's units."""
    aliases = _ALIASES[kind]
    wanted = {name for name, _ in _COLUMNS[kind]}
    mapping = {}  # canonical -> frame column
    header_units = {}
    given = {v: k for k, v in (columns or {}).items()}  # frame column -> canonical
    for col in frame.columns:
        base, unit = _split_header(col)
        if col in given:
            name = given[col]
        elif base in given:
            name = given[base]
        else:
            key = base.lower().replace(" ", "_")
            name = key if key in wanted else aliases.get(key)
        if name not in wanted:
            continue
        if name in mapping:
            raise ValueError(f"columns {mapping[name]!r} and {col!r} both give {name!r}{where_file}; "
                             "pass columns={...} to choose one")
        mapping[name] = col
        header_units[name] = unit
    for name in columns or {}:
        if name not in wanted:
            raise ValueError(f"columns: {name!r} is not a column of kind {kind!r} "
                             f"(columns: {', '.join(sorted(wanted))})")
    for name in units or {}:
        if name not in wanted:
            raise ValueError(f"units: {name!r} is not a column of kind {kind!r} "
                             f"(columns: {', '.join(sorted(wanted))})")
    out_units = {}
    for name, col in mapping.items():
        unit = (units or {}).get(name, header_units[name])
        if unit is None or str(unit).strip() == "":
            header = "" if col == name else f" (header {col!r})"
            raise ValueError(f"column {name!r}{header}{where_file} has no units: write them in "
                             f"the header as '{name} [unit]' or pass units={{'{name}': ...}}")
        out_units[name] = str(unit).strip()
    return mapping, out_units


def read_curves(path_or_frame, *, kind, units=None, columns=None, sep=None):
    """Read measured curves in long format into an xarray Dataset.

    Parameters
    ----------
    path_or_frame : path of a CSV / text export, or a pandas DataFrame
        One row per point.  Lines starting with ``#`` are comments.
    kind : ``"creep"``, ``"startup"`` or ``"flow_curve"``
    units : dict, optional
        Units per column (``{"t": "s", "sigma_ext": "Pa", "gdot": "1/s"}``);
        they override units in the header.  Times: s, ms, min, h; rates: 1/<time>
        in the units of ``t``; stresses: Pa, mPa, kPa, MPa, GPa (or 1); strain: 1 or %.
    columns : dict, optional
        hlcreep name -> column name of the file, for headers that are not
        recognised (recognised: the hlcreep names and time, stress, strain,
        shear_rate, strain_rate, rate, shear_stress, case-insensitive).
    sep : column separator (default: guessed; comma, semicolon, tab, spaces)

    TA Instruments TRIOS text exports and Anton Paar CSV exports are recognised
    and read by :func:`hlcreep.exports.read_export` (the tables of ``kind``).

    Returns
    -------
    xarray.Dataset
        creep: ``gdot`` and/or ``gamma`` over ``(sigma_ext, t)``; start-up: ``sigma``
        over ``(gdot, t)``; flow curve: ``sigma`` over ``gdot``.  Coordinates sorted
        ascending, NaN where a curve has no point; ``units`` and ``long_name`` on
        every variable; ``attrs["kind"]``, ``attrs["source"]``.
    """
    import pandas as pd
    import xarray as xr

    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    if isinstance(path_or_frame, pd.DataFrame):
        frame = path_or_frame.astype(str).reset_index(drop=True)
        where = [f"row {i + 1}" for i in range(len(frame))]
        source, where_file = "DataFrame", ""
    else:
        path = os.fspath(path_or_frame)
        if not os.path.exists(path):
            raise ValueError(f"data file {path!r} does not exist")
        from .exports import read_export, sniff

        if sniff(path) is not None:
            if units or columns:
                raise ValueError(f"{os.path.basename(path)}: a rheometer export carries its own "
                                 "column names and units; units= and columns= do not apply")
            return read_export(path, kind)
        frame, lines = _read_text(path, sep)
        where = [f"row {i + 1} (line {n} of {os.path.basename(path)})" for i, n in enumerate(lines)]
        source, where_file = os.path.basename(path), f" in {os.path.basename(path)}"
    mapping, col_units = _canonical_columns(frame, kind, columns, units, where_file)
    needed = [n for n, _ in _COLUMNS[kind] if n not in _MEASURED[kind]]
    for name in needed:
        if name not in mapping:
            raise ValueError(f"no column {name!r}{where_file} for kind {kind!r} (columns found: "
                             f"{', '.join(map(str, frame.columns))}); pass columns={{'{name}': ...}}")
    measured = [n for n in _MEASURED[kind] if n in mapping]
    if not measured:
        raise ValueError(f"no measured column{where_file} for kind {kind!r}: need "
                         f"{' or '.join(_MEASURED[kind])} (columns found: "
                         f"{', '.join(map(str, frame.columns))})")
    if len(frame) == 0:
        raise ValueError(f"no data rows{where_file}")
    used = needed + measured
    raw = {n: list(frame[mapping[n]]) for n in used}
    values = {n: pd.to_numeric(frame[mapping[n]].str.strip(), errors="coerce").to_numpy(float)
              for n in used}
    tab = _Table(values, raw, where)
    for n in used:
        bad = np.nonzero(~np.isfinite(values[n]))[0]
        if bad.size:
            raise tab.bad(n, bad[0], "not a finite number (NaN, empty or text)")
    return _build(kind, tab, used, measured, col_units, source, xr)


def _check_units(kind, col_units):
    """UDUNITS spellings of every column, and the strain factor; rates must use t's time unit."""
    out, factor = {}, 1.0
    time_unit = None
    if "t" in col_units:
        time_unit = out["t"] = _time_unit(col_units["t"], "t")
    for name, unit in col_units.items():
        if name == "t":
            continue
        role = dict(_COLUMNS[kind])[name]
        if role == "rate":
            tu = _rate_unit(unit, name)
            if time_unit is not None and tu != time_unit:
                raise ValueError(f"column {name!r}: rate units {unit!r} do not match the time "
                                 f"units {time_unit!r} of column 't'; convert one of them")
            out[name] = f"1/{tu}"
        elif role == "stress":
            out[name] = _stress_unit(unit, name)
        elif role == "strain":
            factor = _strain_factor(unit, name)
            out[name] = "1"
    stress = [out[n] for n, r in _COLUMNS[kind] if r == "stress" and n in out]
    return out, factor, stress[0] if stress else None


def _build(kind, tab, used, measured, col_units, source, xr):
    units, strain_factor, _ = _check_units(kind, {n: col_units[n] for n in used})
    v = tab.columns
    if "gamma" in v:
        v["gamma"] = v["gamma"] * strain_factor
    imposed = _IMPOSED[kind]
    n_rows = len(tab.where)
    if kind == "flow_curve":
        g = v["gdot"]
        for i in range(n_rows):
            if not g[i] > 0:
                raise tab.bad("gdot", i, "shear rate must be > 0")
        order = np.argsort(g, kind="stable")
        dup = np.nonzero(np.diff(g[order]) == 0)[0]
        if dup.size:
            i, j = sorted((order[dup[0]], order[dup[0] + 1]))
            raise tab.bad("gdot", j, f"duplicate shear rate (also at {tab.where[i]})")
        coords = {"gdot": ("gdot", g[order], _meta(kind, "gdot", units))}
        data = {"sigma": ("gdot", v["sigma"][order], _meta(kind, "sigma", units))}
        return _finish(xr, data, coords, kind, source, units)

    # group by the imposed quantity, in order of first appearance
    key = v[imposed]
    for i in range(n_rows):
        if kind == "creep" and not key[i] > 0:
            raise tab.bad(imposed, i, "the imposed stress must be > 0")
        if kind == "startup" and not key[i] > 0:
            raise tab.bad(imposed, i, "the imposed shear rate must be > 0 (negative or zero rate)")
        if not v["t"][i] >= 0:
            raise tab.bad("t", i, "time must be >= 0")
    levels = np.unique(key)
    for lev in levels:
        rows = np.nonzero(key == lev)[0]
        t = v["t"][rows]
        step = np.diff(t)
        if np.any(step <= 0):
            k = int(np.nonzero(step <= 0)[0][0])
            what = "duplicate time" if step[k] == 0 else "time decreases (times must increase within a curve)"
            raise tab.bad("t", rows[k + 1], f"{what}: previous time {t[k]:g} at {tab.where[rows[k]]}, "
                                            f"curve {imposed} = {lev:g}")
    if kind == "creep":
        for name in measured:
            what = ("negative or zero rate at positive stress (the fit uses relative errors)"
                    if name == "gdot" else "strain must be > 0 (the fit uses relative errors)")
            bad = np.nonzero(~(v[name] > 0))[0]
            if bad.size:
                raise tab.bad(name, bad[0], what)
    t_all = np.unique(v["t"])
    shape = (levels.size, t_all.size)
    data = {}
    for name in measured:
        arr = np.full(shape, np.nan)
        arr[np.searchsorted(levels, key), np.searchsorted(t_all, v["t"])] = v[name]
        data[name] = ((imposed, "t"), arr, _meta(kind, name, units))
    coords = {imposed: (imposed, levels, _meta(kind, imposed, units)),
              "t": ("t", t_all, _meta(kind, "t", units))}
    return _finish(xr, data, coords, kind, source, units)


def _meta(kind, name, units):
    return {"units": units[name], "long_name": _LONG_NAMES_KIND.get((kind, name), _LONG_NAMES[name])}


def _finish(xr, data, coords, kind, source, units):
    ds = xr.Dataset(data, coords=coords)
    ds.attrs.update(kind=kind, source=source, hlcreep_version=__version__, Conventions="CF-1.10",
                    time_units=units.get("t", ""),
                    stress_units=units.get("sigma_ext", units.get("sigma", "")),
                    description=f"measured {kind.replace('_', ' ')} curves read by hlcreep.read_curves")
    return ds


def curves_from_dataset(ds, kind):
    """Check that a Dataset has the layout :func:`read_curves` returns (for fits of
    Datasets built by hand); returns it unchanged or raises a ValueError naming the problem."""
    imposed = _IMPOSED[kind]
    dims = (imposed, "t") if imposed else ("gdot",)
    measured = [n for n in _MEASURED[kind] if n in ds.data_vars]
    if not measured:
        raise ValueError(f"{kind} data need a variable {' or '.join(_MEASURED[kind])}; "
                         f"found {', '.join(map(str, ds.data_vars)) or 'none'}")
    for name in measured:
        if tuple(ds[name].dims) != dims:
            raise ValueError(f"{kind} data: {name} must have dims {dims}, has {tuple(ds[name].dims)}")
    for name in (*measured, *dims):
        if not str(ds[name].attrs.get("units", "")).strip():
            raise ValueError(f"{kind} data: variable {name!r} has no units attribute")
    return ds


def guess_kind(path):
    """The kind of a long-format file from its header (and, if needed, its values).

    No time column: a flow curve.  A column named ``sigma_ext`` (or a strain):
    creep.  Otherwise (time, a rate and a stress) the imposed quantity is the
    one with fewer distinct values: the stress for creep, the rate for a
    start-up.  Rheometer exports (:mod:`hlcreep.exports`) carry their own kind."""
    from .exports import sniff

    path = os.fspath(path)
    if not os.path.exists(path):
        raise ValueError(f"data file {path!r} does not exist")
    fmt = sniff(path)
    if fmt is not None:
        from .exports import read_export

        return read_export(path, kind=None, kind_only=True)
    frame, _ = _read_text(path, None)
    heads = {}
    for col in frame.columns:
        base = _split_header(col)[0].lower().replace(" ", "_")
        heads[base] = col
    names = set(heads)
    has_t = bool(names & {"t", "time"})
    if not has_t:
        return "flow_curve"
    if "sigma_ext" in names or names & {"gamma", "strain", "shear_strain"}:
        return "creep"
    rate = next((heads[n] for n in ("gdot", "shear_rate", "strain_rate", "rate") if n in heads), None)
    stress = next((heads[n] for n in ("sigma", "stress", "shear_stress") if n in heads), None)
    if rate is None or stress is None:
        raise ValueError(f"{os.path.basename(path)}: cannot tell the kind of data from the header "
                         f"({', '.join(map(str, frame.columns))}); pass kind=")
    import pandas as pd

    nr = pd.to_numeric(frame[rate], errors="coerce").nunique()
    ns = pd.to_numeric(frame[stress], errors="coerce").nunique()
    return "startup" if nr < ns else "creep"
