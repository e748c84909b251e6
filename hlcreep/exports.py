"""Rheometer exports in: TA Instruments TRIOS text exports and Anton Paar-style CSV exports.

Both hold one table per step (TRIOS: ``[step]`` sections) or interval (Anton
Paar: ``Interval data:`` rows), each a header row of column names with a unit
row under it, then the data rows::

    [step]                                    Interval and data points:;1;3
    Creep - 1                                 Interval data:;Point No.;Time;Shear Stress;Shear Rate
    Step time	Stress	Strain	Shear rate     ;;[min];[Pa];[1/s]
    s	Pa	%	1/s                        ;1;0,01;50;0,0012
    0.0100	50.0	0.12	0.0012             ...
    ...

(TRIOS: tab-separated; Anton Paar: semicolons, a decimal comma allowed.)  The
columns map to hlcreep's names (``Step time`` (else ``Time``, ``Interval time``)
-> t; ``Stress``, ``Shear stress`` -> sigma / sigma_ext; ``Shear rate`` -> gdot;
``Strain``, ``Shear strain`` -> gamma; other columns are ignored) and every value
is converted to s, Pa, 1/s and strain 1 (``%`` strain, ``min``/``ms``/``h`` times,
``mPa``/``kPa``/``MPa`` stresses).  The kind of each table: from a TRIOS step's
name (``creep``; ``flow ramp``, ``flow sweep``, ``steady state flow``: flow curve;
``peak hold``, ``start``: start-up), else from its values (a constant stress:
creep; a constant rate: start-up; otherwise a flow curve).  A creep table is one
curve at its (median) stress, a start-up table one at its rate, a flow-curve
table's points join one flow curve.

Errors name the file and the line: a unit row that does not match its header,
a data row with the wrong number of fields or a value that is not a number,
units not understood, a table without the columns its kind needs.
"""

from __future__ import annotations

import os
import re

import numpy as np

#: recognised column names (lower case) -> hlcreep role
_NAMES = {
    "step time": "t", "time": "t_total", "interval time": "t", "t": "t",
    "stress": "stress", "shear stress": "stress", "sigma": "stress",
    "shear rate": "gdot", "rate": "gdot", "gdot": "gdot",
    "strain": "gamma", "shear strain": "gamma", "gamma": "gamma", "deformation": "gamma",
}
_TIME = {"s": 1.0, "sec": 1.0, "ms": 1e-3, "min": 60.0, "h": 3600.0}
#: stress units (case-insensitive but for mPa / MPa, told apart by their case)
_STRESS = {"pa": 1.0, "kpa": 1e3, "mpa": 1e6, "gpa": 1e9}
_RATE = {"1/s": 1.0, "s-1": 1.0, "s^-1": 1.0, "1/min": 1 / 60.0, "1/ms": 1e3}
_STRAIN = {"%": 0.01, "1": 1.0, "": 1.0, "-": 1.0}
_STEP_KIND = (("creep", "creep"), ("flow ramp", "flow_curve"), ("flow sweep", "flow_curve"),
              ("steady state flow", "flow_curve"), ("flow curve", "flow_curve"),
              ("peak hold", "startup"), ("start-up", "startup"), ("startup", "startup"))


class _Block:
    def __init__(self, name, header, units, line):
        self.name, self.header, self.units, self.line = name, header, units, line
        self.rows, self.lines = [], []


def sniff(path):
    """``"trios"``, ``"anton_paar"`` or None (a long-format file) from the first lines."""
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            head = [fh.readline() for _ in range(200)]
    except OSError:
        return None
    if any(line.strip().lower() == "[step]" for line in head):
        return "trios"
    if any(line.lower().startswith(("interval data:", "interval and data points:")) for line in head):
        return "anton_paar"
    return None


def _stress_factor(u, where):
    key = u.strip()
    if key == "mPa":
        return 1e-3
    f = _STRESS.get(key.lower())
    if f is None:
        raise ValueError(f"{where}: stress units {u!r} not understood (Pa, mPa, kPa, MPa, GPa)")
    return f


def _factor(role, unit, where):
    u = unit.strip().strip("[]").strip()
    if role in ("t", "t_total"):
        if u not in _TIME:
            raise ValueError(f"{where}: time units {unit!r} not understood (s, ms, min, h)")
        return _TIME[u]
    if role == "stress":
        return _stress_factor(u, where)
    if role == "gdot":
        f = _RATE.get(u.replace(" ", "").lower())
        if f is None:
            raise ValueError(f"{where}: rate units {unit!r} not understood (1/s, s-1, 1/min)")
        return f
    f = _STRAIN.get(u)
    if f is None:
        raise ValueError(f"{where}: strain units {unit!r} not understood (%, 1)")
    return f


