"""lambda-model mapping of a creep run (supplement, Eqs. S1-S3).

Definitions
-----------
* ``s_d_t(t) = sqrt(<s^2>(t) - sigma_ext^2)``: the standard deviation of the
  local-stress distribution (``<s> = sigma_ext`` is conserved in creep).
  Named ``s_d_t`` so that it does not clash with the ``s_d`` parameter dim of
  a cube (the initial width).
* ``lambda(t) = exp(-(s_d_t / sigma_ext)^2)`` (Eq. S1).
* Eq. (S2): ``d(s_d^2)/dt = 2 G0 sigma_ext gdot - (1/tau) K`` with
  ``K = int_{|s|>sigma_c} P (s^2 - 2 alpha) ds`` (exact for the sharp model:
  multiply Eq. 1 by s^2 and integrate; the delta re-injection puts no s^2).
  The left side is the derivative of the solver's ``s2`` output by the
  7-point interpolating polynomial in ln t (6th order; ``d/dt = (1/t) d/d ln t``);
  ``S2_residual = lhs - rhs`` and ``S2_rel_residual = |residual| /
  (|2 G0 sigma_ext gdot| + |K|/tau)`` (relative to the size of the two terms,
  which nearly cancel on the steady plateau).  ``S2_max_rel_residual`` is its
  maximum over the run.
* ``sigma_ext`` is the run's ``sigma_ext`` (attribute, or variable over the
  parameter dims); failing that, the time average of the ``sigma`` variable.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._cube import T_DIM, m, per_run, require_time, time_values
from ._numerics import local_derivative, valid_prefix

_META = {
    "s_d_t": m("sigma_c", "standard deviation of the local stress",
               "s_d(t) = sqrt(<s^2> - sigma_ext^2)"),
    "lambda": m("1", "lambda-model structural parameter", "lambda = exp(-(s_d/sigma_ext)^2)"),
    "ds_d2_dt": m("sigma_c^2/tau", "rate of change of the stress variance",
                  "d(s_d^2)/dt = d<s^2>/dt by a 7-point local polynomial in ln t"),
    "S2_rhs": m("sigma_c^2/tau", "right-hand side of Eq. (S2)",
                "2 G0 sigma_ext gdot - K/tau, K = int_{|s|>sigma_c} P (s^2 - 2 alpha) ds"),
    "S2_residual": m("sigma_c^2/tau", "residual of Eq. (S2)", "d(s_d^2)/dt - S2_rhs"),
    "S2_rel_residual": m("1", "relative residual of Eq. (S2)",
                         "|S2_residual| / (|2 G0 sigma_ext gdot| + |K|/tau)"),
    "S2_max_rel_residual": m("1", "maximum relative residual of Eq. (S2) over the run",
                             "max over t of S2_rel_residual"),
}


def _deriv_kernel(s2, *, t):
    out = np.full(np.shape(s2), np.nan)
    idx = valid_prefix(t, s2)
    if idx.size >= 3:
        tt = np.asarray(t, float)[idx]
        out[idx] = local_derivative(np.log(tt), np.asarray(s2, float)[idx], 7) / tt
    return out


def lambda_mapping(ds) -> xr.Dataset:
    """The supplement's lambda-model mapping of a creep run or cube.

    s_d(t)^2 = <s^2> - sigma_ext^2, lambda = exp(-(s_d / sigma_ext)^2), and the
    check of Eq. (S2) for d s_d^2 / dt.

    Parameters
    ----------
    ds : xarray.Dataset
        A creep result with ``s2``, ``K`` and ``Gamma`` over ``t``.

    Returns
    -------
    xarray.Dataset
        ``s_d_t``, ``lambda``, ``ds_d2_dt``, the right-hand side ``S2_rhs`` of
        Eq. (S2), its residual (``S2_residual``, ``S2_rel_residual``) and
        ``S2_max_rel_residual``.

    Examples
    --------
    >>> import hlcreep
    >>> lm = hlcreep.lambda_mapping(hlcreep.creep(0.3, 0.28, dsigma=0.2))
    >>> round(float(lm["s_d_t"][0]), 2)
    0.28
    """
    if not isinstance(ds, xr.Dataset):
        raise TypeError("lambda_mapping() needs an xarray.Dataset")
    require_time(ds, what="creep dataset")
    missing = [v for v in ("s2", "K", "gdot") if v not in ds.variables]
    if missing:
        raise ValueError(
            f"lambda_mapping needs the creep variables {missing}: 's2' = <s^2>(t) (second "
            "moment of P) and 'K' = int_{|s|>sigma_c} P (s^2 - 2 alpha) ds, both written by the "
            "solver (hlcreep.creep); this dataset has only "
            f"{sorted(map(str, ds.data_vars))}")
    t = time_values(ds)
    sig = per_run(ds, "sigma_ext", np.nan)
    if not isinstance(sig, xr.DataArray) and not np.isfinite(sig):
        if "sigma" not in ds.variables:
            raise ValueError("lambda_mapping: no sigma_ext attribute/variable and no 'sigma' "
                             "variable to take it from")
        sig = ds["sigma"].mean(T_DIM, skipna=True)
    G0 = float(ds.attrs.get("G0", 1.0))
    tau = float(ds.attrs.get("tau", 1.0))
    s2, K, gdot = ds["s2"], ds["K"], ds["gdot"]
    var = s2 - sig ** 2
    s_d_t = np.sqrt(var.where(var >= 0))
    lam = np.exp(-((s_d_t / sig) ** 2))
    ds2 = xr.apply_ufunc(_deriv_kernel, s2, input_core_dims=[[T_DIM]],
                         output_core_dims=[[T_DIM]], vectorize=True, dask="parallelized",
                         output_dtypes=[float], kwargs={"t": t})
    ds2 = ds2.transpose(*s2.dims)
    term1 = 2 * G0 * sig * gdot
    rhs = term1 - K / tau
    res = ds2 - rhs
    rel = np.abs(res) / (np.abs(term1) + np.abs(K) / tau)
    out = xr.Dataset({
        "s_d_t": s_d_t, "lambda": lam, "ds_d2_dt": ds2, "S2_rhs": rhs,
        "S2_residual": res, "S2_rel_residual": rel,
        "S2_max_rel_residual": rel.max(T_DIM, skipna=True),
    })
    for k, v in out.data_vars.items():
        v.attrs = dict(_META[k])
    out.attrs = {"analysis": "hlcreep.analysis.lambda_mapping", "G0": G0, "tau": tau,
                 "derivative": "7-point local polynomial in ln t"}
    return out
