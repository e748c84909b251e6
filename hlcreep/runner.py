"""``hlcreep.run``: any loading program, from any initial state, error-controlled.

    ds = hlcreep.run(0.3, hlcreep.Stationary(0.1), [hlcreep.Rest(10.0), hlcreep.Stress(0.3, 1e3)])

validates the model, the initial state and the program, chooses the mesh
from the tolerance and what the program will do (the rates and stresses it
imposes), solves it (:func:`hlcreep.solver.solve`, refining where needed),
repeats it on a coarser mesh for the error estimate
(:mod:`hlcreep.error_estimate`) and returns one Dataset over the global time
(:func:`hlcreep.solution.run_dataset`).  The protocols of
:mod:`hlcreep.protocols` are presets over it.
"""

import math
import time as _time
from dataclasses import dataclass, replace

import numpy as np

from . import error_estimate as _est
from . import solver as _solver
from .initial import as_initial_state
from .model import HLModel, check_finite
from .program import Program
from .solution import run_dataset

MESH_KEYS = ("L", "h_min", "ratio", "h_in", "h_out", "h_zero", "near", "h_far")
KERNEL_KEYS = ("atol", "h0", "max_steps", "steady_tol", "steady_slope", "steady_hold",
               "gamma_floor", "wall_tol", "strain_tol")
#: options of the stages that impose a nonzero rate (fronts advected while D ~ 0)
RATE_KEYS = ("limiter", "gamma_atol", "pos_tol")
#: advective-face limiter of imposed-rate stages (stress control keeps central faces)
RATE_LIMITER = "vanleer"
# Imposed rates carry sharp fronts (an initial Gaussian, the trailing edge leaving
# s = -1, the jump Gamma/gdot at the re-injection s = 0) while D = alpha Gamma is
# tiny: cell Péclet numbers >> 2, where central faces oscillate and P goes negative.
# Those faces are van Leer limited (positive, second order where smooth), steps
# that still dip below zero are rejected, and Gamma is error-controlled down to an
# absolute level atol (the mass it stands for) instead of relatively at any size.
# The interior is finer and more gently graded, for accuracy.
RATE_H_IN = 0.005
RATE_RATIO_M1 = 0.05


def check_mesh_scale(mesh_scale, rtol):
    """The main run's mesh scale: ``mesh_scale`` if given, else the tolerance's."""
    if mesh_scale is None:
        return _solver.mesh_scale(rtol)
    v = check_finite("mesh_scale", mesh_scale, positive=True)
    if not 0.01 <= v <= 10.0:
        raise ValueError(f"mesh_scale must be in [0.01, 10], got {mesh_scale!r}")
    return v


def split_options(options):
    """(mesh, kernel, rate) option dicts; an unknown key is a ValueError naming it."""
    allowed = set(MESH_KEYS + KERNEL_KEYS + RATE_KEYS)
    unknown = set(options) - allowed
    if unknown:
        raise ValueError(f"unknown option(s): {sorted(unknown)}; allowed: {sorted(allowed)}")
    pick = lambda keys: {k: options[k] for k in keys if k in options}  # noqa: E731
    rate = pick(RATE_KEYS)
    if "limiter" in rate:
        _solver.limiter_code(rate["limiter"])  # validate before any work
    return pick(MESH_KEYS), pick(KERNEL_KEYS), rate


def mesh_hints(model, init, kstages):
    """(center, width, g_max, D_max) for the mesh policy (kernel units): where P will
    sit (the initial state and every imposed stress) and the fastest rate and
    largest diffusion the program can produce (initial state, steady states of its
    stresses and rates)."""
    from .stationary import stationary_state

    h = init.hints(model.sigma_c)
    a = model.alpha_reduced
    center = h.center
    g_max = abs(h.g0)
    gam_max = h.Gamma0
    for ks in kstages:
        if ks.mode == "stress":
            sig = abs(ks.offset) + abs(ks.amplitude)
            if sig > abs(center):
                center = math.copysign(sig, ks.offset or 1.0)
            g = abs(ks.steady_target)
            g += abs(ks.amplitude * ks.omega)
        else:
            g = abs(ks.offset) + abs(ks.amplitude)
        if g > g_max:
            g_max = g
        if g > 0.0:
            gam_max = max(gam_max, stationary_state(a, g)["Gamma"])
    return center, h.width, g_max, a * gam_max


