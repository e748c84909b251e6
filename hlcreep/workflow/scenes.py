"""The scene table: one entry declares a figure of the pipeline.

A :class:`Scene` names the protocols its sweeps may use, the products its plot
function reads (cubes ``cube:<protocol>`` and analyses ``analysis:<name>``,
passed as keyword arguments of those names), the plot function and the caption.
The config schema (which scenes exist, which protocols each accepts), the figure
rules, the report captions and :func:`hlcreep.plotting.plot_scene` are derived
from this table: a new scene is one entry here plus its plot function.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import import_module


@dataclass(frozen=True)
class Scene:
    """One figure: sweeps of ``protocols``, drawn by ``plot`` from ``inputs``."""

    name: str
    protocols: tuple
    inputs: dict
    plot: str
    caption: str
    optional: tuple = ()
    plot_options: tuple = ("panel_alpha",)

    def plot_function(self):
        """The plot function, ``f(scene=spec, **inputs) -> Figure``."""
        module, func = self.plot.split(":")
        return getattr(import_module(module), func)


_P = "hlcreep.plotting."

SCENES = {
    s.name: s
    for s in (
        Scene(
            "fig1a", ("creep",), {"creep": "cube:creep"}, _P + "creep_curves:plot_fig1a",
            "**Fig. 1(a), creep curves.** Strain rate gdot(t) after a stress step for a fixed "
            "initial aging level s_d = 0.28 and Δσ = σ_ext − σ_y = 0.18, 0.20, …, 0.28 (α = 0.3; "
            "the paper does not state α). Inset: accumulated strain γ(t), the dashed line ∝ t is "
            "a guide for the eye (linear, fluid regime). Log-log axes.",
        ),
        Scene(
            "fig1b", ("creep",), {"creep": "cube:creep"}, _P + "creep_curves:plot_fig1b",
            "**Fig. 1(b), creep curves.** gdot(t) at a fixed applied stress Δσ = 0.18 for "
            "initial aging levels s_d = 0.28, 0.30, …, 0.36 (α = 0.3). Inset: γ(t) with a linear "
            "guide. The creep regime shortens as s_d grows and all curves reach the same steady "
            "rate.",
        ),
        Scene(
            "fig2a", ("creep",),
            {"creep_features": "analysis:creep_features", "fits": "analysis:fits"},
            _P + "fluidisation:plot_fig2a",
            "**Fig. 2(a), fluidisation time.** τ_f (maximum of d ln gdot / d ln t after the "
            "minimum of gdot) against Δσ = σ − σ_y for α = 0.3 and s_d = 0.22, 0.24, …, 0.34, "
            "log-log. Arrested runs (τ_f = ∞) are not drawn. Inset: β against s_d for α = 0.4 "
            "(triangles), 0.3 (squares), 0.2 (circles); β is the power-law exponent of "
            "τ_f = A Δσ^−β or, where the curve is convex, the effective exponent "
            "max(−d ln τ_f / d ln Δσ).",
        ),
        Scene(
            "fig2b", ("creep", "first_activation"),
            {"first_activation": "cube:first_activation",
             "creep_features": "analysis:creep_features"},
            _P + "creep_curves:plot_fig2b",
            "**Fig. 2(b), first activations.** gdot_q(t) (dashed), computed from the "
            "never-activated population P_q alone (paper Eqs. 4–5), against the full gdot(t) "
            "(solid) for one point with a creep regime (α = 0.3, s_d = 0.28, Δσ = 0.18 in the "
            "default config). Vertical lines: τ_m (dotted) and τ_f (dash-dotted) of the full "
            "run. The two agree up to mid-fluidisation.",
            optional=("creep_features",),
        ),
        Scene(
            "fig2c", ("creep",),
            {"creep_features": "analysis:creep_features", "fits": "analysis:fits"},
            _P + "fluidisation:plot_fig2c",
            "**Fig. 2(c), static yield stress.** τ_f against Δσ_s = σ_ext − σ^S_y(s_d) for "
            "α = 0.3, symbols per s_d as in (a), log-log; lines are the best power laws "
            "τ_f = A Δσ_s^−β_s whose shift σ^S_y makes the data straightest.",
        ),
        Scene(
            "fig2d", ("creep",), {"fits": "analysis:fits"}, _P + "fluidisation:plot_fig2d",
            "**Fig. 2(d), static vs dynamic yield stress.** σ^S_y − σ_y against the normalised "
            "initial relaxation s_d/(σ_c − σ_y) for α = 0.4 (triangles), 0.3 (squares), "
            "0.2 (circles), with fit uncertainties. Inset: β_s against s_d/(σ_c − σ_y).",
        ),
        Scene(
            "figS1a", ("creep", "flow_curve"),
            {"flow_curve": "cube:flow_curve", "creep_features": "analysis:creep_features"},
            _P + "flow:plot_figS1a",
            "**Fig. S1(a), flow curves.** Exact stationary flow curves σ(gdot) of the HL model "
            "(dashed, piecewise-exponential stationary solution) for several α, and the steady "
            "states reached by the creep runs (squares: σ_ext against the final steady gdot of "
            "every fluidised creep run).",
        ),
        Scene(
            "figS1b", ("creep",), {"creep": "cube:creep", "fits": "analysis:fits"},
            _P + "creep_curves:plot_figS1b",
            "**Fig. S1(b), creep around the static yield stress.** gdot(t) for α = 0.4, "
            "s_d = 0.26 and, from the bottom to the top, σ_ext − σ_y = 0.10, 0.12, …, 0.28; the "
            "title gives the fitted σ^S_y − σ_y (paper: ≈ 0.185). Curves below σ^S_y decay "
            "faster than any power law (exponential arrest).",
        ),
        Scene(
            "figS2a", ("startup",), {"startup": "cube:startup"}, _P + "startup:plot_figS2a",
            "**Fig. S2(a), start-up.** Stress-strain curves σ(γ) at imposed gdot = 10^−2 for "
            "α = 0.2 and s_d = 0.22, 0.24, …, 0.34 (from the top to the bottom: the overshoot "
            "grows with age, i.e. small s_d).",
        ),
        Scene(
            "figS2b", ("startup",), {"startup": "cube:startup"}, _P + "startup:plot_figS2b",
            "**Fig. S2(b), start-up.** Stress-strain curves σ(γ) for α = 0.2, s_d = 0.26 and "
            "gdot = 10^−0.5, 10^−1, …, 10^−3 (from the top to the bottom).",
        ),
        Scene(
            "figS2c", ("startup",),
            {"startup_features": "analysis:startup_features", "fits": "analysis:fits"},
            _P + "startup:plot_figS2c",
            "**Fig. S2(c), overshoot.** σ_o − σ^S_o against gdot (log-log) for α = 0.2, one "
            "symbol per s_d, where σ_o = max σ(γ) and σ^S_o is the zero-rate limit of the "
            "Herschel–Bulkley-type fit σ_o = σ^S_o + B gdot^n. Inset: the raw σ_o against gdot.",
        ),
        Scene(
            "figS2d", ("startup", "creep"), {"fits": "analysis:fits"}, _P + "startup:plot_figS2d",
            "**Fig. S2(d), static yield stress and overshoot.** Open symbols σ^S_y − σ_y (creep) "
            "and filled symbols σ^S_o − σ_y (start-up) against s_d/(σ_c − σ_y(α)); α = 0.2 blue, "
            "0.3 green, 0.4 red.",
        ),
        Scene(
            "figX_static_yield", ("creep",),
            {"fits": "analysis:fits", "creep_features": "analysis:creep_features"},
            _P + "fluidisation:plot_figX_static_yield",
            "**Beyond the paper: static yield stress at small s_d.** σ^S_y − σ_y against "
            "s_d/(σ_c − σ_y) for α = 0.2, 0.3, 0.4, extending Fig. 2(d) to s_d ≥ 0.10 and "
            "Δσ ≥ 0.02 (the paper stopped at s_d ≥ 0.22, Δσ ≥ 0.12 for numerical reasons). "
            "Symbols with error bars: the best-fit σ^S_y; shaded bars just beside them: the "
            "bracket between the largest arrested and the smallest fluidised σ_ext of the "
            "sweep. Open symbols at s_d = 0 mark the exact limit σ^S_y = σ_c.",
        ),
    )
}
