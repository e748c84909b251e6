"""Creep time series: fig1a, fig1b (gdot(t), inset gamma(t)), fig2b (gdot_q vs gdot),
figS1b (creep curves around the static yield stress)."""

from __future__ import annotations

import numpy as np
from matplotlib import cm

from ._common import LABEL, direct_value, figure, has_point, inset, note, positive, sel, values


def _curves(ax, creep, points, label_fmt, with_gamma=None):
    cmap = cm.viridis
    n = max(len(points), 1)
    drawn = 0
    for i, (pt, lab) in enumerate(points):
        if not has_point(creep, **pt):
            continue
        run = sel(creep, **pt)
        t, g = positive(run["t"], run["gdot"])
        if t.size == 0:
            continue
        color = cmap(0.9 * i / max(n - 1, 1))
        ax.loglog(t, g, color=color, label=label_fmt.format(lab))
        drawn += 1
        if with_gamma is not None and "gamma" in run:
            tg, gg = positive(run["t"], run["gamma"])
            with_gamma.loglog(tg, gg, color=color, lw=0.9)
    return drawn


def _gamma_inset(ax):
    ins = inset(ax, (0.60, 0.10, 0.36, 0.32))
    ins.set_xlabel(LABEL["t"], fontsize=7, labelpad=1)
    ins.set_ylabel(LABEL["gamma"], fontsize=7, labelpad=1)
    ins.tick_params(labelsize=6)
    return ins


def _linear_guide(ins):
    """Dashed gamma ∝ t guide for the eye (the steady, fluid regime)."""
    lines = ins.get_lines()
    if not lines:
        return
    x = np.concatenate([ln.get_xdata() for ln in lines])
    y = np.concatenate([ln.get_ydata() for ln in lines])
    if x.size == 0:
        return
    t_hi = x.max()
    g_hi = y[np.argmax(x)]
    tt = np.array([t_hi / 1e3, t_hi])
    ins.loglog(tt, g_hi * tt / t_hi, "k--", lw=0.8, label=r"$\propto t$")


def _creep_panel(creep, pts, label_fmt, title):
    """gdot(t) curves for the given points, inset gamma(t) with a linear guide."""
    fig, ax = figure((4.8, 3.8))
    ins = _gamma_inset(ax)
    n = _curves(ax, creep, pts, label_fmt, with_gamma=ins)
    _linear_guide(ins)
    ax.set_xlabel(LABEL["t"])
    ax.set_ylabel(LABEL["gdot"])
    ax.set_title(title, fontsize=9)
    if n:
        ax.legend(fontsize=7, loc="upper left", frameon=False)
    else:
        note(ax, "no runs")
    return fig


def plot_fig1a(creep, scene, **_):
    """gdot(t) at fixed s_d for several dsigma; inset gamma(t) with a linear guide."""
    a = values(scene, "alpha", "creep")[0]
    s = values(scene, "s_d", "creep")[0]
    pts = [({"alpha": a, "s_d": s, "dsigma": d}, d) for d in values(scene, "dsigma", "creep")]
    return _creep_panel(creep, pts, r"$\Delta\sigma={:.2f}$", rf"$\alpha={a:g}$, $s_d={s:g}$")


def plot_fig1b(creep, scene, **_):
    """gdot(t) at fixed dsigma for several s_d; inset gamma(t) with a linear guide."""
    a = values(scene, "alpha", "creep")[0]
    d = values(scene, "dsigma", "creep")[0]
    pts = [({"alpha": a, "s_d": s, "dsigma": d}, s) for s in values(scene, "s_d", "creep")]
    return _creep_panel(creep, pts, r"$s_d={:.2f}$", rf"$\alpha={a:g}$, $\Delta\sigma={d:g}$")


def plot_fig2b(first_activation, scene, creep_features=None, **_):
    """gdot_q(t) (dashed, first activations only) against the full gdot(t) (solid)."""
    fig, ax = figure()
    fa = first_activation
    k = 0
    for a in values(scene, "alpha", "first_activation"):
        for s in values(scene, "s_d", "first_activation"):
            for d in values(scene, "dsigma", "first_activation"):
                pt = {"alpha": a, "s_d": s, "dsigma": d}
                if not has_point(fa, **pt):
                    continue
                run = sel(fa, **pt)
                color = f"C{k}"
                lab = rf"$\alpha={a:g}$, $s_d={s:g}$, $\Delta\sigma={d:g}$"
                ax.loglog(*positive(run["t"], run["gdot"]), "-", color=color,
                          label=r"$\dot\gamma$ " + lab)
                if "gdot_q" in run:
                    ax.loglog(*positive(run["t"], run["gdot_q"]), "--", color=color,
                              label=r"$\dot\gamma_q$")
                if creep_features is not None and has_point(creep_features, **pt):
                    f = sel(creep_features, **pt)
                    for name, ls, tex in (("tau_m", ":", r" $\tau_m$"),
                                          ("tau_f", "-.", r" $\tau_f$")):
                        v = float(f[name])
                        if np.isfinite(v):
                            ax.axvline(v, color=color, ls=ls, lw=0.8)
                            ax.text(v, 0.02, tex, transform=ax.get_xaxis_transform(),
                                    fontsize=7)
                k += 1
    ax.set_xlabel(LABEL["t"])
    ax.set_ylabel(r"$\dot\gamma,\ \dot\gamma_q\ [1/\tau]$")
    if k:
        ax.legend(fontsize=7, frameon=False, loc="best")
    else:
        note(ax, "no runs")
    return fig


