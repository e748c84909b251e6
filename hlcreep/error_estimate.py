"""Global error estimate of a run from a companion run on a coarser mesh.

The step controller bounds the local time error only; the mesh error (usually
the larger part) is invisible to it.  The companion repeats the run at
``COMPANION_FACTOR`` x rtol on the main run's mesh with every width and
ratio - 1 multiplied by sqrt(COMPANION_FACTOR) (:func:`hlcreep.solver.default_grid`,
``coarsen``; the widths capped to resolve an initial Gaussian are coarsened
too, else their error would not show).  Both errors scale by 10 between the two
runs (h^2 by 10, the time error ~ rtol), so |X - X_companion| ~ 9 |error of X|
where both are in their asymptotic range.  Dividing by ``COMPANION_DIVISOR`` = 4
keeps a margin for where they are not: when it was chosen, on the benchmark cases
against converged references the estimate was 1.5-3x the true error of gdot(t) and
sigma(t) at rtol 1e-3 to 1e-8 (dividing by 3 it was 2.4-4x, by 6 it was 1.2-2x but
understated a backward flow near alpha = 1/2 by 3.4x: creep(0.445, 0.484,
dsigma=-0.2349)); under tol, over the tolerance benchmark's ten points at tol 1e-2
to 1e-6, true / estimated is 0.19-1.52 on the series (benchmarks/tolerance.py).

The estimated quantity is each stage's response: the rate under stress
control, the stress under rate control.  Rows of the two runs are matched by
output request (stage, time since the stage started), so stages that end at an
event at slightly different times in the two runs still compare like with like.
"""

import math

import numpy as np

COMPANION_FACTOR = 10.0
COMPANION_DIVISOR = 4.0
#: relative errors are taken against max(|y(t)|, FLOOR max_t |y|): a rate that decays
#: by ten decades (arrest) has no meaningful relative error at its tail
FLOOR = 1.0e-6
#: ... and the strain against at least this (units of sigma_c / G0): a sample that does
#: not flow has a strain of ~1e-158 carrying round-off of ~1e-17 (the mean's residual
#: moved into it; ~1e-15 once extrapolated), whose relative size 0.04-0.3 refined such
#: runs to max_cells (stress-test points at s_d 0.02-0.05, tol 1e-5, measured); 1e-12
#: still left 1e-4.  Strains below it are accurate to tol x STRAIN_FLOOR absolute
STRAIN_FLOOR = 1.0e-9
#: the same for a rate (units of 1 / tau) and a stress (sigma_c): a sample that hardly
#: flows (a narrow distribution far inside the thresholds) has a rate of ~1e-23 that
#: decays into round-off of ~1e-30 (stress-test points at s_d 0.04-0.1, measured);
#: floors per response variable, in model units
FLOORS = {"gdot": 1.0e-15, "sigma": 1.0e-15, "gamma": STRAIN_FLOOR}

#: response variable of each control mode, and the kernel column it comes from
RESPONSE = {"stress": "gdot", "rate": "sigma"}


def error_norm(attrs):
    """The run's estimated relative error: the largest ``err_est_<v>`` of its
    responses and its strain."""
    vals = [attrs[k] for k in ("err_est_gdot", "err_est_sigma", "err_est_gamma") if k in attrs]
    vals = [v for v in vals if np.isfinite(v)]
    return max(vals) if vals else math.inf


def companion_settings(rtol):
    """(rtol, coarsening) of the companion run."""
    return min(0.1, COMPANION_FACTOR * rtol), math.sqrt(COMPANION_FACTOR)


def _match(raw, raw_c):
    """Row of the companion for every row of the main run (-1 where none): both runs
    were given the same output requests (stage, stage time), so rows match by request."""
    row_of_request = np.full(raw_c.n_requests, -1, dtype=np.int64)
    row_of_request[raw_c.request] = np.arange(raw_c.request.size)
    return row_of_request[raw.request]


def relative_to(var):
    """What a relative error of ``var`` is relative to, in words (:func:`_reference_size`)."""
    return (f"relative to max(|{var}|, {FLOOR:g} max |{var}|), or to max |{var}| on a stage "
            f"where it changes sign; at least {FLOORS[var]:g} in model units")


