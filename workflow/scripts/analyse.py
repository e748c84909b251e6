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
    import numpy as np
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
        out = analysis.overshoot(cube)
        if isinstance(out, xr.DataArray):
            out = out.to_dataset(name="sigma_o")
        out["was_run"] = cube["was_run"]
        finish(out, cube.attrs)
    elif smk.rule == "fits":
        parts = []
        src_attrs = {}
        if "creep_features" in smk.input.keys():
            feat = load(smk.input.creep_features)
            src_attrs = feat.attrs
            parts.append(analysis.fit_beta(feat, min_points=smk.params.min_points))
            parts.append(analysis.fit_static_yield(feat, min_points=smk.params.min_points))
            sy = feat["sigma_y"].max(dim=[d for d in feat["sigma_y"].dims if d != "alpha"])
            parts.append(xr.Dataset({"sigma_y": sy.assign_attrs(
                units="sigma_c", long_name="dynamic yield stress sigma_y(alpha)")}))
        if "startup_features" in smk.input.keys():
            sf = load(smk.input.startup_features)
            parts.append(analysis.fit_overshoot(sf, min_points=smk.params.min_points))
        out = xr.merge(parts, join="outer", compat="override", combine_attrs="drop")
        finish(out, src_attrs)
    else:
        raise ValueError(smk.rule)


with open(smk.log[0], "w") as log:
    main(log)
