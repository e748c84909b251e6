"""Global error estimate of a run from a companion run on a coarser mesh.

The step controller bounds the local time error only; the mesh error (usually
the larger part) is invisible to it.  The companion repeats the run at
``COMPANION_FACTOR`` x rtol on the main run's mesh with every width and
ratio - 1 multiplied by sqrt(COMPANION_FACTOR) (:func:`hlcreep.solver.default_grid`,
``coarsen``; the widths capped to resolve an initial Gaussian are coarsened
too, else their error would not show).  Both errors scale like rtol (h^2 ~ rtol,
time error ~ rtol), so between the two runs the error falls by ~10;
``|X - X_companion| / COMPANION_DIVISOR`` assumes only a factor 4, so the
estimate errs on the safe side (it may overstate up to ~3x).

The estimated quantity is each stage's response: the rate under stress
control, the stress under rate control.  Rows of the two runs are matched by
output request (stage, time since the stage started), so stages that end at an
event at slightly different times in the two runs still compare like with like.
"""

import math

import numpy as np

COMPANION_FACTOR = 10.0
COMPANION_DIVISOR = 3.0

#: response variable of each control mode, and the kernel column it comes from
RESPONSE = {"stress": "gdot", "rate": "sigma"}


def companion_settings(rtol):
    """(rtol, coarsening) of the companion run."""
    return min(0.1, COMPANION_FACTOR * rtol), math.sqrt(COMPANION_FACTOR)


def _match(raw, raw_c):
    """Row of the companion for every row of the main run (-1 where none): both runs
    were given the same output requests (stage, stage time), so rows match by request."""
    row_of_request = np.full(raw_c.n_requests, -1, dtype=np.int64)
    row_of_request[raw_c.request] = np.arange(raw_c.request.size)
    return row_of_request[raw.request]


def estimate(raw, raw_c, controls, scale):
    """Companion values and estimated errors of each stage's response.

    ``controls``: "stress" or "rate" per stage; ``scale``: name -> factor from kernel
    to user units.  Returns ``(columns, attrs)``: for each response variable ``v``
    present in the program, ``v_companion`` and ``v_err_est`` over the main run's
    rows (NaN on stages that do not respond with ``v``), plus
    ``dlngdot_dlnt_companion`` for the rate; attrs ``err_est_<v>`` (max over t of
    the estimated relative error) and the companion's settings.
    """
    row = _match(raw, raw_c)
    ok = row >= 0
    stage_control = np.array([controls[int(k)] for k in raw.stage], dtype=object)
    columns, attrs = {}, {}
    for control, var in RESPONSE.items():
        on = ok & (stage_control == control)
        if not np.any(stage_control == control):
            continue
        value = raw.column(var) * scale[var]
        comp = np.full(value.size, np.nan)
        comp[on] = raw_c.column(var)[row[on]] * scale[var]
        err = np.abs(value - comp) / COMPANION_DIVISOR
        columns[f"{var}_companion"] = comp
        columns[f"{var}_err_est"] = err
        if var == "gdot":
            slope = np.full(value.size, np.nan)
            slope[on] = raw_c.column("dlngdot_dlnt")[row[on]]
            columns["dlngdot_dlnt_companion"] = slope
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = err / np.abs(value)
        rel = rel[np.isfinite(rel) & raw.is_output]
        attrs[f"err_est_{var}"] = float(rel.max()) if rel.size else math.nan
        attrs[f"err_est_{var}_description"] = (
            f"max over t of the estimated relative error of {var} (companion run at "
            f"{COMPANION_FACTOR:g} x rtol on a mesh coarser by sqrt({COMPANION_FACTOR:g}), "
            f"difference / {COMPANION_DIVISOR:g}): mesh and time error")
    attrs.update(companion_rtol=raw_c.rtol, companion_n_cells=raw_c.grid.n_cells,
                 companion_stop_reason=raw_c.stop_reason)
    return columns, attrs
