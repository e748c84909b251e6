"""Fit results: data and fitted curves above, residuals below, parameters in the legend."""

from __future__ import annotations

import math

import numpy as np
from matplotlib import cm
from matplotlib.lines import Line2D

from ._common import plt, tidy_log_axes

_SYMBOL = {"alpha": r"\alpha", "s_d": r"s_d", "sigma_c": r"\sigma_c", "G0": r"G_0", "tau": r"\tau",
           "G0_tau": r"G_0\tau"}
_AXIS = {"gdot": r"$\dot\gamma$", "gamma": r"$\gamma$", "sigma": r"$\sigma$"}


def _fmt(v, e):
    """value +- error with the error to 2 significant digits and the value to match."""
    if not (math.isfinite(e) and e > 0):
        return f"{v:.4g}"
    digits = max(0, 1 - int(math.floor(math.log10(e))))
    if digits > 6 or abs(v) >= 1e5 or abs(v) < 1e-3:
        return f"{v:.4g} ± {e:.2g}"
    return f"{v:.{digits}f} ± {e:.{digits}f}".replace(".0 ±", " ±") if digits else f"{v:.0f} ± {e:.0f}"


def parameter_lines(ds):
    """Legend text: one line per parameter, value ± standard error (flags for the rest)."""
    lines = []
    free = [str(p) for p in ds["param"].values]
    widths = sorted(n for n in ds.data_vars if n.startswith("s_d_") and n[4:].isdigit())
    for n in ("alpha", "s_d", *widths, "sigma_c", "G0", "tau", "G0_tau"):
        if n not in ds:
            continue
        u = ds[n].attrs.get("units", "")
        u = "" if u == "1" else f" {u}"
        v = float(ds[n])
        if n in free:
            sym = _SYMBOL.get(n, rf"s_{{d,{n[4:]}}}")
            txt = f"${sym}$ = {_fmt(v, float(ds[f'{n}_err']))}{u}"
            if not int(ds["identifiable"].sel(param=n)):
                txt += " (not identifiable)"
        elif f"{n}_err" in ds and ds[n].attrs.get("status", "").startswith("derived"):
            continue
        elif f"{n}_err" in ds:
            txt = f"${_SYMBOL[n]}$ = {_fmt(v, float(ds[f'{n}_err']))}{u} (from $G_0\\tau$)"
        else:
            txt = f"${_SYMBOL.get(n, n)}$ = {v:.4g}{u} (fixed)"
        lines.append(txt)
    return lines


def _panel(top, bot, ds, kind, o, params):
    """Data and fit of observable ``o`` (top) and its residuals (bottom)."""
    y, fit, res = ds[o], ds[f"{o}_fit"], ds[f"{o}_residual"]
    model = res.attrs.get("noise_model", "relative" if res.attrs.get("units") == "1" else "absolute")
    relative = model == "relative"
    if model == "mixed":
        # the standard deviation varies along the curve: plot residual / sd
        res = ds[f"{o}_residual_normalised"]
    if kind == "flow_curve":
        x = ds["gdot"].values
        series = [(None, x, y.values, fit.values, res.values)]
        xlabel = rf"$\dot\gamma$ [{ds['gdot'].attrs.get('units', '')}]"
    else:
        lev = "sigma_ext" if kind == "creep" else "gdot"
        series = [(float(v), ds["t"].values, y.values[i], fit.values[i], res.values[i])
                  for i, v in enumerate(ds[lev].values)]
        xlabel = rf"$t$ [{ds['t'].attrs.get('units', '')}]"
    n = len(series)
    handles = []
    for i, (level, x, yi, fi, ri) in enumerate(series):
        color = cm.viridis(0.85 * i / max(n - 1, 1)) if n > 1 else "tab:blue"
        ok = np.isfinite(yi)
        top.plot(x[ok], yi[ok], "o", ms=2.5, mfc="none", mew=0.6, color=color, alpha=0.7)
        okf = np.isfinite(fi)
        top.plot(x[okf], fi[okf], "-", lw=1.3, color=color)
        bot.plot(x[ok], ri[ok], "o", ms=2.0, color=color, alpha=0.7)
        if level is not None:
            unit = (ds["sigma_ext"] if kind == "creep" else ds["gdot"]).attrs.get("units", "")
            sym = r"\sigma_{\rm ext}" if kind == "creep" else r"\dot\gamma"
            handles.append(Line2D([], [], color=color, marker="o", mfc="none", lw=1.3,
                                  label=rf"${sym}$ = {level:.4g} {unit}"))
    noise = float(ds[f"noise_{o}"])
    band = 1.0 if model == "mixed" else noise
    bot.axhspan(-band, band, color="0.85", zorder=0, lw=0)
    bot.axhline(0.0, color="0.3", lw=0.7)
    top.set_xscale("log")
    bot.set_xscale("log")
    if relative or (kind == "flow_curve" and np.all(ds[o].values[np.isfinite(ds[o].values)] > 0)):
        top.set_yscale("log")
    top.set_ylabel(f"{_AXIS[o]} [{y.attrs.get('units', '')}]")
    bot.set_ylabel(r"$\ln(\mathrm{data}/\mathrm{fit})$" if relative
                   else "(data − fit) / sd" if model == "mixed"
                   else f"data − fit [{res.attrs.get('units', '')}]")
    bot.set_xlabel(xlabel)
    extra = [Line2D([], [], ls="none", label=t) for t in params]
    if not ds.attrs.get("noise_estimated"):
        stat = rf"$\chi^2_\nu$ = {float(ds['chi2_red']):.3g}"
    elif model == "mixed":
        fl = float(ds[f"noise_{o}_floor"])
        stat = f"noise {100 * noise:.2g} % + {fl:.2g} {y.attrs.get('units', '')} (estimated)"
    elif relative:
        stat = f"noise {100 * noise:.2g} % (estimated)"
    else:
        stat = f"noise {noise:.3g} {res.attrs.get('units', '')} (estimated)"
    extra.append(Line2D([], [], ls="none", label=stat))
    top.legend(handles=handles + extra, fontsize=6.5, frameon=False, loc="best",
               handlelength=1.2)


