"""Fluidisation time and static yield stress: fig2a, fig2c, fig2d, figX_static_yield.

Inputs: ``creep_features`` (tau_f, outcome over alpha, s_d, dsigma) and ``fits``
(over alpha, s_d: beta, beta_s, sigma_y_s with errors and the bracket
sigma_y_s_lo..sigma_y_s_hi, sigma_y). Arrested runs have tau_f = +inf and are not drawn.
"""

from __future__ import annotations

import numpy as np

from ._common import (
    ALPHA_COLORS,
    ALPHA_MARKERS,
    LABEL,
    SD_MARKERS,
    figure,
    has_point,
    inset,
    note,
    positive,
    sel,
    values,
)


def _tau_f_points(feat, a, s, dsigmas):
    ds, tf = [], []
    for d in dsigmas:
        pt = {"alpha": a, "s_d": s, "dsigma": d}
        if has_point(feat, **pt):
            v = float(sel(feat, **pt)["tau_f"])
            if np.isfinite(v) and v > 0:
                ds.append(d)
                tf.append(v)
    return np.array(ds), np.array(tf)


def _fit_value(fits, name, a, s):
    if fits is None or name not in fits or not has_point(fits, alpha=a, s_d=s):
        return np.nan
    return float(sel(fits, alpha=a, s_d=s)[name])


