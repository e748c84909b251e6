"""Start-up (imposed gdot) and the stress overshoot: figS2a, figS2b, figS2c, figS2d."""

from __future__ import annotations

import numpy as np
from matplotlib import cm

from ._common import (
    ALPHA_COLORS,
    ALPHA_MARKERS,
    LABEL,
    SD_MARKERS,
    figure,
    has_point,
    inset,
    note,
    sel,
    valid,
    values,
)
from .fluidisation import _static_yield


def _stress_strain(ax, startup, pts, fmt):
    n = 0
    for i, (pt, lab) in enumerate(pts):
        if not has_point(startup, **pt):
            continue
        run = sel(startup, **pt)
        gamma = run["gamma"] if "gamma" in run else run["t"] * pt["gdot"]
        x, y = valid(gamma, run["sigma"])
        if x.size:
            ax.plot(x, y, color=cm.plasma(0.85 * i / max(len(pts) - 1, 1)),
                    label=fmt.format(lab))
            n += 1
    ax.set_xlabel(LABEL["gamma"])
    ax.set_ylabel(LABEL["sigma"])
    if n:
        ax.legend(fontsize=6, frameon=False, loc="lower right")
    else:
        note(ax, "no runs")


def plot_figS2a(startup, scene, **_):
    """Stress-strain curves at fixed gdot, s_d from the top to the bottom."""
    a = values(scene, "alpha", "startup")[0]
    g = values(scene, "gdot", "startup")[0]
    fig, ax = figure()
    pts = [({"alpha": a, "s_d": s, "gdot": g}, s) for s in values(scene, "s_d", "startup")]
    _stress_strain(ax, startup, pts, r"$s_d={:.2f}$")
    ax.set_title(rf"$\alpha={a:g}$, $\dot\gamma=10^{{{np.log10(g):.1f}}}$", fontsize=9)
    return fig


def plot_figS2b(startup, scene, **_):
    """Stress-strain curves at fixed s_d, gdot from the top to the bottom."""
    a = values(scene, "alpha", "startup")[0]
    s = values(scene, "s_d", "startup")[0]
    fig, ax = figure()
    pts = [({"alpha": a, "s_d": s, "gdot": g}, np.log10(g))
           for g in values(scene, "gdot", "startup")[::-1]]
    _stress_strain(ax, startup, pts, r"$\dot\gamma=10^{{{:.1f}}}$")
    ax.set_title(rf"$\alpha={a:g}$, $s_d={s:g}$", fontsize=9)
    return fig


def plot_figS2c(startup_features, fits, scene, **_):
    """sigma_o - sigma_o^S against gdot (log-log) per s_d; inset the raw sigma_o(gdot)."""
    alphas = values(scene, "alpha", "startup")
    a = float(scene.get("plot", {}).get("panel_alpha", alphas[0]))
    fig, ax = figure((4.8, 3.8))
    ins = inset(ax, (0.62, 0.14, 0.34, 0.34))
    n = 0
    gd = values(scene, "gdot", "startup")
    for i, s in enumerate(values(scene, "s_d", "startup")):
        xs, so = [], []
        for g in gd:
            pt = {"alpha": a, "s_d": s, "gdot": g}
            if has_point(startup_features, **pt):
                v = float(sel(startup_features, **pt)["sigma_o"])
                if np.isfinite(v):
                    xs.append(g)
                    so.append(v)
        if not xs:
            continue
        xs, so = np.array(xs), np.array(so)
        mk = SD_MARKERS[i % len(SD_MARKERS)]
        color = f"C{i % 10}"
        ins.semilogx(xs, so, mk, ms=2.5, mfc="none", color=color)
        soS = np.nan
        if fits is not None and "sigma_o_s" in fits and has_point(fits, alpha=a, s_d=s):
            soS = float(sel(fits, alpha=a, s_d=s)["sigma_o_s"])
        if np.isfinite(soS):
            ok = so - soS > 0
            ax.loglog(xs[ok], (so - soS)[ok], mk, ms=4, mfc="none", color=color,
                      label=rf"$s_d={s:.2f}$")
            n += 1
    ax.set_xlabel(LABEL["gdot"])
    ax.set_ylabel(r"$\sigma_o-\sigma_o^S\ [\sigma_c]$")
    ax.set_title(rf"$\alpha={a:g}$; fit $\sigma_o=\sigma_o^S+B\dot\gamma^n$", fontsize=9)
    ins.set_xlabel(LABEL["gdot"], fontsize=6, labelpad=1)
    ins.set_ylabel(r"$\sigma_o$", fontsize=6, labelpad=1)
    ins.tick_params(labelsize=5)
    if n:
        ax.legend(fontsize=6, frameon=False, loc="upper left")
    else:
        note(ax, "no overshoot fits")
    return fig


def plot_figS2d(fits, scene, static_yield=None, **_):
    """sigma_o^S - sigma_y (start-up, filled) against the direct sigma_y^S - sigma_y (creep
    bisection, line with crosses) and the fitted sigma_y^S - sigma_y (open, faint), against
    s_d/(sigma_c - sigma_y); alpha 0.2 blue, 0.3 green, 0.4 red."""
    from .fluidisation import _direct_static_yield, _has_direct

    fig, ax = figure()
    crp = {"sweeps": [sw for sw in scene["sweeps"] if sw["protocol"] == "creep"]}
    sup = {"sweeps": [dict(sw, protocol="creep") for sw in scene["sweeps"]
                      if sw["protocol"] == "startup"]}
    n = 0
    direct = _has_direct(fits, static_yield)
    if crp["sweeps"]:
        if direct:
            n += _direct_static_yield(ax, fits, static_yield, crp, marker="x", line=True,
                                      label_suffix=r"$\sigma_y^S$ direct")
        n += _static_yield(ax, fits, crp, name="sigma_y_s", faint=direct,
                           label_suffix=r" $\sigma_y^S$ fit" if direct else "")
    if sup["sweeps"] and "sigma_o_s" in fits:
        n += _static_yield(ax, fits, sup, name="sigma_o_s", filled=True,
                           label_suffix=r" $\sigma_o^S$" if direct else "")
    ax.set_xlabel(LABEL["s_d_norm"])
    ax.set_ylabel(r"$\sigma^S_y-\sigma_y$, $\sigma^S_o-\sigma_y$ (filled) $[\sigma_c]$")
    ax.axhline(0, color="0.7", lw=0.5)
    if n:
        handles, labels = ax.get_legend_handles_labels()
        ax.legend(handles, labels, fontsize=5, frameon=False, loc="upper right", ncol=2)
    else:
        note(ax, "no fits")
    return fig


__all__ = ["plot_figS2a", "plot_figS2b", "plot_figS2c", "plot_figS2d",
           "ALPHA_COLORS", "ALPHA_MARKERS"]
