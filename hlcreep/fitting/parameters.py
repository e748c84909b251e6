"""The fit parameters: names, units, transforms, bounds, and free/fixed/x0 resolution.

User parameters (what the result reports): ``alpha`` (the dimensionless coupling,
i.e. alpha / sigma_c^2 in the model of :mod:`hlcreep.model`), ``s_d`` (width of the
initial Gaussian, stress units), ``sigma_c`` (local yield threshold, stress),
``G0`` (shear modulus, stress), ``tau`` (plastic relaxation time, time) and, for a
flow curve, ``G0_tau`` (the product, stress x time: the only combination of G0
and tau that a flow curve determines).

Internally the optimiser works on theta: alpha itself and the natural logarithm
of every positive scale (so that the scales stay positive and their steps are
relative).
"""

from __future__ import annotations

import math

#: name -> (unit role, long name)
PARAMS = {
    "alpha": ("1", "mechanical coupling alpha / sigma_c^2 (dimensionless)"),
    "s_d": ("stress", "width of the initial Gaussian of local stresses (age proxy)"),
    "sigma_c": ("stress", "local yield threshold sigma_c"),
    "G0": ("stress", "shear modulus G0"),
    "tau": ("time", "plastic relaxation time tau"),
    "G0_tau": ("stress time", "product G0 tau (a flow curve determines only this combination)"),
}

#: the parameters of each kind of fit, and which of them are free by default
KIND_PARAMS = {
    "creep": ("alpha", "s_d", "sigma_c", "G0", "tau"),
    "startup": ("alpha", "s_d", "sigma_c", "G0", "tau"),
    "flow_curve": ("alpha", "sigma_c", "G0_tau"),
}

#: bounds of alpha (linear); the scales are bounded relative to the data's scales
ALPHA_BOUNDS = (0.02, 1.0)
#: bounds of the scale-free ratio s_d / sigma_c enforced by the model evaluation
S_D_REL_BOUNDS = (0.01, 3.0)
#: the scales (log-parametrised) range over these factors of the data's own scale
SCALE_RANGE = 1.0e4


def units_of(name, stress_units, time_units):
    role = PARAMS[name][0]
    if role == "1":
        return "1"
    if role == "stress":
        return stress_units
    if role == "time":
        return time_units
    return f"{stress_units} {time_units}"


def is_log(name):
    return name != "alpha"


def to_theta(name, value):
    return math.log(value) if is_log(name) else float(value)


def from_theta(name, theta):
    return math.exp(theta) if is_log(name) else float(theta)


def resolve(kind, free, fixed, x0):
    """Check the free / fixed / x0 choice of a fit; return (free tuple, fixed dict, x0 dict).

    Every parameter of the kind must be exactly one of free and fixed.  Names are
    checked (a flow curve refuses ``s_d``, which it does not depend on, and ``G0``
    or ``tau`` as free parameters, since it fixes only their product)."""
    names = KIND_PARAMS[kind]
    free = tuple(names) if free is None else tuple(free)
    fixed = dict(fixed or {})
    x0 = dict(x0 or {})
    if kind == "flow_curve":
        for n in ("G0", "tau"):
            if n in free:
                raise ValueError(f"a flow curve determines only the product G0*tau, not {n}: "
                                 "fit 'G0_tau' instead")
        if "s_d" in free or "s_d" in fixed:
            raise ValueError("a flow curve (steady state) does not depend on s_d; leave it out")
    for n in free:
        if n not in names:
            raise ValueError(f"free: {n!r} is not a parameter of a {kind.replace('_', ' ')} fit "
                             f"(parameters: {', '.join(names)})")
    if len(set(free)) != len(free):
        raise ValueError(f"free: a parameter is listed twice ({', '.join(free)})")
    if not free:
        raise ValueError("free: no parameter to fit")
    extra = ("G0", "tau") if kind == "flow_curve" else ()
    for n, v in fixed.items():
        if n not in names and n not in extra:
            raise ValueError(f"fixed: {n!r} is not a parameter of a {kind.replace('_', ' ')} fit "
                             f"(parameters: {', '.join(names)})")
        if n in free:
            raise ValueError(f"{n!r} is both free and fixed")
        fixed[n] = _check_value(f"fixed {n}", n, v)
    if kind == "flow_curve" and "G0" in fixed and "tau" in fixed:
        raise ValueError("fix at most one of G0 and tau for a flow curve (or fix G0_tau)")
    missing = [n for n in names if n not in free and n not in fixed]
    if missing:
        raise ValueError(f"{', '.join(missing)} neither free nor fixed: list them in free or give "
                         "their values in fixed")
    for n, v in x0.items():
        if n not in free:
            raise ValueError(f"x0: {n!r} is not a free parameter (free: {', '.join(free)})")
        x0[n] = _check_value(f"x0 {n}", n, v)
    return free, fixed, x0


def positive_number(label, v):
    """``float(v)``, or a ValueError naming ``label`` unless it is a finite number > 0."""
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{label} must be a number, got {v!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{label} must be finite and > 0, got {v!r}")
    return v


def _check_value(label, name, v):
    v = positive_number(label, v)
    if name == "alpha" and not ALPHA_BOUNDS[0] <= v <= ALPHA_BOUNDS[1]:
        raise ValueError(f"{label} must lie in [{ALPHA_BOUNDS[0]:g}, {ALPHA_BOUNDS[1]:g}], got {v!r}")
    return v
