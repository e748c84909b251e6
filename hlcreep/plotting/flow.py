"""figS1a: exact flow curves (dashed) and the steady states reached in creep (squares)."""

from __future__ import annotations

import numpy as np

from ._common import ALPHA_COLORS, LABEL, figure, has_point, note, sel, values


def plot_figS1a(flow_curve, scene, creep_features=None, **_):
    fig, ax = figure()
    n = 0
    y_top = 0.0  # the stress range of the creep steady states sets the view
    for k, a in enumerate(values(scene, "alpha", "flow_curve")):
        if not has_point(flow_curve, alpha=a):
            continue
        fc = sel(flow_curve, alpha=a)
        color = ALPHA_COLORS.get(a, f"C{k}")
        g, s = np.asarray(fc["gdot"], float), np.asarray(fc["sigma"], float)
        ok = np.isfinite(s) & (g > 0)
        ax.semilogx(g[ok], s[ok], "--", color=color, lw=1, label=rf"$\alpha={a:g}$ exact")
        n += 1
        if creep_features is None or a not in np.round(creep_features["alpha"].values, 9):
            continue
        cf = sel(creep_features, alpha=a)
        fluid = (cf["outcome"] == 0) & np.isfinite(cf["gdot_inf"]) & (cf["gdot_inf"] > 0)
        if "was_run" in cf:
            fluid = fluid & cf["was_run"]
        sig = (cf["sigma_ext"] if "sigma_ext" in cf
               else cf["dsigma"] + cf["sigma_y"]).broadcast_like(cf["gdot_inf"])
        x = cf["gdot_inf"].values[fluid.values]
        y = sig.values[fluid.values]
        if x.size:
            y_top = max(y_top, float(np.nanmax(y)))
            ax.semilogx(x, y, "s", ms=3.5, mfc="none", color=color,
                        label=rf"$\alpha={a:g}$ creep steady states")
    ax.set_xlabel(LABEL["gdot"])
    ax.set_ylabel(LABEL["sigma"])
    if y_top > 0:
        # the exact curves run on to sigma ~ 10 at gdot = 10; zoom on the creep range
        ax.set_ylim(0.0, 1.25 * y_top)
        ax.set_xlim(right=3.0)
    if n:
        ax.legend(fontsize=6, frameon=False, loc="upper left")
    else:
        note(ax, "no flow curves")
    return fig
