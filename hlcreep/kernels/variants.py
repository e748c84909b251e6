"""What a program's compiled time loop contains: its kind, and the steps chosen by it.

The time loop (:func:`hlcreep.kernels.program.integrate_program`) serves every
program: stress- and rate-controlled stages, Rosenbrock23 and Rodas4, central and
limited faces.  Compiled as one function it held all of them, and the first creep
run of a process with an empty cache compiled LAOS, imposed-rate faces and Rodas4
as well (65 s, measured on 2 cores).  So the loop is compiled per *kind*: a set of
the stage paths a program takes, one bit each,

    ROS23_STRESS   a stress-controlled stage stepped by Rosenbrock23,
    ROS23_RATE     an imposed-rate stage stepped by Rosenbrock23 (any faces),
    RODAS4_STRESS  a stress-controlled stage stepped by Rodas4,
    RODAS4_RATE    an imposed-rate stage with central faces stepped by Rodas4,

and the loop calls the functions below with its kind as a compile-time constant:
each resolves, while the loop is typed, to the real step where the kind holds that
path and to a stub that is never called where it does not, so a creep run compiles
the stress-controlled Rosenbrock23 step alone.  The Python side picks the smallest
compiled entry whose kind covers the program (:func:`kind_of`, :data:`ENTRY_KINDS`).
"""

import numpy as np
from numba import njit, types
from numba.extending import overload

from .operators import rhs, rhs_central
from .rodas import rodas_rate, rodas_step, rodas_stress
from .rosenbrock import step, step_rate, step_stress

ROS23_STRESS = 1
ROS23_RATE = 2
RODAS4_STRESS = 4
RODAS4_RATE = 8
ANY = ROS23_STRESS | ROS23_RATE | RODAS4_STRESS | RODAS4_RATE
RATE = ROS23_RATE | RODAS4_RATE

#: the kinds compiled as entries of their own, smallest first: a creep or a recovery
#: (stress stages by Rosenbrock23), a start-up, relaxation or strain oscillation
#: (imposed rates), both (a pre-shear and rest before creep), a creep at a tight tol
#: (Rodas4), and everything else
ENTRY_KINDS = (ROS23_STRESS, ROS23_RATE, ROS23_STRESS | ROS23_RATE, RODAS4_STRESS, ANY)

#: what each entry is, for the compile notice (:mod:`hlcreep.kernels.notice`), and about
#: how long its first compilation takes on 2 cores (measured cold, machine loaded)
ENTRY_TEXT = {
    ROS23_STRESS: ("the time loop for imposed stress (Rosenbrock23)", 30),
    ROS23_RATE: ("the time loop for imposed rates (Rosenbrock23, limited faces)", 30),
    ROS23_STRESS | ROS23_RATE: ("the time loop for imposed stress and rates (Rosenbrock23)", 40),
    RODAS4_STRESS: ("the time loop for imposed stress (Rodas4)", 30),
    ANY: ("the time loop for any program (Rosenbrock23 and Rodas4)", 60),
}

#: the stub's return value: a rejected step (never taken: the loop checks each stage's
#: path against its kind before it steps)
_NO_STEP = (np.inf, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@njit(cache=True)
def stage_path(stress, rodas):
    """The kind bit of a stage: its control mode (``stress``) and integrator (``rodas``:
    Rodas4, which takes the stages with central faces when the run's method is
    Rodas4)."""
    if stress:
        return RODAS4_STRESS if rodas else ROS23_STRESS
    return RODAS4_RATE if rodas else ROS23_RATE


def kind_of(mode, limiter, rodas_method, mode_stress, limiter_none):
    """The kind of a program from its stages' control modes and limiters (arrays) and
    whether the run's method is Rodas4: the union of :func:`stage_path` over its stages."""
    path = stage_path.py_func  # the same rule in Python: no compiled call per stage
    kind = 0
    for m, lim in zip(np.asarray(mode).tolist(), np.asarray(limiter).tolist()):
        kind |= path(m == mode_stress, bool(rodas_method) and lim == limiter_none)
    return kind


def entry_kind(kind):
    """The smallest of :data:`ENTRY_KINDS` that holds every path of ``kind``."""
    for k in ENTRY_KINDS:
        if kind & ~k == 0:
            return k
    raise ValueError(f"no compiled entry holds kind {kind}")


def _literal(kind):
    if not isinstance(kind, types.IntegerLiteral):
        raise TypeError("the kind of a compiled time loop must be a compile-time constant")
    return kind.literal_value


def ros23_step(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm,
               ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk):
    """:func:`hlcreep.kernels.rosenbrock.step`, compiled for the control modes of ``kind``
    only.  Callable from compiled code only."""
    raise TypeError("ros23_step is for compiled code")


@overload(ros23_step, prefer_literal=True)
def _ros23_step(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm,
                ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk):
    k = _literal(kind)
    fn = {ROS23_STRESS | ROS23_RATE: step, ROS23_STRESS: step_stress, ROS23_RATE: step_rate,
          0: None}[k & (ROS23_STRESS | ROS23_RATE)]
    if fn is None:
        return lambda kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, \
            mass_norm, ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk: _NO_STEP

    def impl(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm,
             ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk):
        return fn(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, limiter, closure, mass_norm,
                  ge_half, ge_new, dge, rtol, atol, gamma_atol, g_atol, wk)
    return impl


def rodas4_step(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge,
                rtol, atol, gamma_atol, g_atol, wk, rk):
    """:func:`hlcreep.kernels.rodas.rodas_step`, compiled for the control modes of ``kind``
    only.  Callable from compiled code only."""
    raise TypeError("rodas4_step is for compiled code")


@overload(rodas4_step, prefer_literal=True)
def _rodas4_step(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge,
                 rtol, atol, gamma_atol, g_atol, wk, rk):
    k = _literal(kind)
    fn = {RODAS4_STRESS | RODAS4_RATE: rodas_step, RODAS4_STRESS: rodas_stress,
          RODAS4_RATE: rodas_rate, 0: None}[k & (RODAS4_STRESS | RODAS4_RATE)]
    if fn is None:
        return lambda kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, \
            ges, dge, rtol, atol, gamma_atol, g_atol, wk, rk: _NO_STEP

    def impl(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge,
             rtol, atol, gamma_atol, g_atol, wk, rk):
        return fn(P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, mass_norm, ges, dge,
                  rtol, atol, gamma_atol, g_atol, wk, rk)
    return impl


def loop_rhs(kind, P, g, Gam, alpha, d_extra, geo, limiter, out, am):
    """:func:`hlcreep.kernels.operators.rhs`, compiled with central faces only where
    ``kind`` has no imposed-rate stage (stress-controlled stages have central faces).
    Callable from compiled code only."""
    raise TypeError("loop_rhs is for compiled code")


@overload(loop_rhs, prefer_literal=True)
def _loop_rhs(kind, P, g, Gam, alpha, d_extra, geo, limiter, out, am):
    if _literal(kind) & RATE:
        def any_faces(kind, P, g, Gam, alpha, d_extra, geo, limiter, out, am):
            rhs(P, g, Gam, alpha, d_extra, geo, limiter, out, am)
        return any_faces

    def central(kind, P, g, Gam, alpha, d_extra, geo, limiter, out, am):
        rhs_central(P, g, Gam, alpha, d_extra, geo, out)
    return central

