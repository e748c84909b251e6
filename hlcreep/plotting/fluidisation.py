"""Fluidisation time and static yield stress: fig2a, fig2c, fig2d, figX_static_yield.

Inputs: ``creep_features`` (tau_f, outcome over alpha, s_d, dsigma) and ``fits``
(over alpha, s_d: beta, beta_s, sigma_y_s with errors and the bracket
sigma_y_s_lo..sigma_y_s_hi, sigma_y). Arrested runs have tau_f = +inf and are not drawn.
The direct static yield stress (:func:`hlcreep.static_yield_stress`) is read from
``fits`` (``sigma_y_s_direct``, ``beta_s_direct``, ... as written by
:func:`hlcreep.analysis.merge_direct`) or from the optional ``static_yield`` cube
(:func:`hlcreep.static_yield_point` files combined); where present it is drawn
filled and the three-parameter fit open beside it.  Without either, the figures
are those of the fit alone.
"""

from __future__ import annotations

import numpy as np

from ._common import (
    ALPHA_COLORS,
    ALPHA_MARKERS,
    LABEL,
    SD_MARKERS,
    direct_value,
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


def plot_fig2c(creep_features, fits, scene, static_yield=None, **_):
    """tau_f against dsigma_s = sigma_ext - sigma_y^S per s_d: filled against the direct
    sigma_y^S with the two-parameter power law (solid; the near-threshold points of the
    static-yield cube as small dots), open against the fitted sigma_y^S with the
    three-parameter fit (dashed)."""
    a = _panel_alpha(scene)
    fig, ax = figure((4.8, 3.8))
    n = 0
    for i, s in enumerate(values(scene, "s_d", "creep")):
        d, tf = _tau_f_points(creep_features, a, s, values(scene, "dsigma", "creep"))
        sy = _fit_value(fits, "sigma_y", a, s)
        if not np.isfinite(sy):
            sy = direct_value(fits, static_yield, "sigma_y", a, s)
        color = f"C{i % 10}"
        mk = SD_MARKERS[i % len(SD_MARKERS)]
        drawn = False
        S_dir = direct_value(fits, static_yield, "sigma_y_s_direct", a, s)
        if np.isfinite(S_dir):
            x, y = positive(sy + d, tf) if d.size else (np.array([]), np.array([]))
            x, y = positive(x - S_dir, y)
            xs_all = list(x)
            if x.size:
                ax.loglog(x, y, mk, ms=4, color=color, label=rf"$s_d={s:.2f}$")
                drawn = True
            if static_yield is not None and has_point(static_yield, alpha=a, s_d=s) \
                    and "tau_f" in static_yield and "dsigma_s" in static_yield:
                pt = sel(static_yield, alpha=a, s_d=s)
                xk, yk = positive(pt["dsigma_s"], pt["tau_f"])
                if xk.size:
                    ax.loglog(xk, yk, ".", ms=3, color=color,
                              label=None if drawn else rf"$s_d={s:.2f}$")
                    xs_all += list(xk)
                    drawn = True
            A = direct_value(fits, static_yield, "A_direct", a, s)
            bs = direct_value(fits, static_yield, "beta_s_direct", a, s)
            if np.isfinite(A) and np.isfinite(bs) and xs_all:
                xx = np.geomspace(min(xs_all), max(xs_all), 30)
                ax.loglog(xx, A * xx**-bs, "-", color=color, lw=0.6)
        S_fit = _fit_value(fits, "sigma_y_s", a, s)
        if np.isfinite(S_fit) and d.size:
            x, y = positive(sy + d - S_fit, tf)
            if x.size:
                ax.loglog(x, y, mk, ms=4, mfc="none", color=color, alpha=0.6,
                          label=None if drawn else rf"$s_d={s:.2f}$ (fit)")
                A = _fit_value(fits, "A_s", a, s)
                bs = _fit_value(fits, "beta_s", a, s)
                if np.isfinite(A) and np.isfinite(bs):
                    xx = np.geomspace(x.min(), x.max(), 20)
                    ax.loglog(xx, A * xx**-bs, "--", color=color, lw=0.5, alpha=0.6)
                drawn = True
        n += drawn
    ax.set_xlabel(LABEL["dsigma_s"])
    ax.set_ylabel(LABEL["tau_f"])
    ax.set_title(rf"$\alpha={a:g}$; filled: direct $\sigma_y^S$, open: fitted", fontsize=9)
    if n:
        ax.legend(fontsize=6, loc="lower left", frameon=False)
    else:
        note(ax, "no static-yield values")
    return fig


def _direct_static_yield(ax, fits, static_yield, scene, *, name="sigma_y_s_direct", marker=None,
                         line=False, label_suffix=""):
    """Direct sigma_y^S - sigma_y against s_d/(sigma_c - sigma_y): filled symbols with error
    bars (half bracket + numerical error), per alpha; ``line`` joins them instead."""
    n = 0
    for k, a in enumerate(values(scene, "alpha", "creep")):
        xs, ys, es = [], [], []
        for s in values(scene, "s_d", "creep"):
            v = direct_value(fits, static_yield, name, a, s)
            sy = _fit_value(fits, "sigma_y", a, s)
            if not np.isfinite(sy):
                sy = direct_value(fits, static_yield, "sigma_y", a, s)
            if not (np.isfinite(v) and np.isfinite(sy)):
                continue
            lo = direct_value(fits, static_yield, f"{name}_lo", a, s)
            hi = direct_value(fits, static_yield, f"{name}_hi", a, s)
            en = direct_value(fits, static_yield, f"{name}_err_num", a, s)
            xs.append(s / (1 - sy))
            ys.append(v - sy)
            es.append(np.nan_to_num(0.5 * (hi - lo)) + np.nan_to_num(en))
        if not xs:
            continue
        color = ALPHA_COLORS.get(a, f"C{k}")
        mk = marker or ALPHA_MARKERS.get(a, "o")
        if line:
            ax.plot(xs, ys, "-", color=color, lw=1.0, marker=mk, ms=3,
                    label=rf"$\alpha={a:g}$ {label_suffix}".strip())
        else:
            ax.errorbar(xs, ys, yerr=es, fmt=mk, ms=4, color=color, mfc=color, lw=0.6,
                        label=rf"$\alpha={a:g}$ {label_suffix}".strip())
        n += 1
    return n


def _static_yield(ax, fits, scene, *, bracket=False, filled=False, name="sigma_y_s",
                  label_suffix=None, faint=False):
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
        suffix = label_suffix if label_suffix is not None else (" fit" if bracket else "")
        ax.errorbar(xs, ys, yerr=np.nan_to_num(es), fmt=ALPHA_MARKERS.get(a, "o"), ms=4,
                    mfc=color if filled else "none", color=color, lw=0.6,
                    alpha=0.55 if faint else 1.0, label=rf"$\alpha={a:g}$" + suffix)
        if bracket:
            lo, hi = np.array(lo), np.array(hi)
            ok = np.isfinite(lo) & np.isfinite(hi)
            # the bracket [largest arrested, smallest fluidised] drawn just beside the fit
            dx = 0.006 * (1 + k)
            ax.vlines(xs[ok] + dx, lo[ok], hi[ok], color=color, lw=2.0, alpha=0.45,
                      label=rf"$\alpha={a:g}$ bracket" if ok.any() else None)
        n += 1
    return n


def _has_direct(fits, static_yield):
    return (fits is not None and "sigma_y_s_direct" in fits) or (
        static_yield is not None and "sigma_y_s" in static_yield)


def _beta_s_inset(ax, fits, static_yield, scene):
    """Inset beta_s against s_d/(sigma_c - sigma_y): direct two-parameter (filled) and the
    three-parameter fit (open)."""
    ins = _param_inset(ax, fits, scene, "beta_s", True, r"$\beta_s$")
    for k, a in enumerate(values(scene, "alpha", "creep")):
        xs, ys, es = [], [], []
        for s in values(scene, "s_d", "creep"):
            b = direct_value(fits, static_yield, "beta_s_direct", a, s)
            sy = _fit_value(fits, "sigma_y", a, s)
            if not np.isfinite(sy):
                sy = direct_value(fits, static_yield, "sigma_y", a, s)
            if np.isfinite(b) and np.isfinite(sy):
                xs.append(s / (1 - sy))
                ys.append(b)
                es.append(np.hypot(np.nan_to_num(direct_value(fits, static_yield, "beta_s_direct_err", a, s)),
                                   np.nan_to_num(direct_value(fits, static_yield, "beta_s_direct_err_sys", a, s))))
        if xs:
            color = ALPHA_COLORS.get(a, f"C{k}")
            ins.errorbar(xs, ys, yerr=es, fmt=ALPHA_MARKERS.get(a, "o"), ms=3, color=color,
                         mfc=color, lw=0.6)
    return ins


def plot_fig2d(fits, scene, static_yield=None, **_):
    """sigma_y^S - sigma_y against s_d/(sigma_c - sigma_y): direct (filled, error bar = half
    bracket + numerical error) and fitted (open); inset beta_s both ways."""
    fig, ax = figure((4.8, 3.8))
    direct = _has_direct(fits, static_yield)
    n = _direct_static_yield(ax, fits, static_yield, scene) if direct else 0
    n += _static_yield(ax, fits, scene, label_suffix=" fit" if direct else "", faint=direct)
    ax.set_xlabel(LABEL["s_d_norm"])
    ax.set_ylabel(LABEL["sigma_y_s"])
    ax.axhline(0, color="0.7", lw=0.5)
    if direct:
        ax.set_title("filled: direct (bisection); open: three-parameter fit", fontsize=8)
    if n:
        ax.legend(fontsize=6, loc="lower left", frameon=False, ncol=2 if direct else 1)
    else:
        note(ax, "no static-yield values")
    _beta_s_inset(ax, fits, static_yield, scene)
    return fig


def plot_figX_static_yield(fits, scene, creep_features=None, static_yield=None, **_):
    """Beyond the paper: sigma_y^S - sigma_y down to s_d = 0.10: the direct value (filled,
    bisection), the fitted value with its error bar (open) and, beside it, the bracket
    between the largest arrested and the smallest fluidised sigma_ext of the sweep. The
    s_d = 0 limit sigma_y^S = sigma_c is marked at the left edge."""
    fig, ax = figure((5.2, 4.0))
    direct = _has_direct(fits, static_yield)
    n = _direct_static_yield(ax, fits, static_yield, scene, label_suffix="direct") if direct else 0
    n += _static_yield(ax, fits, scene, bracket=True, faint=direct)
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
