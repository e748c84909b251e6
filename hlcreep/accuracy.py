"""Accuracy on request: ``tol`` is the relative error wanted on the outputs.

A run at tolerance ``tol`` chooses its step tolerance and its mesh, solves,
estimates its own error with the companion run (:mod:`hlcreep.error_estimate`)
and, while the estimate exceeds ``tol``, refines and repeats: a global error
control on the run's responses (the rate under stress control, the stress under
rate control) and its strain, relative to max(|y(t)|, 1e-6 max |y|), and for a
creep run on tau_m, tau_f and gdot_min located on the solver's steps (for a
start-up on sigma_o and gamma_o).  Each estimate enters with a margin for its own
accuracy (``SERIES_MARGIN``, ``OBSERVABLE_MARGIN``).  Below
``extrapolation.EXTRAPOLATE_BELOW`` every attempt is Richardson-extrapolated over
three meshes and three step tolerances (:mod:`hlcreep.extrapolation`), whose
estimate splits the mesh and time shares itself; above it, a point whose first run
estimates an error so far above tol that it needs the accuracy of an extrapolated run
(:func:`switch_tol`) is refined by one.  The rest of this docstring is the scheme of
one run and its companion.

Measured (the tolerance and work-precision benchmarks): the mesh error is second
order in the mesh scale, with a constant that varies by two orders of magnitude
over the paper's range; the time error of the series is 1-10 rtol, but the time of
a shallow minimum is set by the time error (tau_m 1.3e-3 off at rtol 1e-4 on any
mesh).  So the first attempt of a creep program takes the step tolerance
``RTOL_PER_TOL`` x tol and the mesh scale sqrt(tol / ``MESH_CONSTANT``) (from the
short creep of benchmark case a); while the control error exceeds tol, a second
companion on the same mesh at 10 x rtol separates the time error from the mesh
error (of the series and of the observables) and each is refined by what it needs
(:func:`refine`), within the run's budget: a refinement whose mesh would exceed
``max_cells``, or whose predicted kernel time would exceed what is left of
``max_wall`` (:class:`hlcreep.solver.Budget`), is not started, and the result is
flagged ``tol_met = 0`` with ``tol_stopped_by`` naming the limit.
"""

import math

#: default requested accuracy
DEFAULT_TOL = 1.0e-3
TOL_RANGE = (1.0e-8, 0.1)
#: step tolerance per unit of tol: tau_m of a shallow minimum is set by the time
#: error (alpha 0.2, s_d 0.22, dsigma 0.4: 1.3e-3 off at rtol 1e-4 on any mesh, 5e-4
#: at 3e-5; measured), so the first attempt takes 3e-2 tol rather than 1e-1
RTOL_PER_TOL = 0.03
#: error constant of the first guess, error ~ MESH_CONSTANT scale^2: with the margins
#: below, the short creep of benchmark case a meets tol = 1e-3 at mesh scale 0.33 and
#: rtol 3e-5 (control error 7.2e-4; 1.3e-3 at scale 0.45, measured)
MESH_CONSTANT = 1.6e-2
#: the same for programs of imposed rates only (start-up): the stress series is far
#: inside tol at the looser first guess (benchmark start-ups at tol 1e-3: 6e-5 - 4e-4)
RATE_RTOL_PER_TOL = 0.1
RATE_MESH_CONSTANT = 5.0e-3
#: margins of the control: tol is met when SERIES_MARGIN x the estimated error of the
#: series and OBSERVABLE_MARGIN x that of tau_m, tau_f, gdot_min (creep) are below it.
#: The estimate's own accuracy sets them: over the tolerance benchmark's ten points at
#: tol 1e-2 - 1e-4, true / estimated reached 1.36 on the series (near sigma_y^S, where
#: the steep rise magnifies a shift in time) and 1.8 on tau_m of a shallow minimum (its
#: position is set by the slope of the rate's error)
SERIES_MARGIN = 1.5
OBSERVABLE_MARGIN = 2.0
#: refinements after the first attempt
MAX_REFINEMENTS = 4
#: a refinement shrinks the mesh scale by at least this factor and at most _MAX_SHRINK x,
#: whatever the order of its error (a fourth-order error capped at 100 x, as the
#: second-order one was, let the scale shrink by 3.2 x only: near sigma_y^S, case c at
#: tol 1e-5, the first nested attempt estimated 1.4e-2 and the point took three)
_MIN_SHRINK = 0.7
_MAX_SHRINK = 10.0


def check_tol(tol):
    from .model import check_finite

    v = check_finite("tol", tol, positive=True)
    if not TOL_RANGE[0] <= v <= TOL_RANGE[1]:
        raise ValueError(f"tol must be in [{TOL_RANGE[0]:g}, {TOL_RANGE[1]:g}], got {tol!r}")
    return v


def extrapolated(tol):
    """Whether a run at ``tol`` is Richardson-extrapolated (:mod:`hlcreep.extrapolation`)."""
    from .extrapolation import EXTRAPOLATE_BELOW

    return tol < EXTRAPOLATE_BELOW


