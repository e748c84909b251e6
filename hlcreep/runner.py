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
from dataclasses import replace

from . import error_estimate as _est
from . import solver as _solver
from .initial import as_initial_state
from .model import HLModel, check_finite
from .program import Program
from .solution import run_dataset

MESH_KEYS = ("L", "h_min", "ratio", "h_in", "h_out", "h_zero", "near", "h_far")
KERNEL_KEYS = ("atol", "h0", "max_steps", "steady_tol", "steady_slope", "steady_hold",
               "gamma_floor", "wall_tol")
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

    def __call__(self, rtol, coarsen=1.0, snapshots=True, keep_negative=False):
        m = self.model
        kstages = self.kstages_at(rtol)
        if self.hints is None:  # the same for every tolerance
            self.hints = mesh_hints(m, self.init, kstages)
        center, width, g_max, D_max = self.hints
        scale = self.scale
        base_mesh = dict(self.mesh_opts)
        if self.rate_stages:
            base_mesh = {"h_in": RATE_H_IN * scale,
                         "ratio": 1.0 + min(0.3, RATE_RATIO_M1 * scale)} | base_mesh
        stored = self.init.grid if (coarsen == 1.0 and not self.mesh_opts) else None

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


def prepare(alpha, initial, stages, *, rtol=None, times=None, snapshots=(), sigma_c=1.0, G0=1.0,
            tau=1.0, mesh_scale=None, per_decade=50, n_out=1000, points_per_cycle=None,
            reinject=True, **options):
    """Everything :func:`run` validates and derives before any work: returns
    (model, program, initial state, solve callable, rtol, mesh scale)."""
    model = HLModel(alpha, sigma_c=sigma_c, G0=G0, tau=tau)
    rtol = _solver.check_rtol(rtol)
    scale = check_mesh_scale(mesh_scale, rtol)
    init = as_initial_state(initial, model)
    program = Program(stages)
    mesh_opts, kernel_opts, rate_opts = split_options(options)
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
    return model, program, init, solve, rtol, scale


def run(alpha, initial, stages, *, rtol=None, times=None, snapshots=(), sigma_c=1.0, G0=1.0,
        tau=1.0, estimate_error=True, mesh_scale=None, per_decade=50, n_out=1000,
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
    rtol : step tolerance (default 1e-5); the mesh follows it (widths ~ sqrt(rtol))
        unless ``mesh_scale`` sets it apart.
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
    model, program, init, solve, rtol, scale = prepare(
        alpha, initial, stages, rtol=rtol, times=times, snapshots=snapshots, sigma_c=sigma_c,
        G0=G0, tau=tau, mesh_scale=mesh_scale, per_decade=per_decade, n_out=n_out,
        points_per_cycle=points_per_cycle, reinject=reinject, **options)
    return finish(model, program, init, solve, rtol, scale, estimate_error=estimate_error,
                  wall0=wall0)


def finish(model, program, init, solve, rtol, scale, *, estimate_error, wall0, attrs=None,
           protocol="run", drop=()):
    """Solve a prepared program (and its companion) and build the Dataset."""
    import json

    raw = solve(rtol)
    estimate = None
    if estimate_error:
        r_c, coarsen = _est.companion_settings(rtol)
        raw_c = solve(r_c, coarsen=coarsen, snapshots=False, keep_negative=True)
        u = {"gdot": model.rate_unit, "sigma": model.sigma_c}
        estimate = _est.estimate(raw, raw_c, [s.control for s in program.stages], u)
    base = dict(program=program.to_json(), initial_state=json.dumps(init.describe(), default=float),
                mesh_scale=scale)
    ds = run_dataset(raw, model, attrs=base | (attrs or {}), estimate=estimate, protocol=protocol,
                     drop=drop)
    ds.attrs["wall_time"] = _time.perf_counter() - wall0
    return ds
