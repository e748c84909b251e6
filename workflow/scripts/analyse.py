"""Thin adapter over hlcreep.analysis: cubes -> features and fits (netCDF).

rule creep_features   : features(creep cube)            -> (alpha, s_d, dsigma)
rule startup_features : overshoot(startup cube)         -> (alpha, s_d, gdot)
rule fits             : fit_beta, fit_static_yield,
                        fit_overshoot                   -> (alpha, s_d)
Only points that were run (``was_run``) enter the fits: the union of the scenes'
sweeps is not a full grid and the padding is NaN.
"""

import time

smk = snakemake  # noqa: F821
T0 = time.perf_counter()


def main(log):
    import xarray as xr

    from hlcreep import analysis
    from hlcreep.cubes import COORD_ATTRS, write_cube

    def load(path):
        with xr.open_dataset(path, engine="netcdf4") as ds:
            return ds.load()

    def finish(out, src_attrs):
        for d in out.dims:
            if d in COORD_ATTRS:
                out[d].attrs.update(COORD_ATTRS[d])
        for k in ("hlcreep_version", "scheme", "rtol", "git_commit", "solver_version",
                  "config_hash"):
            if k in src_attrs:
                out.attrs[f"source_{k}" if k in ("rtol", "scheme") else k] = src_attrs[k]
        out.attrs.update({k: str(v) for k, v in smk.params.provenance.items()})
        out.attrs["Conventions"] = "CF-1.8"
        write_cube(out, smk.output[0])
        log.write(f"{smk.rule}: wrote {smk.output[0]} dims {dict(out.sizes)} "
                  f"vars {sorted(out.data_vars)} in {time.perf_counter() - T0:.2f} s\n")

    if smk.rule == "creep_features":
        cube = load(smk.input[0])
        out = analysis.features(cube)
        for v in ("was_run", "sigma_ext", "sigma_y", "stop_reason", "gdot_steady"):
            if v in cube:
                out[v] = cube[v]
        # padding of a sweep union: features of points never run are NaN, not "no data"
        out = out.where(cube["was_run"]) if "was_run" in cube else out
        out["was_run"] = cube["was_run"]
        finish(out, cube.attrs)
    elif smk.rule == "startup_features":
        cube = load(smk.input[0])
        finish(startup_features(cube, analysis), cube.attrs)
    elif smk.rule == "fits":
        parts = []
        src_attrs = {}
        mp = int(smk.params.min_points)
        if "creep_features" in smk.input.keys():
            feat = load(smk.input.creep_features)
            src_attrs = feat.attrs
            # sigma_y(alpha) from the runs (exact stationary solution, one value per alpha)
            sy = feat["sigma_y"].max(dim=[d for d in feat["sigma_y"].dims if d != "alpha"])
            sy = sy.assign_attrs(units="sigma_c", long_name="dynamic yield stress sigma_y(alpha)")
            tau_f = feat["tau_f"].where(feat["was_run"])  # padding never enters a fit
            beta = analysis.fit_beta(tau_f).rename(
                n_fit="n_fit_beta")
            static = analysis.fit_static_yield(tau_f, sy, min_points=mp).rename(
                n_fit="n_fit_static", fit_reason="fit_reason_static", fit_rms="fit_rms_static")
            parts += [beta, static, xr.Dataset({"sigma_y": sy})]
        if "startup_features" in smk.input.keys():
            sf = load(smk.input.startup_features)
            ov = analysis.fit_overshoot(sf["sigma_o"].where(sf["was_run"]), min_points=mp)
            parts.append(ov.rename(n_fit="n_fit_overshoot", fit_reason="fit_reason_overshoot",
                                   fit_rms="fit_rms_overshoot", n="n_overshoot",
                                   n_err="n_overshoot_err"))
        out = xr.merge(parts, join="outer", compat="no_conflicts", combine_attrs="drop")
        finish(out, src_attrs)
    else:
        raise ValueError(smk.rule)


def startup_features(cube, analysis):
    """overshoot() per run: the start-up cube lives on the shared strain grid (gamma),
    each run has its own time axis t = gamma / gdot."""
    import numpy as np
    import xarray as xr

    dims = ("alpha", "s_d", "gdot")
    shape = tuple(cube.sizes[d] for d in dims)
    out = {}
    attrs = {}
    for idx in np.ndindex(*shape):
        pt = {d: cube[d].values[i] for d, i in zip(dims, idx)}
        if not bool(cube["was_run"].sel(pt)):
            continue
        run = cube.sel(pt).dropna("gamma", subset=["sigma"])
        run = run.set_coords("t").swap_dims(gamma="t").reset_coords("gamma")
        run.attrs["gdot"] = float(pt["gdot"])
        res = analysis.overshoot(run)
        for name, da in res.data_vars.items():
            if name not in out:
                fill = np.nan if da.dtype.kind == "f" else -1
                out[name] = np.full(shape, fill, dtype=da.dtype)
                attrs[name] = dict(da.attrs)
            out[name][idx] = da.values
    ds = xr.Dataset({k: (dims, v, attrs[k]) for k, v in out.items()},
                    coords={d: cube[d] for d in dims})
    ds["was_run"] = cube["was_run"]
    return ds


with open(smk.log[0], "w") as log:
    main(log)