class _Solve:
    """One program on one model, solvable at any tolerance and mesh coarsening (the
    main run and its companion share everything else)."""

    def __init__(self, model, init, program, kstages_at, outputs, mesh_opts, kernel_opts,
                 rate_opts, scale, reinject):
        self.model, self.init, self.program = model, init, program
        self.kstages_at, self.outputs = kstages_at, outputs
        self.mesh_opts, self.kernel_opts, self.rate_opts = mesh_opts, kernel_opts, rate_opts
        self.scale, self.reinject = scale, reinject
        self.hints = None
        self.rate_stages = any(program.imposes_rate(k) for k in range(len(program)))

    def __call__(self, rtol, coarsen=1.0, snapshots=True, keep_negative=False, scale=None):
        m = self.model
        kstages = self.kstages_at(rtol)
        if self.hints is None:  # the same for every tolerance
            self.hints = mesh_hints(m, self.init, kstages)
        center, width, g_max, D_max = self.hints
        scale = self.scale if scale is None else scale
        base_mesh = dict(self.mesh_opts)
        if self.rate_stages:
            base_mesh = {"h_in": RATE_H_IN * scale,
                         "ratio": 1.0 + min(0.3, RATE_RATIO_M1 * scale)} | base_mesh
        stored = self.init.grid if (coarsen == 1.0 and not self.mesh_opts
                                    and scale == self.scale) else None

        def make_grid(mesh):
            if stored is not None and mesh == base_mesh:
                return stored
            return _solver.default_grid(m.alpha_reduced, rtol, s_d=width, center=center,
                                        g_max=g_max, D_max=D_max, scale=scale, coarsen=coarsen,
                                        **mesh)

        outputs, flags = self.outputs
        if not snapshots:
            outputs = [_solver.StageOutputs(o.times, o.snapshot & False) for o in outputs]
        kopts = dict(self.kernel_opts)
        return _solver.solve(
            make_grid, lambda grid: self.init.cell_averages(grid, m.sigma_c), m.alpha_reduced,
            kstages, outputs, mesh_opts=base_mesh, refine=not self.init.fixed_mesh,
            keep_negative=keep_negative, gamma0=self.init.gamma0 / m.strain_unit,
            t0=self.init.t0 / m.tau, reinject=self.reinject, rtol=rtol, is_output=flags, **kopts)


@dataclass
class Plan:
    """What :func:`prepare` validated and derived: the model, the program, the
    initial state, the solve callable, and the numerics: ``tol`` (global error
    control; None in the expert mode of an explicit ``rtol`` / mesh) with the
    first attempt's ``rtol`` and mesh ``scale``."""

    model: object
    program: object
    init: object
    solve: object
    rtol: float
    scale: float
    tol: float = None


def numerics(tol, rtol, mesh_scale, mesh_opts):
    """(tol, rtol, mesh scale): ``tol`` (default 1e-3 when nothing is given) sets both
    the step tolerance and the mesh; an explicit ``rtol``, ``mesh_scale`` or mesh key
    is the expert's mode (no global control), and contradicts ``tol``."""
    from . import accuracy

    expert = [k for k, v in (("rtol", rtol), ("mesh_scale", mesh_scale)) if v is not None]
    expert += sorted(mesh_opts)
    if tol is not None and expert:
        raise ValueError(f"give tol or the expert settings {expert}, not both: tol chooses the "
                         "step tolerance and the mesh itself")
    if tol is None and expert:
        r = _solver.check_rtol(rtol)
        return None, r, check_mesh_scale(mesh_scale, r)
    tol = accuracy.check_tol(accuracy.DEFAULT_TOL if tol is None else tol)
    r, scale = accuracy.first_guess(tol)
    return tol, r, scale


