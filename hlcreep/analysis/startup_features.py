"""Start-up (constant gdot) observables: the stress overshoot.

Definitions
-----------
* ``sigma_o``: maximum of the mean stress sigma(t) over the start-up run,
  refined between samples by the maximum of the sextic interpolating sigma
  in ``ln t`` at the 7 samples around the discrete maximum (the output
  grid is log-spaced in t, hence in gamma = gdot t).
* ``gamma_o``: the strain at that maximum (local polynomial of ``gamma`` in
  ln t at the refined time; ``gdot * t`` when ``gamma`` is absent and the
  ``gdot`` rate is known).  ``t_o`` is the time of the maximum.
* The maximum must be interior and sigma must fall after it by more than
  ``min_drop`` (1e-6, relative) by the end of the run: if sigma is largest at
  the last valid sample or flat after its maximum (no overshoot yet, or none
  at all: monotone approach to the flow curve)
  sigma_o, gamma_o are NaN and ``overshoot_reason`` says so.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._cube import T_DIM, assemble, flag_attrs, lift, m, per_run, require_time, require_vars, time_values
from ._numerics import local_extremum, local_value, valid_prefix

REASON = ("ok", "no_interior_maximum", "no_data")
_META = {
    "sigma_o": m("sigma_c", "stress overshoot", "maximum of the mean stress over the start-up run"),
    "gamma_o": m("1", "strain at the stress overshoot", "gamma at the maximum of sigma"),
    "t_o": m("tau", "time of the stress overshoot", "t at the maximum of sigma"),
    "overshoot_reason": m("1", "overshoot status", "reason code", **flag_attrs(REASON)),
}
NAMES = tuple(_META)


def _kernel(sigma, gamma, rate, *, t, has_gamma, min_drop):
    nan = np.nan
    idx = valid_prefix(t, sigma)
    if idx.size < 5:
        return nan, nan, nan, REASON.index("no_data")
    tt = np.asarray(t, float)[idx]
    x = np.log(tt)
    s = np.asarray(sigma, float)[idx]
    k = int(np.argmax(s))
    if k == 0 or k == s.size - 1 or s[k] - s[-1] <= min_drop * abs(s[k]):
        return nan, nan, nan, REASON.index("no_interior_maximum")
    xo, so = local_extremum(x, s, k, "max")
    if has_gamma:
        g = np.asarray(gamma, float)[idx]
        go = local_value(x, g, xo) if np.all(np.isfinite(g)) else nan
    else:
        go = float(rate) * np.exp(xo) if np.isfinite(rate) else nan
    return so, go, np.exp(xo), REASON.index("ok")


def overshoot_values(t, sigma, gamma, *, min_drop=1e-6):
    """(sigma_o, gamma_o) of one run's samples by the rules of :func:`overshoot` (NaN
    without an interior maximum)."""
    so, go, _, _ = _kernel(np.asarray(sigma, float), np.asarray(gamma, float), np.nan,
                           t=np.asarray(t, float), has_gamma=True, min_drop=min_drop)
    return float(so), float(go)


#: values of an extrapolated run (hlcreep.extrapolation), combined from its meshes' and
#: step tolerances' overshoots, and their comparison values (run attributes)
COMBINED = ("sigma_o", "gamma_o")


def overshoot(ds, *, min_drop=1e-6) -> xr.Dataset:
    """The stress overshoot of a start-up run or cube: sigma_o, gamma_o and t_o.

    Parameters
    ----------
    ds : xarray.Dataset
        A start-up result (:func:`hlcreep.startup`), ``sigma`` and ``gamma`` over
        ``t`` (plus any parameter dimensions of a cube).
    min_drop : float, default 1e-6
        The maximum counts as an overshoot only if the stress falls after it by
        more than ``min_drop`` (relative) by the end of the run, so that a
        monotone approach that flattens to round-off is not an overshoot.

    Returns
    -------
    xarray.Dataset
        ``sigma_o`` (the maximum stress), ``gamma_o`` (its strain), ``t_o`` (its
        time), with their estimated errors ``sigma_o_err_est`` and
        ``gamma_o_err_est`` when the run carries a companion.

    Examples
    --------
    >>> import hlcreep
    >>> o = hlcreep.overshoot(hlcreep.startup(0.2, 0.26, 1e-2))
    >>> round(float(o["sigma_o"]), 3), round(float(o["gamma_o"]), 2)
    (0.459, 0.53)
    """
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"overshoot() needs an xarray.Dataset, got {type(ds).__name__}")
    require_time(ds, what="start-up dataset")
    require_vars(ds, ["sigma"], what="start-up dataset")
    t = time_values(ds)
    has_gamma = "gamma" in ds.variables
    sig = ds["sigma"]
    gam = ds["gamma"] if has_gamma else sig
    rate = np.nan
    if not has_gamma:  # gamma = gdot t needs the imposed rate
        if "gdot" in ds.variables and T_DIM in ds["gdot"].dims:
            rate = ds["gdot"].mean(T_DIM, skipna=True)
        else:
            rate = per_run(ds, "gdot", np.nan)
    res = lift(_kernel, [sig, gam, rate], [[T_DIM], [T_DIM], []], len(NAMES),
               [float, float, float, np.int32], {"t": t, "has_gamma": has_gamma, "min_drop": float(min_drop)})
    out = assemble(NAMES, res, _META, {"analysis": "hlcreep.analysis.overshoot"})
    if "sigma_companion" in ds.variables:
        out = _companion_errors(out, ds, min_drop)
    if all(f"{k}_extrapolated" in ds.attrs for k in COMBINED) and not out["sigma_o"].dims:
        out = _combined(out, ds)
    return out


def _combined(out, ds):
    """An extrapolated run's sigma_o and gamma_o: combined from the overshoots of its runs
    (the position of a flat maximum is not read well off the combined series' comparison:
    gamma_o of a start-up was estimated 4x low from it), with |X - X_companion| /
    COMPANION_DIVISOR as their estimates."""
    from ..error_estimate import COMPANION_DIVISOR

    for name in COMBINED:
        x = float(ds.attrs[f"{name}_extrapolated"])
        c = float(ds.attrs.get(f"{name}_extrapolated_companion", np.nan))
        out[name] = out[name].copy(data=x)
        if f"{name}_err_est" in out:
            out[f"{name}_err_est"] = out[f"{name}_err_est"].copy(
                data=abs(x - c) / COMPANION_DIVISOR).assign_attrs(description=(
                    f"extrapolated from the overshoots of the run's meshes and step "
                    f"tolerances (hlcreep.extrapolation): |X - X_companion| / "
                    f"{COMPANION_DIVISOR:g}"))
    out.attrs["overshoot_source"] = "combined from the runs of the extrapolation"
    return out


def _companion_errors(out, ds, min_drop):
    """sigma_o_err_est, gamma_o_err_est from the solver's companion run (10 x rtol, a
    coarser mesh): |X - X_companion| / COMPANION_DIVISOR, as the solver's own
    ``sigma_err_est`` (:mod:`hlcreep.error_estimate`)."""
    from ..error_estimate import COMPANION_DIVISOR

    comp = ds.drop_vars(["sigma", "gamma"], errors="ignore").rename({"sigma_companion": "sigma"})
    if "gamma_companion" in ds.variables:
        comp = comp.rename({"gamma_companion": "gamma"})
    elif "gamma" in ds.variables:
        comp["gamma"] = ds["gamma"]
    oc = overshoot(comp, min_drop=min_drop)
    for name in ("sigma_o", "gamma_o"):
        with np.errstate(invalid="ignore"):
            err = np.abs(out[name] - oc[name]) / COMPANION_DIVISOR
        out[f"{name}_err_est"] = err.assign_attrs(
            units=out[name].attrs.get("units", "1"),
            long_name=f"estimated numerical error of {name}",
            description=(f"|{name} - {name} of the solver's companion run at 10 x rtol on a "
                         f"sqrt(10) x coarser mesh| / {COMPANION_DIVISOR:g}"))
    return out
