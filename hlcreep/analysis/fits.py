"""Fits over a swept parameter: beta, the static yield stress, the overshoot limit.

All fits act on the swept dim (``dsigma``, ``sigma_ext`` or ``gdot``) and are
vectorised over every other dim (alpha, s_d, ...) by ``apply_ufunc``.

Definitions
-----------
* ``fit_beta``: ordinary least squares of ``ln tau_f = ln A - beta ln dsigma``
  over the points with finite, positive tau_f and dsigma > 0 (arrested runs,
  tau_f = inf, and undecided ones, NaN, are excluded); standard errors from the
  OLS covariance.  ``beta_eff = max_i -(ln tau_f[i+1] - ln tau_f[i]) /
  (ln dsigma[i+1] - ln dsigma[i])`` over neighbouring finite points (the
  paper's "max d ln tau_f / d dsigma" read as the log-log slope).  Fewer than
  three finite points: NaN, ``beta_reason`` says so.
* ``fit_static_yield``: the shift ``s*`` (= sigma_y^S) that makes
  ``ln tau_f = ln A - beta_s ln(sigma_ext - s*)`` a straight line, by least
  squares in all three parameters.  For fixed ``s*`` the problem is linear, so
  the residual sum of squares is profiled over ``s*`` in
  ``(sigma_hi - 100 span, sigma_hi - 1e-6 span)`` (``sigma_hi`` the smallest
  fluidised sigma_ext, ``span`` the fitted sigma range): a log-spaced scan of
  the distance ``sigma_hi - s*`` and a bounded Brent refinement.  Errors:
  the Gauss-Newton covariance ``s^2 (J^T J)^-1`` at the optimum with
  ``s^2 = RSS/(n-3)`` (what ``curve_fit`` returns), checked in the tests to
  cover the truth in ~68% of seeded noisy trials.  A profile-likelihood 68%
  interval (``RSS(s*) <= RSS_min (1 + F_{1,n-3}(0.68)/(n-3))``) is reported
  beside it.  The bracket: ``sigma_y_s_lo`` = largest sigma_ext of an arrested
  run (tau_f = +inf), ``sigma_y_s_hi`` = smallest sigma_ext of a fluidised run;
  ``sigma_y_s_bracket_diff`` is the distance of the fit from the bracket
  (0 inside) and ``sigma_y_s_agree`` says whether that distance is within
  2 standard errors.  Needs >= 4 fluidised points (3 parameters + 1 degree of
  freedom for an error).
* ``fit_overshoot``: ``sigma_o = sigma_o_s + B gdot^n`` by least squares,
  profiled over ``n`` in (0.01, 4) (linear in sigma_o_s and B for fixed n),
  covariance as above.  Needs >= 4 finite points.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from ._cube import assemble, flag_attrs, lift, m

FIT_REASON = ("ok", "too_few_points", "optimum_at_bound", "singular")
AGREE = ("agree", "disagree", "no_arrested_run", "no_fit", "bracket_inconsistent")


def _as_da(x, name):
    if isinstance(x, xr.Dataset):
        if name not in x:
            raise ValueError(f"dataset passed to the fit has no {name!r} variable")
        x = x[name]
    if not isinstance(x, xr.DataArray):
        raise TypeError(f"expected an xarray.DataArray of {name}, got {type(x).__name__}")
    return x


def _check_dim(da, dim, fn):
    if dim not in da.dims:
        raise ValueError(f"{fn}: input has no dim {dim!r} (dims: {da.dims})")
    if dim not in da.coords:
        raise ValueError(f"{fn}: dim {dim!r} needs coordinate values")


# --------------------------------------------------------------------------- beta
_BETA_META = {
    "beta": m("1", "fluidisation exponent",
              "least-squares slope of -ln tau_f against ln dsigma over the finite tau_f "
              "(tau_f = A dsigma^-beta)"),
    "beta_err": m("1", "standard error of beta", "OLS standard error of beta"),
    "A": m("tau", "prefactor of the fluidisation power law", "A in tau_f = A dsigma^-beta"),
    "ln_A_err": m("1", "standard error of ln A", "OLS standard error of ln A"),
    "beta_eff": m("1", "effective fluidisation exponent",
                  "max over neighbouring finite points of -d ln tau_f/d ln dsigma "
                  "(log-log slope; meaningful where the curve is convex)"),
    "dsigma_eff": m("sigma_c", "where beta_eff is attained",
                    "geometric mean of the two dsigma values giving beta_eff"),
    "n_fit": m("1", "number of points in the fit", "finite positive tau_f values used"),
    "beta_reason": m("1", "fit status of beta", "reason code", **flag_attrs(FIT_REASON)),
}
_BETA_NAMES = tuple(_BETA_META)


def _beta_kernel(tau, *, x):
    nan = np.nan
    ok = np.isfinite(tau) & (tau > 0) & np.isfinite(x) & (x > 0)
    n = int(ok.sum())
    if n < 3:
        return nan, nan, nan, nan, nan, nan, n, FIT_REASON.index("too_few_points")
    order = np.argsort(x[ok])
    lx, ly = np.log(x[ok][order]), np.log(tau[ok][order])
    X = np.column_stack([np.ones(n), -lx])
    coef, *_ = np.linalg.lstsq(X, ly, rcond=None)
    resid = ly - X @ coef
    dof = n - 2
    s2 = resid @ resid / dof
    cov = s2 * np.linalg.inv(X.T @ X)
    slopes = -np.diff(ly) / np.diff(lx)
    j = int(np.argmax(slopes))
    return (coef[1], np.sqrt(cov[1, 1]), np.exp(coef[0]), np.sqrt(cov[0, 0]), slopes[j],
            np.exp(0.5 * (lx[j] + lx[j + 1])), n, 0)


def fit_beta(tau_f, dsigma_dim="dsigma", *, tau_f_err=None) -> xr.Dataset:
    """Fit the power law ``tau_f = A dsigma^-beta`` (paper Fig. 2) over ``dsigma_dim``.

    The fit is done for every other index of ``tau_f`` (e.g. over ``alpha`` and
    ``s_d`` of a cube).

    Parameters
    ----------
    tau_f : xarray.DataArray or xarray.Dataset
        Fluidisation times over ``dsigma_dim``, or the Dataset returned by
        :func:`hlcreep.features`, whose ``tau_f_err_est`` is then used as
        ``tau_f_err``. Infinite values (arrested runs) are left out.
    dsigma_dim : str, default "dsigma"
        The dimension of the applied stress above sigma_y.
    tau_f_err : xarray.DataArray, optional
        The numerical errors of ``tau_f``: the fit is repeated on inputs shifted
        by them, giving the ``_err_num`` variables.

    Returns
    -------
    xarray.Dataset
        ``beta``, ``beta_err``, ``A``, ``ln_A_err``, the effective exponent
        ``beta_eff`` = max(-d ln tau_f / d ln dsigma) where the curve is convex and
        its ``dsigma_eff``, ``n_fit``, ``beta_reason`` (a flag) and, with the
        inputs' numerical errors, ``beta_err_num``, ``A_err_num``,
        ``beta_eff_err_num``.

    Examples
    --------
    >>> import numpy as np, xarray as xr, hlcreep
    >>> d = np.geomspace(0.1, 0.4, 6)
    >>> tau_f = xr.DataArray(2.0 * d**-1.5, coords={"dsigma": d}, dims="dsigma")
    >>> round(float(hlcreep.fit_beta(tau_f)["beta"]), 6)
    1.5
    """
    if isinstance(tau_f, xr.Dataset) and tau_f_err is None and "tau_f_err_est" in tau_f:
        tau_f_err = tau_f["tau_f_err_est"]
    return _with_numerical_error(_fit_beta, _as_da(tau_f, "tau_f"), tau_f_err,
                                 ("beta", "A", "beta_eff"), dsigma_dim=dsigma_dim)


def _fit_beta(tau_f, dsigma_dim="dsigma"):
    da = _as_da(tau_f, "tau_f")
    _check_dim(da, dsigma_dim, "fit_beta")
    x = np.asarray(da[dsigma_dim].values, float)
    dt = [float] * 6 + [np.int32, np.int32]
    res = lift(_beta_kernel, [da], [[dsigma_dim]], len(_BETA_NAMES), dt, {"x": x})
    return assemble(_BETA_NAMES, res, _BETA_META,
                    {"analysis": "hlcreep.analysis.fit_beta", "fit_dim": dsigma_dim})


def _with_numerical_error(fit, y, y_err, params, **kw):
    """``fit(y, **kw)`` with the numerical part of each parameter's error bar.

    The inputs' numerical errors (the solver's companion estimates, ``y_err``) are
    systematic and smooth across a sweep (neighbouring runs share their mesh
    errors), so they are propagated coherently: the fit is repeated on y + y_err
    and on y - y_err, and ``<p>_err_num`` is the larger change of p.  The fit's
    own ``<p>_err`` (from its residuals) is the statistical part; both are kept
    apart and the Dataset says which is which."""
    out = fit(y, **kw)
    if y_err is None:
        return out
    e = _as_da(y_err, y.name or "y")
    with np.errstate(invalid="ignore"):
        up = fit(y + e.fillna(0.0), **kw)
        down = fit(y - e.fillna(0.0), **kw)
    for p in params:
        num = np.maximum(np.abs(up[p] - out[p]), np.abs(down[p] - out[p]))
        out[f"{p}_err_num"] = num.assign_attrs(
            units=out[p].attrs.get("units", "1"),
            long_name=f"numerical part of the error of {p}",
            description=(f"largest change of {p} when every input moves by its estimated "
                         "numerical error (solver companion estimate), coherently up or down"))
        if f"{p}_err" in out:
            out[f"{p}_err"].attrs["error_kind"] = "statistical (fit residuals)"
        out[f"{p}_err_num"].attrs["error_kind"] = "numerical (solver error of the inputs)"
    out.attrs["error_bars"] = ("<p>_err: statistical (from the fit's residuals); "
                               "<p>_err_num: numerical (the inputs' estimated solver error)")
    return out


# --------------------------------------------------------------- profiled 3-param fits
def _linear_ls(X, y):
    coef, *_ = np.linalg.lstsq(X, y, rcond=None)
    r = y - X @ coef
    return coef, float(r @ r)


def _profile_min(rss, lo, hi, n_scan=161):
    """Minimise a 1-D profile on [lo, hi]: scan then bounded Brent around the best."""
    grid = np.linspace(lo, hi, n_scan)
    vals = np.array([rss(g) for g in grid])
    vals = np.where(np.isfinite(vals), vals, np.inf)
    j = int(np.argmin(vals))
    a, b = grid[max(j - 1, 0)], grid[min(j + 1, n_scan - 1)]
    if a == b:
        return grid[j], vals[j], j in (0, n_scan - 1)
    from scipy.optimize import minimize_scalar  # scipy.optimize: heavy, off the run path

    r = minimize_scalar(rss, bounds=(a, b), method="bounded",
                        options={"xatol": 1e-10 * max(1.0, abs(hi - lo))})
    best, fbest = (r.x, r.fun) if r.fun <= vals[j] else (grid[j], vals[j])
    at_bound = j in (0, n_scan - 1)
    return best, fbest, at_bound


def _profile_interval(rss, best, fmin, lo, hi, n, p):
    """Profile-likelihood 68% interval of the profiled parameter (NaN if open)."""
    from scipy.optimize import brentq  # scipy: heavy, off the run path
    from scipy.stats import f as f_dist

    dof = n - p
    if dof < 1 or not np.isfinite(fmin):
        return np.nan, np.nan
    level = fmin * (1 + f_dist.ppf(0.6827, 1, dof) / dof)

    def g(v):
        val = rss(v)
        return (val if np.isfinite(val) else np.inf) - level

    out = []
    for end in (lo, hi):
        if g(end) <= 0:
            out.append(np.nan)
            continue
        try:
            out.append(brentq(g, min(best, end), max(best, end), xtol=1e-12))
        except ValueError:
            out.append(np.nan)
    return out[0], out[1]


# ------------------------------------------------------------------ static yield
_SY_META = {
    "sigma_y_s": m("sigma_c", "static yield stress",
                   "shift s* making tau_f = A (sigma_ext - s*)^-beta_s straightest in "
                   "log-log (least squares in ln A, beta_s, s*)"),
    "sigma_y_s_err": m("sigma_c", "standard error of the static yield stress",
                       "Gauss-Newton covariance at the least-squares optimum"),
    "sigma_y_s_prof_lo": m("sigma_c", "lower end of the profile 68% interval of sigma_y_s",
                           "RSS(s*) = RSS_min (1 + F_{1,n-3}(0.683)/(n-3)); NaN if open"),
    "sigma_y_s_prof_hi": m("sigma_c", "upper end of the profile 68% interval of sigma_y_s",
                           "as sigma_y_s_prof_lo"),
    "beta_s": m("1", "static fluidisation exponent",
                "beta_s in tau_f = A (sigma_ext - sigma_y_s)^-beta_s"),
    "beta_s_err": m("1", "standard error of beta_s", "Gauss-Newton covariance"),
    "A_s": m("tau", "prefactor of the shifted power law",
             "A in tau_f = A (sigma_ext - sigma_y_s)^-beta_s"),
    "fit_rms": m("1", "rms residual of ln tau_f", "sqrt(RSS/(n-3)) of the shifted fit"),
    "sigma_y_s_lo": m("sigma_c", "lower bracket of the static yield stress",
                      "largest sigma_ext of an arrested run (tau_f = +inf) in the sweep"),
    "sigma_y_s_hi": m("sigma_c", "upper bracket of the static yield stress",
                      "smallest sigma_ext of a fluidised run (finite tau_f) in the sweep"),
    "sigma_y_s_bracket_diff": m("sigma_c", "distance of the fitted sigma_y_s from the bracket",
                                "sigma_y_s - clip(sigma_y_s, lo, hi); 0 inside the bracket"),
    "sigma_y_s_agree": m("1", "fit vs bracket agreement",
                         "agree: |bracket_diff| <= 2 sigma_y_s_err", **flag_attrs(AGREE)),
    "sigma_y_s_minus_sigma_y": m("sigma_c", "static minus dynamic yield stress",
                                 "sigma_y_s - sigma_y(alpha)"),
    "n_fit": m("1", "number of points in the fit", "fluidised points used"),
    "fit_reason": m("1", "fit status", "reason code", **flag_attrs(FIT_REASON)),
}
_SY_NAMES = tuple(_SY_META)


def _static_kernel(tau, sigma_y, *, x, min_points):
    nan = np.nan
    out = dict.fromkeys(_SY_NAMES, nan)
    sig = np.asarray(x, float)
    fin = np.isfinite(tau) & (tau > 0) & np.isfinite(sig)
    arr = np.isposinf(tau) & np.isfinite(sig)
    n = int(fin.sum())
    out["n_fit"] = n
    lo_b = sig[arr].max() if arr.any() else nan
    hi_b = sig[fin].min() if n else nan
    out["sigma_y_s_lo"], out["sigma_y_s_hi"] = lo_b, hi_b
    if n < min_points:
        out["fit_reason"] = FIT_REASON.index("too_few_points")
        out["sigma_y_s_agree"] = AGREE.index("no_fit")
        return tuple(out[k] for k in _SY_NAMES)
    xs, ys = sig[fin], np.log(tau[fin])
    span = xs.max() - xs.min()
    if span <= 0:
        out["fit_reason"] = FIT_REASON.index("singular")
        out["sigma_y_s_agree"] = AGREE.index("no_fit")
        return tuple(out[k] for k in _SY_NAMES)
    ones = np.ones(n)

    # profile over v = ln(hi - s*) (distance of the shift below the smallest point)
    def rss_v(v):
        d = xs - (hi_b - np.exp(v))
        return _linear_ls(np.column_stack([ones, -np.log(d)]), ys)[1]

    vlo, vhi = np.log(1e-6 * span), np.log(100 * span)
    v, fmin, at_bound = _profile_min(rss_v, vlo, vhi)
    s = hi_b - np.exp(v)
    d = xs - s
    coef, rss = _linear_ls(np.column_stack([ones, -np.log(d)]), ys)
    lnA, b = coef
    J = np.column_stack([ones, -np.log(d), b / d])
    dof = n - 3
    s2 = rss / dof
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
        errs = np.sqrt(np.clip(np.diag(cov), 0, None))
    except np.linalg.LinAlgError:
        errs = np.full(3, nan)
    plo_v, phi_v = _profile_interval(rss_v, v, fmin, vlo, vhi, n, 3)
    # s* decreases as v increases
    out["sigma_y_s_prof_lo"] = hi_b - np.exp(phi_v) if np.isfinite(phi_v) else nan
    out["sigma_y_s_prof_hi"] = hi_b - np.exp(plo_v) if np.isfinite(plo_v) else nan
    out.update(sigma_y_s=s, sigma_y_s_err=errs[2], beta_s=b, beta_s_err=errs[1],
               A_s=np.exp(lnA), fit_rms=np.sqrt(s2),
               fit_reason=FIT_REASON.index("optimum_at_bound" if at_bound else "ok"))
    if np.isfinite(sigma_y):
        out["sigma_y_s_minus_sigma_y"] = s - sigma_y
    lo_eff = lo_b if np.isfinite(lo_b) else -np.inf
    diff = s - np.clip(s, lo_eff, hi_b)
    out["sigma_y_s_bracket_diff"] = diff
    if np.isfinite(lo_b) and lo_b > hi_b:
        out["sigma_y_s_agree"] = AGREE.index("bracket_inconsistent")
    elif not np.isfinite(lo_b):
        out["sigma_y_s_agree"] = AGREE.index("no_arrested_run")
    else:
        out["sigma_y_s_agree"] = AGREE.index("agree" if abs(diff) <= 2 * errs[2] else "disagree")
    return tuple(out[k] for k in _SY_NAMES)


def fit_static_yield(tau_f, sigma_y=None, *, dsigma_dim="dsigma", sigma_ext_dim=None,
                     min_points=4, tau_f_err=None) -> xr.Dataset:
    """Fit ``tau_f = A (sigma_ext - sigma_y^S)^-beta_s``: the static yield stress from creep.

    The paper's way of finding sigma_y^S: the shift of the power law that fits
    best. :func:`hlcreep.static_yield_stress` measures it directly instead.

    Parameters
    ----------
    tau_f : xarray.DataArray or xarray.Dataset
        Fluidisation times over a stress dimension (or the Dataset from
        :func:`hlcreep.features`); +inf marks arrested runs, NaN undecided ones
        (ignored by the fit and by the bracket).
    sigma_y : float or xarray.DataArray, optional
        The dynamic yield stress sigma_y(alpha) (it may vary over e.g. ``alpha``).
        Required with ``dsigma_dim`` (sigma_ext = sigma_y + dsigma); optional with
        ``sigma_ext_dim`` (then only used for ``sigma_y_s_minus_sigma_y``).
    dsigma_dim, sigma_ext_dim : str
        The swept stress dimension: dsigma (default) or sigma_ext directly.
    min_points : int, default 4
        The fewest finite points to fit.
    tau_f_err : xarray.DataArray, optional
        The numerical errors of ``tau_f`` (by default ``tau_f_err_est`` of a
        features Dataset), giving ``sigma_y_s_err_num`` and ``beta_s_err_num``.

    Returns
    -------
    xarray.Dataset
        ``sigma_y_s`` (absolute stress) with its standard error and profile
        bounds, ``beta_s``, ``A`` and their errors, the bracket
        ``sigma_y_s_lo``/``sigma_y_s_hi`` between the arrested and fluidised
        runs and whether the fit agrees with it, ``sigma_y_s_minus_sigma_y``,
        ``n_fit`` and ``fit_reason`` (a flag).

    Examples
    --------
    >>> import numpy as np, xarray as xr, hlcreep
    >>> d = np.geomspace(0.1, 0.4, 6)
    >>> tau_f = xr.DataArray(3.0 * (0.2 + d - 0.25)**-1.5, coords={"dsigma": d}, dims="dsigma")
    >>> fit = hlcreep.fit_static_yield(tau_f, 0.2)
    >>> round(float(fit["sigma_y_s"]), 6), round(float(fit["beta_s"]), 6)
    (0.25, 1.5)
    """
    if isinstance(tau_f, xr.Dataset) and tau_f_err is None and "tau_f_err_est" in tau_f:
        tau_f_err = tau_f["tau_f_err_est"]
    return _with_numerical_error(_fit_static_yield, _as_da(tau_f, "tau_f"), tau_f_err,
                                 ("sigma_y_s", "beta_s"), sigma_y=sigma_y, dsigma_dim=dsigma_dim,
                                 sigma_ext_dim=sigma_ext_dim, min_points=min_points)


def _fit_static_yield(tau_f, sigma_y=None, *, dsigma_dim="dsigma", sigma_ext_dim=None,
                      min_points=4) -> xr.Dataset:
    """Static yield stress sigma_y^S and beta_s from the best power-law shift.

    Parameters
    ----------
    tau_f : DataArray (or the Dataset from :func:`features`)
        Fluidisation times over a stress dim; +inf marks arrested runs, NaN
        undecided ones (ignored by the fit and by the bracket).
    sigma_y : float or DataArray, optional
        Dynamic yield stress sigma_y(alpha) (may vary over e.g. ``alpha``).
        Required with ``dsigma_dim`` (sigma_ext = sigma_y + dsigma); optional
        with ``sigma_ext_dim`` (then only used for ``sigma_y_s_minus_sigma_y``).
    dsigma_dim, sigma_ext_dim : str
        The swept stress dim: dsigma (default) or sigma_ext directly.
    """
    da = _as_da(tau_f, "tau_f")
    dim = sigma_ext_dim or dsigma_dim
    _check_dim(da, dim, "fit_static_yield")
    if sigma_y is None:
        if sigma_ext_dim is None:
            raise ValueError("fit_static_yield: sigma_y is needed to turn dsigma into sigma_ext "
                             "(or pass sigma_ext_dim=...)")
        sy = xr.DataArray(np.nan)
    else:
        sy = sigma_y if isinstance(sigma_y, xr.DataArray) else xr.DataArray(float(sigma_y))
    if sigma_ext_dim is None:
        # sigma_ext = sigma_y + dsigma; sigma_y may vary over other dims, so shift tau's coord
        # per run: pass dsigma values and add sigma_y inside by a wrapper
        x = np.asarray(da[dim].values, float)

        def kern(tau, s_y, *, x, min_points):
            return _static_kernel(tau, s_y, x=x + s_y, min_points=min_points)
    else:
        x = np.asarray(da[dim].values, float)
        kern = _static_kernel
    dt = [np.int32 if k in ("sigma_y_s_agree", "n_fit", "fit_reason") else float
          for k in _SY_NAMES]
    res = lift(kern, [da, sy], [[dim], []], len(_SY_NAMES), dt,
               {"x": x, "min_points": int(min_points)})
    out = assemble(_SY_NAMES, res, _SY_META,
                   {"analysis": "hlcreep.analysis.fit_static_yield", "fit_dim": dim,
                    "stress_axis": "sigma_ext" if sigma_ext_dim else "sigma_y + dsigma"})
    return out


# ------------------------------------------------------------------- overshoot fit
_OV_META = {
    "sigma_o_s": m("sigma_c", "zero-rate limit of the stress overshoot",
                   "sigma_o_s in sigma_o = sigma_o_s + B gdot^n (least squares)"),
    "sigma_o_s_err": m("sigma_c", "standard error of sigma_o_s", "Gauss-Newton covariance"),
    "B": m("sigma_c tau^n", "amplitude of the overshoot rate dependence",
           "B in sigma_o = sigma_o_s + B gdot^n"),
    "B_err": m("sigma_c tau^n", "standard error of B", "Gauss-Newton covariance"),
    "n": m("1", "exponent of the overshoot rate dependence", "n in sigma_o_s + B gdot^n"),
    "n_err": m("1", "standard error of n", "Gauss-Newton covariance"),
    "fit_rms": m("sigma_c", "rms residual", "sqrt(RSS/(N-3))"),
    "n_fit": m("1", "number of points in the fit", "finite sigma_o values used"),
    "fit_reason": m("1", "fit status", "reason code", **flag_attrs(FIT_REASON)),
}
_OV_NAMES = tuple(_OV_META)


def _overshoot_kernel(so, *, g, min_points, n_bounds):
    nan = np.nan
    ok = np.isfinite(so) & np.isfinite(g) & (g > 0)
    N = int(ok.sum())
    if N < min_points:
        return (nan,) * 7 + (N, FIT_REASON.index("too_few_points"))
    gs, ys = g[ok], so[ok]
    lg = np.log(gs)
    ones = np.ones(N)

    def rss_n(nn):
        return _linear_ls(np.column_stack([ones, np.exp(nn * lg)]), ys)[1]

    nn, fmin, at_bound = _profile_min(rss_n, *n_bounds)
    coef, rss = _linear_ls(np.column_stack([ones, np.exp(nn * lg)]), ys)
    s0, B = coef
    gn = np.exp(nn * lg)
    J = np.column_stack([ones, gn, B * gn * lg])
    dof = N - 3
    s2 = rss / dof
    try:
        errs = np.sqrt(np.clip(np.diag(s2 * np.linalg.inv(J.T @ J)), 0, None))
    except np.linalg.LinAlgError:
        errs = np.full(3, nan)
    return (s0, errs[0], B, errs[1], nn, errs[2], np.sqrt(s2), N,
            FIT_REASON.index("optimum_at_bound" if at_bound else "ok"))


def fit_overshoot(sigma_o, gdot_dim="gdot", *, min_points=4, n_bounds=(0.01, 4.0),
                  sigma_o_err=None) -> xr.Dataset:
    """Fit ``sigma_o = sigma_o^S + B gdot^n``: the zero-rate limit of the start-up overshoot.

    The fit is done over ``gdot_dim`` for every other index.

    Parameters
    ----------
    sigma_o : xarray.DataArray or xarray.Dataset
        Overshoot stresses over ``gdot_dim``, or the Dataset returned by
        :func:`hlcreep.overshoot` (whose ``sigma_o_err_est`` is then used).
    gdot_dim : str, default "gdot"
        The dimension of the imposed rate.
    min_points : int, default 4
        The fewest points to fit.
    n_bounds : tuple of float, default (0.01, 4.0)
        The bounds of the exponent n.
    sigma_o_err : xarray.DataArray, optional
        The numerical errors of ``sigma_o``, giving ``sigma_o_s_err_num``.

    Returns
    -------
    xarray.Dataset
        ``sigma_o_s``, ``B``, ``n`` and their standard errors, ``fit_rms``,
        ``n_fit`` and ``fit_reason`` (a flag).

    Examples
    --------
    >>> import numpy as np, xarray as xr, hlcreep
    >>> g = np.geomspace(1e-3, 1e-1, 5)
    >>> sigma_o = xr.DataArray(0.4 + 0.5 * g**0.5, coords={"gdot": g}, dims="gdot")
    >>> fit = hlcreep.fit_overshoot(sigma_o)
    >>> round(float(fit["sigma_o_s"]), 6), round(float(fit["n"]), 6)
    (0.4, 0.5)
    """
    if isinstance(sigma_o, xr.Dataset) and sigma_o_err is None and "sigma_o_err_est" in sigma_o:
        sigma_o_err = sigma_o["sigma_o_err_est"]
    return _with_numerical_error(_fit_overshoot, _as_da(sigma_o, "sigma_o"), sigma_o_err,
                                 ("sigma_o_s", "n"), gdot_dim=gdot_dim, min_points=min_points,
                                 n_bounds=n_bounds)


def _fit_overshoot(sigma_o, gdot_dim="gdot", *, min_points=4, n_bounds=(0.01, 4.0)):
    da = _as_da(sigma_o, "sigma_o")
    _check_dim(da, gdot_dim, "fit_overshoot")
    g = np.asarray(da[gdot_dim].values, float)
    dt = [float] * 7 + [np.int32, np.int32]
    res = lift(_overshoot_kernel, [da], [[gdot_dim]], len(_OV_NAMES), dt,
               {"g": g, "min_points": int(min_points), "n_bounds": tuple(map(float, n_bounds))})
    return assemble(_OV_NAMES, res, _OV_META,
                    {"analysis": "hlcreep.analysis.fit_overshoot", "fit_dim": gdot_dim})
