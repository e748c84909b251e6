"""The solver's output as an xarray Dataset in user units.

One Dataset over the global time ``t``: the stress, rate, strain (elastic jumps
included), activity Gamma, diffusion D, the moments and the stage index of
every output; P at the snapshot times; the final state (``P_final`` on the
cells, ``s_face`` the faces) from which a run can be continued exactly; the
error estimate of each stage's response.  The attributes record the model,
the program (machine-readable), each stage's start, end and how it ended, the
mesh, the tolerances, the step counts and the times.
"""

import json
import math
import warnings

import numpy as np

from . import solver as _solver
from .results import annotate, build_dataset

#: kernel columns that become data variables, and their unit (see unit_factors)
_COLUMNS = ("gdot", "gamma", "Gamma", "mass", "sigma", "s2", "K", "p_min", "dlngdot_dlnt")

_SPACE = "finite volumes (graded mesh, volume-weighted faces, exact theta and delta)"
#: the ``method`` attribute per time integrator (hlcreep.solver.METHODS)
METHOD = {
    "ros23": f"{_SPACE} + Rosenbrock23 (ode23s) with exact tridiagonal+rank-2 Jacobian, PI step "
             "control",
    "rodas4": f"{_SPACE} + Rodas4 (Hairer-Wanner) with exact tridiagonal+rank-2 Jacobian, PI "
              "step control (stages of imposed rate: Rosenbrock23)",
}


#: the attributes that say what a run cost and on how many threads: the only ones in
#: which two runs of the same call may differ (:func:`differences`)
RUN_COST_ATTRS = ("wall_time", "kernel_time", "companion_kernel_time", "total_kernel_time",
                  "discarded_kernel_time", "speculative_kernel_time", "threads")


def differences(a, b):
    """Names of the data variables and attributes (``RUN_COST_ATTRS`` aside) in which two
    run Datasets differ, bit for bit ([] when one is a repetition of the other)."""
    names = sorted(set(a.data_vars) ^ set(b.data_vars)) + sorted(
        set(a.attrs) ^ set(b.attrs))
    for v in sorted(set(a.data_vars) & set(b.data_vars)):
        if not np.array_equal(a[v].values, b[v].values, equal_nan=a[v].dtype.kind == "f"):
            names.append(v)
    for k in sorted((set(a.attrs) & set(b.attrs)) - set(RUN_COST_ATTRS)):
        x, y = np.asarray(a.attrs[k]), np.asarray(b.attrs[k])
        if not np.array_equal(x, y, equal_nan=x.dtype.kind == "f"):
            names.append(k)
    return names


def unit_factors(model):
    """Factor from kernel units (sigma_c = G0 = tau = 1) to user units, per variable."""
    m = model
    return {
        "t": m.tau, "gdot": m.rate_unit, "gamma": m.strain_unit, "Gamma": 1.0 / m.tau, "mass": 1.0,
        "sigma": m.sigma_c, "s2": m.sigma_c**2, "K": m.sigma_c**2, "p_min": 1.0 / m.sigma_c,
        "dlngdot_dlnt": 1.0, "D": m.sigma_c**2 / m.tau, "P": 1.0 / m.sigma_c, "s": m.sigma_c,
    }


def unique_time_rows(t, is_output):
    """The output rows of a run with one row per time: where two stages both have an
    output at their common boundary (the end of one, t' = 0 of the next: an oscillation
    or a zero-duration step after any stage), the boundary belongs to the later stage,
    as a requested time on a boundary does (:meth:`hlcreep.program.Program.outputs`);
    an elastic step there is in the attributes (``stage_elastic_steps``)."""
    sel = np.array(is_output, dtype=bool, copy=True)
    rows = np.flatnonzero(sel)
    tr = np.asarray(t)[rows]
    sel[rows[:-1][tr[1:] == tr[:-1]]] = False
    return sel


