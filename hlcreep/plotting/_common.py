"""Shared plotting helpers: selection with tolerance, styles, reproducible saving."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

TOL = 1e-9
ALPHA_MARKERS = {0.2: "o", 0.3: "s", 0.4: "^"}  # paper: circle, square, triangle
ALPHA_COLORS = {0.2: "tab:blue", 0.3: "tab:green", 0.4: "tab:red"}  # paper Fig. S2d
SD_MARKERS = ["o", "s", "^", "v", "D", "p", "h", "<", ">", "*", "P", "X", "d"]

LABEL = {
    "t": r"$t\ [\tau]$",
    "gdot": r"$\dot\gamma\ [1/\tau]$",
    "gamma": r"$\gamma$",
    "tau_f": r"$\tau_f\ [\tau]$",
    "dsigma": r"$\Delta\sigma=\sigma^{\rm ext}-\sigma_y\ [\sigma_c]$",
    "dsigma_s": r"$\Delta\sigma_s=\sigma^{\rm ext}-\sigma^S_y\ [\sigma_c]$",
    "sigma": r"$\sigma\ [\sigma_c]$",
    "s_d": r"$s_d\ [\sigma_c]$",
    "s_d_norm": r"$s_d/(\sigma_c-\sigma_y)$",
    "sigma_y_s": r"$\sigma^S_y-\sigma_y\ [\sigma_c]$",
}


def sel(ds, **coords):
    """Exact-point selection (nearest within 1e-9: never a silent neighbour)."""
    return ds.sel(coords, method="nearest", tolerance=TOL)


def has_point(ds, **coords):
    try:
        sub = sel(ds, **coords)
    except KeyError:
        return False
    return "was_run" not in ds or bool(sub["was_run"].values.all())


def values(scene, axis, protocol=None):
    """The float values of one axis over a scene's sweeps (optionally one protocol)."""
    out = set()
    for sw in scene["sweeps"]:
        if (protocol is None or sw["protocol"] == protocol) and axis in sw:
            out.update(float(v) for v in sw[axis])
    return sorted(out)


def figure(figsize=(4.8, 3.6)):
    fig, ax = plt.subplots(figsize=figsize, layout="constrained")
    return fig, ax


def inset(ax, bounds=(0.58, 0.14, 0.38, 0.36)):
    return ax.inset_axes(bounds)


def valid(x, y):
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


def positive(x, y):
    x, y = valid(x, y)
    ok = (x > 0) & (y > 0)
    return x[ok], y[ok]


def note(ax, text):
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center",
            fontsize=8, color="0.4")


def tidy_log_axes(fig):
    """Log axes spanning less than a decade label their minor ticks and overlap:
    label 1-2-5 ticks in plain numbers instead."""
    from matplotlib.ticker import LogLocator, NullFormatter, FuncFormatter

    for ax in fig.get_axes():
        for axis, lim in ((ax.xaxis, ax.get_xlim()), (ax.yaxis, ax.get_ylim())):
            if axis.get_scale() != "log" or min(lim) <= 0:
                continue
            if np.log10(max(lim) / min(lim)) < 1.5:
                axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
                axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
                axis.set_minor_formatter(NullFormatter())


def save_figure(fig, pdf, png=None, dpi=150):
    """pdf with metadata CreationDate=None (byte-identical across runs), png beside."""
    tidy_log_axes(fig)
    pdf = Path(pdf)
    pdf.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(pdf, metadata={"CreationDate": None})
    if png is not None:
        fig.savefig(png, dpi=dpi, metadata={"Software": None})
    plt.close(fig)


def direct_value(fits, static_yield, name, a, s):
    """A direct static-yield value at (alpha, s_d), in the fits naming
    (``sigma_y_s_direct``, ``beta_s_direct``, ...; see
    :data:`hlcreep.analysis.power_law.DIRECT_NAMES`): from ``fits`` when it carries
    it, else from the static-yield cube; NaN when neither has the point."""
    from hlcreep.analysis.power_law import DIRECT_NAMES

    for ds, key in ((fits, name), (static_yield, DIRECT_NAMES.get(name, name))):
        if ds is None or key not in ds or not has_point(ds, alpha=a, s_d=s):
            continue
        v = sel(ds, alpha=a, s_d=s)[key]
        if v.ndim:
            continue
        v = float(v)
        if np.isfinite(v):
            return v
    return np.nan