def _blocks_trios(lines, fname):
    blocks, k = [], 0
    n = len(lines)
    while k < n:
        if lines[k].strip().lower() != "[step]":
            k += 1
            continue
        # the step's name, then the header and the unit row
        j = k + 1
        while j < n and not lines[j].strip():
            j += 1
        if j + 2 >= n:
            raise ValueError(f"{fname}, line {k + 1}: [step] without a name, a header row and a unit row")
        name = lines[j].strip()
        header = [c.strip() for c in lines[j + 1].rstrip("\n").split("\t")]
        units = [c.strip() for c in lines[j + 2].rstrip("\n").split("\t")]
        if len(units) < len(header):
            units += [""] * (len(header) - len(units))
        if len(units) != len(header):
            raise ValueError(f"{fname}, line {j + 3}: the unit row has {len(units)} fields, the header "
                             f"row (line {j + 2}) {len(header)}")
        b = _Block(name, header, units, j + 2)
        k = j + 3
        while k < n and lines[k].strip() and lines[k].strip().lower() != "[step]":
            b.rows.append(lines[k].rstrip("\n").split("\t"))
            b.lines.append(k + 1)
            k += 1
        blocks.append(b)
    return blocks


def _split_ap(line):
    return [c.strip().strip('"') for c in line.rstrip("\n").split(";")]


def _blocks_anton_paar(lines, fname):
    blocks, name, k, n = [], "", 0, len(lines)
    while k < n:
        s = lines[k].strip()
        low = s.lower()
        if low.startswith("interval and data points:"):
            name = "interval " + (_split_ap(s)[1] if len(_split_ap(s)) > 1 else "")
            k += 1
            continue
        if not low.startswith("interval data:"):
            k += 1
            continue
        header = _split_ap(s)[1:]
        if k + 1 >= n:
            raise ValueError(f"{fname}, line {k + 1}: a header row without a unit row")
        units = _split_ap(lines[k + 1])[1:]
        if len(units) < len(header):
            units += [""] * (len(header) - len(units))
        bad = [u for u in units if u and not re.fullmatch(r"\[.*\]", u)]
        if bad or len(units) != len(header):
            raise ValueError(f"{fname}, line {k + 2}: expected a unit row of {len(header)} bracketed "
                             f"units under the header row (line {k + 1}), got {lines[k + 1].strip()!r}")
        b = _Block(name or "interval", header, units, k + 1)
        k += 2
        while k < n and lines[k].strip() and not lines[k].lower().startswith(
                ("interval data:", "interval and data points:", "result:", "test:", "project:")):
            b.rows.append(_split_ap(lines[k])[1:])
            b.lines.append(k + 1)
            k += 1
        blocks.append(b)
    return blocks


def _number(text, decimal_comma):
    t = text.strip()
    if decimal_comma:
        t = t.replace(".", "").replace(",", ".") if "," in t else t
    return float(t)


def _table(b, fname, decimal_comma):
    """{role: values in SI} of one block; errors name the line."""
    roles = {}
    for c, (h, u) in enumerate(zip(b.header, b.units)):
        role = _NAMES.get(h.strip().lower())
        if role is None or role in roles:
            continue
        roles[role] = (c, _factor(role, u, f"{fname}, line {b.line + 1}, column {h!r}"), h)
    if "t" not in roles and "t_total" in roles:
        roles["t"] = roles.pop("t_total")
    roles.pop("t_total", None)
    out = {r: np.empty(len(b.rows)) for r in roles}
    for i, (row, ln) in enumerate(zip(b.rows, b.lines)):
        if len(row) < len(b.header):
            raise ValueError(f"{fname}, line {ln}: {len(row)} fields, the header (line {b.line}) has "
                             f"{len(b.header)}")
        for r, (c, f, h) in roles.items():
            try:
                v = _number(row[c], decimal_comma)
            except ValueError:
                raise ValueError(f"{fname}, line {ln}, column {h!r}: {row[c]!r} is not a number") from None
            if not np.isfinite(v):
                raise ValueError(f"{fname}, line {ln}, column {h!r}: {row[c]!r} is not a finite number")
            out[r][i] = v * f
    return out, roles


def _block_kind(b, cols):
    low = b.name.lower()
    for key, kind in _STEP_KIND:
        if key in low:
            return kind

    def const(x):
        return x.size > 1 and np.all(x > 0) and x.max() / x.min() - 1 < 0.02

    if "t" in cols and "stress" in cols and const(cols["stress"]):
        return "creep"
    if "t" in cols and "gdot" in cols and const(cols["gdot"]):
        return "startup"
    if "gdot" in cols and "stress" in cols:
        return "flow_curve"
    return None


def _parse(path):
    path = os.fspath(path)
    fname = os.path.basename(path)
    fmt = sniff(path)
    if fmt is None:
        raise ValueError(f"{fname}: not a TRIOS text export ([step] sections) or an Anton Paar CSV "
                         "export (Interval data: rows)")
    with open(path, encoding="utf-8-sig", errors="replace") as fh:
        lines = fh.read().splitlines()
    blocks = _blocks_trios(lines, fname) if fmt == "trios" else _blocks_anton_paar(lines, fname)
    if not blocks:
        raise ValueError(f"{fname}: no data table found")
    decimal_comma = fmt == "anton_paar" and any(
        re.search(r"\d,\d", ",".join(r)) for b in blocks for r in b.rows[:5])
    tables = []
    for b in blocks:
        if not b.rows:
            continue
        cols, roles = _table(b, fname, decimal_comma)
        tables.append((b, cols, _block_kind(b, cols)))
    return fmt, fname, tables