def _tail_exponent(t, g, span=10.0):
    """OLS slope of -ln gdot against ln t over the last decade of a curve (NaN if short)."""
    t, g = positive(t, g)
    if t.size < 5:
        return np.nan
    sel_ = t >= t[-1] / span
    if sel_.sum() < 5:
        return np.nan
    return float(-np.polyfit(np.log(t[sel_]), np.log(g[sel_]), 1)[0])


def plot_figS1b(creep, scene, fits=None, creep_features=None, static_yield=None, **_):
    """Creep curves at (alpha, s_d) for dsigma from the bottom to the top. Solid: above the
    direct sigma_y^S (fluidise); dashed: below it, where the sharp model decays like a
    power law (the paper saw an exponential); the dotted guide is t^-nu with nu the
    OLS exponent of the sub-threshold curves over their last decade (median)."""
    a = values(scene, "alpha", "creep")[0]
    s = values(scene, "s_d", "creep")[0]
    fig, ax = figure((4.8, 3.8))
    S_dir = direct_value(fits, static_yield, "sigma_y_s_direct", a, s)
    cmap = cm.viridis
    dsig = values(scene, "dsigma", "creep")
    n, nus, tails = 0, [], []
    for i, d in enumerate(dsig):
        pt = {"alpha": a, "s_d": s, "dsigma": d}
        if not has_point(creep, **pt):
            continue
        run = sel(creep, **pt)
        t, g = positive(run["t"], run["gdot"])
        if t.size == 0:
            continue
        # per-run sigma_y (a cube may have broadcast it over t)
        sy = float(np.nanmax(run["sigma_y"].values)) if "sigma_y" in run else \
            direct_value(fits, static_yield, "sigma_y", a, s)
        below = np.isfinite(S_dir) and np.isfinite(sy) and sy + d < S_dir
        color = cmap(0.9 * i / max(len(dsig) - 1, 1))
        ax.loglog(t, g, "--" if below else "-", color=color, lw=0.9,
                  label=rf"$\sigma^{{\rm ext}}-\sigma_y={d:.2f}$")
        n += 1
        if below:
            nu = _tail_exponent(t, g)
            if np.isfinite(nu):
                nus.append(nu)
                tails.append((t, g))
    title = rf"$\alpha={a:g}$, $s_d={s:g}$"
    if np.isfinite(S_dir):
        sy = direct_value(fits, static_yield, "sigma_y", a, s)
        if not np.isfinite(sy) and fits is not None and "sigma_y" in fits and has_point(fits, alpha=a, s_d=s):
            sy = float(sel(fits, alpha=a, s_d=s)["sigma_y"])
        if np.isfinite(sy):
            title += rf"; direct $\sigma^S_y-\sigma_y={S_dir - sy:.4f}$"
    if fits is not None and has_point(fits, alpha=a, s_d=s) and "sigma_y_s" in fits:
        f = sel(fits, alpha=a, s_d=s)
        v = float(f["sigma_y_s"]) - float(f["sigma_y"])
        if np.isfinite(v):
            title += rf"; fit ${v:.3f}$"
    if nus:
        nu = float(np.median(nus))
        t, g = tails[0]  # the lowest sub-threshold curve: the guide a factor 10 below it
        t1 = t[-1]
        tt = np.array([t1 / 100.0, t1])
        g1 = g[-1] / 10.0
        ax.loglog(tt, g1 * (tt / t1) ** -nu, "k:", lw=1.2)
        ax.text(tt[0], g1 * 100.0 ** nu / 10.0, rf"$\propto t^{{-\nu}}$, $\nu={nu:.2f}$" + "\n"
                + rf"(last decade of the {len(nus)} dashed curves: {min(nus):.2f}-{max(nus):.2f})",
                fontsize=6, ha="left", va="top")
    ax.set_title(title, fontsize=8)
    ax.set_xlabel(LABEL["t"])
    ax.set_ylabel(LABEL["gdot"])
    if n:
        ax.legend(fontsize=5.5, loc="lower left", frameon=False, ncol=2)
    else:
        note(ax, "no runs")
    return fig
