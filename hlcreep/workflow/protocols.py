"""The protocol table: what the pipeline can sweep, and how one point is solved.

A protocol entry declares its sweep axes (the cube's dimensions, in the order
of the file names), its options (with how sweeps that share a point combine
them), the schemes it supports, the function that solves one point, the
sample dimension of its results and the variables the store keeps.  The config
schema, the run rules, the file names and the cubes are all derived from this
table, so a new protocol is one :class:`Protocol` entry plus one solve function
of ``(point, options) -> xarray.Dataset``, e.g. for a relaxation protocol::

    def _solve_relaxation(point, opts):
        from hlcreep.protocols import relaxation
        return relaxation(point["alpha"], point["s_d"], point["gdot"], point["strain"],
                          t_relax=opts["t_relax"], rtol=opts["rtol"])

    Protocol("relaxation", axes=(ALPHA_ANY, S_D, GDOT, STRAIN),
             options=(RTOL, Option("t_relax", POSITIVE, "max")),
             defaults={"rtol": 1.0e-5, "t_relax": 1.0e3},
             solve=_solve_relaxation, modules=("hlcreep.protocols",), sample_dim="t",
             store=("sigma", "gamma", "Gamma"))
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

# ----------------------------------------------------------------------------- axes


@dataclass(frozen=True)
class Axis:
    """A sweep axis: its value domain and its file-name form.

    ``scale="lin"`` values are named with ``digits`` decimals (0.3 -> "0.3000"),
    ``scale="log"`` values with ``digits`` significant digits (0.01 -> "1.0000e-02").
    The name is the identity of a point: two values with the same name are the
    same point, and a listed value the name cannot represent is refused.
    """

    name: str
    scale: str = "lin"
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    exclusive_maximum: bool = False
    digits: int = 4
    description: str = ""

    def label(self, value):
        """File-name form of ``value``."""
        if self.scale == "log":
            return f"{value:.{self.digits - 1}e}"
        s = f"{value:.{self.digits}f}"
        return s[1:] if s.startswith("-") and float(s) == 0 else s

    def quantise(self, value):
        """The value a label stands for."""
        return float(self.label(value))

    @property
    def resolution(self):
        """Human-readable naming resolution."""
        if self.scale == "log":
            return f"{self.digits} significant digits"
        return f"{10.0 ** -self.digits:g}"

    def representable(self, value):
        """Whether the label of ``value`` carries it to round-off."""
        q = self.quantise(value)
        return abs(q - value) <= 1e-9 * max(abs(value), 10.0 ** -self.digits)

    @property
    def regex(self):
        if self.scale == "log":
            return rf"\d\.\d{{{self.digits - 1}}}e[-+]\d{{2,3}}"
        return rf"-?\d+\.\d{{{self.digits}}}"

    def value_schema(self):
        """JSON schema of one value."""
        s = {"type": "number"}
        if self.minimum is not None:
            s["exclusiveMinimum" if self.exclusive_minimum else "minimum"] = self.minimum
        if self.maximum is not None:
            s["exclusiveMaximum" if self.exclusive_maximum else "maximum"] = self.maximum
        if self.description:
            s["description"] = self.description
        return s

    def range_schema(self):
        """JSON schema of a range: both ends get the bounds of a value (a range is
        monotone, so every value between them is in bounds too)."""
        if self.scale == "log":
            end = {"type": "number"}
            if self.minimum is not None and self.minimum > 0:
                end["exclusiveMinimum" if self.exclusive_minimum else "minimum"] = math.log10(self.minimum)
            if self.maximum is not None and self.maximum > 0:
                end["exclusiveMaximum" if self.exclusive_maximum else "maximum"] = math.log10(self.maximum)
            return {
                "type": "object",
                "additionalProperties": False,
                "required": ["log10_start", "log10_stop", "log10_step"],
                "properties": {
                    "log10_start": end,
                    "log10_stop": end,
                    "log10_step": {"type": "number", "exclusiveMinimum": 0},
                },
            }
        return {
            "type": "object",
            "additionalProperties": False,
            "required": ["start", "stop", "step"],
            "properties": {
                "start": self.value_schema(),
                "stop": self.value_schema(),
                "step": {"type": "number", "exclusiveMinimum": 0},
            },
        }

    def values_schema(self):
        """An explicit non-empty list, or a range."""
        return {
            "oneOf": [
                {"type": "array", "minItems": 1, "items": self.value_schema()},
                self.range_schema(),
            ]
        }


ALPHA = Axis("alpha", minimum=0.0, maximum=0.5, exclusive_minimum=True, exclusive_maximum=True,
             description="coupling alpha; a yield stress (hence dsigma) exists only for alpha < 1/2")
ALPHA_ANY = Axis("alpha", minimum=0.0, maximum=2.0, exclusive_minimum=True,
                 description="coupling alpha (alpha > 1/2: a fluid at rest)")
S_D = Axis("s_d", minimum=0.0, maximum=2.0, exclusive_minimum=True,
           description="width of the initial Gaussian stress distribution")
DSIGMA = Axis("dsigma", minimum=-1.0, maximum=1.0, description="sigma_ext - sigma_y(alpha)")
GDOT = Axis("gdot", scale="log", minimum=0.0, maximum=100.0, exclusive_minimum=True, digits=5,
            description="imposed strain rate")
STRAIN = Axis("strain", minimum=0.0, maximum=100.0, exclusive_minimum=True,
              description="imposed strain")
SIGMA_EXT = Axis("sigma_ext", minimum=0.0, maximum=2.0, exclusive_minimum=True,
                 description="imposed stress of the creep (loading) stage, sigma_c")
T_W = Axis("t_w", scale="log", minimum=0.0, maximum=1.0e6, exclusive_minimum=True, digits=5,
           description="waiting time at rest after the pre-shear, tau")
T_LOAD = Axis("t_load", scale="log", minimum=0.0, maximum=1.0e6, exclusive_minimum=True, digits=5,
              description="duration of the loading at constant stress, tau")
GAMMA0 = Axis("gamma0", scale="log", minimum=0.0, maximum=100.0, exclusive_minimum=True, digits=5,
              description="strain amplitude of the oscillation")
ALPHA_STATIC = Axis("alpha", minimum=0.0, maximum=0.5, exclusive_minimum=True,
                    exclusive_maximum=True,
                    description="coupling alpha < 1/2 (above, no run arrests: no static yield "
                                "stress)")

# ----------------------------------------------------------------------------- options

POSITIVE = {"type": "number", "exclusiveMinimum": 0}


@dataclass(frozen=True)
class Option:
    """A solver option a sweep (or the protocol's defaults) may set.

    ``merge`` says how the values of several sweeps that share a point combine:
    ``"max"`` (the longer run serves both), ``"min"`` (the tighter tolerance) or
    ``"equal"`` (they must agree; a conflict is a config error).
    """

    name: str
    schema: dict
    merge: str = "equal"
    description: str = ""

    def json_schema(self):
        s = dict(self.schema)
        if self.description:
            s["description"] = self.description
        return s


T_END = Option("t_end", POSITIVE, "max", "end of the run (tau); the run may stop earlier (steady, arrested)")
STRAIN_END = Option("strain_end", POSITIVE, "max", "strain at the end of a start-up run")
RTOL = Option("rtol", {"type": "number", "exclusiveMinimum": 0, "maximum": 0.1}, "min",
              "expert step tolerance, no global error control (the mesh follows it); "
              "exclusive with tol")
TOL = Option("tol", {"type": "number", "minimum": 1.0e-8, "maximum": 0.1}, "min",
             "requested relative accuracy of the outputs: the run picks its step tolerance and "
             "mesh and refines until its error estimate is below it (hlcreep.accuracy); "
             "exclusive with rtol and mesh_scale")
H_MIN = Option("h_min", {"type": "number", "exclusiveMinimum": 0, "maximum": 0.01}, "min",
               "smallest cell width of the mesh (a fixed floor: the absorbing layer of a dying "
               "activity is resolved from the start instead of by a repeated run)")
PPD = Option("ppd", {"type": "integer", "minimum": 1, "maximum": 1000}, "max",
             "output times per decade of t")
N_OUT = Option("n_out", {"type": "integer", "minimum": 10, "maximum": 100000}, "max",
               "output times, uniform in strain")
MESH_SCALE = Option("mesh_scale", {"type": "number", "minimum": 0.01, "maximum": 10}, "min",
                    "cell widths relative to those at the default rtol (default: from rtol)")
GDOT_GRID = Option("gdot", GDOT.values_schema(), "equal", "rates of the exact flow curve")

#: options that choose the numerics: ``tol`` (global error control) or the expert's
#: ``rtol`` / ``mesh_scale``; a sweep (or the defaults) setting one side drops the
#: other side of the layer below it, and one point may not be asked for both
NUMERICS_TOL = ("tol",)
NUMERICS_EXPERT = ("rtol", "mesh_scale", "h_min")


def scheme_option(schemes):
    return Option("scheme", {"type": "string", "enum": list(schemes)}, "equal",
                  "fv (default solver)" + (" or paper (the paper's explicit Euler)" if "paper" in schemes else ""))


# ----------------------------------------------------------------------------- protocols


@dataclass(frozen=True)
class Protocol:
    """One sweepable protocol (see the module docstring).

    ``store`` are the variables the run store keeps when a run has them,
    ``store_required`` those every run must have (default: all of ``store``);
    variables a config lists in ``runs.variables`` are all required.
    ``scalars`` are 0-d variables of a run kept per point with their attributes
    (the cube's variables over the axes); ``indexed`` variables over a dimension
    of their own (per-cycle moduli over ``cycle``, the mesh over ``face``) are kept
    per point, padded with NaN to the longest; ``array_attrs`` are run attributes
    holding arrays (the stages' start times...), kept as JSON lists.
    ``point_batches``: one point per batch (a job per point: for points that take
    seconds each) instead of one row per batch.
    """

    name: str
    axes: tuple
    options: tuple
    defaults: dict
    solve: object
    modules: tuple
    sample_dim: str = "t"
    store: tuple = ()
    store_float64: tuple = ()
    store_required: tuple = None
    summaries: tuple = ()
    scalars: tuple = ()
    indexed: tuple = ()
    array_attrs: tuple = ()
    point_batches: bool = False
    schemes: tuple = ("fv",)
    description: str = ""
    cost: object = None
    option_names: tuple = field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "option_names", tuple(o.name for o in self.options))

    @property
    def axis_names(self):
        return tuple(a.name for a in self.axes)

    def option(self, name):
        return next(o for o in self.options if o.name == name)

    @property
    def batch_axes(self):
        """The axes a batch fixes: all but the last (a row), or all (one point)."""
        return self.axes if self.point_batches else self.axes[:-1]

    def batch_regex(self):
        """Wildcard regex of a batch name: the fixed axes as directories and file
        stem, an optional scene group (``_g`` and six hex digits) for rows whose
        points are used by different sets of scenes, an optional part number for
        rows longer than a batch."""
        fixed = self.batch_axes
        tail = r"(_g[0-9a-f]{6})?(_part\d{3})?"
        if not fixed:
            return "all" + tail
        parts = [f"{a.name}{a.regex}" for a in fixed]
        head = parts[0] if len(parts) == 1 else parts[0] + "/" + "_".join(parts[1:])
        return head + tail

    def batch_name(self, fixed_values, part=None, group=None):
        """Name of the batch holding the row ``fixed_values`` (the values of
        :attr:`batch_axes`), or of the points of that row used by the scene group
        ``group`` (:func:`hlcreep.workflow.sweeps.scene_group`)."""
        fixed = self.batch_axes
        labels = [f"{a.name}{a.label(v)}" for a, v in zip(fixed, fixed_values)]
        if not labels:
            head = "all"
        elif len(labels) == 1:
            head = labels[0]
        else:
            head = labels[0] + "/" + "_".join(labels[1:])
        if group is not None:
            head = f"{head}_{group}"
        return head if part is None else f"{head}_part{part:03d}"


# Solve functions: one parameter point (a dict axis -> float) and its merged
# options -> the protocol's Dataset.  They import lazily: planning a workflow
# must not pay for numba and xarray.

def _fv_kwargs(opts):
    """The options as solver keywords: unset numerics (None) left out, so that the
    solver's own default applies (tol = 1e-3 when neither tol nor rtol is given)."""
    o = dict(opts)
    for k in ("mesh_scale", "tol", "rtol", "h_min"):
        if k in o and o[k] is None:
            o.pop(k)
    return o


def _solve_creep(point, opts):
    from hlcreep import protocols

    o = _fv_kwargs(opts)
    o["per_decade"] = o.pop("ppd")
    return protocols.creep(point["alpha"], point["s_d"], dsigma=point["dsigma"], **o)


def _solve_first_activation(point, opts):
    from hlcreep import protocols

    o = _fv_kwargs(opts)
    o["per_decade"] = o.pop("ppd")
    o.pop("scheme", None)  # fv only (the schema refuses anything else)
    return protocols.first_activation(point["alpha"], point["s_d"], dsigma=point["dsigma"], **o)


def _solve_startup(point, opts):
    from hlcreep import protocols

    return protocols.startup(point["alpha"], point["s_d"], point["gdot"], **_fv_kwargs(opts))


def _solve_flow_curve(point, opts):
    from hlcreep.stationary import flow_curve

    from .sweeps import expand_values

    return flow_curve(point["alpha"], expand_values(opts["gdot"], "gdot"))


#: variables of a static-yield point kept as per-point values (over alpha, s_d in the cube)
STATIC_YIELD_SCALARS = (
    "sigma_y_s", "sigma_y_s_lo", "sigma_y_s_hi", "sigma_y_s_bracket", "sigma_y_s_err_num",
    "sigma_y_s_companion", "sigma_y_s_companion_lo", "sigma_y_s_companion_hi", "sigma_y",
    "sigma_y_s_minus_sigma_y", "status", "n_runs", "search_time",
    # the two-parameter power law above it (absent with n_power = 0)
    "beta_s_direct", "beta_s_direct_err", "beta_s_direct_err_sys", "A_direct", "ln_A_direct_err",
    "fit_rms_direct", "n_fit_direct", "fit_reason_direct",
)
#: variables of a static-yield point over k, the stresses above sigma_y^S
STATIC_YIELD_SERIES = ("dsigma_s", "sigma_ext", "tau_f", "tau_f_err_est", "outcome_k",
                       "run_time_k", "beta_local", "beta_local_err_sys")


def _store_form(ds, squeeze):
    """A Dataset as the run store takes it: the dims ``squeeze`` (of length 1) dropped,
    flag scalars as their meanings (strings: a cube pads them with "", not with a
    float NaN that would not fit an integer flag)."""
    from hlcreep.analysis import decode_flag

    ds = ds.isel({d: 0 for d in squeeze if d in ds.dims}, drop=True)
    for name in list(ds.data_vars):
        var = ds[name]
        if "flag_meanings" in var.attrs and var.ndim == 0:
            ds[name] = decode_flag(var).astype(object).assign_attrs(
                long_name=var.attrs.get("long_name", name),
                description=var.attrs.get("description", ""))
        elif "flag_meanings" in var.attrs:  # a series: its code, as a number
            attrs = {k: v for k, v in var.attrs.items()
                     if k not in ("flag_values", "flag_meanings", "units", "units_scale")}
            ds[name] = var.astype(float).assign_attrs(attrs)
    ds.attrs.pop("Conventions", None)
    return ds


def _solve_static_yield(point, opts):
    """One (alpha, s_d): the direct search for sigma_y^S and (n_power > 0) the power
    law above it, :func:`hlcreep.static_yield_point`."""
    from hlcreep.static_yield import static_yield_point

    ds = static_yield_point(point["alpha"], point["s_d"], tol=opts["tol"], t_max=opts["t_max"],
                            n_power=opts["n_power"], x_lo=opts["x_lo"], x_hi=opts["x_hi"])
    ds = _store_form(ds, ("alpha", "s_d"))
    if "k" not in ds.dims:  # the search alone: one empty sample (the cube pads with NaN)
        ds = ds.assign_coords(k=("k", [0], {"units": "1", "long_name": "index of the stress "
                                            "above sigma_y^S"}))
    ds.attrs["n_power"] = int(opts["n_power"])
    return ds


def _numerics(opts):
    return {k: opts[k] for k in ("tol", "rtol", "h_min") if opts.get(k) is not None}


def _solve_aged_creep(point, opts):
    from hlcreep import protocols

    return protocols.aged_creep(point["alpha"], point["sigma_ext"], gdot_pre=opts["gdot_pre"],
                                t_w=point["t_w"], t_creep=opts["t_creep"], **_numerics(opts))


def _solve_recovery(point, opts):
    from hlcreep import protocols

    return protocols.recovery(point["alpha"], opts["s_d"], point["sigma_ext"], point["t_load"],
                              opts["t_recover"], **_numerics(opts))


def _solve_relaxation(point, opts):
    from hlcreep import protocols

    return protocols.relaxation(point["alpha"], opts["s_d"], opts["gdot"], point["strain"],
                                opts["t_relax"], **_numerics(opts))


def initial_state(desc):
    """The initial state of a description {"type": "Gaussian", "s_d": .., "center": ..}
    or {"type": "Stationary", "gdot": ..} (the oscillatory protocol's ``initial``)."""
    from hlcreep.initial import Gaussian, Stationary

    d = dict(desc)
    kind = d.pop("type")
    return {"Gaussian": Gaussian, "Stationary": Stationary}[kind](**d)


def _solve_oscillatory(point, opts):
    from hlcreep import protocols

    return protocols.oscillatory(point["alpha"], initial_state(opts["initial"]),
                                 gamma0=point["gamma0"], omega=opts["omega"],
                                 cycles=opts["cycles"], **_numerics(opts))


INITIAL = {
    "type": "object",
    "additionalProperties": False,
    "required": ["type"],
    "properties": {
        "type": {"enum": ["Gaussian", "Stationary"]},
        "s_d": {"type": "number", "exclusiveMinimum": 0, "description": "Gaussian: width"},
        "center": {"type": "number", "description": "Gaussian: centre"},
        "gdot": {"type": "number", "minimum": 0,
                 "description": "Stationary: the exact steady state at this rate (0: rest)"},
    },
}

#: run attributes of a loading program that hold one value per stage
STAGE_ATTRS = ("stage_start_times", "stage_end_times", "stage_n_steps", "stage_elastic_steps")
#: what a history run keeps (hlcreep.analysis.histories reads them): the stage index,
#: the responses, the companion's for the error estimates
_HISTORY_CREEP = ("stage", "gdot", "gamma", "Gamma", "sigma", "dlngdot_dlnt", "gdot_companion",
                  "dlngdot_dlnt_companion")


def _history_protocol(name, *, store, **fields):
    """A protocol of a loading program (hlcreep.analysis.histories reads its runs): the
    history modules, float64 series (their observables are differences: the recovered
    strain gamma_load - gamma, the relaxed stress, the delayed strain, where float32's
    6e-8 of the total is up to 1e-4 of the difference, measured), mass and p_min
    summaries and the per-stage attributes."""
    return Protocol(name, modules=_HISTORY, store=store, store_float64=store,
                    summaries=("mass", "p_min"), array_attrs=STAGE_ATTRS, **fields)

#: the numerics of the history sweeps (hlcreep.analysis.histories.HISTORY_OPTIONS): explicit
#: rtol and a fixed smallest cell (the activity dies: the layer is resolved from the start)
HISTORY_RTOL, HISTORY_H_MIN = 1.0e-5, 1.0e-6


#: measured: the paper scheme's kernel takes ~12 us per step at N = 8192 cells
PAPER_SECONDS_PER_CELL_STEP = 12e-6 / 8192
PAPER_N, PAPER_DT = 8192, 1.0e-5


def _paper_cost_creep(point, opts):
    return math.ceil(opts["t_end"] / PAPER_DT) * PAPER_N * PAPER_SECONDS_PER_CELL_STEP


def _paper_cost_startup(point, opts):
    return math.ceil(opts["strain_end"] / point["gdot"] / PAPER_DT) * PAPER_N * PAPER_SECONDS_PER_CELL_STEP


_CORE = ("hlcreep.protocols", "hlcreep.stationary")
_HISTORY = ("hlcreep.protocols", "hlcreep.initial")

PROTOCOLS = {
    p.name: p
    for p in (
        Protocol(
            "creep",
            axes=(ALPHA, S_D, DSIGMA),
            options=(T_END, TOL, RTOL, PPD, MESH_SCALE, scheme_option(("fv", "paper"))),
            defaults={"t_end": 1.0e4, "tol": None, "rtol": 1.0e-5, "ppd": 50, "mesh_scale": None,
                      "scheme": "fv"},
            solve=_solve_creep,
            modules=_CORE,
            sample_dim="t",
            # what the scenes and analyses read (features: gdot, its slope, gamma and
            # the companion's for the error estimates) and the plastic activity
            store=("gdot", "gamma", "Gamma", "dlngdot_dlnt", "gdot_companion",
                   "dlngdot_dlnt_companion"),
            # the paper scheme has no slope and no error-estimate companion
            store_required=("gdot", "gamma", "Gamma"),
            # the invariants (mass, mean stress) and positivity stay checkable
            summaries=("mass", "sigma", "p_min"),
            schemes=("fv", "paper"),
            description="step stress sigma_ext = sigma_y(alpha) + dsigma on a Gaussian of width s_d",
            cost=_paper_cost_creep,
        ),
        Protocol(
            "startup",
            axes=(ALPHA, S_D, GDOT),
            options=(STRAIN_END, TOL, RTOL, N_OUT, MESH_SCALE, scheme_option(("fv", "paper"))),
            defaults={"strain_end": 5.0, "tol": None, "rtol": 1.0e-5, "n_out": 1000,
                      "mesh_scale": None, "scheme": "fv"},
            solve=_solve_startup,
            modules=_CORE,
            # the runs of a sweep share the strain grid gamma_k = strain_end k / n_out
            sample_dim="gamma",
            store=("sigma", "Gamma", "t", "sigma_companion"),
            store_float64=("t",),
            store_required=("sigma", "Gamma", "t"),
            summaries=("mass", "p_min"),
            schemes=("fv", "paper"),
            description="constant strain rate gdot from a Gaussian of width s_d",
            cost=_paper_cost_startup,
        ),
        Protocol(
            "first_activation",
            axes=(ALPHA, S_D, DSIGMA),
            options=(T_END, TOL, RTOL, PPD, MESH_SCALE, scheme_option(("fv",))),
            defaults={"t_end": 1.0e4, "tol": None, "rtol": 1.0e-5, "ppd": 50, "mesh_scale": None,
                      "scheme": "fv"},
            solve=_solve_first_activation,
            modules=_CORE,
            sample_dim="t",
            store=("gdot", "Gamma", "gdot_q", "Gamma_q", "mass_q"),
            description="creep with the first-activation split (paper Eqs. 4-5)",
        ),
        Protocol(
            "flow_curve",
            axes=(ALPHA,),
            options=(GDOT_GRID,),
            defaults={"gdot": {"log10_start": -6.0, "log10_stop": 1.0, "log10_step": 0.1}},
            solve=_solve_flow_curve,
            modules=("hlcreep.stationary",),
            sample_dim="gdot",
            store=("sigma", "Gamma", "D"),
            store_float64=("sigma", "Gamma", "D"),
            description="exact stationary flow curve sigma(gdot)",
        ),
        Protocol(
            "static_yield",
            axes=(ALPHA_STATIC, S_D),
            options=(
                Option("tol", {"type": "number", "minimum": 1.0e-6, "maximum": 0.05}, "min",
                       "width of the final bracket of sigma_y^S (sigma_c), also the target of its "
                       "numerical error; sets the search's mesh (hlcreep.static_yield_stress)"),
                Option("t_max", {"type": "number", "minimum": 100}, "max",
                       "horizon of every run of the search (tau)"),
                Option("n_power", {"type": "integer", "minimum": 0, "maximum": 100}, "max",
                       "stresses above sigma_y^S at which tau_f is measured for the power law "
                       "(0: the search alone; else >= 3)"),
                Option("x_lo", {"type": "number", "exclusiveMinimum": 0, "maximum": 1}, "min",
                       "smallest sigma_ext - sigma_y^S of the power law (at least 10 brackets)"),
                Option("x_hi", {"type": "number", "exclusiveMinimum": 0, "maximum": 1}, "max",
                       "largest sigma_ext - sigma_y^S of the power law"),
            ),
            defaults={"tol": 1.0e-4, "t_max": 1.0e8, "n_power": 12, "x_lo": 1.0e-3, "x_hi": 0.1},
            solve=_solve_static_yield,
            modules=("hlcreep.static_yield",),
            sample_dim="k",
            store=STATIC_YIELD_SERIES,
            store_float64=STATIC_YIELD_SERIES,
            store_required=(),
            scalars=STATIC_YIELD_SCALARS,
            point_batches=True,
            description="static yield stress sigma_y^S(alpha, s_d) bracketed by bisection on the "
                        "imposed stress, and tau_f above it (hlcreep.static_yield_point)",
        ),
        _history_protocol(
            "aged_creep",
            axes=(ALPHA_ANY, SIGMA_EXT, T_W),
            options=(Option("gdot_pre", POSITIVE, "equal", "rate of the steady pre-shear"),
                     Option("t_creep", POSITIVE, "max", "longest creep after the rest (tau); "
                            "it stops at steady flow or arrest"),
                     RTOL, H_MIN),
            defaults={"gdot_pre": 0.1, "t_creep": 1.0e4, "rtol": HISTORY_RTOL,
                      "h_min": HISTORY_H_MIN},
            solve=_solve_aged_creep,
            store=_HISTORY_CREEP,
            store_required=_HISTORY_CREEP[:6],
            description="steady pre-shear at gdot_pre, rest t_w at fixed strain, creep at "
                        "sigma_ext (hlcreep.aged_creep)",
        ),
        _history_protocol(
            "recovery",
            axes=(ALPHA_ANY, SIGMA_EXT, T_LOAD),
            options=(Option("s_d", POSITIVE, "equal", "width of the quenched Gaussian"),
                     Option("t_recover", POSITIVE, "max", "duration of the recovery at sigma = 0"),
                     RTOL, H_MIN),
            defaults={"s_d": 0.28, "t_recover": 1.0e3, "rtol": HISTORY_RTOL,
                      "h_min": HISTORY_H_MIN},
            solve=_solve_recovery,
            store=_HISTORY_CREEP,
            store_required=_HISTORY_CREEP[:6],
            description="creep of the quenched Gaussian at sigma_ext for t_load, then the stress "
                        "removed (hlcreep.recovery)",
        ),
        _history_protocol(
            "relaxation",
            axes=(ALPHA_ANY, STRAIN),
            options=(Option("s_d", POSITIVE, "equal", "width of the quenched Gaussian"),
                     Option("gdot", POSITIVE, "equal", "rate of the start-up"),
                     Option("t_relax", POSITIVE, "max", "duration of the rest at fixed strain"),
                     RTOL, H_MIN),
            defaults={"s_d": 0.28, "gdot": 0.1, "t_relax": 1.0e3, "rtol": HISTORY_RTOL,
                      "h_min": HISTORY_H_MIN},
            solve=_solve_relaxation,
            store=("stage", "sigma", "gamma", "Gamma", "gdot", "sigma_companion"),
            store_required=("stage", "sigma", "gamma", "Gamma", "gdot"),
            description="start-up at gdot to the strain, then rest at fixed strain "
                        "(hlcreep.relaxation)",
        ),
        _history_protocol(
            "oscillatory",
            axes=(ALPHA_ANY, GAMMA0),
            options=(Option("initial", INITIAL, "equal", "initial state"),
                     Option("omega", POSITIVE, "equal", "angular frequency (1/tau)"),
                     Option("cycles", {"type": "integer", "minimum": 1, "maximum": 1000}, "equal",
                            "number of cycles"),
                     RTOL),
            # no fixed h_min: the strain sweeps P across the finest cells twice a cycle
            defaults={"initial": {"type": "Gaussian", "s_d": 0.28}, "omega": 0.1, "cycles": 4,
                      "rtol": HISTORY_RTOL},
            solve=_solve_oscillatory,
            # K and s2 close the energy balance of a cycle (cycle_moduli, also of the
            # companion's stress for the error estimate of G', G'')
            store=("stage", "sigma", "gamma", "gdot", "Gamma", "K", "s2", "sigma_companion"),
            store_required=("stage", "sigma", "gamma", "gdot", "Gamma", "K", "s2"),
            # per cycle (first harmonics, energy balance) and the final mesh (the linear
            # response about the rest state is taken on it)
            indexed=("G_storage", "G_loss", "G_abs", "I3_I1", "work", "dissipated",
                     "elastic_change", "change", "s_face"),
            description="strain-controlled oscillation gamma0 sin(omega t) from an initial state "
                        "(hlcreep.oscillatory)",
        ),
    )
}

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
for _p in PROTOCOLS.values():
    assert _NAME.match(_p.name), _p.name
    assert set(_p.defaults) == set(_p.option_names), _p.name
