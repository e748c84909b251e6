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
            "fig2c", ("creep", "static_yield"),
            {"creep_features": "analysis:creep_features", "fits": "analysis:fits",
             "static_yield": "analysis:static_yield"},
            _P + "fluidisation:plot_fig2c",
            "**Fig. 2(c), static yield stress.** τ_f against Δσ_s = σ_ext − σ^S_y(s_d) for "
            "α = 0.3, symbols per s_d as in (a), log-log. Filled: against the direct σ^S_y "
            "(bisection on the imposed stress between an arrested and a fluidised run), with "
            "the two-parameter power law τ_f = A Δσ_s^−β_s (solid) and the runs of the search "
            "just above σ^S_y (small dots); open: against the paper's three-parameter fit, "
            "whose shift σ^S_y makes the data straightest (dashed).",
            optional=("static_yield",),
        ),
        Scene(
            "fig2d", ("creep", "static_yield"),
            {"fits": "analysis:fits", "static_yield": "analysis:static_yield"},
            _P + "fluidisation:plot_fig2d",
            "**Fig. 2(d), static vs dynamic yield stress.** σ^S_y − σ_y against the normalised "
            "initial relaxation s_d/(σ_c − σ_y) for α = 0.4 (triangles), 0.3 (squares), "
            "0.2 (circles). Filled: measured directly (bisection; error bar: half the bracket "
            "plus the numerical error); open: the paper's three-parameter fit with its "
            "standard error. Inset: β_s against s_d/(σ_c − σ_y), with σ^S_y fixed to the "
            "direct value (filled) and fitted (open).",
            optional=("static_yield",),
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
            "figS1b", ("creep", "static_yield"),
            {"creep": "cube:creep", "fits": "analysis:fits",
             "static_yield": "analysis:static_yield"},
            _P + "creep_curves:plot_figS1b",
            "**Fig. S1(b), creep around the static yield stress.** gdot(t) for α = 0.4, "
            "s_d = 0.26 and, from the bottom to the top, σ_ext − σ_y = 0.10, 0.12, …, 0.28; the "
            "title gives σ^S_y − σ_y measured directly and fitted (paper: ≈ 0.185). Solid: "
            "above the direct σ^S_y (the runs fluidise); dashed: below it, where the rate "
            "decays as a power law t^−ν, ν ≈ 2 (dotted guide, the median exponent of their "
            "last decade): the strain converges. The paper's exponential decay is a property "
            "of its grid (docs/static_yield.md).",
            optional=("static_yield",),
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
            "figS2d", ("startup", "creep", "static_yield"),
            {"fits": "analysis:fits", "static_yield": "analysis:static_yield"},
            _P + "startup:plot_figS2d",
            "**Fig. S2(d), static yield stress and overshoot.** Filled symbols σ^S_o − σ_y "
            "(start-up, zero-rate limit of the overshoot), lines with crosses the direct "
            "σ^S_y − σ_y (creep, bisection) and faint open symbols the fitted σ^S_y − σ_y, "
            "against s_d/(σ_c − σ_y(α)); α = 0.2 blue, 0.3 green, 0.4 red.",
            optional=("static_yield",),
        ),
        Scene(
            "figX_static_yield", ("creep", "static_yield"),
            {"fits": "analysis:fits", "creep_features": "analysis:creep_features",
             "static_yield": "analysis:static_yield"},
            _P + "fluidisation:plot_figX_static_yield",
            "**Beyond the paper: static yield stress at small s_d.** σ^S_y − σ_y against "
            "s_d/(σ_c − σ_y) for α = 0.2, 0.3, 0.4, extending Fig. 2(d) to s_d ≥ 0.10 and "
            "Δσ ≥ 0.02 (the paper stopped at s_d ≥ 0.22, Δσ ≥ 0.12 for numerical reasons). "
            "Filled symbols: σ^S_y measured directly (bisection on the imposed stress); open "
            "symbols with error bars: the best-fit σ^S_y; shaded bars just beside them: the "
            "bracket between the largest arrested and the smallest fluidised σ_ext of the "
            "creep sweep. Open symbols at s_d = 0 mark the exact limit σ^S_y = σ_c.",
            optional=("static_yield",),
        ),
        Scene(
            "figX_power_law", ("static_yield",),
            {"static_yield": "analysis:static_yield", "fits": "analysis:fits"},
            _P + "power_law:plot_figX_power_law",
            "**Beyond the paper: is τ_f a power law of σ_ext − σ^S_y?** The local exponent "
            "−d ln τ_f / d ln(σ_ext − σ^S_y) against σ_ext − σ^S_y, with σ^S_y measured "
            "directly (bisection), one panel per α = 0.2, 0.3, 0.4, one curve per s_d = 0.22, "
            "0.28, 0.34; error bars: the systematic part from the uncertainty of σ^S_y (half "
            "the bracket plus its numerical error). Dashed: the two-parameter β_s over the "
            "same points; open symbols at the right edge: the paper's three-parameter β_s. A "
            "power law would be flat: the exponent tends to 1.5 at the threshold and dips "
            "between.",
            optional=("fits",), plot_options=(),
        ),
        Scene(
            "figX_aging", ("aged_creep",), {"aging": "analysis:figX_aging"},
            _P + "histories:plot_figX_aging",
            "**Beyond the paper: creep after aging.** α = 0.3. The sample flows steadily at "
            "γ̇_p = 0.1 (the exact stationary state), rests at fixed strain for a waiting time "
            "t_w = 0.1 … 10⁴ τ (two per decade), then creeps at σ_ext = 0.32, 0.42, 0.52 "
            "(σ_y + 0.10, 0.20, 0.30); t − t_w is the time since the stress step. Top: γ̇ "
            "against t − t_w, one line per t_w (colour); dashed: the creep of the paper's "
            "quenched Gaussian whose τ_f equals that of the oldest sample. Bottom: τ_f (the "
            "inflection of γ̇ on log-log axes, as in Fig. 2) against t_w, missing where the "
            "young sample decelerates monotonically onto its steady rate; the residual stress "
            "left by the rest; and the width s_d of the Gaussian with the same τ_f. Both τ_f "
            "and the residual stress saturate by t_w ≈ 100 τ (the activity dies as t⁻², the "
            "distribution freezes); the oldest samples map onto s_d ≈ 0.41 at all three "
            "stresses.",
            plot_options=(),
        ),
        Scene(
            "figX_recovery", ("recovery",), {"recovery": "analysis:figX_recovery"},
            _P + "histories:plot_figX_recovery",
            "**Beyond the paper: creep recovery.** α = 0.3, the paper's quenched Gaussian "
            "s_d = 0.28 loaded at σ = 0.27, 0.37, 0.47 (σ_y + 0.05, 0.15, 0.25) for t_load = "
            "1 … 10³ τ, then σ = 0 for 10³ τ. Top: the delayed recovered strain γ_r − σ/G₀ "
            "against the time since the release, one panel per stress, one line per loading "
            "time (colour); γ_r = γ_load − γ(t′) includes the instantaneous elastic recoil "
            "σ/G₀ (given in each title). Bottom, against t_load: the final recovered strain "
            "(dashed: σ/G₀), its fraction of the strain at the release, and its delayed part "
            "(symmetric-log axis); dotted: τ_f of the loading creep. Below the static yield "
            "stress a few per cent of the creep strain comes back; after fluidisation the "
            "sample keeps flowing forward after the release (negative delayed part).",
            plot_options=(),
        ),
        Scene(
            "figX_relaxation", ("relaxation",), {"relaxation": "analysis:figX_relaxation"},
            _P + "histories:plot_figX_relaxation",
            "**Beyond the paper: stress relaxation after start-up.** The paper's quenched "
            "Gaussian s_d = 0.28 sheared at γ̇ = 0.1 to a pre-strain γ_pre = 0.1 … 5, then held "
            "at fixed strain for 10³ τ. Left and middle: σ against the time since the stop for "
            "α = 0.3 and α = 0.6, one line per pre-strain (colour), log axes cut at 10⁻⁸ of the "
            "largest stress (below, a relaxed stress is round-off). Right: the residual stress "
            "(filled) and the stress at the stop (open) against the pre-strain. Below α = 1/2 "
            "the stress relaxes to a plateau (for steady pre-shear the one the aging scene "
            "reaches); at α = 0.6 it relaxes to zero once the start-up has made sites yield "
            "(γ_pre ≥ 0.5), while a smaller pre-strain leaves the quenched sample jammed with "
            "its stress.",
            plot_options=(),
        ),
        Scene(
            "figX_laos", ("oscillatory",), {"laos": "analysis:figX_laos"},
            _P + "histories:plot_figX_laos",
            "**Beyond the paper: large-amplitude oscillatory shear.** Strain-controlled "
            "γ = γ₀ sin ωt at ω = 0.1/τ, 4 cycles, for α = 0.3 (from the paper's quenched "
            "Gaussian s_d = 0.28) and α = 0.6 (from its rest state). Left and middle, last "
            "cycle, one column per α: elastic Lissajous curves σ/σ_max against "
            "(γ − ⟨γ⟩)/γ₀ (top) and viscous ones against γ̇/(γ₀ω) (bottom) at γ₀ = 0.1, 0.5, 2. "
            "Right: G′ (filled) and G″ (open) of the last cycle against γ₀, with the error "
            "estimate of the solver where it exceeds 10 % (the G″ ~ 10⁻⁴ of the solid at small "
            "strain is at that level), the small-amplitude limits as dashed (G′) and dotted "
            "(G″) lines — the linear response about the rest state for α = 0.6, the elastic "
            "solid G′ = G₀, G″ = 0 for α = 0.3 — and the crossover G′ = G″ (thin vertical "
            "lines); below, the third-harmonic ratio I₃/I₁. The fluid (α = 0.6) crosses over "
            "gradually at γ₀ ≈ 0.12; the solid (α = 0.3) stays elastic up to γ₀ = 0.3 and "
            "yields abruptly, crossing over at γ₀ ≈ 0.6.",
            plot_options=("lissajous_gamma0",),
        ),
    )
}

#: JSON schema of each plot option a scene may take (``scenes.<name>.plot``)
PLOT_OPTIONS = {
    "panel_alpha": {"type": "number", "exclusiveMinimum": 0, "exclusiveMaximum": 0.5,
                    "description": "alpha of the main panel"},
    "lissajous_gamma0": {"type": "array", "minItems": 1, "items": {"type": "number",
                                                                    "exclusiveMinimum": 0},
                         "description": "amplitudes of the Lissajous curves (the nearest swept "
                                        "ones are drawn)"},
}
