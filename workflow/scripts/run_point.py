"""Thin adapter: one parameter point -> one netCDF file (written atomically).

Called by the run_* rules through Snakemake's ``script:`` directive. Imports only
what the protocol needs (numpy + the hlcreep module of the protocol; xarray comes
with the results writer).
"""

import json
import os
import sys
import time
import traceback
from pathlib import Path

T0 = time.perf_counter()
smk = snakemake  # noqa: F821  (injected by Snakemake)
LOG = open(smk.log[0], "w", buffering=1)


def log(msg):
    LOG.write(f"[{time.perf_counter() - T0:8.3f} s] {msg}\n")


def write_atomic(ds, path):
    """Write to a temporary name in the same directory, then rename (POSIX-atomic)."""
    try:
        from hlcreep.results import write_netcdf
    except ImportError:  # results module not there yet
        write_netcdf = None
    if write_netcdf is not None:
        return write_netcdf(ds, path)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        ds.to_netcdf(tmp, engine="netcdf4")
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def main():
    rule = smk.rule
    wc = smk.wildcards
    out = smk.output[0]
    opts = dict(getattr(smk.params, "opts", {}) or {})
    log(f"rule {rule} wildcards {dict(wc)} opts {json.dumps(opts)}")
    log(f"solver_version {smk.params.solver_version} python {sys.executable}")
    ppd = int(opts.pop("ppd", 50))
    # each protocol takes its own end criterion
    opts.pop("t_end" if rule == "run_startup" else "strain_end", None)
    alpha, s_d = float(wc.alpha), float(getattr(wc, "s_d", "nan"))
    if rule == "run_creep":
        from hlcreep.protocols import creep

        log("imported hlcreep.protocols; solving")
        ds = creep(alpha, s_d, dsigma=float(wc.dsigma), per_decade=ppd, **opts)
    elif rule == "run_first_activation":
        from hlcreep.protocols import first_activation

        if opts.pop("scheme", "fv") != "fv":
            raise ValueError("first_activation is implemented for scheme='fv' only")
        log("imported hlcreep.protocols; solving")
        ds = first_activation(alpha, s_d, dsigma=float(wc.dsigma), per_decade=ppd, **opts)
    elif rule == "run_startup":
        from hlcreep.protocols import startup

        log("imported hlcreep.protocols; solving")
        ds = startup(alpha, s_d, float(wc.gdot), **opts)
    elif rule == "run_flow_curve":
        ds = flow_curve_dataset(alpha, smk.params.gdot)
    else:
        raise ValueError(f"unknown rule {rule}")
    log(f"solved; stop_reason={ds.attrs.get('stop_reason', '-')} "
        f"n_steps={ds.attrs.get('n_steps', '-')} wall_time={ds.attrs.get('wall_time', '-')}")
    ds.attrs["solver_version"] = smk.params.solver_version
    write_atomic(ds, out)
    log(f"wrote {out}")


def flow_curve_dataset(alpha, gdot):
    import numpy as np
    import xarray as xr

    from hlcreep import stationary

    gdot = np.asarray(gdot, dtype=float)
    res = stationary.flow_curve(alpha, gdot)
    if isinstance(res, xr.Dataset):
        ds = res
    else:
        if isinstance(res, dict):
            data = {k: ("gdot", np.asarray(v)) for k, v in res.items() if np.ndim(v) == 1}
        elif isinstance(res, tuple):
            data = {"sigma": ("gdot", np.asarray(res[0]))}
            if len(res) > 1:
                data["Gamma"] = ("gdot", np.asarray(res[1]))
        else:
            data = {"sigma": ("gdot", np.asarray(res))}
        ds = xr.Dataset(data, coords={"gdot": gdot})
    if "gdot" in ds.data_vars:
        ds = ds.set_coords("gdot")
    ds.attrs.update(protocol="flow_curve", alpha=alpha,
                    sigma_y=float(stationary.yield_stress(alpha)))
    ds["gdot"].attrs.update(units="1/tau", long_name="strain rate")
    if "sigma" in ds:
        ds["sigma"].attrs.update(units="sigma_c", long_name="stationary mean stress")
    if "Gamma" in ds:
        ds["Gamma"].attrs.update(units="1/tau", long_name="plastic activity rate")
    return ds


try:
    main()
except BaseException:
    log("FAILED\n" + traceback.format_exc())
    raise
finally:
    log(f"total job script time {time.perf_counter() - T0:.3f} s")
    LOG.close()
