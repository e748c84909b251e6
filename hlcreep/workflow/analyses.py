"""The analysis table: products computed from cubes (and from other analyses).

* ``creep_features``   : :func:`hlcreep.features` of every creep run -> (alpha, s_d, dsigma)
* ``startup_features`` : :func:`hlcreep.overshoot` of every start-up run -> (alpha, s_d, gdot)
* ``fits``             : fit_beta, fit_static_yield, fit_overshoot -> (alpha, s_d)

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

    ``inputs`` maps keyword -> product id; ``optional`` inputs may be absent
    (at least one input must be present).
    """

    name: str
    inputs: dict
    function: str
    optional: tuple = ()
    description: str = ""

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
    return flags_as_int(out)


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


def fits(creep_features=None, startup_features=None, min_points=4):
    """beta, beta_s, sigma_y^S (creep) and sigma_o^S (start-up) per (alpha, s_d)."""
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
    return flags_as_int(out)


ANALYSES = {
    a.name: a
    for a in (
        Analysis("creep_features", {"creep": "cube:creep"}, "creep_features",
                 description="tau_m, tau_f, mu, outcome per creep run"),
        Analysis("startup_features", {"startup": "cube:startup"}, "startup_features",
                 description="stress overshoot per start-up run"),
        Analysis("fits",
                 {"creep_features": "analysis:creep_features",
                  "startup_features": "analysis:startup_features"},
                 "fits", optional=("creep_features", "startup_features"),
                 description="beta, beta_s, sigma_y^S, sigma_o^S per (alpha, s_d)"),
    )
}