def prepare(alpha, initial, stages, *, tol=None, rtol=None, times=None, snapshots=(), sigma_c=1.0,
            G0=1.0, tau=1.0, mesh_scale=None, per_decade=50, n_out=1000, points_per_cycle=None,
            reinject=True, **options):
    """Everything :func:`run` validates and derives before any work (a :class:`Plan`)."""
    model = HLModel(alpha, sigma_c=sigma_c, G0=G0, tau=tau)
    mesh_opts, kernel_opts, rate_opts = split_options(options)
    tol, rtol, scale = numerics(tol, rtol, mesh_scale, mesh_opts)
    init = as_initial_state(initial, model)
    program = Program(stages)
    from .program import POINTS_PER_CYCLE

    outputs = program.outputs(model, times=times, snapshots=snapshots, t0=init.t0,
                              per_decade=per_decade, n_out=n_out,
                              points_per_cycle=points_per_cycle or POINTS_PER_CYCLE)

    base = program.kernel_stages(model, rtol, {})

    def kstages_at(r):
        """The kernel stages at step tolerance r (the companion's differs): the rate
        stages' absolute tolerances and the oscillating stress's rate floor follow r."""
        atol = kernel_opts.get("atol") or _solver.ATOL_FACTOR * r
        rate = {"limiter": RATE_LIMITER, "pos_tol": _solver.NEGATIVITY_TOL,
                "gamma_atol": atol} | rate_opts
        return [replace(ks, **rate) if program.imposes_rate(k)
                else replace(ks, g_atol=ks.g_atol * r / rtol) for k, ks in enumerate(base)]

    solve = _Solve(model, init, program, kstages_at, outputs, mesh_opts, kernel_opts, rate_opts,
                   scale, reinject)
    return Plan(model, program, init, solve, rtol, scale, tol)


def run(alpha, initial, stages, *, tol=None, rtol=None, times=None, snapshots=(), sigma_c=1.0,
        G0=1.0, tau=1.0, estimate_error=True, mesh_scale=None, per_decade=50, n_out=1000,
        points_per_cycle=None, reinject=True, **options):
    """Run a loading program from an initial state (paper Eq. 1 under any history).

    Parameters
    ----------
    alpha : mechanical coupling (units of stress squared; alpha / sigma_c^2 is the
        dimensionless coupling, a yield stress exists below 1/2).
    initial : :class:`hlcreep.Gaussian`, :class:`hlcreep.Stationary`, a callable
        P0(s), cell averages on the solver mesh, or a Dataset returned by any
        protocol (the run continues from its final state, time and strain).
    stages : list of :class:`hlcreep.Stress`, :class:`hlcreep.Rate`,
        :class:`hlcreep.Rest`, :class:`hlcreep.OscillatoryStrain`,
        :class:`hlcreep.OscillatoryStress` (or their dict descriptions).
    tol : the relative accuracy wanted on the outputs (default 1e-3): the run chooses
        its step tolerance and mesh, checks them with its error estimate and refines
        until the estimate is below tol (:mod:`hlcreep.accuracy`); the result says
        what it did (``tol_met``, ``tol_attempts``, ``err_est_total``).
    rtol : the expert's step tolerance instead of tol (no global control); the mesh
        follows it (widths ~ sqrt(rtol / 1e-5)) unless ``mesh_scale`` sets it apart.
    times, snapshots : global output times and the times at which P(s) is stored;
        default outputs: per stage, ``per_decade`` log-spaced points per decade
        under constant stress and at rest, ``n_out`` uniform points under a
        constant rate, ``points_per_cycle`` (64) per cycle of an oscillation.
    estimate_error : repeat the run on a coarser mesh at 10 x rtol and report the
        estimated error of each stage's response (``gdot_err_est`` under stress
        control, ``sigma_err_est`` under rate control).
    reinject : False drops the delta re-injection (the never-activated population
        P_q of paper Eq. 4).
    **options : mesh keys (L, h_min, ratio, h_in, h_out, h_zero, near, h_far), kernel
        keys (atol, h0, max_steps, steady_tol, steady_slope, steady_hold,
        gamma_floor, wall_tol) and the imposed-rate keys (limiter, gamma_atol, pos_tol).

    Returns an xarray Dataset over the global time ``t`` (see
    :mod:`hlcreep.solution`); bad input raises a ValueError naming the stage and
    the field before any work starts.
    """
    wall0 = _time.perf_counter()
    plan = prepare(alpha, initial, stages, tol=tol, rtol=rtol, times=times, snapshots=snapshots,
                   sigma_c=sigma_c, G0=G0, tau=tau, mesh_scale=mesh_scale, per_decade=per_decade,
                   n_out=n_out, points_per_cycle=points_per_cycle, reinject=reinject, **options)
    return finish(plan, estimate_error=estimate_error, wall0=wall0)