def _panel_alpha(scene):
    alphas = values(scene, "alpha", "creep")
    return float(scene.get("plot", {}).get("panel_alpha", alphas[len(alphas) // 2]))


def _param_inset(ax, fits, scene, name, xnorm, ylabel):
    ins = inset(ax, (0.60, 0.60, 0.36, 0.36))
    drawn = False
    for a in values(scene, "alpha", "creep"):
        if fits is None or name not in fits:
            break
        sy = _fit_value(fits, "sigma_y", a, values(scene, "s_d", "creep")[0])
        xs, ys, es = [], [], []
        for s in values(scene, "s_d", "creep"):
            v = _fit_value(fits, name, a, s)
            if np.isfinite(v):
                xs.append(s / (1 - sy) if xnorm else s)
                ys.append(v)
                es.append(_fit_value(fits, f"{name}_err", a, s))
        if xs:
            ins.errorbar(xs, ys, yerr=np.nan_to_num(es), fmt=ALPHA_MARKERS.get(a, "o"),
                         ms=3, mfc="none", color=ALPHA_COLORS.get(a), lw=0.6,
                         label=rf"$\alpha={a:g}$")
            drawn = True
    ins.set_xlabel(LABEL["s_d_norm"] if xnorm else LABEL["s_d"], fontsize=7, labelpad=1)
    ins.set_ylabel(ylabel, fontsize=7, labelpad=1)
    ins.tick_params(labelsize=6)
    if drawn:
        ins.legend(fontsize=5, frameon=False)
    return ins


def plot_fig2a(creep_features, fits, scene, **_):
    """tau_f against dsigma (log-log) per s_d at the panel alpha; inset beta vs s_d."""
    a = _panel_alpha(scene)
    fig, ax = figure((4.8, 3.8))
    n = 0
    for i, s in enumerate(values(scene, "s_d", "creep")):
        d, tf = _tau_f_points(creep_features, a, s, values(scene, "dsigma", "creep"))
        if d.size:
            ax.loglog(d, tf, SD_MARKERS[i % len(SD_MARKERS)] + "-", ms=4, mfc="none",
                      lw=0.6, label=rf"$s_d={s:.2f}$")
            n += 1
    ax.set_xlabel(LABEL["dsigma"])
    ax.set_ylabel(LABEL["tau_f"])
    ax.set_title(rf"$\alpha={a:g}$", fontsize=9)
    if n:
        ax.legend(fontsize=6, loc="lower left", frameon=False)
    else:
        note(ax, "no fluidised runs")
    _param_inset(ax, fits, scene, "beta", False, r"$\beta$")
    return fig


def plot_fig2c(creep_features, fits, scene, **_):
    """tau_f against dsigma_s = sigma_ext - sigma_y^S, with the power-law fits."""
    a = _panel_alpha(scene)
    fig, ax = figure((4.8, 3.8))
    n = 0
    for i, s in enumerate(values(scene, "s_d", "creep")):
        d, tf = _tau_f_points(creep_features, a, s, values(scene, "dsigma", "creep"))
        sy = _fit_value(fits, "sigma_y", a, s)
        syS = _fit_value(fits, "sigma_y_s", a, s)
        if not d.size or not np.isfinite(syS):
            continue
        x, y = positive(sy + d - syS, tf)
        if not x.size:
            continue
        color = f"C{i % 10}"
        ax.loglog(x, y, SD_MARKERS[i % len(SD_MARKERS)], ms=4, mfc="none", color=color,
                  label=rf"$s_d={s:.2f}$")
        A = _fit_value(fits, "A_s", a, s)
        bs = _fit_value(fits, "beta_s", a, s)
        if np.isfinite(A) and np.isfinite(bs):
            xx = np.geomspace(x.min(), x.max(), 20)
            ax.loglog(xx, A * xx**-bs, "-", color=color, lw=0.6)
        n += 1
    ax.set_xlabel(LABEL["dsigma_s"])
    ax.set_ylabel(LABEL["tau_f"])
    ax.set_title(rf"$\alpha={a:g}$; lines: $\tau_f=A\,\Delta\sigma_s^{{-\beta_s}}$", fontsize=9)
    if n:
        ax.legend(fontsize=6, loc="lower left", frameon=False)
    else:
        note(ax, "no static-yield fits")
    return fig


def _static_yield(ax, fits, scene, *, bracket=False, filled=False, name="sigma_y_s"):
    n = 0
    for k, a in enumerate(values(scene, "alpha", "creep")):
        xs, ys, es, lo, hi = [], [], [], [], []
        for s in values(scene, "s_d", "creep"):
            sy = _fit_value(fits, "sigma_y", a, s)
            v = _fit_value(fits, name, a, s)
            b_lo = _fit_value(fits, f"{name}_lo", a, s)
            b_hi = _fit_value(fits, f"{name}_hi", a, s)
            if not (np.isfinite(v) or (bracket and np.isfinite(b_lo + b_hi))):
                continue
            xs.append(s / (1 - sy))
            ys.append(v - sy)
            es.append(_fit_value(fits, f"{name}_err", a, s))
            lo.append(b_lo - sy)
            hi.append(b_hi - sy)
        if not xs:
            continue
        xs, ys = np.array(xs), np.array(ys)
        color = ALPHA_COLORS.get(a, f"C{k}")
        ax.errorbar(xs, ys, yerr=np.nan_to_num(es), fmt=ALPHA_MARKERS.get(a, "o"), ms=4,
                    mfc=color if filled else "none", color=color, lw=0.6,
                    label=rf"$\alpha={a:g}$" + (" fit" if bracket else ""))
        if bracket:
            lo, hi = np.array(lo), np.array(hi)
            ok = np.isfinite(lo) & np.isfinite(hi)
            # the bracket [largest arrested, smallest fluidised] drawn just beside the fit
            dx = 0.006 * (1 + k)
            ax.vlines(xs[ok] + dx, lo[ok], hi[ok], color=color, lw=2.0, alpha=0.45,
                      label=rf"$\alpha={a:g}$ bracket" if ok.any() else None)
        n += 1
    return n


def plot_fig2d(fits, scene, **_):
    """sigma_y^S - sigma_y against s_d/(sigma_c - sigma_y); inset beta_s."""
    fig, ax = figure((4.8, 3.8))
    n = _static_yield(ax, fits, scene)
    ax.set_xlabel(LABEL["s_d_norm"])
    ax.set_ylabel(LABEL["sigma_y_s"])
    ax.axhline(0, color="0.7", lw=0.5)
    if n:
        ax.legend(fontsize=7, loc="lower left", frameon=False)
    else:
        note(ax, "no static-yield fits")
    _param_inset(ax, fits, scene, "beta_s", True, r"$\beta_s$")
    return fig


def plot_figX_static_yield(fits, scene, creep_features=None, **_):
    """Beyond the paper: sigma_y^S - sigma_y down to s_d = 0.10, the fitted value with its
    error bar and, beside it, the bracket between the largest arrested and the smallest
    fluidised sigma_ext. The paper's s_d = 0 limit sigma_y^S = sigma_c is the dotted line."""
    fig, ax = figure((5.2, 4.0))
    n = _static_yield(ax, fits, scene, bracket=True)
    ax.set_xlabel(LABEL["s_d_norm"])
    ax.set_ylabel(LABEL["sigma_y_s"])
    ax.axhline(0, color="0.7", lw=0.5)
    # s_d -> 0: sigma_y^S -> sigma_c, i.e. sigma_y^S - sigma_y -> 1 - sigma_y (per alpha)
    for k, a in enumerate(values(scene, "alpha", "creep")):
        sy = _fit_value(fits, "sigma_y", a, values(scene, "s_d", "creep")[0])
        if np.isfinite(sy):
            ax.plot([0], [1 - sy], ALPHA_MARKERS.get(a, "o"), color=ALPHA_COLORS.get(a),
                    ms=5, mfc="none", mew=0.5, ls="none")
    ax.set_xlim(left=0)
    ax.set_title(r"$s_d\geq0.10$, $\Delta\sigma\geq0.02$ (paper: $s_d\geq0.22$, "
                 r"$\Delta\sigma\geq0.12$); at $s_d=0$: $\sigma_c-\sigma_y$", fontsize=8)
    if n:
        ax.legend(fontsize=6, loc="upper right", frameon=False, ncol=2)
    else:
        note(ax, "no static-yield fits")
    return fig
