"""Plots of loading-program runs: the history of stress, rate and strain with the
stages marked, and Lissajous curves of an oscillation."""

from __future__ import annotations

import json

import numpy as np

from ._common import plt

_STAGE_COLORS = ("#f2f2f2", "#dde8f5")


def _stage_spans(ds):
    starts = np.atleast_1d(np.asarray(ds.attrs.get("stage_start_times", [float(ds.t[0])]), float))
    ends = np.atleast_1d(np.asarray(ds.attrs.get("stage_end_times", [float(ds.t[-1])]), float))
    try:
        names = [s["type"] for s in json.loads(ds.attrs.get("program", "[]"))]
    except (TypeError, ValueError):
        names = []
    names += [""] * (starts.size - len(names))
    return starts, ends, names


def plot_program(ds, *, log_time=None, title=None):
    """Stress, rate and strain against time, one panel each, the stages shaded and
    named.  ``log_time``: log axis (default when the run spans over two decades)."""
    t = ds.t.values
    if log_time is None:
        pos = t[t > 0]
        log_time = pos.size > 1 and pos.max() / pos.min() > 100.0
    fig, axes = plt.subplots(3, 1, figsize=(6.0, 6.2), sharex=True, constrained_layout=True)
    starts, ends, names = _stage_spans(ds)
    for k, (a, b) in enumerate(zip(starts, ends)):
        for ax in axes:
            ax.axvspan(max(a, t[t > 0].min()) if log_time else a, b,
                       color=_STAGE_COLORS[k % 2], zorder=0, lw=0)
        axes[0].annotate(names[k], xy=(a if not log_time or a > 0 else t[t > 0].min(), 1.0),
                         xycoords=("data", "axes fraction"), xytext=(3, -10),
                         textcoords="offset points", fontsize=7)
    panels = (("sigma", r"$\sigma\ [\sigma_c]$"), ("gdot", r"$\dot\gamma\ [\sigma_c/(G_0\tau)]$"),
              ("gamma", r"$\gamma\ [\sigma_c/G_0]$"))
    for ax, (name, label) in zip(axes, panels):
        ax.plot(t, ds[name].values, lw=1.2)
        ax.set_ylabel(label)
    if log_time:
        for ax in axes:
            ax.set_xscale("log")
    axes[-1].set_xlabel(r"$t\ [\tau]$")
    a = ds.attrs
    axes[0].set_title(title or f"{a.get('protocol', 'run')}: alpha = {a.get('alpha', np.nan):g}",
                      fontsize=9)
    return fig


def plot_lissajous(ds, *, cycle=-1):
    """Elastic (sigma against gamma) and viscous (sigma against gdot) Lissajous
    curves of one cycle of an oscillation (default the last)."""
    from ..analysis.oscillation import cycle_moduli

    omega = float(ds.attrs["omega"])
    k = int(ds.stage.max())
    t0 = float(np.atleast_1d(ds.attrs["stage_start_times"])[k])
    on = ds.stage.values == k
    tt = ds.t.values[on] - t0
    period = 2 * np.pi / omega
    n = int(np.floor(tt[-1] / period + 1e-9))
    c = (n + cycle) % n if n else 0
    sel = (tt >= c * period - 1e-9 * period) & (tt <= (c + 1) * period + 1e-9 * period)
    sig, gam, gd = (ds[v].values[on][sel] for v in ("sigma", "gamma", "gdot"))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(7.0, 3.2), constrained_layout=True)
    a1.plot(gam - gam.mean(), sig)
    a1.set_xlabel(r"$\gamma - \langle\gamma\rangle$")
    a1.set_ylabel(r"$\sigma\ [\sigma_c]$")
    a2.plot(gd, sig)
    a2.set_xlabel(r"$\dot\gamma\ [1/\tau]$")
    m = cycle_moduli(ds, control=ds.attrs.get("control", "strain"), omega=omega).isel(cycle=c)
    fig.suptitle(rf"cycle {c}: $G'$ = {float(m.G_storage):.4g}, $G''$ = {float(m.G_loss):.4g}, "
                 rf"$I_3/I_1$ = {float(m.I3_I1):.2g}", fontsize=9)
    return fig