def switch_tol(tol, err, exponent=1.0):
    """The tol whose first guess a point needs, after one run at ``tol`` estimated an error
    ``err`` (the control's): tol (tol / err)^exponent, tol^2 / err by default.  The first guess of a single run meets tol at a
    typical point (benchmark case a); a point where it estimates err is err / tol times
    harder, and its extrapolated error is taken to be as many times larger (near
    sigma_y^S, case c, 142 x at tol 1e-3 for the single run and 110 x at tol 1e-5 for the
    extrapolated one, against case a, measured).  When that tol is below
    ``extrapolation.EXTRAPOLATE_BELOW`` the refinement is an extrapolated run at its
    first guess (:func:`hlcreep.runner.finish`): a single run would need ~(err / tol)^(1/2)
    times finer meshes, and more attempts.  The mesh of that first guess takes the
    scheme's ``hardness_exponent`` (:class:`hlcreep.extrapolation.ExtrapolationScheme`):
    on nested meshes the Romberg error of a hard point is harder still than its
    second-order one (case c: its constant ~(142)^2 x case a's at tol 1e-3)."""
    # an infinite estimate (an observable found by one run and not the other) says
    # nothing of how much harder the point is
    return tol * (tol / err) ** exponent if 0.0 < err < math.inf else tol


def switch_guess(tol, err, stress, rate_stages, creep):
    """(rtol, mesh scale) of the extrapolated run that refines a single run at ``tol``
    whose control error was ``err`` (:func:`switch_tol`): the step tolerance of the first
    guess at tol^2 / err, the mesh of the first guess at tol (tol / err)^exponent, the
    exponent the scheme's ``hardness_exponent``."""
    from . import extrapolation

    exponent = extrapolation.scheme_for(rate_stages, creep).hardness_exponent
    rtol = first_guess(switch_tol(tol, err), stress, rate_stages=rate_stages, creep=creep)[0]
    scale = first_guess(switch_tol(tol, err, exponent), stress, rate_stages=rate_stages,
                        creep=creep)[1]
    return rtol, scale


def first_guess(tol, stress=True, extrapolate=True, rate_stages=None, creep=True):
    """(rtol, mesh scale) of the first attempt at ``tol``; ``stress``: the program has a
    stress-controlled stage (a creep response, its extrema controlled too), else the
    first guess of imposed rates (RATE_RTOL_PER_TOL, RATE_MESH_CONSTANT).  A run that is
    extrapolated (``extrapolate`` and :func:`extrapolated`) takes the mesh scale of its
    extrapolated error instead: on nested meshes (a creep run of imposed stress alone, a
    Romberg result) fifth order, (tol / extrapolation.ROMBERG_MESH_CONSTANT)^(1/5) and at most
    extrapolation.NESTED_MAX_SCALE, else third order, (tol /
    extrapolation.MESH_CONSTANT)^(1/3); and the step tolerance of its time error (~ the
    scheme's time_constant x rtol, or what is left of it:
    :func:`hlcreep.extrapolation.scheme_for`; ``rate_stages``, whether a stage imposes the
    rate, default not ``stress``; ``creep``, whether it is one constant-stress stage)."""
    from . import extrapolation

    per_tol, constant = (RTOL_PER_TOL, MESH_CONSTANT) if stress else \
        (RATE_RTOL_PER_TOL, RATE_MESH_CONSTANT)
    rtol = per_tol * tol
    if extrapolate and extrapolated(tol):
        scheme = extrapolation.scheme_for(not stress if rate_stages is None else rate_stages,
                                          creep)
        if scheme.nested:
            scale = min(scheme.max_scale,
                        (tol / scheme.mesh_constant) ** (1.0 / scheme.mesh_order))
        else:
            scale = (tol / (extrapolation.MESH_CONSTANT if stress
                            else extrapolation.RATE_MESH_CONSTANT)) ** (1.0 / 3.0)
        tc, margin = (scheme.time_constant, OBSERVABLE_MARGIN) if stress else \
            (extrapolation.RATE_TIME_CONSTANT, SERIES_MARGIN)
        rtol = extrapolation.SHARES[0] * tol / (margin * tc)
    else:
        scale = math.sqrt(tol / constant)
    return rtol, min(3.0, max(0.005, scale))


def refine(rtol, scale, tol, estimate, time_estimate, mesh_order=2, time_order=1.0,
           shares=(0.25, 0.25)):
    """(rtol, mesh scale) of the next attempt after an estimate above tol.

    The companion changes mesh and step tolerance together (both errors scale by
    ~10 between it and the run), so it cannot tell which dominates, and either can:
    the time error of gdot at the minimum of a long creep regime is ~10 rtol, the
    mesh error there ~7e-3 (mesh scale)^2 (measured).  ``time_estimate`` comes from a
    second companion at 10 x rtol on the same mesh; the mesh's share is the rest.
    Each is brought to tol / 4 (the margin the companion estimate needs when the
    two shares change by different factors: measured true/estimated up to 1.7 at
    tol / 2.5): rtol scales with its error, the mesh
    scale with the square root of its error (second order in h); at least one of
    them shrinks by 0.7 or more.  ``mesh_order``: the order of the mesh error in the mesh
    scale (3 or 4 for an extrapolated run, whose time share is known exactly: its time
    comparison), ``time_order`` that of the time error in rtol (2/3 there), ``shares``
    the fractions of tol the time and the mesh error are brought to (there the two
    estimates add up by construction and need no further margin: 0.4 and 0.5)."""
    e_time = min(time_estimate, estimate) if math.isfinite(time_estimate) else estimate
    e_mesh = max(estimate - e_time, 0.0)
    f_time = max(1.0, e_time / (shares[0] * tol))
    f_mesh = max(1.0, e_mesh / (shares[1] * tol))
    if f_time < 1.0 / _MIN_SHRINK and f_mesh < 1.0 / _MIN_SHRINK ** mesh_order:
        f_mesh = 1.0 / _MIN_SHRINK ** mesh_order  # both small: make progress on the mesh
    return (max(1e-12, rtol / min(f_time ** (1.0 / time_order), 100.0)),
            scale / min(f_mesh ** (1.0 / mesh_order), _MAX_SHRINK))
