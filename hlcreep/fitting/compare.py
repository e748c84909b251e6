"""A model comparison beside the fit: Herschel–Bulkley against HL on the steady data.

Steady points (gdot, sigma): every point of a flow curve; the late plateau of a
creep curve's rate (log-slope below 0.1 over the last fifth of ln t: the rate
at that imposed stress); the late stress of a start-up curve (log-slope of the
stress below 0.1 over its last fifth: the stress at that imposed rate).

On these points, in the noise model of the flow-curve data (relative when there
is no flow curve), three curves are compared:

* **HB**: Herschel–Bulkley ``sigma = sigma_y + K gdot^n`` (3 parameters), fitted;
* **HL**: the exact HL flow curve ``sigma_c Sigma(alpha, G0 tau gdot/sigma_c)``
  (3 parameters: alpha, sigma_c, G0_tau), fitted to the same points;
* **HL (joint)**: the HL flow curve at the parameters of the fit it sits beside
  (not refitted; its criterion is not minimised on these points).

Information criteria, for Gaussian errors of standard deviation ``c sd_k`` (sd_k
the noise model's, at the curve's own values; c the maximum-likelihood scale
common to all points)::

    AIC = N ln(chi2 / N) + sum_k ln sd_k^2 + 2 k
    BIC = N ln(chi2 / N) + sum_k ln sd_k^2 + k ln N,      chi2 = sum_k (res_k / sd_k)^2

with N points, k parameters, and res_k = ln(sigma_data/sigma_model) (relative)
or sigma_data - sigma_model; the constants common to both models
(N ln 2 pi + N, and the scale parameter) are left out, so only differences mean
anything.  ``delta_aic = aic_hl - aic_hb`` below -2 favours HL, above +2 HB.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import least_squares

from .noise import NoiseSpec, estimate, sd_of

#: the fewest steady points for a comparison (3 parameters each, and a residual)
MIN_POINTS = 5


def steady_points(datasets):
    """(gdot, sigma, origin) arrays of the steady points of ``[(kind, Dataset), ...]``."""
    from .start import _plateau

    g, s, where = [], [], []
    for i, (kind, d) in enumerate(datasets):
        if kind == "flow_curve":
            y = d["sigma"].values
            ok = np.isfinite(y) & (y > 0)
            g += list(d["gdot"].values[ok])
            s += list(y[ok])
            where += [f"d{i} flow curve"] * int(ok.sum())
        elif kind == "creep" and "gdot" in d:
            for k, lev in enumerate(d["sigma_ext"].values):
                y = d["gdot"].values[k]
                ok = np.isfinite(y)
                P = _plateau(d["t"].values[ok], y[ok])
                if P is not None:
                    g.append(P)
                    s.append(float(lev))
                    where.append(f"d{i} creep plateau at {lev:g}")
        elif kind == "startup":
            for k, lev in enumerate(d["gdot"].values):
                y = d["sigma"].values[k]
                ok = np.isfinite(y)
                S = _plateau(d["t"].values[ok], y[ok])
                if S is not None:
                    g.append(float(lev))
                    s.append(S)
                    where.append(f"d{i} start-up steady stress at {lev:g}")
    g, s = np.array(g, float), np.array(s, float)
    order = np.argsort(g, kind="stable")
    return g[order], s[order], [where[j] for j in order]


def _residual(spec, y, m):
    if spec.model == "relative":
        return np.log(y / m)
    return y - m


def information_criteria(spec, y, m, k, level):
    """(chi2, AIC, BIC, rms of ln(y/m)) of model values ``m`` (the module's definitions)."""
    sd = sd_of(spec, m, level)
    r = _residual(spec, y, m)
    chi2 = float(np.sum((r / sd) ** 2))
    N = y.size
    base = N * math.log(max(chi2, 1e-300) / N) + float(np.sum(np.log(sd**2)))
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = float(np.sqrt(np.mean(np.log(y / m) ** 2)))
    return chi2, base + 2 * k, base + k * math.log(N), rms


def fit_herschel_bulkley(gdot, sigma, spec):
    """Herschel–Bulkley ``sigma = sigma_y + K gdot^n`` fitted in the noise model ``spec``.

    Parameters ``ln sigma_y``, ``ln K`` and ``n`` (0.05 <= n <= 2); a mixed model is
    reweighted at the fitted curve (two rounds), levels not given estimated.
    Returns (values dict, standard errors dict, model values, level)."""
    gdot, sigma = np.asarray(gdot, float), np.asarray(sigma, float)

    def model(th):
        return math.exp(th[0]) + math.exp(th[1]) * gdot ** th[2]

    # start: sigma_y from the slowest point, n and K from the excess at the fast end
    sy0 = 0.8 * sigma.min()
    ex = np.maximum(sigma - sy0, 1e-3 * sigma.max())
    n0, lk0 = np.polyfit(np.log(gdot[-max(3, gdot.size // 3):]), np.log(ex[-max(3, gdot.size // 3):]), 1)
    th = np.array([math.log(sy0), lk0, float(np.clip(n0, 0.1, 1.5))])
    lo = np.array([math.log(sigma.min()) - 12, -60.0, 0.05])
    hi = np.array([math.log(sigma.max()) + 2, 60.0, 2.0])
    level = None
    for _ in range(3):
        sd = sd_of(spec, model(th), level) if spec.model != "relative" else np.ones(sigma.size)

        def res(t, sd=sd):
            m = model(t)
            if spec.model == "relative":
                return np.log(sigma / m)
            return (sigma - m) / sd

        sol = least_squares(res, np.clip(th, lo + 1e-9, hi - 1e-9), bounds=(lo, hi), method="trf")
        th = sol.x
        if not spec.given:
            raw = _residual(spec, sigma, model(th))
            N = sigma.size
            level = estimate(spec, raw, model(th), N / max(N - 3, 1))
        if spec.model != "mixed":
            break
    m = model(th)
    # the optimiser's Jacobian is that of the residuals it was given: rescale its rows
    # to the final standard deviations
    J = sol.jac * (sd / sd_of(spec, m, level))[:, None]
    try:
        cov = np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    se = np.sqrt(np.abs(np.diag(cov)))
    vals = {"sigma_y": math.exp(th[0]), "K": math.exp(th[1]), "n": float(th[2])}
    errs = {"sigma_y": vals["sigma_y"] * se[0], "K": vals["K"] * se[1], "n": float(se[2])}
    return vals, errs, m, level


def compare_steady(datasets, hl_params=None, noise_model=None, noise=None):
    """HB and HL on the steady points of ``datasets`` (a list of (kind, Dataset)).

    Returns a dict with the points, each curve's values, residuals, chi2, AIC,
    BIC and rms, or None with fewer than :data:`MIN_POINTS` steady points."""
    from .api import fit_flow_curve
    from .synthetic import _dataset

    g, s, where = steady_points(datasets)
    if g.size < MIN_POINTS or np.unique(g).size != g.size:
        return None
    su = next((d["sigma"].attrs["units"] for k, d in datasets if k == "flow_curve"),
              next((d["sigma_ext"].attrs["units"] if k == "creep" else d["sigma"].attrs["units"]
                    for k, d in datasets), "Pa"))
    ru = next((d["gdot"].attrs["units"] for k, d in datasets if k in ("flow_curve", "startup")),
              next((d["gdot"].attrs["units"] for k, d in datasets if k == "creep"), "1/s"))
    model = noise_model or "relative"
    spec = NoiseSpec(model)
    if noise is not None:
        from .noise import resolve

        spec = resolve("flow_curve", ("sigma",), model, noise)["sigma"]
    vals, errs, m_hb, lvl_hb = fit_herschel_bulkley(g, s, spec)
    steady = _dataset("flow_curve", {"sigma": (s, su, "steady shear stress")},
                      {"gdot": (g, ru, "shear rate")}, {}, 0.0, None, 0.0, su, ru[2:])
    steady.attrs["source"] = "steady points"
    hl = fit_flow_curve(steady, noise_model=model, noise=noise, compare=False, profile=False)
    m_hl = hl["sigma_fit"].values
    nz = float(hl["noise_sigma"])
    lvl_hl = {"relative": (nz, None), "absolute": (None, nz),
              "mixed": (nz, float(hl["noise_sigma_floor"]) if "noise_sigma_floor" in hl else None)}[model]
    out = dict(gdot=g, sigma=s, origin=where, units=(ru, su), noise_model=model,
               hb=dict(values=vals, errors=errs, model=m_hb, k=3),
               hl=dict(values={n: float(hl[n]) for n in ("alpha", "sigma_c", "G0_tau")},
                       errors={n: float(hl[f"{n}_err"]) for n in ("alpha", "sigma_c", "G0_tau")},
                       model=m_hl, k=3))
    if hl_params is not None:
        from ..stationary import stationary_state

        a, sc, gt = hl_params["alpha"], hl_params["sigma_c"], hl_params["G0_tau"]
        out["hl_joint"] = dict(model=np.array([stationary_state(a, gt * x / sc)["sigma"] * sc for x in g]),
                               k=3)
    # one noise level for every curve (HL's fitted one) so that the criteria differ by the fit only
    level = lvl_hl if not spec.given else None
    for key in ("hb", "hl", "hl_joint"):
        if key in out:
            chi2, aic, bic, rms = information_criteria(spec, s, out[key]["model"], out[key]["k"], level)
            out[key].update(chi2=chi2, aic=aic, bic=bic, rms=rms)
    return out


def attach_comparison(ds, datasets, fitter, stats, flow_group=None):
    """Add the ``steady_*`` variables and the criteria of :func:`compare_steady` to a fit result.

    ``flow_group``: the noise group of the flow-curve data, whose noise model the
    comparison takes (None: relative)."""
    v = stats["values"]
    if "alpha" not in v or "sigma_c" not in v:
        return ds
    gt = v["G0_tau"] if "G0_tau" in v else v["G0"] * v["tau"]
    fc = [flow_group] if flow_group is not None else []
    model = fitter.specs[fc[0]].model if fc else "relative"
    noise = None
    if fc and fitter.specs[fc[0]].given:
        sp = fitter.specs[fc[0]]
        noise = sp.rel if model == "relative" else sp.abs if model == "absolute" else (sp.rel, sp.abs)
    cmp = compare_steady(datasets, dict(alpha=v["alpha"], sigma_c=v["sigma_c"], G0_tau=gt), model, noise)
    if cmp is None:
        ds.attrs["model_comparison"] = (f"not made: fewer than {MIN_POINTS} distinct steady points "
                                        "(flow-curve points, creep plateaus, steady start-up stresses)")
        return ds
    ru, su = cmp["units"]
    dim = "steady"
    ds.coords["steady_gdot"] = (dim, cmp["gdot"], dict(units=ru, long_name="shear rate of the steady point"))
    ds["steady_sigma"] = (dim, cmp["sigma"], dict(units=su, long_name="steady shear stress (data)"))
    ds["steady_origin"] = (dim, np.array(cmp["origin"], dtype=object),
                           dict(long_name="where the steady point comes from"))
    names = {"hb": "Herschel-Bulkley sigma_y + K gdot^n, fitted to the steady points",
             "hl": "HL flow curve, fitted to the steady points (alpha, sigma_c, G0_tau)",
             "hl_joint": "HL flow curve at the fitted parameters"}
    for key, lname in names.items():
        if key not in cmp:
            continue
        c = cmp[key]
        ds[f"steady_sigma_{key}"] = (dim, c["model"], dict(units=su, long_name=lname))
        with np.errstate(invalid="ignore", divide="ignore"):
            res = np.log(cmp["sigma"] / c["model"]) if model == "relative" else cmp["sigma"] - c["model"]
        ds[f"steady_residual_{key}"] = (dim, res, dict(
            units="1" if model == "relative" else su,
            long_name=("ln(sigma_data / sigma_model)" if model == "relative" else "sigma_data - sigma_model")
            + f" of the {key} curve", noise_model=model))
        for crit in ("aic", "bic", "chi2", "rms"):
            ds[f"{crit}_{key}"] = ((), float(c[crit]), dict(
                units="1", long_name={"aic": "Akaike information criterion", "bic": "Bayesian "
                                      "information criterion", "chi2": "sum of squared normalised "
                                      "residuals", "rms": "rms of ln(sigma_data / sigma_model)"}[crit]
                + f" of the {key} curve on the steady points"))
    for n in ("sigma_y", "K", "n"):
        u = su if n == "sigma_y" else (f"{su} {ru[2:]}^n" if n == "K" else "1")
        ds[f"hb_{n}"] = ((), float(cmp["hb"]["values"][n]), dict(units=u, long_name=f"Herschel-Bulkley {n}"))
        ds[f"hb_{n}_err"] = ((), float(cmp["hb"]["errors"][n]), dict(
            units=u, long_name=f"standard error of the Herschel-Bulkley {n} (linearised)"))
    d_aic = float(cmp["hl"]["aic"] - cmp["hb"]["aic"])
    verdict = ("HL favoured" if d_aic < -2 else "Herschel-Bulkley favoured" if d_aic > 2
               else "no preference (|delta AIC| <= 2)")
    ds["delta_aic"] = ((), d_aic, dict(units="1", long_name="aic_hl - aic_hb (HL fitted to the steady points)",
                                       verdict=verdict))
    ds.attrs["model_comparison"] = (
        f"{cmp['gdot'].size} steady points, {model} noise: HL (3 parameters) AIC {cmp['hl']['aic']:.2f}, "
        f"rms {100 * cmp['hl']['rms']:.2f} %; Herschel-Bulkley (3) AIC {cmp['hb']['aic']:.2f}, rms "
        f"{100 * cmp['hb']['rms']:.2f} %; {verdict}. AIC = N ln(chi2/N) + sum ln sd^2 + 2k, "
        "BIC = N ln(chi2/N) + sum ln sd^2 + k ln N (common constants left out)")
    return ds