def _solve_once(plan, rtol, scale, estimate_error):
    """The main run and, with ``estimate_error``, its companion and estimate."""
    raw = plan.solve(rtol, scale=scale)
    if not estimate_error:
        return raw, None
    r_c, coarsen = _est.companion_settings(rtol)
    raw_c = plan.solve(r_c, coarsen=coarsen, snapshots=False, keep_negative=True, scale=scale)
    m = plan.model
    u = {"gdot": m.rate_unit, "sigma": m.sigma_c, "gamma": m.strain_unit}
    estimate = _est.estimate(raw, raw_c, [s.control for s in plan.program.stages], u)
    raw.discarded_time += raw_c.discarded_time
    raw.companion_time = raw_c.kernel_time
    return raw, estimate


def finish(plan, *, estimate_error, wall0, attrs=None, protocol="run", drop=()):
    """Solve a prepared program (with its companion, and with tol refining until the
    estimate meets it) and build the Dataset."""
    import json
    import warnings

    from . import accuracy

    rtol, scale = plan.rtol, plan.scale
    raw, estimate = _solve_once(plan, rtol, scale, estimate_error)
    extra = {}
    if plan.tol is not None:
        attempts = [(scale, raw.grid.n_cells)]
        discarded = 0.0
        err = _est.error_norm(estimate[1]) if estimate else math.nan
        while estimate is not None and not err <= plan.tol \
                and len(attempts) <= accuracy.MAX_REFINEMENTS:
            raw_t = plan.solve(_est.companion_settings(rtol)[0], snapshots=False,
                               keep_negative=True, scale=scale)
            m = plan.model
            e_time = _est.error_norm(_est.estimate(
                raw, raw_t, [s.control for s in plan.program.stages],
                {"gdot": m.rate_unit, "sigma": m.sigma_c, "gamma": m.strain_unit})[1])
            discarded += raw_t.kernel_time + raw_t.discarded_time
            r_next, s_next = accuracy.refine(rtol, scale, plan.tol, err, e_time)
            if raw.grid.n_cells * scale / s_next > accuracy.MAX_CELLS:
                break  # the next mesh would exceed the budget: flagged below
            discarded += raw.kernel_time + raw.discarded_time + getattr(raw, "companion_time", 0.0)
            rtol, scale = r_next, s_next
            raw, estimate = _solve_once(plan, rtol, scale, estimate_error)
            err = _est.error_norm(estimate[1])
            attempts.append((scale, raw.grid.n_cells))
        raw.discarded_time += discarded
        met = bool(err <= plan.tol) if estimate is not None else None
        extra = dict(tol=plan.tol, tol_met=-1 if met is None else int(met),
                     tol_met_description=("1: the estimated error (err_est_total) is below tol; "
                                          "0: not met within the refinements; -1: not checked "
                                          "(estimate_error=False)"),
                     tol_attempts=len(attempts), err_est_total=err,
                     attempt_mesh_scales=np.array([a[0] for a in attempts]),
                     attempt_n_cells=np.array([a[1] for a in attempts], dtype=np.int64))
        if met is False:
            warnings.warn(f"{protocol} run: tol = {plan.tol:g} not met after {len(attempts)} "
                          f"attempts (estimated error {err:.2e} at mesh scale {scale:.3g}, "
                          f"{raw.grid.n_cells} cells; budget {accuracy.MAX_CELLS} cells); the "
                          "result is flagged tol_met = 0",
                          RuntimeWarning, stacklevel=3)
    elif estimate is not None:
        extra = dict(err_est_total=_est.error_norm(estimate[1]))
    base = dict(program=plan.program.to_json(), initial_state=json.dumps(plan.init.describe(),
                                                                          default=float),
                mesh_scale=scale)
    ds = run_dataset(raw, plan.model, attrs=base | extra | (attrs or {}), estimate=estimate,
                     protocol=protocol, drop=drop)
    ds.attrs["wall_time"] = _time.perf_counter() - wall0
    return ds
