"""The power law tau_f = A (sigma_ext - sigma_y^S)^-beta_s tested against the direct sigma_y^S.

Paper (Liu, Martens & Barrat, PRL 120, 028004, 2018, Fig. 2c and text): with
the right static yield stress, ``tau_f ~ Delta sigma_s^-beta_s`` with
``Delta sigma_s = sigma_ext - sigma_y^S``.  The paper fitted sigma_y^S and
beta_s together; here sigma_y^S comes from the direct bisection
(:func:`hlcreep.static_yield_stress`), so the power law can be tested instead of
assumed.

Definitions
-----------
* :func:`power_law_stresses`: ``x_k = Delta sigma_s`` geometric from
  ``max(x_lo, 10 w)`` to ``x_hi`` (``w`` the width of the bracket of sigma_y^S;
  default 1e-3 ... 1e-1, 12 points), ``sigma_ext_k = sigma_y^S + x_k``.
* :func:`fit_power_law` over the point dim ``k`` (every other dim vectorised):

  - ``beta_local_k = -d ln tau_f / d ln x`` at each point: the derivative of
    the parabola through the point and its two neighbours (second order on the
    non-uniform grid; one-sided parabola at the ends).  A power law has a
    constant ``beta_local``.
  - ``beta_s_direct``, ``A_direct``: ordinary least squares of
    ``ln tau_f = ln A - beta_s ln x`` over the finite points (two parameters:
    sigma_y^S is fixed to the direct value), OLS standard errors.
  - systematic part from sigma_y^S: the same fit and local exponents with
    sigma_y^S moved by ``+-delta`` (``delta`` = the half bracket plus the
    numerical error of the direct value): ``beta_s_direct_err_sys`` and
    ``beta_local_err_sys`` are half the spread.
* :func:`compare_fits`: the three-parameter fit of :func:`fit_static_yield`
  beside the direct value: ``sigma_y_s_fit_minus_direct`` (the fit's systematic
  error), the same in units of the fit's own standard error
  (``sigma_y_s_fit_n_err``), and ``beta_s_fit_minus_direct``.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._cube import assemble, flag_attrs, lift, m

K_DIM = "k"
FIT_REASON = ("ok", "too_few_points")


def _as_da(x):
    return x if isinstance(x, xr.DataArray) else xr.DataArray(float(x))


def power_law_stresses(sigma_y_s, bracket=0.0, *, n=12, x_lo=1e-3, x_hi=1e-1) -> xr.Dataset:
    """The stresses at which to measure tau_f above a directly measured sigma_y^S.

    Geometric in sigma_ext - sigma_y^S from max(x_lo, 10 bracket) to x_hi, so
    that the bracket of sigma_y^S is small against the closest distance.

    Parameters
    ----------
    sigma_y_s : float or xarray.DataArray
        The static yield stress (e.g. over alpha, s_d).
    bracket : float or xarray.DataArray, default 0
        The width of its bracket.
    n : int, default 12
        The number of stresses, >= 3.
    x_lo, x_hi : float, default 1e-3, 1e-1
        The range of distances above sigma_y^S.

    Returns
    -------
    xarray.Dataset
        ``dsigma_s`` (the distances) and ``sigma_ext`` (the stresses) over
        ``(..., k)``.

    Raises
    ------
    ValueError
        ``n < 3`` or not ``0 < x_lo < x_hi``.

    Examples
    --------
    >>> import hlcreep
    >>> p = hlcreep.power_law_stresses(0.3, n=3)
    >>> p.dsigma_s.values.round(6), p.sigma_ext.values.round(6)
    (array([0.001, 0.01 , 0.1  ]), array([0.301, 0.31 , 0.4  ]))
    """
    n = int(n)
    if n < 3:
        raise ValueError(f"power_law_stresses: n must be >= 3, got {n}")
    if not (np.isfinite(x_lo) and np.isfinite(x_hi) and 0 < x_lo < x_hi):
        raise ValueError(f"power_law_stresses: need 0 < x_lo < x_hi, got {x_lo!r}, {x_hi!r}")
    S = _as_da(sigma_y_s)
    w = _as_da(bracket)
    start = np.maximum(x_lo, 10.0 * w.fillna(0.0))
    u = xr.DataArray(np.linspace(0.0, 1.0, n), dims=K_DIM)
    x = np.exp(np.log(start) + u * (np.log(x_hi) - np.log(start)))
    x = x.where(start < x_hi)
    out = xr.Dataset({"dsigma_s": x, "sigma_ext": S + x})
    out = out.assign_coords({K_DIM: np.arange(n, dtype=np.int32)})
    out["dsigma_s"].attrs.update(m("sigma_c", "distance above the static yield stress",
                                   "sigma_ext - sigma_y^S (direct), geometric from "
                                   "max(x_lo, 10 bracket) to x_hi"))
    out["sigma_ext"].attrs.update(m("sigma_c", "imposed stress", "sigma_y^S + dsigma_s"))
    out[K_DIM].attrs.update(units="1", long_name="index of the stress above sigma_y^S")
    return out


def _d_parabola(lx, ly):
    """d ly / d lx by the parabola through each point and its neighbours (ends: one-sided)."""
    n = lx.size
    d = np.full(n, np.nan)
    for i in range(n):
        j = min(max(i - 1, 0), n - 3)
        xs, ys = lx[j:j + 3], ly[j:j + 3]
        c = np.polyfit(xs - lx[i], ys, 2)
        d[i] = c[1]
    return d


def _ols(lx, ly):
    X = np.column_stack([np.ones(lx.size), -lx])
    coef, *_ = np.linalg.lstsq(X, ly, rcond=None)
    r = ly - X @ coef
    dof = lx.size - 2
    if dof > 0:
        cov = (r @ r / dof) * np.linalg.inv(X.T @ X)
        errs = np.sqrt(np.clip(np.diag(cov), 0, None))
        rms = np.sqrt(r @ r / dof)
    else:
        errs, rms = np.full(2, np.nan), np.nan
    return coef, errs, rms


def _local_and_fit(tau, x, delta):
    """(beta_local[k], beta_local_err_sys[k], scalars...) of one (alpha, s_d)."""
    nan = np.nan
    nk = tau.size
    loc = np.full(nk, nan)
    loc_sys = np.full(nk, nan)
    ok = np.isfinite(tau) & (tau > 0) & np.isfinite(x) & (x > 0)
    n = int(ok.sum())
    if n < 3:
        return loc, loc_sys, nan, nan, nan, nan, nan, nan, n, FIT_REASON.index("too_few_points")
    idx = np.flatnonzero(ok)
    lx, ly = np.log(x[idx]), np.log(tau[idx])
    loc[idx] = -_d_parabola(lx, ly)
    coef, errs, rms = _ols(lx, ly)
    sys_b = nan
    if np.isfinite(delta) and delta > 0:
        b_pm, l_pm = [], []
        for sgn in (+1.0, -1.0):
            # sigma_y^S higher by delta: every distance x smaller by delta
            xx = x[idx] - sgn * delta
            if np.all(xx > 0):
                b_pm.append(_ols(np.log(xx), ly)[0][1])
                l_pm.append(-_d_parabola(np.log(xx), ly))
        if len(b_pm) == 2:
            sys_b = 0.5 * abs(b_pm[0] - b_pm[1])
            loc_sys[idx] = 0.5 * np.abs(l_pm[0] - l_pm[1])
        else:
            sys_b = np.inf
            loc_sys[idx] = np.inf
    return (loc, loc_sys, coef[1], errs[1], sys_b, np.exp(coef[0]), errs[0], rms, n,
            FIT_REASON.index("ok"))


_META = {
    "beta_local": m("1", "local fluidisation exponent",
                    "-d ln tau_f / d ln(sigma_ext - sigma_y^S) at each stress: derivative of "
                    "the parabola in log-log through the point and its neighbours"),
    "beta_local_err_sys": m("1", "systematic error of the local exponent from sigma_y^S",
                            "half the change of beta_local when sigma_y^S moves by +-delta "
                            "(half bracket + numerical error)"),
    "beta_s_direct": m("1", "static fluidisation exponent (sigma_y^S fixed)",
                       "OLS slope of -ln tau_f against ln(sigma_ext - sigma_y^S direct): "
                       "two-parameter fit"),
    "beta_s_direct_err": m("1", "standard error of beta_s_direct", "OLS standard error"),
    "beta_s_direct_err_sys": m("1", "systematic error of beta_s_direct from sigma_y^S",
                               "half the change of the fitted exponent when sigma_y^S moves "
                               "by +-delta"),
    "A_direct": m("tau", "prefactor of the power law (sigma_y^S fixed)",
                  "A in tau_f = A (sigma_ext - sigma_y^S)^-beta_s_direct"),
    "ln_A_direct_err": m("1", "standard error of ln A_direct", "OLS standard error"),
    "fit_rms_direct": m("1", "rms residual of ln tau_f in the two-parameter fit",
                        "sqrt(RSS/(n-2)): zero for an exact power law"),
    "n_fit_direct": m("1", "number of points in the two-parameter fit", "finite positive tau_f"),
    "fit_reason_direct": m("1", "status of the two-parameter fit", "reason code",
                           **flag_attrs(FIT_REASON)),
}
_NAMES = tuple(_META)


def fit_power_law(tau_f, dsigma_s, delta=0.0, *, dim=K_DIM) -> xr.Dataset:
    """Local exponents and the two-parameter power law over ``dim``.

    Parameters
    ----------
    tau_f : DataArray over (..., dim)
        Fluidisation times at the stresses ``dsigma_s`` above the direct sigma_y^S.
    dsigma_s : DataArray over (..., dim) (or a 1-D array along dim)
        sigma_ext - sigma_y^S (direct).
    delta : float or DataArray over (...)
        Uncertainty of sigma_y^S used for the systematic errors (half bracket +
        numerical error); 0 skips them.
    dim : str, default "k"
        The dimension of the stresses.

    Returns
    -------
    xarray.Dataset
        The local exponents ``beta_local`` = -d ln tau_f / d ln dsigma_s over
        ``dim`` (with ``beta_local_err_sys``), and the two-parameter power law
        tau_f = A dsigma_s^-beta_s over all of them: ``beta_s_direct``,
        ``A_direct`` with their errors, ``fit_rms_direct``, ``n_fit_direct``,
        ``fit_reason_direct``.

    Examples
    --------
    >>> import hlcreep, xarray as xr
    >>> p = hlcreep.power_law_stresses(0.3, n=3)
    >>> fit = hlcreep.fit_power_law(2.0 * p.dsigma_s**-1.5, p.dsigma_s)
    >>> round(float(fit["beta_s_direct"]), 6), fit.beta_local.values.round(6)
    (1.5, array([1.5, 1.5, 1.5]))
    """
    if not isinstance(tau_f, xr.DataArray):
        raise TypeError(f"fit_power_law: tau_f must be a DataArray, got {type(tau_f).__name__}")
    if dim not in tau_f.dims:
        raise ValueError(f"fit_power_law: tau_f has no dim {dim!r} (dims: {tau_f.dims})")
    x = dsigma_s if isinstance(dsigma_s, xr.DataArray) else xr.DataArray(
        np.asarray(dsigma_s, float), dims=dim)
    if dim not in x.dims:
        raise ValueError(f"fit_power_law: dsigma_s has no dim {dim!r}")
    d = _as_da(delta)
    res = xr.apply_ufunc(
        _local_and_fit, tau_f, x, d,
        input_core_dims=[[dim], [dim], []],
        output_core_dims=[[dim], [dim]] + [[] for _ in range(8)],
        vectorize=True, dask="parallelized",
        output_dtypes=[float, float] + [float] * 6 + [np.int32, np.int32],
        dask_gufunc_kwargs={"output_sizes": {dim: tau_f.sizes[dim]}})
    out = assemble(_NAMES, res, _META, {"analysis": "hlcreep.analysis.fit_power_law",
                                        "fit_dim": dim})
    out["dsigma_s"] = x
    if "units" not in x.attrs:
        out["dsigma_s"].attrs.update(m("sigma_c", "distance above the static yield stress",
                                       "sigma_ext - sigma_y^S (direct)"))
    return out


_CMP_META = {
    "sigma_y_s_fit_minus_direct": m("sigma_c", "systematic error of the fitted static yield stress",
                                    "sigma_y_s (three-parameter fit) - sigma_y_s (direct bisection)"),
    "sigma_y_s_fit_n_err": m("1", "fit error in units of its own standard error",
                             "(sigma_y_s fit - direct) / sigma_y_s_err of the fit"),
    "beta_s_fit_minus_direct": m("1", "difference of the fitted static exponents",
                                 "beta_s (three-parameter fit) - beta_s_direct (two-parameter)"),
}


def _cmp_kernel(s_fit, s_err, s_dir, b_fit, b_dir):
    d = s_fit - s_dir
    with np.errstate(divide="ignore", invalid="ignore"):
        return d, d / s_err if s_err > 0 else np.nan, b_fit - b_dir


def compare_fits(fit3, direct, power=None) -> xr.Dataset:
    """Fitted (``fit_static_yield``) minus direct sigma_y^S and beta_s, over shared dims.

    ``fit3`` holds ``sigma_y_s``, ``sigma_y_s_err``, ``beta_s``; ``direct`` holds
    ``sigma_y_s`` (from :func:`hlcreep.static_yield_stress`, combined over the
    dims); ``power`` (optional) holds ``beta_s_direct`` (else NaN).
    """
    for name, ds, need in (("fit3", fit3, ("sigma_y_s", "sigma_y_s_err", "beta_s")),
                           ("direct", direct, ("sigma_y_s",))):
        missing = [v for v in need if v not in ds]
        if missing:
            raise ValueError(f"compare_fits: {name} lacks {missing}")
    f3, dr = xr.align(fit3, direct, join="inner")
    if power is not None:
        if "beta_s_direct" not in power:
            raise ValueError("compare_fits: power lacks ['beta_s_direct']")
        f3, dr, bd = xr.align(f3, dr, power["beta_s_direct"], join="inner")
    else:
        bd = xr.full_like(dr["sigma_y_s"], np.nan)
    bdv = bd
    res = lift(_cmp_kernel, [f3["sigma_y_s"], f3["sigma_y_s_err"], dr["sigma_y_s"], f3["beta_s"], bdv],
               [[], [], [], [], []], 3, [float] * 3)
    return assemble(tuple(_CMP_META), res, _CMP_META, {"analysis": "hlcreep.analysis.compare_fits"})


#: fits.nc names of the direct values -> names in the static-yield cube
DIRECT_NAMES = {
    "sigma_y_s_direct": "sigma_y_s",
    "sigma_y_s_direct_lo": "sigma_y_s_lo",
    "sigma_y_s_direct_hi": "sigma_y_s_hi",
    "sigma_y_s_direct_err_num": "sigma_y_s_err_num",
    "sigma_y_s_direct_status": "status",
    "beta_s_direct": "beta_s_direct",
    "beta_s_direct_err": "beta_s_direct_err",
    "beta_s_direct_err_sys": "beta_s_direct_err_sys",
    "A_direct": "A_direct",
}


_DIRECT_META = {
    "sigma_y_s_direct": m("sigma_c", "static yield stress (direct search)",
                          "midpoint of the bisection bracket (hlcreep.static_yield_stress)"),
    "sigma_y_s_direct_lo": m("sigma_c", "largest imposed stress that arrested", "bracket end"),
    "sigma_y_s_direct_hi": m("sigma_c", "smallest imposed stress that fluidised", "bracket end"),
    "sigma_y_s_direct_err_num": m("sigma_c", "numerical error of the direct sigma_y^S",
                                  "companion-level estimate (hlcreep.static_yield_stress)"),
    "beta_s_direct": _META["beta_s_direct"], "beta_s_direct_err": _META["beta_s_direct_err"],
    "beta_s_direct_err_sys": _META["beta_s_direct_err_sys"], "A_direct": _META["A_direct"],
}


def merge_direct(fits, static_yield) -> xr.Dataset:
    """Add the direct sigma_y^S of a static-yield cube to fitted values, for comparison.

    Parameters
    ----------
    fits : xarray.Dataset
        Fits over alpha, s_d (from :func:`fit_static_yield` and the like).
    static_yield : xarray.Dataset
        The direct values: :func:`hlcreep.static_yield_point` files combined
        (the pipeline's ``results/cubes/static_yield.nc``).

    Returns
    -------
    xarray.Dataset
        ``fits`` with ``sigma_y_s_direct`` (and ``_lo``, ``_hi``, ``_err_num``,
        ``_status``), ``beta_s_direct`` (with errors), ``A_direct`` and the
        comparison of the fitted and direct values. Points of ``fits`` without a
        direct value get NaN.
    """
    add = xr.Dataset()
    for new, old in DIRECT_NAMES.items():
        if old in static_yield:
            da = static_yield[old]
            add[new] = da.copy()
            attrs = dict(_DIRECT_META.get(new, {}))
            attrs.update(da.attrs)
            if "long_name" in da.attrs:
                attrs["long_name"] = da.attrs["long_name"] + " (direct search)"
            add[new].attrs = attrs
    out = xr.merge([fits, add], join="left", compat="no_conflicts", combine_attrs="override")
    for new in add.data_vars:  # merge may drop attrs of the left-joined variables
        out[new].attrs = dict(add[new].attrs)
    if {"sigma_y_s", "sigma_y_s_err", "beta_s"} <= set(fits.data_vars) and "sigma_y_s" in static_yield:
        power = static_yield if "beta_s_direct" in static_yield else None
        cmp = compare_fits(fits, static_yield, power).reindex_like(fits)
        for v in cmp.data_vars:
            out[v] = cmp[v]
            out[v].attrs = dict(cmp[v].attrs)
    return out