def run_dataset(raw, model, *, attrs, estimate=None, wall_time=math.nan, protocol="run",
                drop=(), warn_negative=True):
    """Dataset of a run (see the module docstring).

    ``estimate``: ``(columns, attrs)`` from :func:`hlcreep.error_estimate.estimate`;
    ``drop``: variables a preset does not report (e.g. the log-slope of an imposed
    rate).  The Dataset is built in one go: every later ``ds[name] = ...`` would
    re-align it.
    """
    u = unit_factors(model)
    neg = _solver.negativity(raw)
    if warn_negative and neg < -_solver.NEGATIVITY_TOL:
        warnings.warn(
            f"{protocol} run: the density went negative (min P / max P = {neg:.2e}); "
            "a front is under-resolved; refine the mesh (smaller rtol or h_in/h_min)",
            RuntimeWarning, stacklevel=3)
    sel = unique_time_rows(raw.t, raw.is_output)
    data = {name: ("t", raw.column(name)[sel] * u[name]) for name in _COLUMNS}
    data["D"] = ("t", raw.column("Gamma")[sel] * model.alpha_reduced * u["D"])
    data["stage"] = ("t", raw.stage[sel].astype(np.int32))
    coords = {"t": raw.t[sel] * u["t"]}
    if raw.snaps.shape[0]:
        coords.update(t_snap=raw.snap_t * u["t"], s=raw.grid.x * u["s"])
        data["P"] = (("t_snap", "s"), raw.snaps * u["P"])
    # the final state on dimensions without an index (a coordinate index per run cost
    # ~0.3 ms, a tenth of a creep run)
    data["P_final"] = ("cell", raw.P_final * u["P"])
    data["s_face"] = ("face", raw.grid.faces * u["s"])
    extra_attrs = {}
    if estimate is not None:
        columns, extra_attrs = estimate
        for name, values in columns.items():
            data[name] = ("t", values[sel])
    for name in drop:
        data.pop(name, None)
    ds = build_dataset(data, coords)
    g = raw.grid
    st = raw.stages
    ds.attrs.update(model.attrs())
    ds.attrs.update(attrs)
    ds.attrs.update(
        protocol=protocol, scheme="fv", solver_version=_solver.SOLVER_VERSION,
        method=METHOD[raw.method],
        rtol=raw.rtol, atol=raw.atol, n_cells=g.n_cells, L=g.L * u["s"],
        h_min=float(g.h.min()) * u["s"], grid_ratio=g.ratio, h_in=g.h_in * u["s"],
        h_out=g.h_out * u["s"], stop_reason=raw.stop_reason, t_stop=raw.t_final * u["t"],
        t_final=raw.t_final * u["t"], gamma_final=raw.gamma_final * u["gamma"],
        n_steps=raw.n_steps, n_rejected=raw.n_rejected,
        err_est=raw.err_est, err_est_description=(
            "max over accepted steps of the local error estimate in units of the tolerance "
            "(<= 1 by construction)"),
        wall_time=wall_time, kernel_time=raw.kernel_time,
        discarded_kernel_time=raw.discarded_time,
        speculative_kernel_time=raw.speculative_time,
        speculative_kernel_time_description=(
            "kernel seconds of comparison runs started beside the main run on another "
            "thread and redone from the thinner absorbing layer it found; not part of "
            "total_kernel_time nor charged to max_wall"),
        negativity=neg,
        mesh_refinements=raw.refinements, ell_min=raw.ell_min,
        ell_min_description=("thinnest absorbing layer beyond sigma_c met during the run, "
                             "(sqrt(gdot^2 + 4 D) + gdot)/2; the mesh keeps >= 4 cells of "
                             "width h_min across it"),
        stage_start_times=np.array([s["t_start"] for s in st]) * u["t"],
        stage_end_times=np.array([s["t_end"] for s in st]) * u["t"],
        stage_ends=json.dumps([s["end"] for s in st]),
        stage_n_steps=np.array([s["n_steps"] for s in st], dtype=np.int64),
        stage_elastic_steps=np.array([s["elastic_step"] for s in st]) * u["sigma"],
    )
    ds.attrs.update(extra_attrs)
    return annotate(ds)
