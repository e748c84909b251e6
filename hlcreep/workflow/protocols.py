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
              "relative tolerance (the mesh follows it)")
PPD = Option("ppd", {"type": "integer", "minimum": 1, "maximum": 1000}, "max",
             "output times per decade of t")
N_OUT = Option("n_out", {"type": "integer", "minimum": 10, "maximum": 100000}, "max",
               "output times, uniform in strain")
MESH_SCALE = Option("mesh_scale", {"type": "number", "minimum": 0.01, "maximum": 10}, "min",
                    "cell widths relative to those at the default rtol (default: from rtol)")
GDOT_GRID = Option("gdot", GDOT.values_schema(), "equal", "rates of the exact flow curve")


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
    store_required: tuple = ()
    summaries: tuple = ()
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

    def batch_regex(self):
        """Wildcard regex of a batch name: the fixed axes as directories and file
        stem, an optional part number for rows longer than a batch."""
        fixed = self.axes[:-1]
        if not fixed:
            return r"all(_part\d{3})?"
        parts = [f"{a.name}{a.regex}" for a in fixed]
        head = parts[0] if len(parts) == 1 else parts[0] + "/" + "_".join(parts[1:])
        return head + r"(_part\d{3})?"

    def batch_name(self, fixed_values, part=None):
        """Name of the batch holding the row ``fixed_values`` (all axes but the last)."""
        fixed = self.axes[:-1]
        labels = [f"{a.name}{a.label(v)}" for a, v in zip(fixed, fixed_values)]
        if not labels:
            head = "all"
        elif len(labels) == 1:
            head = labels[0]
        else:
            head = labels[0] + "/" + "_".join(labels[1:])
        return head if part is None else f"{head}_part{part:03d}"


# Solve functions: one parameter point (a dict axis -> float) and its merged
# options -> the protocol's Dataset.  They import lazily: planning a workflow
# must not pay for numba and xarray.

def _fv_kwargs(opts):
    o = dict(opts)
    if o.get("mesh_scale") is None:
        o.pop("mesh_scale", None)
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


#: measured: the paper scheme's kernel takes ~12 us per step at N = 8192 cells
PAPER_SECONDS_PER_CELL_STEP = 12e-6 / 8192
PAPER_N, PAPER_DT = 8192, 1.0e-5


def _paper_cost_creep(point, opts):
    return math.ceil(opts["t_end"] / PAPER_DT) * PAPER_N * PAPER_SECONDS_PER_CELL_STEP


def _paper_cost_startup(point, opts):
    return math.ceil(opts["strain_end"] / point["gdot"] / PAPER_DT) * PAPER_N * PAPER_SECONDS_PER_CELL_STEP


_CORE = ("hlcreep.protocols", "hlcreep.stationary")

PROTOCOLS = {
    p.name: p
    for p in (
        Protocol(
            "creep",
            axes=(ALPHA, S_D, DSIGMA),
            options=(T_END, RTOL, PPD, MESH_SCALE, scheme_option(("fv", "paper"))),
            defaults={"t_end": 1.0e4, "rtol": 1.0e-5, "ppd": 50, "mesh_scale": None, "scheme": "fv"},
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
            options=(STRAIN_END, RTOL, N_OUT, MESH_SCALE, scheme_option(("fv", "paper"))),
            defaults={"strain_end": 5.0, "rtol": 1.0e-5, "n_out": 1000, "mesh_scale": None,
                      "scheme": "fv"},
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
            options=(T_END, RTOL, PPD, MESH_SCALE, scheme_option(("fv",))),
            defaults={"t_end": 1.0e4, "rtol": 1.0e-5, "ppd": 50, "mesh_scale": None, "scheme": "fv"},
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
    )
}

_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
for _p in PROTOCOLS.values():
    assert _NAME.match(_p.name), _p.name
    assert set(_p.defaults) == set(_p.option_names), _p.name
