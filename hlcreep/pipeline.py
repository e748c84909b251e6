"""Pipeline adapters: one parameter point -> one netCDF file (written atomically).

The run rules call :func:`run_point` from a Snakemake ``run:`` block, i.e. inside
the Snakemake process: the interpreter start, the imports (~2 s) and the numba
cache load (~0.8 s) are paid once per workflow instead of once per job, and
``-j2`` runs two points in two threads (the time loop releases the GIL).
"""

import json
import time
import traceback


def _solve(protocol, wildcards, opts, flow_gdot=None):
    opts = dict(opts or {})
    ppd = int(opts.pop("ppd", 50))
    # each protocol takes its own end criterion
    opts.pop("t_end" if protocol == "startup" else "strain_end", None)
    alpha = float(wildcards["alpha"])
    if protocol == "flow_curve":
        from .stationary import flow_curve

        return flow_curve(alpha, flow_gdot)
    s_d = float(wildcards["s_d"])
    from . import protocols

    if protocol == "creep":
        return protocols.creep(alpha, s_d, dsigma=float(wildcards["dsigma"]), per_decade=ppd, **opts)
    if protocol == "first_activation":
        if opts.pop("scheme", "fv") != "fv":
            raise ValueError("first_activation is implemented for scheme='fv' only")
        return protocols.first_activation(alpha, s_d, dsigma=float(wildcards["dsigma"]),
                                          per_decade=ppd, **opts)
    if protocol == "startup":
        return protocols.startup(alpha, s_d, float(wildcards["gdot"]), **opts)
    raise ValueError(f"unknown protocol {protocol!r}")


def run_point(protocol, wildcards, opts, output, log_path, solver_version, flow_gdot=None):
    """Solve one point of a sweep and write it atomically to ``output``; log to ``log_path``."""
    from .results import write_netcdf

    t0 = time.perf_counter()
    wildcards = dict(wildcards)
    with open(log_path, "w", buffering=1) as log:
        def say(msg):
            log.write(f"[{time.perf_counter() - t0:8.3f} s] {msg}\n")

        say(f"{protocol} {wildcards} opts {json.dumps(opts, default=str)} solver {solver_version}")
        try:
            ds = _solve(protocol, wildcards, opts, flow_gdot)
            say(f"solved: stop_reason={ds.attrs.get('stop_reason', '-')} "
                f"n_steps={ds.attrs.get('n_steps', '-')} wall_time={ds.attrs.get('wall_time', '-')}")
            ds.attrs["solver_version"] = solver_version
            write_netcdf(ds, output)
            say(f"wrote {output}; job time {time.perf_counter() - t0:.3f} s")
        except BaseException:
            say("FAILED\n" + traceback.format_exc())
            raise