def _reference_size(value, stage, on, floor=0.0):
    """What an error of ``value`` is relative to, per output: |value|, floored at
    FLOOR x its largest size (a rate decaying by ten decades has no meaningful
    relative error at its tail); on a stage where the value changes sign (an
    oscillation, a backward recoil) its largest size on that stage: relative to
    |value| every zero crossing would demand an absolute accuracy of 1e-6 of the
    amplitude (a strain oscillation refined without end); everywhere at least
    ``floor`` (the variable's ``FLOORS``, in the units of ``value``)."""
    size = np.abs(value)
    out = np.full(value.size, np.nan)
    for k in np.unique(stage[on]):
        sel = on & (stage == k)
        vk = value[sel]
        top = np.nanmax(np.abs(vk))
        # a sign change of values above the floors only: a rate decaying into round-off
        # flips sign at 1e-30 of its start, and was judged against its largest value
        # (a creep point 1 % off at 1e-6 of its initial rate, estimated 1e-4)
        small = max(FLOOR * top, floor)
        if np.nanmin(vk) < -small and np.nanmax(vk) > small:
            out[sel] = top
        else:
            out[sel] = np.maximum(size[sel], FLOOR * top)
    return np.maximum(out, floor)


def estimate(raw, raw_c, controls, scale, size=None):
    """Companion values and estimated errors of each stage's response.

    ``controls``: "stress" or "rate" per stage; ``scale``: name -> factor from kernel
    to user units.  Returns ``(columns, attrs)``: for each response variable ``v``
    present in the program, ``v_companion`` and ``v_err_est`` over the main run's
    rows (NaN on stages that do not respond with ``v``), plus
    ``dlngdot_dlnt_companion`` for the rate, and the same for the strain ``gamma``
    over every stage; attrs ``err_est_<v>`` (max over t of the estimated relative
    error) and the companion's settings.  ``size``: {variable: the estimated error's size
    on the rows of ``raw``, kernel units} to take instead of |X - X_companion| /
    COMPANION_DIVISOR (an extrapolated run, whose comparison carries the error's shape
    and sign but whose shares can cancel in it: :mod:`hlcreep.extrapolation`).
    """
    row = _match(raw, raw_c)
    ok = row >= 0
    stage_control = np.asarray(controls, dtype=object)[raw.stage.astype(np.int64)]
    columns, attrs = {}, {}
    series = [(c, v) for c, v in RESPONSE.items() if np.any(stage_control == c)]
    for control, var in series + [(None, "gamma")]:
        on = ok & ((stage_control == control) if control else True)
        value = raw.column(var) * scale[var]
        comp = np.full(value.size, np.nan)
        comp[on] = raw_c.column(var)[row[on]] * scale[var]
        err = np.abs(value - comp) / COMPANION_DIVISOR if size is None or var not in size \
            else np.where(on, size[var] * scale[var], np.nan)
        columns[f"{var}_companion"] = comp
        columns[f"{var}_err_est"] = err
        if var == "gdot":
            slope = np.full(value.size, np.nan)
            slope[on] = raw_c.column("dlngdot_dlnt")[row[on]]
            columns["dlngdot_dlnt_companion"] = slope
        with np.errstate(invalid="ignore", divide="ignore"):
            # a response that is exactly zero in both runs (a frozen state) has no error
            rel = np.where(err == 0.0, 0.0, err / _reference_size(value, raw.stage, on,
                                                                  FLOORS[var] * scale[var]))
        rel = rel[np.isfinite(rel) & raw.is_output]
        attrs[f"err_est_{var}"] = float(rel.max()) if rel.size else math.nan
        attrs[f"err_est_{var}_description"] = (
            f"max over t of the estimated relative error of {var} (companion run at "
            f"{COMPANION_FACTOR:g} x rtol on a mesh coarser by sqrt({COMPANION_FACTOR:g}), "
            f"difference / {COMPANION_DIVISOR:g}, {relative_to(var)}): mesh and time error")
    attrs.update(companion_rtol=raw_c.rtol, companion_n_cells=raw_c.grid.n_cells,
                 companion_stop_reason=raw_c.stop_reason)
    return columns, attrs
