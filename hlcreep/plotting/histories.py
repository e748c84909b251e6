"""Scenes beyond the paper, from loading-program runs: figX_aging, figX_recovery,
figX_relaxation, figX_laos.

Each ``plot_<scene>`` takes the scene's analysis Dataset (from
:mod:`hlcreep.analysis.histories`: the stage time series and the observables
together) and, optionally, the scene description; it never calls the solver.
Panels are laid out from the data: one per value of the scene's first axis
(stress or alpha) and the summary panels beside them.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib import cm
from matplotlib.cm import ScalarMappable
from matplotlib.colors import ListedColormap, LogNorm, Normalize

from ._common import note, plt, valid

#: lowest stress drawn on the log axes of the relaxation, relative to the largest
RELAX_FLOOR = 1e-8
#: default amplitudes of the Lissajous curves (the nearest swept ones are drawn)
LISSAJOUS_GAMMA0 = (0.1, 0.5, 2.0)


def _grid(n_top, n_bottom, size=(3.1, 2.6)):
    """A figure with ``n_top`` panels above ``n_bottom`` (0: one row only)."""
    ncols = max(n_top, n_bottom, 1)
    nrows = 2 if n_bottom else 1
    fig, axes = plt.subplots(nrows, ncols, figsize=(size[0] * ncols, size[1] * nrows),
                             layout="constrained", squeeze=False)
    for j in range(n_top, ncols):
        axes[0, j].remove()
    for j in range(n_bottom, ncols if n_bottom else 0):
        axes[1, j].remove()
    return fig, list(axes[0, :n_top]), list(axes[1, :n_bottom]) if n_bottom else []


_CMAP = ListedColormap(cm.viridis(np.linspace(0.0, 0.9, 256)))


def _colors(values):
    """Line colours for the values of a swept axis (log scale when they span a decade)
    and the ScalarMappable of a colour bar for them."""
    v = np.asarray(values, float)
    pos = v[np.isfinite(v) & (v > 0)]
    if pos.size and pos.max() / pos.min() >= 10:
        norm = LogNorm(pos.min(), pos.max())
    else:
        lo, hi = (float(np.nanmin(v)), float(np.nanmax(v))) if v.size else (0.0, 1.0)
        norm = Normalize(lo, hi if hi > lo else lo + 1.0)
    sm = ScalarMappable(norm=norm, cmap=_CMAP)
    return [sm.to_rgba(x) for x in v], sm


def _colorbar(fig, axes, sm, label):
    if axes:
        cb = fig.colorbar(sm, ax=axes, shrink=0.9, pad=0.01, aspect=25)
        cb.set_label(label, fontsize=8)
        cb.ax.tick_params(labelsize=7)


def _plot_valid(ax, x, y, *args, log=(False, False), **kw):
    x, y = valid(x, y)
    ok = np.ones(x.size, bool)
    if log[0]:
        ok &= x > 0
    if log[1]:
        ok &= y > 0
    if ok.any():
        ax.plot(x[ok], y[ok], *args, **kw)
        return True
    return False


def _fmt(v):
    return f"{v:.3g}"


def _no_data(axes):
    for ax in axes:
        if not ax.has_data():
            note(ax, "no data")


# ----------------------------------------------------------------------------- aging

def plot_figX_aging(aging, scene=None, **_):
    """Top: gdot(t') of the creep stage after the rest t_w, one panel per stress, one
    line per t_w (dashed: the Gaussian of the same tau_f at the oldest mapped t_w).
    Bottom: tau_f, the residual stress and the equivalent s_d against t_w."""
    ds = aging
    sigmas = ds["sigma_ext"].values
    tws = ds["t_w"].values
    fig, top, bottom = _grid(len(sigmas), 3)
    colors, sm = _colors(tws)
    t = ds["t"].values
    for ax, sig in zip(top, sigmas):
        sub = ds.sel(sigma_ext=sig)
        for c, tw in zip(colors, tws):
            _plot_valid(ax, t, sub["gdot"].sel(t_w=tw).values, color=c, lw=1.0, log=(True, True))
        if "gdot_equivalent" in sub and "s_d_equivalent" in sub:
            sd = sub["s_d_equivalent"].values
            ok = np.flatnonzero(np.isfinite(sd))
            if ok.size:
                j = int(ok[-1])
                _plot_valid(ax, t, sub["gdot_equivalent"].isel(t_w=j).values, "k--", lw=0.9,
                            label=rf"Gaussian $s_d={sd[j]:.3f}$", log=(True, True))
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"$t-t_w\ [\tau]$ (creep time)")
        ax.set_ylabel(r"$\dot\gamma\ [1/\tau]$")
        ax.set_title(rf"$\sigma^{{\rm ext}}={sig:g}$", fontsize=9)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=6, frameon=False, loc="best")
    _colorbar(fig, top, sm, r"$t_w\ [\tau]$")
    a_tf, a_sr, a_sd = bottom
    markers = "os^vD"
    for i, sig in enumerate(sigmas):
        sub = ds.sel(sigma_ext=sig)
        mk = markers[i % len(markers)] + "-"
        _plot_valid(a_tf, tws, sub["tau_f"].values, mk, ms=3, lw=0.7, mfc="none",
                    label=rf"$\sigma^{{\rm ext}}={sig:g}$", log=(True, True))
        _plot_valid(a_sr, tws, sub["sigma_residual"].values, mk, ms=3, lw=0.7, mfc="none",
                    log=(True, False))
        if "s_d_equivalent" in sub:
            _plot_valid(a_sd, tws, sub["s_d_equivalent"].values, mk, ms=3, lw=0.7, mfc="none",
                        log=(True, False))
    for ax in bottom:
        ax.set_xscale("log")
        ax.set_xlabel(r"$t_w\ [\tau]$")
    a_tf.set_yscale("log")
    a_tf.set_ylabel(r"$\tau_f\ [\tau]$ (creep time)")
    a_sr.set_ylabel(r"residual stress $\sigma(t_w)\ [\sigma_c]$")
    a_sd.set_ylabel(r"equivalent $s_d\ [\sigma_c]$")
    if a_tf.has_data():
        a_tf.legend(fontsize=6, frameon=False)
    a = ds.attrs
    fig.suptitle(rf"aged creep: $\alpha={a.get('alpha', math.nan):g}$, steady pre-shear, rest "
                 r"$t_w$, then $\sigma^{\rm ext}$", fontsize=9)
    _no_data(top + bottom)
    return fig


# ----------------------------------------------------------------------------- recovery

def plot_figX_recovery(recovery, scene=None, **_):
    """Top: the delayed recovered strain gamma_r(t') - sigma/G0 after the release, one
    panel per loading stress, one line per loading time.  Bottom: the final recovered
    strain (dashed: the elastic recoil sigma/G0), the recovered fraction of the
    strain, and the delayed part, against the loading time."""
    ds = recovery
    sigmas = ds["sigma_ext"].values
    tls = ds["t_load"].values
    fig, top, bottom = _grid(len(sigmas), 3)
    colors, sm = _colors(tls)
    t = ds["t"].values
    for ax, sig in zip(top, sigmas):
        sub = ds.sel(sigma_ext=sig)
        for c, tl in zip(colors, tls):
            _plot_valid(ax, t, sub["gamma_delayed"].sel(t_load=tl).values, color=c, lw=1.0,
                        log=(True, False))
        ax.set_xscale("log")
        ax.axhline(0.0, color="0.6", lw=0.6)
        ax.set_xlabel(r"$t'\ [\tau]$ since the release")
        ax.set_ylabel(r"$\gamma_r-\sigma/G_0$")
        title = rf"$\sigma={sig:g}$"
        if "elastic_recoil" in sub:
            title += rf"; elastic recoil $\sigma/G_0={float(sub['elastic_recoil'].max()):.3g}$"
        ax.set_title(title, fontsize=8)
    _colorbar(fig, top, sm, r"$t_{\rm load}\ [\tau]$")
    a_fin, a_frac, a_del = bottom
    markers = "os^vD"
    for i, sig in enumerate(sigmas):
        sub = ds.sel(sigma_ext=sig)
        color = f"C{i}"
        mk = markers[i % len(markers)]
        lab = rf"$\sigma={sig:g}$"
        _plot_valid(a_fin, tls, sub["gamma_recovered_final"].values, mk + "-", color=color, ms=3,
                    lw=0.7, mfc="none", label=lab, log=(True, False))
        if "elastic_recoil" in sub:
            a_fin.axhline(float(sub["elastic_recoil"].max()), color=color, ls="--", lw=0.6)
        _plot_valid(a_frac, tls, sub["recovered_fraction"].values, mk + "-", color=color, ms=3,
                    lw=0.7, mfc="none", log=(True, True))
        _plot_valid(a_del, tls, sub["gamma_delayed_final"].values, mk + "-", color=color, ms=3,
                    lw=0.7, mfc="none", log=(True, False))
        if "tau_f_loading" in sub:
            tf = float(sub["tau_f_loading"])
            if np.isfinite(tf):
                for ax in bottom:
                    ax.axvline(tf, color=color, ls=":", lw=0.7)
    for ax in bottom:
        ax.set_xscale("log")
        ax.set_xlabel(r"loading time $t_{\rm load}\ [\tau]$")
    a_fin.set_ylabel(r"final recovered strain $\gamma_{r,\infty}$")
    a_frac.set_yscale("log")
    a_frac.set_ylabel(r"$\gamma_{r,\infty}/\gamma_{\rm load}$")
    a_del.set_yscale("symlog", linthresh=1e-4)
    a_del.axhline(0.0, color="0.6", lw=0.6)
    a_del.set_ylabel(r"delayed part $\gamma_{r,\infty}-\sigma/G_0$")
    a_del.margins(y=0.1)
    if a_fin.has_data():
        a_fin.legend(fontsize=6, frameon=False, loc="lower right", bbox_to_anchor=(1.0, 0.1))
    a = ds.attrs
    fig.suptitle(rf"creep recovery: $\alpha={a.get('alpha', math.nan):g}$; dotted: $\tau_f$ of the "
                 "loading creep", fontsize=9)
    _no_data(top + bottom)
    return fig


# ----------------------------------------------------------------------------- relaxation

def plot_figX_relaxation(relaxation, scene=None, **_):
    """sigma(t') at rest after start-up to each pre-strain, one panel per alpha (log
    stress axis: alpha > 1/2 relaxes to zero), and the residual stress (filled) beside
    the stress at the stop (open) against the pre-strain."""
    ds = relaxation
    alphas = ds["alpha"].values
    strains = ds["strain"].values
    fig, top, _ = _grid(len(alphas) + 1, 0, size=(3.2, 2.9))
    colors, sm = _colors(strains)
    t = ds["t"].values
    for ax, a in zip(top, alphas):
        sub = ds.sel(alpha=a)
        for c, g in zip(colors, strains):
            _plot_valid(ax, t, sub["sigma"].sel(strain=g).values, color=c, lw=1.0,
                        log=(True, True))
        ax.set_xscale("log")
        ax.set_yscale("log")
        # below ~1e-9 (the solver's absolute tolerance) a relaxed stress is round-off
        if ax.has_data():
            top_s = np.nanmax(np.abs(sub["sigma"].values))
            ax.set_ylim(bottom=max(ax.get_ylim()[0], RELAX_FLOOR * top_s))
        ax.set_xlabel(r"$t'\ [\tau]$ at rest")
        ax.set_ylabel(r"$\sigma\ [\sigma_c]$")
        ax.set_title(rf"$\alpha={a:g}$", fontsize=9)
    _colorbar(fig, top[:-1], sm, r"pre-strain $\gamma_{\rm pre}$")
    ax = top[-1]
    for i, a in enumerate(alphas):
        sub = ds.sel(alpha=a)
        color = f"C{i}"
        _plot_valid(ax, strains, sub["sigma_residual"].values, "o-", color=color, ms=4, lw=0.8,
                    label=rf"residual, $\alpha={a:g}$", log=(True, False))
        _plot_valid(ax, strains, sub["sigma_start"].values, "o--", color=color, ms=4, lw=0.6,
                    mfc="none", label=rf"at the stop, $\alpha={a:g}$", log=(True, False))
    ax.set_xscale("log")
    ax.set_xlabel(r"pre-strain $\gamma_{\rm pre}$")
    ax.set_ylabel(r"$\sigma\ [\sigma_c]$")
    if ax.has_data():
        ax.legend(fontsize=6, frameon=False)
    fig.suptitle("stress relaxation after start-up", fontsize=9)
    _no_data(top)
    return fig


# ----------------------------------------------------------------------------- LAOS

def _lissajous_amplitudes(ds, scene):
    g0 = ds["gamma0"].values
    plot_opts = scene.get("plot", {}) if isinstance(scene, dict) else {}
    wanted = plot_opts.get("lissajous_gamma0") or LISSAJOUS_GAMMA0
    picked = [float(g0[np.argmin(np.abs(np.log(g0 / w)))]) for w in wanted]
    return sorted(set(picked))


def last_cycle(ds, omega):
    """Boolean mask over ``t`` of the last complete cycle of the oscillation."""
    t = ds["t"].values
    period = 2.0 * math.pi / float(omega)
    n = int(math.floor(np.nanmax(t) / period + 1e-9))
    if n < 1:
        return np.zeros(t.size, bool)
    return (t >= (n - 1) * period - 1e-9 * period) & (t <= n * period + 1e-9 * period)


def plot_figX_laos(laos, scene=None, **_):
    """Lissajous curves of the last cycle at three amplitudes, sigma/sigma_max against
    (gamma - <gamma>)/gamma0 (top) and against gdot/(gamma0 omega) (bottom), one column per
    alpha; right: G' (filled), G'' (open) of the last cycle against gamma0 (error bars:
    the solver's estimate, where it exceeds 10 % of the value) with the
    small-amplitude limit (dashed, G''_lin dotted) and the crossover G' = G'' (thin
    vertical line), and I3/I1."""
    ds = laos
    alphas = ds["alpha"].values
    omega = float(ds.attrs.get("omega", math.nan))
    fig, top, bottom = _grid(len(alphas) + 1, len(alphas) + 1, size=(3.0, 2.7))
    amps = _lissajous_amplitudes(ds, scene)
    colors, _ = _colors(amps)
    mask = last_cycle(ds, omega) if np.isfinite(omega) else np.zeros(ds.sizes["t"], bool)
    for j, a in enumerate(alphas):
        ax_e, ax_v = top[j], bottom[j]
        for c, g0 in zip(colors, amps):
            sub = ds.sel(alpha=a, gamma0=g0)
            sig, gam, gd = (sub[v].values[mask] for v in ("sigma", "gamma", "gdot"))
            ok = np.isfinite(sig) & np.isfinite(gam) & np.isfinite(gd)
            if ok.sum() < 3:
                continue
            sig, gam, gd = sig[ok], gam[ok], gd[ok]
            smax = np.max(np.abs(sig))
            if not smax > 0:
                continue
            lab = rf"$\gamma_0={_fmt(g0)}$, $\sigma_{{\max}}={smax:.3g}$"
            ax_e.plot((gam - 0.5 * (gam.max() + gam.min())) / g0, sig / smax, color=c, lw=1.0,
                      label=lab)
            ax_v.plot(gd / (g0 * omega), sig / smax, color=c, lw=1.0)
        ax_e.set_title(rf"$\alpha={a:g}$, $\omega={omega:g}/\tau$", fontsize=9)
        ax_e.set_xlabel(r"$(\gamma-\langle\gamma\rangle)/\gamma_0$")
        ax_e.set_ylabel(r"$\sigma/\sigma_{\max}$")
        ax_v.set_xlabel(r"$\dot\gamma/(\gamma_0\omega)$")
        ax_v.set_ylabel(r"$\sigma/\sigma_{\max}$")
        if ax_e.has_data():
            ax_e.legend(fontsize=5, frameon=False, loc="upper left")
    ax_g, ax_i = top[-1], bottom[-1]
    g0 = ds["gamma0"].values
    for i, a in enumerate(alphas):
        sub = ds.sel(alpha=a)
        color = f"C{i}"
        _plot_valid(ax_g, g0, sub["G_storage_last"].values, "o-", color=color, ms=3, lw=0.8,
                    label=rf"$G'$, $\alpha={a:g}$", log=(True, True))
        _plot_valid(ax_g, g0, sub["G_loss_last"].values, "o--", color=color, ms=3, lw=0.8,
                    mfc="none", label=r"$G''$", log=(True, True))
        for name in ("G_storage", "G_loss"):
            if f"{name}_err_est_last" not in sub:
                continue
            y, e = sub[f"{name}_last"].values, sub[f"{name}_err_est_last"].values
            # error bars where the estimate is visible on the log axis (> 10 % of the value)
            ok = np.isfinite(y) & np.isfinite(e) & (y > 0) & (e > 0.1 * np.abs(y))
            if ok.any():
                lo = np.minimum(e[ok], 0.9 * y[ok])
                ax_g.errorbar(g0[ok], y[ok], yerr=[lo, e[ok]], fmt="none", ecolor=color,
                              elinewidth=0.7, capsize=2)
        if "G_storage_linear" in sub:
            gs, gl = float(sub["G_storage_linear"]), float(sub["G_loss_linear"])
            if np.isfinite(gs) and gs > 0:
                ax_g.axhline(gs, color=color, ls="--", lw=0.6)
            if np.isfinite(gl) and gl > 0:
                ax_g.axhline(gl, color=color, ls=":", lw=0.6)
        if "gamma0_crossover" in sub:
            gc = float(sub["gamma0_crossover"])
            if np.isfinite(gc):
                ax_g.axvline(gc, color=color, lw=0.5, alpha=0.5)
        _plot_valid(ax_i, g0, sub["I3_I1_last"].values, "s-", color=color, ms=3, lw=0.8,
                    label=rf"$\alpha={a:g}$", log=(True, True))
    for ax in (ax_g, ax_i):
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(r"$\gamma_0$")
    ax_g.set_ylabel(r"$G',\ G''\ [G_0]$ (last cycle)")
    ax_i.set_ylabel(r"$I_3/I_1$")
    if ax_g.has_data():
        ax_g.legend(fontsize=5, frameon=False, loc="lower left")
    fig.suptitle("strain-controlled oscillation (LAOS)", fontsize=9)
    _no_data(top + bottom)
    return fig
