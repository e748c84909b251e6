"""figX_power_law: the local fluidisation exponent above the direct static yield stress.

Input: a static-yield cube (:func:`hlcreep.static_yield_point` files combined over
alpha, s_d) with ``beta_local`` and ``dsigma_s`` over ``(alpha, s_d, k)``,
``beta_local_err_sys`` and the two-parameter ``beta_s_direct``; optionally ``fits``
(the three-parameter ``beta_s``). A power law tau_f ~ dsigma_s^-beta_s has a flat
local exponent.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from ._common import LABEL, SD_MARKERS, has_point, note, sel, values


def _axis_values(scene, static_yield, name):
    vals = values(scene, name, "static_yield") if scene else []
    if not vals and static_yield is not None and name in static_yield.coords:
        vals = [float(v) for v in static_yield[name].values]
    return vals


def plot_figX_power_law(static_yield, scene=None, fits=None, **_):
    """-d ln tau_f / d ln(sigma_ext - sigma_y^S) against sigma_ext - sigma_y^S (direct), one
    panel per alpha, one curve per s_d (error bars: the systematic part from the
    uncertainty of sigma_y^S); dashed: the two-parameter beta_s over the same points;
    open symbol at the right edge: the three-parameter fit's beta_s (``fits``)."""
    alphas = _axis_values(scene, static_yield, "alpha")
    sds = _axis_values(scene, static_yield, "s_d")
    fig, axes = plt.subplots(1, max(len(alphas), 1), figsize=(3.2 * max(len(alphas), 1), 3.4),
                             layout="constrained", sharey=True, squeeze=False)
    axes = axes[0]
    n = 0
    for ax, a in zip(axes, alphas):
        for i, s in enumerate(sds):
            if not has_point(static_yield, alpha=a, s_d=s) or "beta_local" not in static_yield:
                continue
            pt = sel(static_yield, alpha=a, s_d=s)
            x = np.asarray(pt["dsigma_s"], float)
            b = np.asarray(pt["beta_local"], float)
            e = np.asarray(pt["beta_local_err_sys"], float) if "beta_local_err_sys" in pt \
                else np.zeros_like(b)
            ok = np.isfinite(x) & np.isfinite(b) & (x > 0)
            if not ok.any():
                continue
            color = f"C{i % 10}"
            ax.errorbar(x[ok], b[ok], yerr=np.nan_to_num(e[ok], posinf=0.0), fmt=SD_MARKERS[i % len(SD_MARKERS)] + "-",
                        ms=3.5, lw=0.7, color=color, label=rf"$s_d={s:.2f}$")
            if "beta_s_direct" in pt and np.isfinite(float(pt["beta_s_direct"])):
                ax.hlines(float(pt["beta_s_direct"]), x[ok].min(), x[ok].max(), colors=color,
                          linestyles="--", lw=0.6)
            if fits is not None and "beta_s" in fits and has_point(fits, alpha=a, s_d=s):
                bf = float(sel(fits, alpha=a, s_d=s)["beta_s"])
                if np.isfinite(bf):
                    ax.plot([x[ok].max() * 1.4], [bf], SD_MARKERS[i % len(SD_MARKERS)],
                            mfc="none", color=color, ms=5)
            n += 1
        ax.set_xscale("log")
        ax.set_xlabel(LABEL["dsigma_s"] + " (direct)", fontsize=8)
        ax.set_title(rf"$\alpha={a:g}$", fontsize=9)
        ax.legend(fontsize=6, frameon=False, loc="best")
    axes[0].set_ylabel(r"$-d\ln\tau_f/d\ln(\sigma^{\rm ext}-\sigma_y^S)$")
    if not n:
        note(axes[0], "no static-yield data")
    return fig


__all__ = ["plot_figX_power_law"]
