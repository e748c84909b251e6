"""First-activation observables (paper Eqs. 4-5): how long gdot_q tracks gdot.

Definitions
-----------
* ``t_track``: the first time at which ``|gdot_q/gdot - 1| > tol`` (default
  0.05), located by linear interpolation of the deviation in ln t between the
  two samples that bracket the crossing.  If the deviation never exceeds tol,
  ``t_track`` is the last valid time and ``track_flag`` = ``tracks_to_end``
  (a lower bound); if it exceeds tol at the first sample, ``t_track`` is that
  time and the flag ``deviates_at_start``.
* ``activated_at_tau_m`` / ``activated_at_tau_f``: ``1 - mass_q`` (fraction
  of sites activated at least once) at tau_m and tau_f, from a local
  polynomial of ``mass_q`` in ln t; NaN when the time is NaN, infinite, or
  outside the run.  ``activated_final``: ``1 - mass_q`` at the last sample.
* tau_m and tau_f are taken from ``tau_m``/``tau_f`` arguments or variables of
  ``ds`` when given, otherwise computed by :func:`features` on ``gdot``.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._cube import T_DIM, assemble, flag_attrs, lift, m, require_time, require_vars, time_values
from ._numerics import local_value, valid_prefix

FLAG = ("ok", "tracks_to_end", "deviates_at_start", "no_data")
_META = {
    "t_track": m("tau", "time up to which gdot_q tracks gdot",
                 "first t with |gdot_q/gdot - 1| > tol (linear interpolation in ln t)"),
    "track_flag": m("1", "status of t_track", "flag", **flag_attrs(FLAG)),
    "activated_at_tau_m": m("1", "fraction of sites activated at least once at tau_m",
                            "1 - mass_q(tau_m)"),
    "activated_at_tau_f": m("1", "fraction of sites activated at least once at tau_f",
                            "1 - mass_q(tau_f)"),
    "activated_final": m("1", "fraction of sites activated at least once at the end",
                         "1 - mass_q at the last valid sample"),
    "tau_m": m("tau", "time of the first minimum of the strain rate", "as in features()"),
    "tau_f": m("tau", "fluidisation time", "as in features()"),
}
NAMES = tuple(_META)


def _kernel(gdot, gdot_q, mass_q, tau_m, tau_f, *, t, tol):
    nan = np.nan
    idx = valid_prefix(t, gdot, gdot_q, mass_q, positive=[True, False, False])
    if idx.size < 3:
        return nan, FLAG.index("no_data"), nan, nan, nan, tau_m, tau_f
    x = np.log(np.asarray(t, float)[idx])
    dev = np.abs(np.asarray(gdot_q, float)[idx] / np.asarray(gdot, float)[idx] - 1) - tol
    above = np.flatnonzero(dev > 0)
    if above.size == 0:
        tt, flag = np.exp(x[-1]), FLAG.index("tracks_to_end")
    elif above[0] == 0:
        tt, flag = np.exp(x[0]), FLAG.index("deviates_at_start")
    else:
        k = above[0]
        xa, xb, da, db = x[k - 1], x[k], dev[k - 1], dev[k]
        tt, flag = np.exp(xa + (xb - xa) * (-da) / (db - da)), FLAG.index("ok")
    mq = np.asarray(mass_q, float)[idx]

    def act(tau):
        if not np.isfinite(tau) or tau <= 0 or np.log(tau) < x[0] or np.log(tau) > x[-1]:
            return nan
        return 1.0 - local_value(x, mq, np.log(tau))

    return tt, flag, act(tau_m), act(tau_f), 1.0 - mq[-1], tau_m, tau_f


def first_activation_features(ds, *, tol=0.05, tau_m=None, tau_f=None) -> xr.Dataset:
    """When the never-activated sites stop carrying the flow, and how many have yielded.

    Parameters
    ----------
    ds : xarray.Dataset
        A first-activation result (:func:`hlcreep.first_activation`) or cube.
    tol : float, default 0.05
        ``t_track`` is the last time at which gdot_q follows gdot within this
        relative tolerance.
    tau_m, tau_f : float or xarray.DataArray, optional
        The creep run's tau_m and tau_f (default: read off ``ds`` by
        :func:`hlcreep.features`).

    Returns
    -------
    xarray.Dataset
        ``t_track``, ``track_flag``, the fractions of sites activated at least
        once at tau_m, at tau_f and at the end (``activated_at_tau_m``,
        ``activated_at_tau_f``, ``activated_final``), ``tau_m``, ``tau_f``.

    Examples
    --------
    >>> import hlcreep
    >>> fa = hlcreep.first_activation_features(hlcreep.first_activation(0.3, 0.28, dsigma=0.2))
    >>> round(float(fa["activated_at_tau_f"]), 2)
    0.21
    """
    if not isinstance(ds, xr.Dataset):
        raise TypeError("first_activation_features() needs an xarray.Dataset")
    require_time(ds, what="first-activation dataset")
    require_vars(ds, ["gdot", "gdot_q", "mass_q"], what="first-activation dataset")
    t = time_values(ds)
    if tau_m is None or tau_f is None:
        if "tau_m" in ds.variables and "tau_f" in ds.variables:
            feats = ds[["tau_m", "tau_f"]]
        else:
            from .creep_features import features

            feats = features(ds)
        tau_m = feats["tau_m"] if tau_m is None else tau_m
        tau_f = feats["tau_f"] if tau_f is None else tau_f
    res = lift(_kernel, [ds["gdot"], ds["gdot_q"], ds["mass_q"], tau_m, tau_f],
               [[T_DIM]] * 3 + [[], []], len(NAMES),
               [float, np.int32, float, float, float, float, float], {"t": t, "tol": float(tol)})
    return assemble(NAMES, res, _META,
                    {"analysis": "hlcreep.analysis.first_activation_features", "tol": float(tol)})