def _long_frame(kind, tables, fname):
    """Rows of the long format (hlcreep names) and the line of each row."""
    need = {"creep": ("t", "stress"), "startup": ("t", "gdot", "stress"), "flow_curve": ("gdot", "stress")}
    rows = {"creep": ("t", "sigma_ext", "gdot", "gamma"), "startup": ("t", "gdot", "sigma"),
            "flow_curve": ("gdot", "sigma")}[kind]
    data = {r: [] for r in rows}
    where = []
    for b, cols, k in tables:
        if k != kind:
            continue
        missing = [r for r in need[kind] if r not in cols]
        if kind == "creep" and not ({"gdot", "gamma"} & set(cols)):
            missing.append("gdot or gamma")
        if missing:
            raise ValueError(f"{fname}, line {b.line}: the {kind.replace('_', ' ')} table {b.name!r} has no "
                             f"{' / '.join(missing)} column (columns: {', '.join(b.header)})")
        n = len(b.rows)
        if kind == "creep":
            level = float(np.median(cols["stress"]))
            data["t"] += list(cols["t"])
            data["sigma_ext"] += [level] * n
            for r in ("gdot", "gamma"):
                data[r] += list(cols[r]) if r in cols else [np.nan] * n
        elif kind == "startup":
            data["t"] += list(cols["t"])
            data["gdot"] += [float(np.median(cols["gdot"]))] * n
            data["sigma"] += list(cols["stress"])
        else:
            data["gdot"] += list(cols["gdot"])
            data["sigma"] += list(cols["stress"])
        where += [f"line {ln} of {fname}" for ln in b.lines]
    if kind == "creep":
        # a column that some steps lack is left out (the fit needs it on every curve's points)
        for r in ("gdot", "gamma"):
            if any(np.isnan(v) for v in data[r]):
                del data[r]
        if "gdot" not in data and "gamma" not in data:
            raise ValueError(f"{fname}: no creep step has a rate or strain column that every creep "
                             "step has")
    return {r: np.array(v, float) for r, v in data.items()}, where


def kinds_in(path):
    """The kinds of the tables of an export, in order of first appearance."""
    _, fname, tables = _parse(path)
    out = []
    for b, _, k in tables:
        if k is None:
            continue
        if k not in out:
            out.append(k)
    if not out:
        raise ValueError(f"{fname}: no table is a creep, start-up or flow-curve step")
    return out


def read_export(path, kind=None, kind_only=False):
    """Read the tables of one kind from a TRIOS or Anton Paar export into the Dataset of
    :func:`hlcreep.read_curves` (units s, Pa, 1/s, strain 1).

    Parameters
    ----------
    path : the export file
    kind : ``"creep"``, ``"startup"`` or ``"flow_curve"``; None: the file's only kind
    kind_only : return the kind instead of the Dataset

    Returns
    -------
    xarray.Dataset (``attrs["source"]`` the file name, ``attrs["export_format"]``)

    Raises
    ------
    ValueError
        naming the file and line (see the module docstring); also when ``kind``
        is None and the file holds tables of several kinds, or none of ``kind``.
    """
    import xarray as xr

    from .curves import _Table, _build

    fmt, fname, tables = _parse(path)
    kinds = [k for k in dict.fromkeys(k for _, _, k in tables) if k is not None]
    if kind is None:
        if len(kinds) != 1:
            raise ValueError(f"{fname}: tables of {len(kinds)} kinds ({', '.join(kinds) or 'none'}); "
                             "pass kind=")
        kind = kinds[0]
    if kind_only:
        return kind
    if kind not in kinds:
        names = ", ".join(f"{b.name!r} (line {b.line})" for b, _, _ in tables)
        raise ValueError(f"{fname}: no {kind.replace('_', ' ')} table (tables: {names})")
    data, where = _long_frame(kind, tables, fname)
    used = list(data)
    measured = [n for n in {"creep": ("gdot", "gamma"), "startup": ("sigma",),
                            "flow_curve": ("sigma",)}[kind] if n in data]
    units = {"t": "s", "sigma_ext": "Pa", "sigma": "Pa", "gdot": "1/s", "gamma": "1"}
    raw = {n: [f"{v:g}" for v in data[n]] for n in used}
    tab = _Table(data, raw, where)
    ds = _build(kind, tab, used, measured, {n: units[n] for n in used}, fname, xr)
    ds.attrs["export_format"] = {"trios": "TA Instruments TRIOS text export",
                                 "anton_paar": "Anton Paar CSV export"}[fmt]
    return ds