def plot_fit(ds, title=None):
    """Figure of a fit result (:func:`hlcreep.fit_creep`, ``fit_startup``, ``fit_flow_curve``).

    One column per observable; top: data (points) and the fitted model (lines) per
    curve, bottom: residuals (ln(data/fit) for relative errors, data - fit for
    absolute ones) with the +-1 noise band."""
    kind = ds.attrs["kind"]
    obs = [o for o in ("gdot", "gamma", "sigma") if f"{o}_fit" in ds]
    fig, axes = plt.subplots(2, len(obs), figsize=(5.2 * len(obs), 5.4), sharex="col",
                             gridspec_kw={"height_ratios": (3, 1.3)}, layout="constrained",
                             squeeze=False)
    for j, o in enumerate(obs):
        _panel(axes[0, j], axes[1, j], ds, kind, o, parameter_lines(ds) if j == 0 else [])
    src = ds.attrs.get("source", "")
    ttl = title or f"HL fit: {kind.replace('_', ' ')}" + (f" ({src})" if src else "")
    if not ds.attrs.get("success", 1):
        ttl += " — not converged"
    fig.suptitle(ttl, fontsize=9)
    tidy_log_axes(fig)
    return fig


def save_fit_plot(ds, path, title=None):
    """Write the figure of a fit to ``path`` (png or pdf, reproducible metadata)."""
    fig = plot_joint(ds, title=title) if ds.attrs.get("kind") == "joint" else plot_fit(ds, title=title)
    meta = {"CreationDate": None} if str(path).endswith(".pdf") else {"Software": None}
    fig.savefig(path, dpi=150, metadata=meta)
    plt.close(fig)
    return path


def _part(ds, info):
    """The variables of one data set of a joint result, in the single-fit layout."""
    pre = info["prefix"]
    names = [n for n in ds.data_vars if n.startswith(pre)]
    sub = ds[names]
    sub = sub.rename({n: n[len(pre):] for n in names})
    dims = {d: d[len(pre):] for d in sub.dims if d.startswith(pre)}
    sub = sub.rename(dims).copy()
    sub.attrs = dict(ds.attrs, kind=info["kind"])
    return sub


def plot_comparison(ax, bot, ds):
    """The steady points with the HL and Herschel–Bulkley curves (top) and residuals (bottom)."""
    g = ds["steady_gdot"].values
    s = ds["steady_sigma"].values
    ax.plot(g, s, "o", ms=3, mfc="none", color="k", label="steady points")
    styles = {"hl_joint": ("tab:blue", "-", "HL (fit)"), "hl": ("tab:green", ":", "HL (flow curve only)"),
              "hb": ("tab:red", "--", "Herschel–Bulkley")}
    for key, (c, ls, lab) in styles.items():
        if f"steady_sigma_{key}" not in ds:
            continue
        m = ds[f"steady_sigma_{key}"].values
        aic = float(ds[f"aic_{key}"])
        ax.plot(g, m, ls, color=c, lw=1.3, label=f"{lab}: AIC {aic:.1f}, rms {100 * float(ds[f'rms_{key}']):.1f} %")
        bot.plot(g, ds[f"steady_residual_{key}"].values, "o", ms=2.5, color=c, alpha=0.8)
    bot.axhline(0.0, color="0.3", lw=0.7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    bot.set_xscale("log")
    u = ds["steady_sigma"].attrs.get("units", "")
    ax.set_ylabel(rf"steady $\sigma$ [{u}]")
    rel = ds["steady_residual_hb"].attrs.get("noise_model") == "relative"
    bot.set_ylabel(r"$\ln(\mathrm{data}/\mathrm{model})$" if rel else f"data − model [{u}]")
    bot.set_xlabel(rf"$\dot\gamma$ [{ds['steady_gdot'].attrs.get('units', '')}]")
    ax.legend(fontsize=6.5, frameon=False, loc="best")
    ax.set_title(str(ds["delta_aic"].attrs.get("verdict", "")), fontsize=8)


def plot_joint(ds, title=None):
    """Figure of a joint fit (:func:`hlcreep.fit`): one column per observable of each
    data set (data and fit above, residuals below), and the comparison with
    Herschel–Bulkley on the steady points in the last column."""
    import json

    infos = ds.attrs["datasets"]
    infos = json.loads(infos) if isinstance(infos, str) else infos
    panels = [(info, o) for info in infos for o in info["observables"]]
    ncol = len(panels) + ("steady_sigma" in ds)
    fig, axes = plt.subplots(2, ncol, figsize=(4.6 * ncol, 5.4), gridspec_kw={"height_ratios": (3, 1.3)},
                             layout="constrained", squeeze=False)
    for j, (info, o) in enumerate(panels):
        sub = _part(ds, info)
        for n in ("chi2_red",):
            sub[n] = ds[n]
        _panel(axes[0, j], axes[1, j], sub, info["kind"], o, parameter_lines(ds) if j == 0 else [])
        axes[0, j].set_title(f"{info['prefix'][:-1]}: {info['kind'].replace('_', ' ')}"
                             + (f" ({info['source']})" if info.get("source") else ""), fontsize=8)
    if "steady_sigma" in ds:
        plot_comparison(axes[0, -1], axes[1, -1], ds)
    fig.suptitle(title or f"HL joint fit of {len(infos)} data sets", fontsize=9)
    tidy_log_axes(fig)
    return fig
