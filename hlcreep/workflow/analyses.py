"""The analysis table: products computed from cubes (and from other analyses).

* ``creep_features``   : :func:`hlcreep.features` of every creep run -> (alpha, s_d, dsigma)
* ``startup_features`` : :func:`hlcreep.overshoot` of every start-up run -> (alpha, s_d, gdot)
* ``static_yield``     : the direct sigma_y^S and the power law above it -> (alpha, s_d[, k])
* ``fits``             : fit_beta, fit_static_yield, fit_overshoot -> (alpha, s_d), with the
  direct values beside them (:func:`hlcreep.analysis.merge_direct`)
* ``figX_aging``, ``figX_recovery``, ``figX_relaxation``, ``figX_laos``: the loading-program
  scenes of :mod:`hlcreep.analysis.histories`, from the runs rebuilt out of their cubes
  (:func:`runs_from_cube`)

Only points that were run (``was_run``) enter: the union of the scenes' sweeps
is not a full grid.  Points never run get NaN in quantities and the ``no_data``
code in flag variables (flags stay integers).  Variable attributes (units,
long names, flag tables) are kept through every step.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Analysis:
    """An analysis product: ``function(**inputs, **options) -> Dataset``.

    ``inputs`` maps keyword -> product id; ``optional`` inputs may be absent, but
    at least one of ``any_of`` (default: the optional ones, when nothing is required)
    must be present.  ``solves``: the analysis runs the solver itself (its rule then
    waits for the warm-up, :mod:`hlcreep.workflow.warmup`).
    """

    name: str
    inputs: dict
    function: str
    optional: tuple = ()
    any_of: tuple = ()
    description: str = ""
    solves: bool = False

    def run(self, **kwargs):
        return globals()[self.function](**kwargs)


def _no_data(out, was_run):
    """Padding of the sweep union: NaN in quantities, no_data in flags."""
    from hlcreep.results import flags_as_int

    mask = was_run.astype(bool)
    for name in list(out.data_vars):
        var = out[name]
        if name == "was_run" or not set(mask.dims) <= set(var.dims):
            continue
        if "flag_meanings" in var.attrs:
            out[name] = var.astype(float).where(mask).assign_attrs(var.attrs)
        elif var.dtype.kind == "f":
            out[name] = var.where(mask).assign_attrs(var.attrs)
    return with_no_data_code(flags_as_int(out))


def with_no_data_code(ds):
    """Every flag table of ``ds`` with a ``no_data`` code, whether or not a point lacks
    data: the tables of a product do not depend on how full its grid is."""
    import numpy as np

    for name in list(ds.variables):
        attrs = ds[name].attrs
        if "flag_meanings" not in attrs:
            continue
        meanings = str(attrs["flag_meanings"]).split()
        if "no_data" in meanings:
            continue
        values = np.asarray(attrs.get("flag_values", np.arange(len(meanings))), dtype=np.int32)
        attrs["flag_values"] = np.append(values, np.int32(values.max(initial=-1) + 1))
        attrs["flag_meanings"] = " ".join(meanings + ["no_data"])
    return ds


def creep_features(creep):
    """hlcreep.features over the creep cube, plus the per-run context the plots read."""
    from hlcreep import analysis

    out = analysis.features(creep)
    for v in ("sigma_ext", "sigma_y", "stop_reason", "gdot_steady"):
        if v in creep:
            out[v] = creep[v]
    out["was_run"] = creep["was_run"]
    return _no_data(out, creep["was_run"])


def startup_features(startup):
    """overshoot() per run: the start-up cube lives on the shared strain grid (gamma),
    each run has its own time axis t = gamma / gdot."""
    import numpy as np
    import xarray as xr

    from hlcreep import analysis

    dims = ("alpha", "s_d", "gdot")
    shape = tuple(startup.sizes[d] for d in dims)
    out, attrs = {}, {}
    was_run = startup["was_run"].transpose(*dims).values
    sigma = startup["sigma"].transpose(*dims, "gamma").values
    t = startup["t"].transpose(*dims, "gamma").values
    gamma = startup["gamma"].values
    for idx in zip(*np.nonzero(was_run)):
        ok = np.isfinite(sigma[idx]) & np.isfinite(t[idx])
        run = xr.Dataset(
            {"sigma": ("t", sigma[idx][ok].astype(float)), "gamma": ("t", gamma[ok])},
            coords={"t": t[idx][ok].astype(float)},
            attrs={"gdot": float(startup["gdot"].values[idx[2]])},
        )
        res = analysis.overshoot(run)
        for name, da in res.data_vars.items():
            if name not in out:
                fill = np.nan if da.dtype.kind == "f" else -1
                out[name] = np.full(shape, fill, dtype=da.dtype)
                attrs[name] = dict(da.attrs)
            out[name][idx] = da.values
    ds = xr.Dataset({k: (dims, v, attrs[k]) for k, v in out.items()},
                    coords={d: startup[d] for d in dims})
    ds["was_run"] = startup["was_run"]
    return _no_data(ds, startup["was_run"])


def fits(creep_features=None, startup_features=None, static_yield=None, min_points=4):
    """beta, beta_s, sigma_y^S (creep) and sigma_o^S (start-up) per (alpha, s_d); with
    ``static_yield`` also the direct values beside the fitted ones
    (:func:`hlcreep.analysis.merge_direct`: ``sigma_y_s_direct`` and its bracket,
    ``beta_s_direct``, ``sigma_y_s_fit_minus_direct``...)."""
    import xarray as xr

    from hlcreep import analysis
    from hlcreep.results import flags_as_int

    parts = []
    if creep_features is not None:
        feat = creep_features
        # sigma_y(alpha) from the runs (exact stationary solution, one value per alpha)
        sy = feat["sigma_y"].max(dim=[d for d in feat["sigma_y"].dims if d != "alpha"])
        sy = sy.assign_attrs(units="sigma_c", long_name="dynamic yield stress sigma_y(alpha)")
        tau_f = feat["tau_f"].where(feat["was_run"])  # padding never enters a fit
        beta = analysis.fit_beta(tau_f).rename(n_fit="n_fit_beta")
        static = analysis.fit_static_yield(tau_f, sy, min_points=min_points).rename(
            n_fit="n_fit_static", fit_reason="fit_reason_static", fit_rms="fit_rms_static")
        parts += [beta, static, xr.Dataset({"sigma_y": sy})]
    if startup_features is not None:
        sf = startup_features
        ov = analysis.fit_overshoot(sf["sigma_o"].where(sf["was_run"]), min_points=min_points)
        parts.append(ov.rename(n_fit="n_fit_overshoot", fit_reason="fit_reason_overshoot",
                               fit_rms="fit_rms_overshoot", n="n_overshoot",
                               n_err="n_overshoot_err"))
    if not parts:
        raise ValueError("fits: needs creep_features or startup_features")
    # variable attributes (units, long names, flag tables) must survive the merge:
    # "drop_conflicts" keeps every attribute the parts agree on
    out = xr.merge(parts, join="outer", compat="no_conflicts", combine_attrs="drop_conflicts")
    if static_yield is not None:
        out = analysis.merge_direct(out, static_yield)
    return with_no_data_code(flags_as_int(out))


# ----------------------------------------------------------------------------- static yield

def static_yield(static_yield):
    """The direct sigma_y^S per (alpha, s_d) from the static-yield cube: the layout of
    :func:`hlcreep.static_yield_point` files combined by coordinates (scalars over
    (alpha, s_d), the power law over (alpha, s_d, k)), flags restored as int32 tables
    with a ``no_data`` code, points never run NaN."""
    import numpy as np

    from hlcreep.analysis.creep_features import OUTCOME
    from hlcreep.analysis.power_law import FIT_REASON
    from hlcreep.static_yield import STATUS

    from .protocols import PROTOCOLS

    cube = static_yield
    p = PROTOCOLS["static_yield"]
    dims = p.axis_names
    out = cube[[v for v in (*p.scalars, *p.store) if v in cube]].copy()
    # per-point settings of the searches (they may differ between sweeps)
    for name, (units, long_name) in _SEARCH_SETTINGS.items():
        if name in cube.data_vars and cube[name].dims == dims:
            out[name] = cube[name].assign_attrs(units=units, long_name=long_name)
    for name, table, over in (("status", STATUS, dims), ("fit_reason_direct", FIT_REASON, dims),
                              ("outcome_k", OUTCOME, dims + ("k",))):
        if name not in cube:
            continue
        var = cube[name]
        meanings = list(table) + ([] if "no_data" in table else ["no_data"])
        if var.dtype.kind in "OUS":  # stored as the meanings
            codes = np.array([meanings.index(v) if v in meanings else meanings.index("no_data")
                              for v in np.asarray(var.values, dtype=str).ravel()],
                             dtype=np.int32).reshape(var.shape)
        else:  # stored as the code (a float, NaN where padded or not run)
            vals = np.asarray(var.values, dtype=float)
            codes = np.where(np.isfinite(vals) & (vals >= 0), vals,
                             meanings.index("no_data")).astype(np.int32)
        attrs = {k: v for k, v in var.attrs.items() if k in ("long_name", "description")}
        attrs.update(flag_values=np.arange(len(meanings), dtype=np.int32),
                     flag_meanings=" ".join(meanings))
        out[name] = (var.dims, codes, attrs)
    out["was_run"] = cube["was_run"]
    out = _no_data(out, cube["was_run"])
    out = out.assign_coords(k=out["k"].values.astype(np.int32))
    out["k"].attrs.update(units="1", long_name="index of the stress above sigma_y^S")
    for k in ("method", "initial_condition", "units_note", "t_max", "x_lo", "x_hi"):
        if k in cube.attrs:
            out.attrs[k] = cube.attrs[k]
    out.attrs["analysis"] = "hlcreep.static_yield_point (combined over alpha, s_d)"
    return out


#: settings a static-yield search records per point (cube variables where they vary)
_SEARCH_SETTINGS = {
    "tol": ("sigma_c", "requested width of the bracket of sigma_y^S"),
    "rtol": ("1", "step tolerance of the main level of the search"),
    "mesh_scale": ("1", "mesh scale of the main level of the search"),
    "companion_rtol": ("1", "step tolerance of the companion level"),
    "companion_mesh_scale": ("1", "mesh scale of the companion level"),
    "n_power": ("1", "stresses above sigma_y^S at which tau_f was measured"),
    "t_max": ("tau", "horizon of every run of the search"),
}


# ----------------------------------------------------------------------------- histories

#: the cube dims each history analysis keeps (the others must have one value)
HISTORY_DIMS = {
    "aged_creep": ("sigma_ext", "t_w"),
    "recovery": ("sigma_ext", "t_load"),
    "relaxation": ("alpha", "strain"),
    "oscillatory": ("alpha", "gamma0"),
}


def runs_from_cube(cube, protocol):
    """The runs of a history cube as the Datasets the presets returned: for every point
    that was run, its own output times (where ``stage`` is defined), its time series,
    the variables over a dimension of their own (per cycle, the mesh faces) trimmed of
    their padding, and its attributes (those the cube holds globally, the per-point
    ones, the stages' JSON lists as arrays), with ``sweep_coords``.

    What is not stored (the final state P, the series a history analysis does not
    read) is not there; ``hlcreep.analysis.histories`` needs only what is."""
    import itertools
    import json

    import numpy as np
    import xarray as xr

    from .protocols import PROTOCOLS

    p = PROTOCOLS[protocol]
    dims = p.axis_names
    sd = p.sample_dim
    t = cube[sd].values
    series = [v for v in cube.data_vars if cube[v].dims == dims + (sd,)]
    indexed = [v for v in cube.data_vars if len(cube[v].dims) == len(dims) + 1
               and cube[v].dims[:-1] == dims and cube[v].dims[-1] != sd]
    point_vars = [v for v in cube.data_vars if cube[v].dims == dims and v != "was_run"
                  and "summary_of" not in cube[v].attrs]
    skip = {"title", "history", "Conventions", "source", "references", "n_runs",
            "n_grid_points", "full_grid", "git_commit", "config_hash", "store_format",
            "run_version"}
    glob = {k: v for k, v in cube.attrs.items() if k not in skip and not k.startswith("version_")}
    was_run = cube["was_run"].values.astype(bool)
    runs = []
    for idx in itertools.product(*(range(cube.sizes[d]) for d in dims)):
        if not was_run[idx]:
            continue
        point = {d: float(cube[d].values[i]) for d, i in zip(dims, idx)}
        stage = cube["stage"].values[idx]
        on = np.isfinite(stage)
        data = {"stage": ((sd,), stage[on].astype(np.int32), dict(cube["stage"].attrs))}
        for v in series:
            if v != "stage":
                data[v] = ((sd,), np.asarray(cube[v].values[idx][on], dtype=np.float64),
                           dict(cube[v].attrs))
        for v in indexed:
            vals = np.asarray(cube[v].values[idx], dtype=np.float64)
            fin = np.flatnonzero(np.isfinite(vals))
            data[v] = ((cube[v].dims[-1],), vals[: fin[-1] + 1 if fin.size else 0],
                       dict(cube[v].attrs))
        attrs = dict(glob)
        for v in point_vars:
            val = cube[v].values[idx]
            val = val.item() if isinstance(val, np.generic) else val
            if isinstance(val, float) and np.isnan(val) or val == "":
                continue
            # a run attribute named like a stored variable became run_<name> in the store
            attrs[v[4:] if v.startswith("run_") and v[4:] not in point_vars else v] = val
        for k in p.array_attrs:
            if isinstance(attrs.get(k), str):
                attrs[k] = np.asarray(json.loads(attrs[k]), dtype=float)
        for d, v in point.items():
            attrs.setdefault(d, v)
        attrs["sweep_coords"] = json.dumps(point, sort_keys=True)
        ds = xr.Dataset(data, coords={sd: ((sd,), t[on], dict(cube[sd].attrs))}, attrs=attrs)
        if "cycle" in ds.dims:
            ds = ds.assign_coords(cycle=np.arange(ds.sizes["cycle"]))
        runs.append(ds)
    if not runs:
        raise ValueError(f"the {protocol} cube holds no run")
    fixed = [d for d in dims if d not in HISTORY_DIMS[protocol] and cube.sizes[d] > 1]
    if fixed:
        raise ValueError(f"the {protocol} analysis takes one value of {fixed} (its scene is "
                         f"drawn at one), the cube has {[cube[d].values.tolist() for d in fixed]}")
    return runs


def figX_aging(aged_creep, creep_kw=None):
    """:func:`hlcreep.analysis.histories.aging_analysis` of the aged-creep runs (its
    equivalent-s_d mapping solves ~130 creep runs of the quenched Gaussian)."""
    from hlcreep.analysis import histories

    return _history_product(histories.aging_analysis(runs_from_cube(aged_creep, "aged_creep"),
                                                     creep_kw=creep_kw))


def figX_recovery(recovery):
    from hlcreep.analysis import histories

    return _history_product(histories.recovery_analysis(runs_from_cube(recovery, "recovery")))


def figX_relaxation(relaxation):
    from hlcreep.analysis import histories

    return _history_product(histories.relaxation_analysis(runs_from_cube(relaxation,
                                                                         "relaxation")))


def figX_laos(oscillatory):
    from hlcreep.analysis import histories

    return _history_product(histories.laos_analysis(runs_from_cube(oscillatory, "oscillatory")))


def _history_product(ds):
    """A history analysis as a pipeline product: flag tables with a no_data code, the
    string per-point variables with a long name."""
    from hlcreep.results import flags_as_int

    return with_no_data_code(flags_as_int(ds))


ANALYSES = {
    a.name: a
    for a in (
        Analysis("creep_features", {"creep": "cube:creep"}, "creep_features",
                 description="tau_m, tau_f, mu, outcome per creep run"),
        Analysis("startup_features", {"startup": "cube:startup"}, "startup_features",
                 description="stress overshoot per start-up run"),
        Analysis("static_yield", {"static_yield": "cube:static_yield"}, "static_yield",
                 description="direct sigma_y^S (bisection), beta_s and the local exponent above "
                             "it per (alpha, s_d)"),
        Analysis("fits",
                 {"creep_features": "analysis:creep_features",
                  "startup_features": "analysis:startup_features",
                  "static_yield": "analysis:static_yield"},
                 "fits", optional=("creep_features", "startup_features", "static_yield"),
                 any_of=("creep_features", "startup_features"),
                 description="beta, beta_s, sigma_y^S, sigma_o^S per (alpha, s_d), the direct "
                             "values beside them"),
        Analysis("figX_aging", {"aged_creep": "cube:aged_creep"}, "figX_aging",
                 description="creep after aging: tau_f, residual stress, equivalent s_d",
                 solves=True),
        Analysis("figX_recovery", {"recovery": "cube:recovery"}, "figX_recovery",
                 description="recovered strain after creep"),
        Analysis("figX_relaxation", {"relaxation": "cube:relaxation"}, "figX_relaxation",
                 description="stress relaxation after start-up"),
        Analysis("figX_laos", {"oscillatory": "cube:oscillatory"}, "figX_laos",
                 description="G', G'', I3/I1 against the strain amplitude"),
    )
}
