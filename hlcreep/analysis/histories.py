"""Observables of loading-program runs over sweeps: four scenes beyond the paper.

Each scene is

* a **sweep as data** (:func:`aging_sweep`, :func:`recovery_sweep`,
  :func:`relaxation_sweep`, :func:`laos_sweep`): the preset it runs, its axes
  and their values, the fixed program parameters and the solver options, in
  the layout of the pipeline's config (``{"sweeps": [{"protocol": ..., axis:
  [values], ...}]}``);
* a **stage cube**: one stage of every run, over the stage's own time
  ``t`` (time since the stage started), on dimensions named after the sweep's
  axes, e.g. ``(sigma_ext, t_w, t)`` for the creep stage of aged creep
  (:func:`stage_dataset` for one run, :func:`stage_cube` for a sweep);
* **observables** read off the cube (``*_observables``), vectorised over the
  parameter dimensions with :func:`xarray.apply_ufunc`, and an ``*_analysis``
  function that goes from the runs to the one Dataset the scene's plot reads
  (time series and observables together).

Definitions (time t' is the time since the stage started; units are the runs'
sigma_c, G0, tau):

* aging (:func:`aging_observables`): tau_f, tau_m, outcome of the creep stage
  by :func:`hlcreep.analysis.features` on t' (the paper's definitions, t_min =
  tau); sigma_residual, the stress at the end of the rest; the local aging
  exponent d ln tau_f / d ln t_w; and (:func:`equivalent_s_d`) the width s_d
  of the paper's quenched Gaussian whose creep at the same stress has the same
  tau_f.
* recovery (:func:`recovery_observables`): the recovered strain
  gamma_r(t') = gamma_load - gamma(t') after the stress is removed (gamma_load
  the strain at the end of the loading, the elastic jump at the load
  included), its elastic part sigma/G0 (the recoil at the release), its delayed
  part gamma_r - sigma/G0, and their final values.
* relaxation (:func:`relaxation_observables`): sigma(t') at rest after the
  start-up, the residual stress (at the end of the rest), the relaxed fraction
  1 - sigma_residual/sigma_start and the half-relaxation time.
* oscillation (:func:`laos_observables`): G', G'' and I3/I1 of the last cycle
  (:func:`hlcreep.analysis.oscillation.cycle_moduli`), the amplitude where
  G' = G'', and the small-amplitude limit: the linear response about the rest
  state (:func:`hlcreep.linear_response.complex_modulus`) for alpha > 1/2, the
  elastic solid G* = G0 for alpha < 1/2 (no site yields at vanishing strain once
  the activity has died).

Only :func:`run_sweep` and :func:`equivalent_s_d` call the time-stepping
solver; every other function reads Datasets.  Variables carry CF ``units``
(UDUNITS: quantities in the model's scales are dimensionless, ``"1"``, with the
scale in ``units_scale``), ``long_name`` and ``description``; flags are int32
with ``flag_values`` / ``flag_meanings``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import xarray as xr

from ._cube import flag_attrs, lift

T_DIM = "t"

# ----------------------------------------------------------------------------- sweeps

#: the preset of each protocol and the preset argument each sweep axis feeds
PRESETS = {
    "aged_creep": {"sigma_ext": "sigma"},
    "recovery": {"sigma_ext": "sigma"},
    "relaxation": {},
    "oscillatory": {},
}
#: the run attribute that holds each axis' value (default: the axis' own name)
RUN_ATTRS = {
    "aged_creep": {},
    "recovery": {"sigma_ext": "sigma"},
    "relaxation": {},
    "oscillatory": {"gamma0": "amplitude"},
}
#: solver options every history sweep passes: a fixed smallest cell width.  The
#: activity of these histories decays towards zero (rest, recovery, training by
#: oscillation), and the absorbing layer beyond sigma_c thins with it; without a
#: fixed h_min the solver finishes a run, finds the layer under-resolved and runs
#: it again on a finer mesh (measured: a recovery run 2.5 s instead of 0.06 s, the
#: same recovered strain to 7 digits).  1e-6 resolves layers down to D ~ 1e-11.
HISTORY_OPTIONS = {"rtol": 1.0e-5, "h_min": 1.0e-6}


def _half_decades(lo, hi):
    k0, k1 = round(2 * math.log10(lo)), round(2 * math.log10(hi))
    return [float(f"{10 ** (k / 2):.4g}") for k in range(k0, k1 + 1)]


def aging_sweep(*, sigma_ext=(0.32, 0.42, 0.52), t_w=None, alpha=0.3, gdot_pre=0.1,
                t_creep=1.0e4, options=None):
    """figX_aging: steady pre-shear at ``gdot_pre`` (the exact stationary state), rest
    ``t_w``, creep at ``sigma_ext`` (stopping at steady flow or arrest).

    Default t_w: 0.1 to 1e4 tau, two per decade; the stresses are sigma_y(0.3) +
    0.1, 0.2, 0.3 rounded to two decimals.  Solver options: :data:`HISTORY_OPTIONS`
    (the rest decays the activity to ~1e-9).
    """
    return _scene("figX_aging", "aged_creep", ("sigma_ext", "t_w"),
                  {"alpha": [alpha], "sigma_ext": list(sigma_ext),
                   "t_w": list(t_w) if t_w is not None else _half_decades(0.1, 1e4)},
                  {"gdot_pre": gdot_pre, "t_creep": t_creep}, options, stage=-1)


def recovery_sweep(*, sigma_ext=(0.27, 0.37, 0.47), t_load=None, alpha=0.3, s_d=0.28,
                   t_recover=1.0e3, options=None):
    """figX_recovery: creep of the quenched Gaussian (width ``s_d``) at ``sigma_ext`` for
    ``t_load``, then sigma = 0 for ``t_recover``.

    Default stresses: sigma_y(0.3) + 0.05 (below the static yield stress of s_d =
    0.28: the creep slows down for ever), + 0.15 (fluidises at tau_f ~ 30) and
    + 0.25 (tau_f ~ 4); loading times 1 to 1e3 tau, two per decade.
    """
    return _scene("figX_recovery", "recovery", ("sigma_ext", "t_load"),
                  {"alpha": [alpha], "sigma_ext": list(sigma_ext),
                   "t_load": list(t_load) if t_load is not None else _half_decades(1.0, 1e3)},
                  {"s_d": s_d, "t_recover": t_recover}, options, stage=-1)


def relaxation_sweep(*, alpha=(0.3, 0.6), strain=(0.1, 0.2, 0.5, 1.0, 2.0, 5.0), s_d=0.28,
                     gdot=0.1, t_relax=1.0e3, options=None):
    """figX_relaxation: start-up at ``gdot`` from the quenched Gaussian (width ``s_d``)
    to the pre-strain ``strain``, then rest for ``t_relax``."""
    return _scene("figX_relaxation", "relaxation", ("alpha", "strain"),
                  {"alpha": list(alpha), "strain": list(strain)},
                  {"s_d": s_d, "gdot": gdot, "t_relax": t_relax}, options, stage=-1)


def laos_sweep(*, gamma0=(0.01, 0.03, 0.1, 0.2, 0.3, 0.5, 0.7, 1.0, 2.0), omega=0.1, cycles=4,
               solid=(0.3, {"type": "Gaussian", "s_d": 0.28}),
               fluid=(0.6, {"type": "Stationary", "gdot": 0.0}), options=None):
    """figX_laos: strain-controlled oscillation gamma = gamma0 sin(omega t) for
    ``cycles`` cycles, one row per (alpha, initial state): by default alpha = 0.3
    from the paper's quenched Gaussian (s_d = 0.28, centred at 0) and alpha = 0.6
    from its rest state (the exact stationary state at gdot = 0).

    omega = 0.1 / tau: slow enough that the flowing response at large amplitude
    is viscous (G'' > G'), so both couplings cross over; 4 cycles: G* of the
    yielding cycles changes by < 1e-5 from the third on (the sub-yield cycles of
    alpha = 0.3 keep training: their G'' falls from cycle to cycle).  No fixed
    h_min (unlike the other history sweeps): the strain sweeps P across the
    finest cells at |s| = sigma_c twice a cycle, and cells of 1e-6 there cost 2-3x
    the steps (measured at alpha = 0.3, gamma0 = 0.3: 7.0 s instead of 2.2 s for
    6 cycles, the same G'' to 1e-5).
    """
    rows = []
    for alpha, initial in (solid, fluid):
        rows.append(_row("oscillatory", {"alpha": [alpha], "gamma0": list(gamma0)},
                         {"initial": dict(initial), "omega": omega, "cycles": cycles},
                         {"rtol": 1.0e-5} if options is None else options))
    return {"name": "figX_laos", "dims": ("alpha", "gamma0"), "stage": 0, "sweeps": rows}


def _row(protocol, axes, fixed, options):
    return {"protocol": protocol, **{k: [float(v) for v in vals] for k, vals in axes.items()},
            "fixed": dict(fixed), "options": dict(HISTORY_OPTIONS if options is None else options)}


def _scene(name, protocol, dims, axes, fixed, options, stage):
    return {"name": name, "dims": dims, "stage": stage,
            "sweeps": [_row(protocol, axes, fixed, options)]}


SWEEPS = {"figX_aging": aging_sweep, "figX_recovery": recovery_sweep,
          "figX_relaxation": relaxation_sweep, "figX_laos": laos_sweep}


def initial_state(desc):
    """An initial state from its description: {"type": "Gaussian", "s_d": ..,
    "center": ..} or {"type": "Stationary", "gdot": ..}."""
    from ..initial import Gaussian, Stationary

    d = dict(desc)
    kind = d.pop("type", None)
    if kind == "Gaussian":
        return Gaussian(**d)
    if kind == "Stationary":
        return Stationary(**d)
    raise ValueError(f"initial: type must be 'Gaussian' or 'Stationary', got {kind!r}")


def sweep_points(spec):
    """Every run of a scene: a list of (protocol, preset keyword arguments, the run's
    coordinates on the scene's axes), in the order of the sweep's axes."""
    import itertools

    out = []
    for row in spec["sweeps"]:
        prot = row["protocol"]
        if prot not in PRESETS:
            raise ValueError(f"unknown history protocol {prot!r}; known: {sorted(PRESETS)}")
        axes = [k for k in row if k not in ("protocol", "fixed", "options")]
        for values in itertools.product(*(row[a] for a in axes)):
            coords = dict(zip(axes, (float(v) for v in values)))
            kwargs = {PRESETS[prot].get(a, a): v for a, v in coords.items()}
            kwargs.update(row.get("fixed", {}))
            kwargs.update(row.get("options", {}))
            out.append((prot, kwargs, coords))
    return out


def run_point(protocol, kwargs):
    """Solve one point of a history sweep with its preset (calls the solver)."""
    from .. import protocols

    kw = dict(kwargs)
    alpha = kw.pop("alpha")
    if protocol == "aged_creep":
        return protocols.aged_creep(alpha, kw.pop("sigma"), **kw)
    if protocol == "recovery":
        return protocols.recovery(alpha, kw.pop("s_d"), kw.pop("sigma"), kw.pop("t_load"),
                                  kw.pop("t_recover"), **kw)
    if protocol == "relaxation":
        return protocols.relaxation(alpha, kw.pop("s_d"), kw.pop("gdot"), kw.pop("strain"),
                                    kw.pop("t_relax"), **kw)
    if protocol == "oscillatory":
        return protocols.oscillatory(alpha, initial_state(kw.pop("initial")), **kw)
    raise ValueError(f"unknown history protocol {protocol!r}; known: {sorted(PRESETS)}")


def run_sweep(spec, progress=None):
    """All runs of a scene (calls the solver): a list of Datasets, each with the
    run's coordinates in ``attrs["sweep_coords"]`` (JSON)."""
    runs = []
    for prot, kwargs, coords in sweep_points(spec):
        ds = run_point(prot, kwargs)
        ds.attrs["sweep_coords"] = json.dumps(coords, sort_keys=True)
        runs.append(ds)
        if progress is not None:
            progress(prot, coords, ds)
    return runs


# ----------------------------------------------------------------------------- units

_MODEL_UNITS = ("tau", "1/tau", "sigma_c", "sigma_c^2", "1/sigma_c", "sigma_c^2/tau")


def _cf(units):
    """(units, extra attrs) in UDUNITS: a quantity in the model's scales is
    dimensionless, its scale goes to ``units_scale``."""
    if units in _MODEL_UNITS:
        return "1", {"units_scale": units}
    return units, {}


def meta(units, long_name, description, **extra):
    """CF attributes of one output variable (``units`` in the model's scales)."""
    u, more = _cf(units)
    return {"units": u, **more, "long_name": long_name, "description": description, **extra}


def _cf_var(da):
    """A copied time series with its model units turned into CF ones."""
    attrs = dict(da.attrs)
    if "units" in attrs:
        u, more = _cf(attrs["units"])
        attrs.update(units=u, **more)
    return da.copy(data=da.values).assign_attrs(attrs)


# ----------------------------------------------------------------------------- stages

def _stages(ds):
    try:
        return json.loads(ds.attrs.get("program", "[]"))
    except (TypeError, ValueError):
        return []


def stage_dataset(ds, stage=-1):
    """One stage of a run as a Dataset over the stage's own time.

    ``t`` becomes t' = t - t_start (t_start = ``attrs["stage_start_times"][stage]``),
    the time since the stage started; the variables along ``t`` are those outputs
    whose ``stage`` index is this one. Variables without ``t`` (the final state,
    snapshots) are dropped: they do not belong to one stage.

    Parameters
    ----------
    ds : xarray.Dataset
        A run of :func:`hlcreep.run` or of a preset.
    stage : int, default -1
        The stage's index (negative counts from the last).

    Returns
    -------
    xarray.Dataset
        The stage's outputs over t'. The attributes are the run's, plus
        ``stage_index``, ``stage_start``, ``stage_end``, ``stage_end_reason`` (how
        the stage ended), ``stage_elastic_step`` (the stress step it began with),
        ``stage_description`` (JSON) and, so that :func:`hlcreep.features` reads
        the stage like a creep run, ``stop_reason`` (the stage's end) and, for a
        constant stress stage, ``stage_sigma`` (its stress) and ``gdot_steady``
        (the exact stationary rate at that stress; 0 below the yield stress).

    Examples
    --------
    >>> import hlcreep
    >>> ac = hlcreep.aged_creep(0.3, 0.35, gdot_pre=0.1, t_w=10.0)
    >>> creep = hlcreep.stage_dataset(ac)              # the last stage: the creep
    >>> creep.attrs["stage_end_reason"], round(float(hlcreep.features(creep)["tau_f"]), 1)
    ('steady', 5.3)
    """
    if "stage" not in ds.variables or "stage_start_times" not in ds.attrs:
        raise ValueError("stage_dataset needs a run of hlcreep.run or one of its presets "
                         "(variable 'stage', attribute 'stage_start_times')")
    starts = np.atleast_1d(np.asarray(ds.attrs["stage_start_times"], dtype=float))
    ends = np.atleast_1d(np.asarray(ds.attrs.get("stage_end_times", starts), dtype=float))
    n = starts.size
    k = int(stage)
    if not -n <= k < n:
        raise ValueError(f"stage {stage} out of range: the run has {n} stage(s)")
    k %= n
    on = np.asarray(ds["stage"].values) == k
    keep = [v for v in ds.data_vars if T_DIM in ds[v].dims]
    sub = ds[keep].isel({T_DIM: np.flatnonzero(on)})
    t_rel = sub[T_DIM].values - starts[k]
    # round-off of the subtraction (t_start up to 1e4, t' down to 1e-2) is ~1e-16 t_start
    t_rel[np.abs(t_rel) <= 1e-13 * max(1.0, abs(starts[k]))] = 0.0
    t_attrs = dict(ds[T_DIM].attrs) | {"long_name": "time since the stage started"}
    sub = sub.assign_coords({T_DIM: (T_DIM, t_rel, t_attrs)})
    try:
        end_reason = json.loads(ds.attrs.get("stage_ends", "[]"))[k]
    except (TypeError, ValueError, IndexError):
        end_reason = ""
    stages = _stages(ds)
    desc = stages[k] if k < len(stages) else {}
    steps = np.atleast_1d(np.asarray(ds.attrs.get("stage_elastic_steps", np.zeros(n)), float))
    attrs = dict(ds.attrs)
    attrs.update(stage_index=k, stage_start=float(starts[k]), stage_end=float(ends[k]),
                 stage_end_reason=str(end_reason), stage_elastic_step=float(steps[k]),
                 stage_description=json.dumps(desc, sort_keys=True), stop_reason=str(end_reason))
    if desc.get("type") == "Stress":
        from ..stationary import gdot_of_sigma

        sig = float(desc["sigma"])
        units = {u: float(ds.attrs.get(u, 1.0)) for u in ("sigma_c", "G0", "tau")}
        g = gdot_of_sigma(float(ds.attrs["alpha"]), abs(sig), **units) if sig != 0 else 0.0
        attrs.update(stage_sigma=sig, gdot_steady=math.copysign(g, sig))
    sub.attrs = attrs
    return sub


def _cluster_times(arrays, rtol=1e-9):
    """The union of several time grids, times within ``rtol`` (relative) merged."""
    allt = np.sort(np.concatenate([np.asarray(a, float) for a in arrays]))
    allt = allt[np.isfinite(allt)]
    if allt.size == 0:
        return allt
    scale = np.maximum(np.abs(allt), 1e-12)
    new = np.r_[True, np.diff(allt) > rtol * scale[1:]]
    return allt[new]


def _run_coords(ds, dims, protocol):
    """The run's coordinates on ``dims``: from ``sweep_coords`` (set by run_sweep),
    else from the preset's attributes."""
    coords = {}
    if "sweep_coords" in ds.attrs:
        coords = json.loads(ds.attrs["sweep_coords"])
    names = RUN_ATTRS.get(protocol, {})
    out = {}
    for d in dims:
        if d in coords:
            out[d] = float(coords[d])
        else:
            key = names.get(d, d)
            if key not in ds.attrs:
                raise ValueError(f"run has no coordinate {d!r} (attribute {key!r}); "
                                 f"protocol {protocol!r}")
            out[d] = float(ds.attrs[key])
    return out


#: coordinate attributes of the sweep axes (units in the model's scales)
AXIS_META = {
    "alpha": ("sigma_c^2", "mechanical coupling strength alpha"),
    "sigma_ext": ("sigma_c", "applied stress of the creep (loading) stage"),
    "t_w": ("tau", "waiting time at rest after the pre-shear"),
    "t_load": ("tau", "duration of the loading at constant stress"),
    "strain": ("1", "pre-strain of the start-up before the rest"),
    "gamma0": ("1", "strain amplitude of the oscillation"),
    "cycle": ("1", "cycle index"),
}


def _axis_attrs(name):
    units, long_name = AXIS_META.get(name, ("1", name))
    if name == "alpha":  # alpha / sigma_c^2 is the dimensionless coupling
        return {"units": "1", "units_scale": "sigma_c^2", "long_name": long_name}
    u, more = _cf(units)
    return {"units": u, **more, "long_name": long_name}


def stage_cube(runs, dims, *, stage=-1, per_run=(), variables=None, rtol=1e-9):
    """One stage of several runs as a cube over ``(*dims, t)``, t the stage's own time.

    ``runs``: Datasets of one protocol (from :func:`run_sweep` or the presets),
    each run's coordinates read from ``attrs["sweep_coords"]`` or its preset's
    attributes (:data:`RUN_ATTRS`).  The stage time grids are merged (times equal
    to ``rtol`` are one: every stage of a given length shares the default output
    grid); points not run and times after a run stopped are NaN, ``was_run`` says
    which points hold data.  Stages of different lengths add their end times to
    the grid, which are holes in the others (the analyses stop at a run's first
    hole): cube only stages of one length (or runs that stop early).
    ``per_run``: run attributes stored as variables over ``dims`` (floats, or
    strings such as ``stop_reason``; the stage's own
    ``stop_reason``, ``stage_sigma`` and ``gdot_steady`` come from
    :func:`stage_dataset`).  ``variables``: the time series to keep (default: all
    numeric ones every run has).  The model attributes (alpha unless it is a
    dimension, sigma_c, G0, tau, protocol) of the first run are kept.
    """
    runs = list(runs)
    if not runs:
        raise ValueError("stage_cube needs at least one run")
    protocol = str(runs[0].attrs.get("protocol", ""))
    stages = [stage_dataset(r, stage) for r in runs]
    coords = [_run_coords(r, dims, protocol) for r in runs]
    keys = [tuple(c[d] for d in dims) for c in coords]
    if len(set(keys)) != len(keys):
        dup = sorted({k for k in keys if keys.count(k) > 1})
        raise ValueError(f"two runs share the coordinates {dup[0]} on {tuple(dims)}")
    axes = {d: np.array(sorted({c[d] for c in coords})) for d in dims}
    t = _cluster_times([s[T_DIM].values for s in stages], rtol)
    if variables is None:
        common = set.intersection(*(set(s.data_vars) for s in stages))
        variables = sorted(v for v in common
                           if stages[0][v].dtype.kind in "fiu" and v != "stage")
    shape = tuple(axes[d].size for d in dims) + (t.size,)
    data = {v: np.full(shape, np.nan) for v in variables}
    scalar_names = [n for n in ("stop_reason", "stage_sigma", "gdot_steady", *per_run)
                    if n not in dims]
    scalars = {}
    was_run = np.zeros(shape[:-1], dtype=np.int32)
    for s, c in zip(stages, coords):
        idx = tuple(int(np.searchsorted(axes[d], c[d])) for d in dims)
        ts = s[T_DIM].values
        j = np.searchsorted(t, ts)
        j = np.clip(j, 0, t.size - 1)
        left = np.clip(j - 1, 0, t.size - 1)
        j = np.where(np.abs(t[left] - ts) < np.abs(t[j] - ts), left, j)
        for v in variables:
            data[v][idx + (j,)] = s[v].values
        was_run[idx] = 1
        for name in scalar_names:
            if name not in s.attrs:
                continue
            val = s.attrs[name]
            if name not in scalars:
                kind = object if isinstance(val, str) else float
                scalars[name] = np.full(shape[:-1], "" if kind is object else np.nan, dtype=kind)
            scalars[name][idx] = val
    out = xr.Dataset(coords={d: (d, axes[d], _axis_attrs(d)) for d in dims})
    out = out.assign_coords({T_DIM: (T_DIM, t, dict(_T_ATTRS))})
    for v in variables:
        da = xr.DataArray(data[v], dims=(*dims, T_DIM), attrs=stages[0][v].attrs)
        out[v] = _cf_var(da)
    for name, arr in scalars.items():
        out[name] = xr.DataArray(arr, dims=tuple(dims))
    out["was_run"] = xr.DataArray(was_run, dims=tuple(dims), attrs={
        "units": "1", "long_name": "whether the point was run", **flag_attrs(("not_run", "run"))})
    _scalar_meta(out)
    a0 = runs[0].attrs
    keep = ("alpha", "sigma_c", "G0", "tau", "protocol", "hlcreep_version", "solver_version",
            "rtol", "mesh_scale")
    out.attrs = {k: a0[k] for k in keep if k in a0 and k not in dims}
    out.attrs.update(stage_index=int(stages[0].attrs["stage_index"]),
                     stage_description=stages[0].attrs["stage_description"],
                     Conventions="CF-1.8")
    return out


_SCALAR_META = {
    "stop_reason": ("", "how the stage ended (t_end, steady, arrested)"),
    "stage_sigma": ("sigma_c", "stress imposed during the stage"),
    "gdot_steady": ("1/tau", "exact stationary strain rate at the stage's stress"),
    "sigma_residual": ("sigma_c", "stress at the end of the rest"),
    "sigma_start": ("sigma_c", "stress at the start of the rest"),
    "t_creep_start": ("tau", "time at which the creep stage started"),
    "gamma_load": ("1", "strain at the end of the loading, elastic jump included"),
    "gamma_final": ("1", "strain at the end of the run"),
    "gamma_recovered": ("1", "gamma_load - gamma_final"),
    "wall_time": ("s", "wall time of the run, error-estimate companion included"),
    "kernel_time": ("s", "time in the solver kernel"),
    "n_steps": ("1", "accepted time steps of the run"),
    "periodic_from_cycle": ("1", "first cycle from which G* changes by less than periodic_tol"),
}


def _scalar_meta(ds):
    for name, (units, long_name) in _SCALAR_META.items():
        if name in ds.variables:
            if units:
                u, more = _cf(units)
                ds[name].attrs.update(units=u, **more)
            ds[name].attrs["long_name"] = long_name


def _model_attrs(ds):
    return {k: v for k, v in ds.attrs.items() if k in ("sigma_c", "G0", "tau", "protocol")}


_T_ATTRS = {"units": "1", "units_scale": "tau", "long_name": "time since the stage started"}


def _coord_attrs(ds):
    """Coordinate attributes of every sweep axis, t and cycle (arithmetic such as
    xr.where drops them from the result it aligns)."""
    for name in ds.coords:
        if name == T_DIM:
            ds[name].attrs.update(_T_ATTRS)
        elif name in AXIS_META:
            ds[name].attrs.update(_axis_attrs(name))
    return ds


def _as_cube(runs_or_cube, dims, stage, per_run=()):
    if isinstance(runs_or_cube, xr.Dataset) and all(d in runs_or_cube.dims for d in dims):
        if "stage_index" not in runs_or_cube.attrs:
            # a cube over the runs' global time would give times since the program
            # started, not since the stage did
            raise ValueError("the cube is not a stage cube (no attribute 'stage_index'): build it "
                             "with hlcreep.analysis.histories.stage_cube, in stage time")
        return runs_or_cube
    if isinstance(runs_or_cube, xr.Dataset):
        runs_or_cube = [runs_or_cube]
    return stage_cube(runs_or_cube, dims, stage=stage, per_run=per_run)


def _check(ds, names, what):
    missing = [n for n in names if n not in ds.variables]
    if missing:
        raise ValueError(f"{what} lacks {missing}; present: {sorted(map(str, ds.variables))}")


def _lift_t(func, arrays, n_out, kwargs=None):
    """``func`` of 1-D series along t, scalar outputs, vectorised over the other dims."""
    return lift(func, arrays, [[T_DIM]] * len(arrays), n_out, [float] * n_out, kwargs)


def _last_valid(y):
    ok = np.flatnonzero(np.isfinite(y))
    return y[ok[-1]] if ok.size else np.nan


# ----------------------------------------------------------------------------- aging

S_D_FLAG = ("ok", "no_tau_f", "outside_gaussian_range", "not_mapped")
S_D_GRID = tuple(np.round(np.arange(0.10, 0.801, 0.05), 4))


def aging_observables(cube):
    """Observables of the creep stage of aged-creep runs.

    ``cube``: a stage cube over (sigma_ext, t_w, t) of the creep stage (or the
    runs, from which it is built).  Returns a Dataset over (sigma_ext, t_w):
    ``tau_f``, ``tau_f_flag``, ``tau_m``, ``gdot_min``, ``gdot_inf``, ``outcome``
    (:func:`hlcreep.analysis.features` on the stage time; ``tau_f_err_est`` when the
    runs carry their error-estimate companion), ``gdot_start`` (the
    rate 1e-2 tau after the stress step), ``sigma_residual`` and the local aging
    exponent ``aging_exponent_tau_f`` = d ln tau_f / d ln t_w (centred differences
    on the t_w axis; one-sided at its ends).
    """
    from .creep_features import features

    cube = _as_cube(cube, ("sigma_ext", "t_w"), -1, per_run=("sigma_residual",))
    _check(cube, ["gdot", "sigma_residual"], "aging cube")
    f = features(cube)
    keep = ["tau_f", "tau_f_flag", "tau_m", "gdot_min", "gdot_inf", "outcome"]
    keep += [v for v in ("tau_f_err_est",) if v in f]  # with the runs' companion
    out = f[keep].copy()
    for name in ("tau_f", "tau_m", "gdot_min", "gdot_inf", "tau_f_err_est"):
        if name not in out:
            continue
        attrs = dict(out[name].attrs)
        u, more = _cf(attrs.get("units", "1"))
        out[name].attrs.update(units=u, **more)
    out["gdot_start"] = _first_valid(cube["gdot"]).assign_attrs(meta(
        "1/tau", "strain rate just after the stress step",
        "gdot at the first output of the creep stage (t' = 1e-2 tau)"))
    out["sigma_residual"] = cube["sigma_residual"].assign_attrs(meta(
        "sigma_c", "residual stress after the rest",
        "stress at the end of the rest at fixed strain, before the creep step"))
    out["aging_exponent_tau_f"] = _log_gradient(out["tau_f"], "t_w").assign_attrs(meta(
        "1", "local aging exponent of the fluidisation time",
        "d ln tau_f / d ln t_w, centred differences on the t_w axis (one-sided at its ends)"))
    out.attrs.update(analysis="hlcreep.analysis.histories.aging_observables",
                     **{k: v for k, v in cube.attrs.items() if k in ("alpha", "protocol")})
    return _coord_attrs(out)


def _first_valid(da):
    def first(y):
        ok = np.flatnonzero(np.isfinite(y))
        return y[ok[0]] if ok.size else np.nan

    return _lift_t(first, [da], 1)[0]


def _log_gradient(da, dim):
    x = np.log(da[dim].values)

    def grad(y):
        with np.errstate(divide="ignore", invalid="ignore"):
            ly = np.log(np.where((y > 0) & np.isfinite(y), y, np.nan))
        if x.size < 2:
            return np.full_like(ly, np.nan)
        return np.gradient(ly, x)

    return xr.apply_ufunc(grad, da, input_core_dims=[[dim]], output_core_dims=[[dim]],
                          vectorize=True, dask="parallelized", output_dtypes=[float])


def tau_f_of_run(ds):
    """tau_f of one creep run, by :func:`hlcreep.analysis.features`."""
    from .creep_features import features

    return float(features(ds).tau_f)


def _gaussian_tau_f(alpha, s_d, sigma_ext, creep_kw):
    from ..protocols import creep

    ds = creep(alpha, s_d, sigma_ext=sigma_ext, **creep_kw)
    return tau_f_of_run(ds), ds


def equivalent_s_d(tau_f, *, alpha, sigma_ext, s_d_grid=S_D_GRID, xtol=5e-5, n_bisect=6,
                   creep_kw=None, keep_runs=False):
    """The width s_d of the paper's quenched Gaussian whose creep has a given fluidisation time.

    F(s_d) = ln tau_f(s_d) - ln tau_f, with tau_f(s_d) that of
    ``hlcreep.creep(alpha, s_d, sigma_ext=sigma_ext)`` on its default output grid
    (the definition of :func:`hlcreep.features`); this calls the solver. tau_f(s_d)
    is finite only where the Gaussian's creep has a rising inflection: not for wide
    Gaussians (the rate falls monotonically to its plateau) nor for narrow ones
    (arrest, or no inflection by t = 1e4). The neighbouring points of ``s_d_grid``
    are walked from the largest s_d down, F evaluated on demand (one run per point,
    shared by all targets); an interval with F of both signs is refined by Brent's
    method to ``xtol`` in s_d; an interval with F finite at one end only is
    bisected ``n_bisect`` times towards the other end, looking for a finite F of
    the other sign. The first root met (the largest s_d) is taken.

    Parameters
    ----------
    tau_f : float or array_like
        The target fluidisation times (units of ``tau``).
    alpha : float
        The mechanical coupling.
    sigma_ext : float
        The creep stress.
    s_d_grid : sequence of float, optional
        The widths walked (default 0.1 to 0.8 in steps of 0.05).
    xtol : float, default 5e-5
        The tolerance of the root in s_d (9 xtol ~ 5e-4 in tau_f, the solver's own
        tau_f error at the default rtol).
    n_bisect : int, default 6
        Bisections towards the edge of the finite range.
    creep_kw : dict, optional
        Further arguments of :func:`hlcreep.creep`.
    keep_runs : bool, default False
        Also return the creep Datasets at the roots (None where none).

    Returns
    -------
    s_d, tau_f_gaussian, flag : numpy.ndarray
        Shaped like ``tau_f``: the width, the Gaussian's tau_f there, and a flag
        of ``hlcreep.analysis.histories.S_D_FLAG`` (``no_tau_f``: the target is not
        finite; ``outside_gaussian_range``: no Gaussian of the grid's span has that
        tau_f). With ``keep_runs`` a fourth item, the runs.

    Examples
    --------
    The aged sample of :func:`stage_dataset`'s example creeps like a quenched
    Gaussian of width 0.415:

    >>> import hlcreep
    >>> s_d, tau_f, flag = hlcreep.equivalent_s_d(5.2593, alpha=0.3, sigma_ext=0.35)
    >>> round(float(s_d[0]), 3), int(flag[0])
    (0.415, 0)
    """
    from scipy.optimize import brentq

    creep_kw = {"estimate_error": False} | dict(creep_kw or {})
    targets = np.atleast_1d(np.asarray(tau_f, dtype=float))
    grid = np.sort(np.asarray(s_d_grid, dtype=float))[::-1]  # largest s_d first
    cache = {}

    def lntf(sd):
        if sd not in cache:
            cache[sd] = _gaussian_tau_f(alpha, float(sd), sigma_ext, creep_kw)
        tf = cache[sd][0]
        return math.log(tf) if np.isfinite(tf) and tf > 0 else math.nan

    def root_in(hi, lo, target):
        """A root of F in [lo, hi], or None."""
        F = lambda sd: lntf(sd) - math.log(target)  # noqa: E731

        def F_strict(sd):
            f = F(sd)
            if not math.isfinite(f):
                raise _NoInflection(sd)
            return f

        f_hi, f_lo = F(hi), F(lo)
        for _ in range(n_bisect + 1):
            if math.isfinite(f_hi) and math.isfinite(f_lo):
                if f_hi == 0.0:
                    return hi
                if f_lo == 0.0:
                    return lo
                if f_hi * f_lo > 0:
                    return None
                try:
                    return brentq(F_strict, lo, hi, xtol=xtol, rtol=1e-12)
                except _NoInflection:  # tau_f not finite inside the bracket
                    return None
            if not (math.isfinite(f_hi) or math.isfinite(f_lo)):
                return None
            mid = 0.5 * (hi + lo)
            f_mid = F(mid)
            finite_end_is_hi = math.isfinite(f_hi)
            f_fin = f_hi if finite_end_is_hi else f_lo
            # a bracket between mid and the finite end
            if math.isfinite(f_mid) and f_mid * f_fin <= 0:
                hi, lo, f_hi, f_lo = ((hi, mid, f_hi, f_mid) if finite_end_is_hi
                                      else (mid, lo, f_mid, f_lo))
            elif math.isfinite(f_mid):  # same sign: the finite end moves towards the other
                if finite_end_is_hi:
                    hi, f_hi = mid, f_mid
                else:
                    lo, f_lo = mid, f_mid
            else:  # not finite: the non-finite end moves towards the finite one
                if finite_end_is_hi:
                    lo, f_lo = mid, f_mid
                else:
                    hi, f_hi = mid, f_mid
        return None

    s_out = np.full(targets.shape, np.nan)
    tf_out = np.full(targets.shape, np.nan)
    flag = np.full(targets.shape, S_D_FLAG.index("not_mapped"), dtype=np.int32)
    runs = [None] * targets.size
    for i, target in enumerate(targets.ravel()):
        if not (np.isfinite(target) and target > 0):
            flag.flat[i] = S_D_FLAG.index("no_tau_f")
            continue
        root = None
        for hi, lo in zip(grid[:-1], grid[1:]):
            root = root_in(hi, lo, target)
            if root is not None:
                break
        if root is None:
            flag.flat[i] = S_D_FLAG.index("outside_gaussian_range")
            continue
        lntf(root)
        s_out.flat[i] = root
        tf_out.flat[i], run = cache[root]
        flag.flat[i] = S_D_FLAG.index("ok")
        runs[i] = run if keep_runs else None
    if keep_runs:
        return s_out, tf_out, flag, runs
    return s_out, tf_out, flag


class _NoInflection(Exception):
    """tau_f(s_d) is not finite at an s_d a root find asked for."""


def map_age_to_s_d(obs, cube=None, *, alpha=None, s_d_grid=S_D_GRID, xtol=5e-5, creep_kw=None):
    """``s_d_equivalent``, ``tau_f_equivalent`` and ``s_d_flag`` over (sigma_ext, t_w)
    from the tau_f of :func:`aging_observables` (calls the solver, see
    :func:`equivalent_s_d`); with the creep ``cube`` also ``gdot_equivalent`` over
    (sigma_ext, t_w, t), the Gaussian's creep curve on the cube's time grid
    (log-log interpolation; NaN after that run stopped)."""
    alpha = float(obs.attrs.get("alpha") if alpha is None else alpha)
    tf = obs["tau_f"].transpose("sigma_ext", "t_w")
    s = np.full(tf.shape, np.nan)
    tfe = np.full(tf.shape, np.nan)
    fl = np.full(tf.shape, S_D_FLAG.index("not_mapped"), dtype=np.int32)
    curves = None
    if cube is not None:
        t = cube[T_DIM].values
        curves = np.full(tf.shape + (t.size,), np.nan)
    for i, sig in enumerate(tf.sigma_ext.values):
        res = equivalent_s_d(tf.values[i], alpha=alpha, sigma_ext=float(sig), s_d_grid=s_d_grid,
                             xtol=xtol, creep_kw=creep_kw, keep_runs=curves is not None)
        s[i], tfe[i], fl[i] = res[:3]
        if curves is not None:
            for j, run in enumerate(res[3]):
                if run is not None:
                    curves[i, j] = _loglog_interp(t, run[T_DIM].values, run["gdot"].values)
    dims = ("sigma_ext", "t_w")
    out = xr.Dataset(coords={d: tf[d] for d in dims})
    out["s_d_equivalent"] = xr.DataArray(s, dims=dims, attrs=meta(
        "sigma_c", "equivalent width of the quenched Gaussian",
        "s_d whose creep hlcreep.creep(alpha, s_d, sigma_ext) has the same tau_f as the "
        "aged sample (Brent root of ln tau_f(s_d) - ln tau_f)"))
    out["tau_f_equivalent"] = xr.DataArray(tfe, dims=dims, attrs=meta(
        "tau", "fluidisation time of the equivalent Gaussian",
        "tau_f of the creep at s_d_equivalent"))
    out["s_d_flag"] = xr.DataArray(fl, dims=dims, attrs={
        "units": "1", "long_name": "how s_d_equivalent was obtained",
        "description": "ok; no_tau_f: the aged run has no finite tau_f; outside_gaussian_range: "
                       "no Gaussian on the grid brackets it", **flag_attrs(S_D_FLAG)})
    if curves is not None:
        out["gdot_equivalent"] = xr.DataArray(curves, dims=(*dims, T_DIM),
                                              coords={T_DIM: cube[T_DIM]}, attrs=meta(
            "1/tau", "strain rate of the creep of the equivalent Gaussian",
            "gdot(t) of hlcreep.creep(alpha, s_d_equivalent, sigma_ext), log-log interpolated "
            "onto the stage time grid"))
    out.attrs.update(s_d_grid=np.asarray(s_d_grid, float), s_d_xtol=float(xtol))
    return _coord_attrs(out)


def _loglog_interp(t, ts, ys):
    ok = np.isfinite(ys) & (ys > 0) & (ts > 0)
    if ok.sum() < 2:
        return np.full(t.shape, np.nan)
    lt, lts = np.log(np.where(t > 0, t, np.nan)), np.log(ts[ok])
    out = np.exp(np.interp(lt, lts, np.log(ys[ok]), left=np.nan, right=np.nan))
    return np.where(np.isfinite(lt), out, np.nan)


def aging_analysis(runs_or_cube, *, map_s_d=True, s_d_grid=S_D_GRID, creep_kw=None):
    """The figX_aging Dataset: the creep stage cube (gdot, gamma over (sigma_ext, t_w,
    t)), :func:`aging_observables` and, with ``map_s_d``, :func:`map_age_to_s_d`."""
    cube = _as_cube(runs_or_cube, ("sigma_ext", "t_w"), -1, per_run=("sigma_residual",))
    obs = aging_observables(cube)
    parts = [cube[["gdot", "gamma"]], obs]
    if map_s_d:
        parts.append(map_age_to_s_d(obs, cube, s_d_grid=s_d_grid, creep_kw=creep_kw))
    out = xr.merge(parts, combine_attrs="drop_conflicts")
    out.attrs.update(cube.attrs)
    out.attrs["analysis"] = "hlcreep.analysis.histories.aging_analysis"
    return _coord_attrs(out)


# ----------------------------------------------------------------------------- recovery

def recovery_observables(cube, loading=None):
    """Recovered strain after the release.

    ``cube``: a stage cube over (sigma_ext, t_load, t) of the recovery stage
    (sigma = 0) with the per-run ``gamma_load``; ``loading`` (optional): tau_f of
    the loading stage over (sigma_ext, t_load), for the creep's tau_f per stress.  Returns over
    (sigma_ext, t_load, t): ``gamma_recovered`` = gamma_load - gamma(t'),
    ``gamma_delayed`` = gamma_recovered - sigma_ext/G0; over (sigma_ext, t_load):
    their final values, ``gamma_load``, ``gamma_creep`` = gamma_load - sigma_ext/G0
    (the strain the loading added to the elastic jump), ``recovered_fraction`` =
    gamma_recovered_final / gamma_load, ``delayed_fraction`` =
    gamma_delayed_final / gamma_creep and ``final_change`` (the change of
    gamma_recovered over the last decade of t', how final the final value is).
    """
    cube = _as_cube(cube, ("sigma_ext", "t_load"), -1, per_run=("gamma_load",))
    _check(cube, ["gamma", "gamma_load"], "recovery cube")
    G0 = float(cube.attrs.get("G0", 1.0))
    elastic = cube["sigma_ext"] / G0
    out = xr.Dataset(coords={d: cube[d] for d in ("sigma_ext", "t_load", T_DIM)})
    rec = cube["gamma_load"] - cube["gamma"]
    out["gamma_recovered"] = rec.assign_attrs(meta(
        "1", "recovered strain since the release",
        "gamma_load - gamma(t'), gamma_load the strain at the end of the loading (elastic jump "
        "included); the elastic recoil sigma_ext/G0 happens at t' = 0"))
    out["gamma_delayed"] = (rec - elastic).assign_attrs(meta(
        "1", "delayed part of the recovered strain",
        "gamma_recovered - sigma_ext/G0: recovery after the elastic recoil (negative if the "
        "sample kept flowing forward after the release)"))

    def final_and_change(t, y):
        idx = np.flatnonzero(np.isfinite(y) & (t > 0))
        if idx.size < 2:
            return np.nan, np.nan
        tt, yy = t[idx], y[idx]
        y10 = np.interp(math.log(tt[-1] / 10.0), np.log(tt), yy) if tt[0] <= tt[-1] / 10 else np.nan
        return yy[-1], yy[-1] - y10

    tt = xr.broadcast(cube[T_DIM], rec)[0]
    fin, chg = _lift_t(final_and_change, [tt, rec], 2)
    out["gamma_recovered_final"] = fin.assign_attrs(meta(
        "1", "final recovered strain", "gamma_recovered at the end of the recovery stage"))
    out["gamma_delayed_final"] = (fin - elastic).assign_attrs(meta(
        "1", "final delayed recovered strain", "gamma_recovered_final - sigma_ext/G0"))
    out["final_change"] = chg.assign_attrs(meta(
        "1", "change of the recovered strain over the last decade",
        "gamma_recovered(t'_end) - gamma_recovered(t'_end / 10)"))
    out["gamma_load"] = cube["gamma_load"].assign_attrs(meta(
        "1", "strain at the end of the loading",
        "total strain at the release, elastic jump included"))
    creep = cube["gamma_load"] - elastic
    out["gamma_creep"] = creep.assign_attrs(meta(
        "1", "creep strain of the loading", "gamma_load - sigma_ext/G0"))
    with np.errstate(divide="ignore", invalid="ignore"):
        out["recovered_fraction"] = (fin / cube["gamma_load"]).assign_attrs(meta(
            "1", "recovered fraction of the strain", "gamma_recovered_final / gamma_load"))
        out["delayed_fraction"] = ((fin - elastic) / creep).assign_attrs(meta(
            "1", "recovered fraction of the creep strain", "gamma_delayed_final / gamma_creep"))
    out["elastic_recoil"] = (elastic + 0 * cube["gamma_load"]).assign_attrs(meta(
        "1", "elastic recoil at the release", "sigma_ext / G0"))
    if loading is not None:
        tf = loading.where(np.isfinite(loading) & (loading > 0))
        # the longest loading that has an inflection gives the creep's tau_f
        best = lift(_last_valid, [tf], [["t_load"]], 1, [float])[0]
        out["tau_f_loading"] = best.assign_attrs(meta(
            "tau", "fluidisation time of the loading creep",
            "tau_f (hlcreep.analysis.features) of the longest loading at each stress with a "
            "finite tau_f; NaN if no loading fluidised"))
    out.attrs.update(analysis="hlcreep.analysis.histories.recovery_observables",
                     **{k: v for k, v in cube.attrs.items()
                        if k in ("alpha", "G0", "sigma_c", "tau", "protocol")})
    return _coord_attrs(out)


def recovery_analysis(runs):
    """The figX_recovery Dataset from the recovery runs: :func:`recovery_observables`
    with the loading stage's tau_f."""
    from .creep_features import features

    runs = list(runs)
    rec = stage_cube(runs, ("sigma_ext", "t_load"), stage=1, per_run=("gamma_load",))
    # tau_f of each loading from its own stage: the loading stages end at different
    # times, and a time one of them ends at would be a hole in the others in a cube
    tf = xr.full_like(rec["gamma_load"], np.nan).assign_attrs({})
    for r in runs:
        c = _run_coords(r, ("sigma_ext", "t_load"), "recovery")
        tf.loc[c] = float(features(stage_dataset(r, 0))["tau_f"])
    out = recovery_observables(rec, tf)
    out.attrs["analysis"] = "hlcreep.analysis.histories.recovery_analysis"
    return _coord_attrs(out)


# ----------------------------------------------------------------------------- relaxation

RELAX_FLAG = ("residual_stress", "relaxed_to_zero", "no_data")


def relaxation_observables(cube, *, zero_tol=1e-6):
    """Stress relaxation at rest after a start-up.

    ``cube``: a stage cube over (alpha, strain, t) of the rest stage with per-run
    ``sigma_start`` and ``sigma_residual``.  Returns over (alpha, strain, t):
    ``sigma`` (the stress at rest); over (alpha, strain): ``sigma_start``,
    ``sigma_residual``, ``relaxed_fraction`` = 1 - sigma_residual/sigma_start,
    ``t_half`` (the first t' at which sigma - sigma_residual has fallen to half of
    sigma_start - sigma_residual, log-linear interpolation), ``sigma_change`` (the
    change of sigma over the last decade of t'), ``Gamma_final`` (the activity at
    the end) and ``relaxation_flag``: relaxed_to_zero when |sigma_residual| <
    ``zero_tol`` sigma_start.
    """
    cube = _as_cube(cube, ("alpha", "strain"), -1, per_run=("sigma_start", "sigma_residual"))
    _check(cube, ["sigma", "Gamma", "sigma_start", "sigma_residual"], "relaxation cube")
    out = xr.Dataset(coords={d: cube[d] for d in ("alpha", "strain", T_DIM)})
    out["sigma"] = cube["sigma"].assign_attrs(meta(
        "sigma_c", "stress at rest after the start-up", "sigma(t') at fixed strain"))
    s0, sr = cube["sigma_start"], cube["sigma_residual"]
    out["sigma_start"] = s0.assign_attrs(meta(
        "sigma_c", "stress at the start of the rest", "first output of the rest stage (t' = 1e-2)"))
    out["sigma_residual"] = sr.assign_attrs(meta(
        "sigma_c", "residual stress", "stress at the end of the rest"))
    with np.errstate(divide="ignore", invalid="ignore"):
        out["relaxed_fraction"] = (1 - sr / s0).assign_attrs(meta(
            "1", "relaxed fraction of the stress", "1 - sigma_residual / sigma_start"))

    def t_half(t, y):
        idx = np.flatnonzero(np.isfinite(y) & (t > 0))
        if idx.size < 2:
            return np.nan
        tt, yy = t[idx], y[idx]
        drop = yy[0] - yy[-1]
        if not drop > 0:
            return np.nan
        below = np.flatnonzero(yy - yy[-1] <= 0.5 * drop)
        k = int(below[0])
        if k == 0:
            return tt[0]
        x0, x1 = math.log(tt[k - 1]), math.log(tt[k])
        f0, f1 = yy[k - 1] - yy[-1] - 0.5 * drop, yy[k] - yy[-1] - 0.5 * drop
        return math.exp(x0 + (x1 - x0) * f0 / (f0 - f1))

    def change(t, y):
        idx = np.flatnonzero(np.isfinite(y) & (t > 0))
        if idx.size < 2 or t[idx[0]] > t[idx[-1]] / 10:
            return np.nan
        tt, yy = t[idx], y[idx]
        return yy[-1] - np.interp(math.log(tt[-1] / 10), np.log(tt), yy)

    tt = xr.broadcast(cube[T_DIM], cube["sigma"])[0]
    out["t_half"] = _lift_t(t_half, [tt, cube["sigma"]], 1)[0].assign_attrs(meta(
        "tau", "half-relaxation time",
        "first t' with sigma - sigma_residual <= (sigma_start - sigma_residual) / 2"))
    out["sigma_change"] = _lift_t(change, [tt, cube["sigma"]], 1)[0].assign_attrs(meta(
        "sigma_c", "change of the stress over the last decade of the rest",
        "sigma(t'_end) - sigma(t'_end / 10)"))
    out["Gamma_final"] = _lift_t(_last_valid, [cube["Gamma"]], 1)[0].assign_attrs(meta(
        "1/tau", "plastic activity at the end of the rest", "Gamma at the last output"))
    with np.errstate(invalid="ignore"):
        code = xr.where(np.abs(sr) < zero_tol * np.abs(s0), 1, 0)
    code = xr.where(np.isfinite(sr) & np.isfinite(s0), code, 2).astype(np.int32)
    out["relaxation_flag"] = code.assign_attrs(
        units="1", long_name="outcome of the relaxation",
        description=f"relaxed_to_zero: |sigma_residual| < {zero_tol:g} sigma_start",
        **flag_attrs(RELAX_FLAG))
    out.attrs.update(analysis="hlcreep.analysis.histories.relaxation_observables",
                     zero_tol=float(zero_tol),
                     **_model_attrs(cube))
    return _coord_attrs(out)


def relaxation_analysis(runs):
    """The figX_relaxation Dataset from the relaxation runs."""
    cube = stage_cube(list(runs), ("alpha", "strain"), stage=1,
                      per_run=("sigma_start", "sigma_residual"))
    out = relaxation_observables(cube)
    out.attrs["analysis"] = "hlcreep.analysis.histories.relaxation_analysis"
    return _coord_attrs(out)


# ----------------------------------------------------------------------------- oscillation

LINEAR_FLAG = ("rest_state_linear_response", "elastic_solid")
_CYCLE_VARS = ("G_storage", "G_loss", "I3_I1", "change", "G_storage_err_est", "G_loss_err_est")


def _moduli_error(run):
    """|G - G_companion| / 3 per cycle (the solver's error-estimate convention): the
    moduli of the companion run (10 x rtol, coarser mesh), whose stress the run
    carries as ``sigma_companion``; under strain control the strain is imposed, so the
    stress is all that differs.  NaN without a companion."""
    from .oscillation import cycle_moduli

    n = int(run.sizes.get("cycle", 0))
    if "sigma_companion" not in run or run.attrs.get("control", "strain") != "strain":
        return np.full(n, np.nan), np.full(n, np.nan)
    comp = run.drop_vars([v for v in run.data_vars if "cycle" in run[v].dims])
    comp["sigma"] = comp["sigma_companion"]
    m = cycle_moduli(comp, control="strain", omega=float(run.attrs["omega"]))
    return (np.abs(run["G_storage"].values - m["G_storage"].values) / 3.0,
            np.abs(run["G_loss"].values - m["G_loss"].values) / 3.0)


def laos_observables(runs, *, dims=("alpha", "gamma0")):
    """G', G'' against amplitude from strain-controlled oscillations.

    ``runs``: Datasets of :func:`hlcreep.oscillatory` (their per-cycle moduli over
    ``cycle``).  Returns a Dataset with the oscillatory stage over (alpha, gamma0,
    t) (``sigma``, ``gamma``, ``gdot``), the per-cycle ``G_storage``, ``G_loss``,
    ``I3_I1``, ``change`` and the error estimates ``G_storage_err_est``,
    ``G_loss_err_est`` (from the companion run's stress, the solver's convention
    |X - X_companion| / 3) over (alpha, gamma0, cycle), their last-cycle values
    ``G_storage_last`` ..., ``periodic_from_cycle``; over alpha the small-amplitude
    limit ``G_storage_linear``, ``G_loss_linear`` with ``linear_flag`` (the linear
    response about the rest state on the run's mesh for alpha > 1/2; the elastic
    solid G' = G0, G'' = 0 for alpha < 1/2) and ``gamma0_crossover``, the amplitude
    at which G' = G'' (the first sign change of ln(G'/G'') from + to - along gamma0,
    log-linear interpolation; NaN if none).
    """
    runs = list(runs)
    cube = stage_cube(runs, dims, stage=0, variables=["sigma", "gamma", "gdot"])
    omega = float(runs[0].attrs["omega"])
    coords = [_run_coords(r, dims, "oscillatory") for r in runs]
    n_cyc = max(int(r.sizes.get("cycle", 0)) for r in runs)
    shape = tuple(cube[d].size for d in dims)
    per = {v: np.full(shape + (n_cyc,), np.nan) for v in _CYCLE_VARS}
    periodic = np.full(shape, -1, dtype=np.int32)
    faces = {}
    for r, c in zip(runs, coords):
        idx = tuple(int(np.searchsorted(cube[d].values, c[d])) for d in dims)
        err_s, err_l = _moduli_error(r)
        for v in _CYCLE_VARS:
            vals = {"G_storage_err_est": err_s, "G_loss_err_est": err_l}.get(v)
            vals = np.asarray(r[v].values if vals is None else vals, float)
            per[v][idx + (slice(0, vals.size),)] = vals
        periodic[idx] = int(r.attrs.get("periodic_from_cycle", -1))
        # the linear response is taken on the mesh of the smallest amplitude's run
        if c["alpha"] not in faces or c["gamma0"] < faces[c["alpha"]][0]:
            faces[c["alpha"]] = (c["gamma0"], np.asarray(r["s_face"].values, float),
                                 float(r.attrs.get("sigma_c", 1.0)), float(r.attrs.get("G0", 1.0)),
                                 float(r.attrs.get("tau", 1.0)))
    out = cube[["sigma", "gamma", "gdot"]].drop_vars(["stop_reason", "stage_sigma", "gdot_steady"],
                                                     errors="ignore")
    out = out.assign_coords(cycle=("cycle", np.arange(n_cyc), _axis_attrs("cycle")))
    cyc_meta = {
        "G_storage": meta("sigma_c", "storage modulus G' of the cycle",
                          "first harmonic, s1/g1 real part"),
        "G_loss": meta("sigma_c", "loss modulus G'' of the cycle",
                       "first harmonic, s1/g1 imaginary part"),
        "I3_I1": meta("1", "third- to first-harmonic ratio of the stress",
                      "|s3| / |s1| of the cycle"),
        "change": meta("1", "relative change of G* from the previous cycle",
                       "|G*_n - G*_(n-1)| / |G*_n|"),
        "G_storage_err_est": meta("sigma_c", "estimated error of G'",
                                  "|G' - G' of the solver's companion run (10 x rtol)| / 3"),
        "G_loss_err_est": meta("sigma_c", "estimated error of G''",
                               "|G'' - G'' of the solver's companion run (10 x rtol)| / 3"),
    }
    for v in _CYCLE_VARS:
        out[v] = xr.DataArray(per[v], dims=(*dims, "cycle"), attrs=cyc_meta[v])
        last = np.array([[_last_valid(per[v][i, j]) for j in range(shape[1])]
                         for i in range(shape[0])])
        m = dict(cyc_meta[v])
        m["long_name"] += ", last cycle"
        out[f"{v}_last"] = xr.DataArray(last, dims=dims, attrs=m)
    out["periodic_from_cycle"] = xr.DataArray(periodic, dims=dims, attrs={
        "units": "1", "long_name": "first cycle of the periodic state (-1: not reached)",
        "description": "first cycle from which G* changes by less than periodic_tol from "
                       "cycle to cycle (hlcreep.analysis.oscillation.cycle_moduli)"})
    # small-amplitude limit per alpha
    from ..linear_response import complex_modulus

    alphas = cube["alpha"].values
    gl_s, gl_l = np.full(alphas.size, np.nan), np.full(alphas.size, np.nan)
    lflag = np.zeros(alphas.size, dtype=np.int32)
    for i, a in enumerate(alphas):
        if a not in faces:
            continue
        _, f, sc, G0, tau = faces[a]
        a_red = a / sc**2
        if a_red > 0.5:
            G = complex_modulus(a_red, [omega * tau], f / sc)[0] * G0
            gl_s[i], gl_l[i] = G.real, G.imag
            lflag[i] = LINEAR_FLAG.index("rest_state_linear_response")
        else:
            gl_s[i], gl_l[i] = G0, 0.0
            lflag[i] = LINEAR_FLAG.index("elastic_solid")
    out["G_storage_linear"] = xr.DataArray(gl_s, dims=("alpha",), attrs=meta(
        "sigma_c", "small-amplitude limit of G'",
        "alpha > 1/2: Re G*(omega) of the linear response about the rest state on the run's mesh "
        "(hlcreep.linear_response.complex_modulus); alpha < 1/2: G0 (elastic solid)"))
    out["G_loss_linear"] = xr.DataArray(gl_l, dims=("alpha",), attrs=meta(
        "sigma_c", "small-amplitude limit of G''",
        "alpha > 1/2: Im G*(omega) of the linear response about the rest state; alpha < 1/2: 0"))
    out["linear_flag"] = xr.DataArray(lflag, dims=("alpha",), attrs={
        "units": "1", "long_name": "what the small-amplitude limit is",
        "description": "rest_state_linear_response (alpha > 1/2) or elastic_solid (alpha < 1/2: "
                       "the activity dies, nothing yields at vanishing strain)",
        **flag_attrs(LINEAR_FLAG)})
    ratio = out["G_storage_last"] / out["G_loss_last"]
    g0 = np.log(out["gamma0"].values)

    def crossing(r):
        with np.errstate(divide="ignore", invalid="ignore"):
            lr = np.log(np.where(r > 0, r, np.nan))
        k = np.flatnonzero((lr[:-1] > 0) & (lr[1:] <= 0))
        if k.size == 0:
            return np.nan
        k = int(k[0])
        return math.exp(g0[k] + (g0[k + 1] - g0[k]) * lr[k] / (lr[k] - lr[k + 1]))

    cross = lift(crossing, [ratio], [["gamma0"]], 1, [float])[0]
    out["gamma0_crossover"] = cross.assign_attrs(meta(
        "1", "crossover amplitude G' = G''",
        "first amplitude where ln(G'/G'') of the last cycle changes sign from + to -, "
        "log-linear interpolation in gamma0"))
    out.attrs.update(analysis="hlcreep.analysis.histories.laos_observables", omega=omega,
                     cycles=float(runs[0].attrs.get("cycles", np.nan)),
                     **_model_attrs(cube))
    return _coord_attrs(out)


laos_analysis = laos_observables

ANALYSES = {"figX_aging": aging_analysis, "figX_recovery": recovery_analysis,
            "figX_relaxation": relaxation_analysis, "figX_laos": laos_analysis}
