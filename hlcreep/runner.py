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
from .kernels.rosenbrock import RATE_ROUNDOFF
from .model import HLModel, check_finite
from .program import Program
from .solution import run_dataset

MESH_KEYS = ("L", "h_min", "ratio", "h_in", "h_out", "h_zero", "near", "h_far")
KERNEL_KEYS = ("atol", "h0", "steady_tol", "steady_slope", "steady_hold", "gamma_floor",
               "wall_tol", "strain_tol", "integrator")
#: options of the stages that impose a nonzero rate (fronts advected while D ~ 0)
RATE_KEYS = ("limiter", "gamma_atol", "pos_tol")
#: the cost budget of a run (:class:`hlcreep.solver.Budget`), the threads it may use included
BUDGET_KEYS = ("max_cells", "max_steps", "max_wall", "threads")
#: how each numeric option is checked: "positive", "nonnegative" or "ratio"
_OPTION_RULES = {"L": "positive", "h_min": "positive", "ratio": "ratio", "h_in": "positive",
                 "h_out": "positive", "h_zero": "positive", "near": "positive",
                 "h_far": "positive", "atol": "positive", "h0": "nonnegative",
                 "steady_tol": "positive", "steady_slope": "positive",
                 "steady_hold": "positive", "gamma_floor": "nonnegative",
                 "wall_tol": "positive", "strain_tol": "nonnegative",
                 "gamma_atol": "nonnegative", "pos_tol": "nonnegative",
                 "max_wall": "positive"}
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
#: absolute floor of the error control of Gamma and of the rate under stress control,
#: per unit of rtol.  Relative control alone kept the steps of an arrested creep run
#: (Gamma -> 1e-40, the rate with it) at ~100 tau: 1e6 steps did not reach t = 1.3e8;
#: with the floor it reaches 1e9 in ~2000.  It is far below any Gamma or rate that
#: matters (the arrest floor is 1e-12) and adds nothing to the tolerance of larger
#: ones in double precision (1e-20 beside rtol x 1e-3 or more), so runs that do not
#: arrest are unchanged to the last bit.
FLOOR_PER_RTOL = 1.0e-20


def check_mesh_scale(mesh_scale, rtol):
    """The main run's mesh scale: ``mesh_scale`` if given, else the tolerance's."""
    if mesh_scale is None:
        return _solver.mesh_scale(rtol)
    v = check_finite("mesh_scale", mesh_scale, positive=True)
    if not 0.01 <= v <= 10.0:
        raise ValueError(f"mesh_scale must be in [0.01, 10], got {mesh_scale!r}")
    return v


def split_options(options):
    """(mesh, kernel, rate, budget) from the options, each value validated (a number
    where a number is meant: strings and booleans refused; counts integral); an
    unknown key or a bad value is a ValueError naming it."""
    allowed = set(MESH_KEYS + KERNEL_KEYS + RATE_KEYS + BUDGET_KEYS)
    unknown = set(options) - allowed
    if unknown:
        raise ValueError(f"unknown option(s): {sorted(unknown)}; allowed: {sorted(allowed)}")
    checked = {}
    for k, v in options.items():
        if k == "limiter":
            _solver.limiter_code(v)  # validate before any work
            checked[k] = v
        elif k == "integrator":
            if not isinstance(v, str) or v not in _solver.METHODS:
                raise ValueError(f"integrator must be one of {sorted(_solver.METHODS)}, got {v!r}")
            checked[k] = v
        elif k in ("max_cells", "max_steps", "threads"):
            checked[k] = _solver.check_count(k, v)
        elif _OPTION_RULES[k] == "ratio":
            r = check_finite(k, v)
            if not 1.0 < r <= 1.5:
                raise ValueError(f"{k} must be in (1, 1.5], got {v!r}")
            checked[k] = r
        else:
            checked[k] = check_finite(k, v, **{_OPTION_RULES[k]: True})
    if "L" in checked and not checked["L"] > 1.0:
        raise ValueError(f"L must exceed sigma_c = 1 (the domain must contain the sink), got "
                         f"{options['L']!r}")
    pick = lambda keys: {k: checked[k] for k in keys if k in checked}  # noqa: E731
    return pick(MESH_KEYS), pick(KERNEL_KEYS), pick(RATE_KEYS), pick(BUDGET_KEYS)


def check_count(name, value, minimum=1):
    """A count option (``per_decade``, ``n_out``, ``points_per_cycle``): an integer >= 1."""
    return _solver.check_count(name, value, minimum)


def check_flag(name, value):
    """A boolean option: True or False (a string such as "no" would be truthy)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def mesh_hints(model, init, kstages):
    """Keywords of :func:`hlcreep.solver.default_grid` (kernel units) from the model, the
    initial state and the program:

    * ``center``, ``s_d``: where P sits (the initial state and every imposed stress)
      and how wide it starts; ``initial_out``: the initial state itself reaches beyond
      sigma_c (within s_d of it);
    * ``g_max``, ``D_max``: the fastest rate and the largest diffusion the program
      can produce (initial state, steady states of its stresses and rates);
    * ``reach``: the farthest |s| the density can get to, for programs without a
      stress stage (the initial extent plus, per stage, the strain it imposes and
      six diffusion lengths sqrt(2 alpha t)); None otherwise;
    * ``ell_layer``: the thinnest absorbing layer of the steady states and of the
      initial state;
    * ``peclet``: (2 D / gdot, the tail's extent, gdot, D) of the steady flows under
      stress control (central faces; the smallest 2 D / gdot), or None.
    """
    from .stationary import gdot_of_sigma, stationary_state

    h = init.hints(model.sigma_c)
    a = model.alpha_reduced
    center = h.center
    g_max = abs(h.g0)
    gam_max = h.Gamma0
    layers = []
    if h.Gamma0 > 0.0:
        layers.append(_solver.decay_length(h.g0, a * h.Gamma0))
    pe_width, pe_extent, pe_flow = math.inf, 0.0, (math.nan, math.nan)
    reach = init.extent(model.sigma_c) if hasattr(init, "extent") else None
    for ks in kstages:
        if ks.mode == "stress":
            sig = abs(ks.offset) + abs(ks.amplitude)
            if sig > abs(center):
                center = math.copysign(sig, ks.offset or 1.0)
            g = abs(ks.steady_target)
            g += abs(ks.amplitude * ks.omega)
            reach = None  # the rate under stress control is not known in advance
            # the steady flow at the largest stress of the stage
            g_flow = abs(ks.steady_target) if ks.amplitude == 0.0 else (
                gdot_of_sigma(a, sig) if (a >= 0.5 or sig > _yield(a)) else 0.0)
            if g_flow > 0.0:
                D_flow = a * stationary_state(a, g_flow)["Gamma"]
                if 2.0 * D_flow / g_flow < pe_width:
                    pe_width, pe_flow = 2.0 * D_flow / g_flow, (g_flow, D_flow)
                pe_extent = max(pe_extent, _solver.PECLET_TAIL_LENGTHS
                                * _solver.decay_length(g_flow, D_flow))
                layers.append(_solver.decay_length(g_flow, D_flow))
        else:
            g = abs(ks.offset) + abs(ks.amplitude)
            if reach is not None and ks.duration > 0:
                strain = g * ks.duration
                if ks.amplitude != 0.0 and ks.omega > 0.0:
                    strain = min(strain, abs(ks.offset) * ks.duration
                                 + 2.0 * abs(ks.amplitude) / ks.omega)
                reach += strain + 6.0 * math.sqrt(2.0 * a * ks.duration)
            if ks.offset != 0.0 and ks.amplitude == 0.0:
                layers.append(_solver.decay_length(
                    g, a * stationary_state(a, abs(ks.offset))["Gamma"]))
        if g > g_max:
            g_max = g
        if g > 0.0:
            gam_max = max(gam_max, stationary_state(a, g)["Gamma"])
    layers = [e for e in layers if e > 0.0 and math.isfinite(e)]
    return dict(center=center, s_d=h.width, initial_out=abs(h.center) + h.width > 1.0,
                g_max=g_max, D_max=a * gam_max, reach=reach,
                ell_layer=min(layers) if layers else None,
                peclet=(pe_width, pe_extent) + pe_flow if pe_width < math.inf else None)


def _yield(a):
    from .stationary import yield_stress

    return yield_stress(a) if a < 0.5 else 0.0


#: the default of :meth:`_Solve.__call__`'s ``layer_width``: the thinnest found so far
_KNOWN = object()


class _Solve:
    """One program on one model, solvable at any tolerance and mesh coarsening (the
    main run and its companion share everything else, the budget included)."""

    def __init__(self, model, init, program, kstages_at, outputs, mesh_opts, kernel_opts,
                 rate_opts, scale, reinject, budget):
        self.model, self.init, self.program = model, init, program
        self.kstages_at, self.outputs = kstages_at, outputs
        self.mesh_opts, self.rate_opts = mesh_opts, rate_opts
        #: the expert's time integrator (solver.METHODS), apart from the kernel keys
        self.integrator = kernel_opts.get("integrator", "ros23")
        self.kernel_opts = {k: v for k, v in kernel_opts.items() if k != "integrator"}
        self.scale, self.reinject = scale, reinject
        self.budget = budget
        self.hints = None
        self.rate_stages = _has_rate(program)
        #: one constant-stress stage: its extrapolation is the Romberg result
        self.creep = _is_creep(program)
        #: the thinnest layer width a solve refined its h_min for: later solves start
        #: from it (solver.solve's ``layer_width``) instead of rediscovering it on a
        #: discarded attempt
        self.layer_width = None

    @property
    def nests(self):
        """Whether the extrapolated runs' coarser meshes can be the finest mesh's cells
        merged (:meth:`hlcreep.grid.Grid.coarsened`; the scheme decides whether they are:
        :func:`hlcreep.extrapolation.scheme_for`): programs of imposed stress on the
        mesh policy's meshes.  A stage of imposed rate keeps the mesh family of
        :func:`hlcreep.solver.default_grid` (its limited faces' error is not smooth in the
        mesh: on nested meshes start-up case d's extrapolated error still fell as the
        square of the mesh scale, measured), and so does a state tied to its own mesh."""
        return not (self.rate_stages or self.mesh_opts or self.init.fixed_mesh
                    or self.init.grid is not None)

    def grid_maker(self, rtol, coarsen=1.0, scale=None, nested=False):
        """(make_grid(mesh), base mesh options) of a solve at ``rtol``.  ``nested`` (with
        :attr:`nests`): the mesh is that of ``coarsen`` 1 made :meth:`nestable
        <hlcreep.grid.Grid.nestable>` by :data:`hlcreep.extrapolation.NEST_FACTOR` and :meth:`coarsened
        <hlcreep.grid.Grid.coarsened>` by ``coarsen``, its options (h_min) those of the
        finest mesh (the caller checks :attr:`nests`)."""
        m = self.model
        if self.hints is None:  # the same for every tolerance
            self.hints = mesh_hints(m, self.init, self.kstages_at(rtol))
        scale = self.scale if scale is None else scale
        base_mesh = dict(self.mesh_opts)
        if self.rate_stages:
            base_mesh = {"h_in": RATE_H_IN * scale,
                         "ratio": 1.0 + min(0.3, RATE_RATIO_M1 * scale)} | base_mesh
        from . import extrapolation as ex

        stored = self.init.grid if (coarsen == 1.0 and not self.mesh_opts
                                    and scale == self.scale and not nested) else None
        fixed = set(self.mesh_opts)

        def make_grid(mesh, count_only=False):
            if stored is not None and mesh == base_mesh:
                return stored.n_cells if count_only else stored
            if nested:
                fine = _solver.default_grid(m.alpha_reduced, rtol, scale=scale,
                                            max_cells=self.budget.max_cells, fixed=fixed,
                                            count_only=count_only, **self.hints, **mesh)
                if count_only:
                    return int(math.ceil(fine / coarsen))
                return fine.nestable(ex.NEST_FACTOR).coarsened(int(coarsen))
            return _solver.default_grid(m.alpha_reduced, rtol, scale=scale, coarsen=coarsen,
                                        max_cells=self.budget.max_cells, fixed=fixed,
                                        count_only=count_only, rate_shape=self.rate_stages,
                                        **self.hints, **mesh)

        return make_grid, base_mesh

    def __call__(self, rtol, coarsen=1.0, snapshots=True, keep_negative=False, scale=None,
                 pinned=None, layer_width=_KNOWN, on_layer=None, method=None, nested=False,
                 fine_grid=None):
        """One solve.  ``layer_width``: the absorbing layer's width to start from (default:
        the thinnest found so far, and this solve's own is kept for later solves; given,
        nothing is kept: the caller keeps the solves it uses, :meth:`keep_layer`).
        ``on_layer``: :func:`hlcreep.solver.solve`'s; ``method``: the time integrator
        (:data:`hlcreep.solver.METHODS`; default the expert's ``integrator`` option, else
        Rosenbrock23); ``nested``: :meth:`grid_maker`'s (a coarser mesh of a nested family is
        the finest mesh's cells merged, as it is: it is not refined again); ``fine_grid``:
        that finest mesh, as its run ended (after a refinement for negativity its options
        alone do not rebuild it)."""
        m = self.model
        known = layer_width is _KNOWN
        if known:
            layer_width = self.layer_width
        kstages = self.kstages_at(rtol)
        if pinned:  # stages ended by an event in another run: its durations, no event
            kstages = [replace(ks, duration=pinned[k], until=frozenset()) if k in pinned else ks
                       for k, ks in enumerate(kstages)]
        nested = nested and self.nests
        make_grid, base_mesh = self.grid_maker(rtol, coarsen, scale, nested)
        merged = nested and coarsen != 1.0
        if merged and fine_grid is not None:
            coarse = fine_grid.coarsened(int(coarsen))

            def make_grid(mesh, count_only=False):
                return coarse.n_cells if count_only else coarse
        outputs, flags = self.outputs
        if not snapshots:
            outputs = [_solver.StageOutputs(o.times, o.snapshot & False) for o in outputs]
        raw = _solver.solve(
            make_grid, lambda grid: self.init.cell_averages(grid, m.sigma_c), m.alpha_reduced,
            kstages, outputs, mesh_opts=base_mesh, refine=not (self.init.fixed_mesh or merged),
            keep_negative=keep_negative, budget=self.budget, layer_width=layer_width,
            gamma0=self.init.gamma0 / m.strain_unit, t0=self.init.t0 / m.tau,
            reinject=self.reinject, rtol=rtol, is_output=flags,
            mesh_scale=(1.0 if merged else coarsen) * (self.scale if scale is None else scale),
            on_layer=on_layer,
            method=self.integrator if method is None else method, **self.kernel_opts)
        if known:
            self.keep_layer(raw)
        return raw

    def keep_layer(self, raw):
        """Later solves start from the layer ``raw`` refined for, if thinner."""
        self.layer_width = thinner(self.layer_width, raw.layer_width)


def thinner(a, b):
    """The thinner of two layer widths (None: no layer found)."""
    return b if a is None else a if b is None else min(a, b)


@dataclass
class Plan:
    """What :func:`prepare` validated and derived: the model, the program, the
    initial state, the solve callable, and the numerics: ``tol`` (global error
    control; None in the expert mode of an explicit ``rtol`` / mesh) with the
    first attempt's ``rtol`` and mesh ``scale``; the cost ``budget`` and the
    estimate made before any work (``estimate``: cells, steps, kernel seconds)."""

    model: object
    program: object
    init: object
    solve: object
    rtol: float
    scale: float
    tol: float = None
    budget: object = None
    estimate: dict = None


def numerics(tol, rtol, mesh_scale, mesh_opts, stress=True, rate_stages=None, creep=True):
    """(tol, rtol, mesh scale): ``tol`` (default 1e-3 when nothing is given) sets both
    the step tolerance and the mesh (:func:`hlcreep.accuracy.first_guess`; ``stress``:
    the program has a stress-controlled stage, ``rate_stages``: one that imposes the
    rate, default not ``stress``); an explicit ``rtol``, ``mesh_scale`` or
    mesh key (or the ``integrator``, in ``mesh_opts`` too) is the expert's mode (no global
    control), and contradicts ``tol``: tol chooses the step tolerance, the mesh and the time
    integrator itself."""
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
    r, scale = accuracy.first_guess(tol, stress, rate_stages=rate_stages, creep=creep)
    return tol, r, scale


def estimate_cost(plan):
    """The cost of a prepared run, from its parameters alone: cells of the first
    attempt's mesh (exact to a few per cent), steps (rough: see
    :func:`hlcreep.solver.estimate_steps`) and kernel seconds (cells x steps x
    ``COST_PER_CELL_STEP``, the companion's third included).  Raises
    :class:`~hlcreep.solver.BudgetError` if a limit of ``plan.budget`` would be
    exceeded: the mesh (``max_cells``, naming what makes it large), the steps
    (``max_steps``) or the time (``max_wall``), the last two only if even the lower
    figure of the steps is over (the guards of the kernel calls catch the rest)."""
    b = plan.budget
    make_grid, base_mesh = plan.solve.grid_maker(plan.rtol)
    cells = int(make_grid(base_mesh, count_only=True))
    kstages = plan.solve.kstages_at(plan.rtol)
    steps = _solver.estimate_steps(kstages, plan.rtol)
    low = _solver.estimate_steps(kstages, plan.rtol, lower=True)
    seconds = _solver.COST_PER_CELL_STEP * cells * steps * 4.0 / 3.0
    low_seconds = _solver.COST_PER_CELL_STEP * cells * low * 4.0 / 3.0

    def per_stage():  # for the error messages only
        return "; ".join(
            f"stage {k} ({type(st).__name__}): {_solver.estimate_steps([ks], plan.rtol)}"
            for k, (st, ks) in enumerate(zip(plan.program.stages, kstages)))

    if low > b.max_steps:
        raise _solver.BudgetError(
            f"the program needs at least ~{low:.3g} steps (estimate ~{steps:.3g}: {per_stage()}), more "
            f"than max_steps = {b.max_steps}: a shorter program (fewer cycles, a shorter "
            "duration), a looser tol / rtol, or raise max_steps", "max_steps")
    if low_seconds > b.max_wall:
        raise _solver.BudgetError(
            f"{cells} cells x at least ~{low} steps (estimate ~{steps}: {per_stage()}) take at least "
            f"~{low_seconds:.3g} s of kernel time, more than max_wall = {b.max_wall:g} s: a "
            "coarser mesh or looser tol / rtol, a shorter program, or raise max_wall",
            "max_wall")
    return dict(cells=cells, steps=steps, seconds=seconds)


def prepare(alpha, initial, stages, *, tol=None, rtol=None, times=None, snapshots=(), sigma_c=1.0,
            G0=1.0, tau=1.0, mesh_scale=None, per_decade=50, n_out=1000, points_per_cycle=None,
            reinject=True, **options):
    """Everything :func:`run` validates and derives before any work (a :class:`Plan`),
    the cost estimate included (:func:`estimate_cost`)."""
    model = HLModel(alpha, sigma_c=sigma_c, G0=G0, tau=tau)
    mesh_opts, kernel_opts, rate_opts, budget_opts = split_options(options)
    budget = _solver.Budget.from_options(**budget_opts)
    program = Program(stages)
    # the integrator is an expert setting beside the mesh keys: tol chooses it itself
    expert_opts = mesh_opts | ({"integrator": kernel_opts["integrator"]}
                               if "integrator" in kernel_opts else {})
    tol, rtol, scale = numerics(tol, rtol, mesh_scale, expert_opts, stress=_has_stress(program),
                                rate_stages=_has_rate(program), creep=_is_creep(program))
    per_decade = check_count("per_decade", per_decade)
    n_out = check_count("n_out", n_out)
    from .program import POINTS_PER_CYCLE

    points_per_cycle = POINTS_PER_CYCLE if points_per_cycle is None \
        else check_count("points_per_cycle", points_per_cycle)
    reinject = check_flag("reinject", reinject)
    init = as_initial_state(initial, model)
    base = program.kernel_stages(model, rtol, {})

    built = {}

    def kstages_at(r):
        """The kernel stages at step tolerance r (the companion's differs): the rate
        stages' absolute tolerances and the oscillating stress's rate floor follow r.
        Built once per r (every solve, the cost estimate and the output projection ask
        for them); the stages are frozen and the list is not to be changed."""
        if r not in built:
            atol = kernel_opts.get("atol") or _solver.ATOL_FACTOR * r
            rate = {"limiter": RATE_LIMITER, "pos_tol": _solver.NEGATIVITY_TOL,
                    "gamma_atol": atol} | rate_opts
            floor = FLOOR_PER_RTOL * r
            built[r] = [replace(ks, **rate) if program.imposes_rate(k)
                        else replace(ks, g_atol=max(ks.g_atol * r / rtol, floor),
                                     gamma_atol=max(ks.gamma_atol, floor))
                        for k, ks in enumerate(base)]
        return built[r]

    solve = _Solve(model, init, program, kstages_at, None, mesh_opts, kernel_opts, rate_opts,
                   scale, reinject, budget)
    plan = Plan(model, program, init, solve, rtol, scale, tol, budget)
    plan.estimate = estimate_cost(plan)  # before the outputs: 1e5 cycles made 6e6 of them
    solve.outputs = program.outputs(model, times=times, snapshots=snapshots, t0=init.t0,
                                    per_decade=per_decade, n_out=n_out,
                                    points_per_cycle=points_per_cycle)
    return plan


def run(alpha, initial, stages, *, tol=None, rtol=None, times=None, snapshots=(), sigma_c=1.0,
        G0=1.0, tau=1.0, estimate_error=True, mesh_scale=None, per_decade=50, n_out=1000,
        points_per_cycle=None, reinject=True, **options):
    """Run a loading program from an initial state (paper Eq. 1 under any history).

    Parameters
    ----------
    alpha : float
        The mechanical coupling (units of stress squared; ``alpha / sigma_c**2`` is
        the dimensionless coupling, a yield stress exists below 1/2).
    initial : Gaussian, Stationary, Density, callable, array or xarray.Dataset
        The initial state: :class:`hlcreep.Gaussian`, :class:`hlcreep.Stationary`,
        :class:`hlcreep.Density` or a callable P0(s), cell averages on the solver
        mesh, or a Dataset returned by any protocol (the run continues from its
        final state, time and strain).
    stages : list of stages
        :class:`hlcreep.Stress`, :class:`hlcreep.Rate`, :class:`hlcreep.Rest`,
        :class:`hlcreep.OscillatoryStrain`, :class:`hlcreep.OscillatoryStress` (or
        their dict descriptions, ``{"type": "Stress", "sigma": ..., ...}``).
    tol : float, optional
        The relative accuracy wanted on the outputs (default 1e-3): the run
        chooses its step tolerance and mesh, checks them with its error estimate
        and refines until the estimate is below tol (:mod:`hlcreep.accuracy`); the
        result says what it did (``tol_met``, ``tol_attempts``, ``err_est_total``).
    rtol : float, optional
        The expert's step tolerance instead of tol (no global control); the mesh
        follows it (widths ~ sqrt(rtol / 1e-5)) unless ``mesh_scale`` sets it
        apart.
    times, snapshots : sequence of float, optional
        Global output times and the times at which P(s) is stored, strictly
        increasing, within the program's span (its nominal span: every stage at its
        full duration). Default outputs, per stage: ``per_decade`` log-spaced points
        per decade under constant stress and at rest, ``n_out`` uniform points under
        a constant rate, ``points_per_cycle`` (64) per cycle of an oscillation. A
        stage that ends early at an event (``until``) writes none of its outputs
        after the event: they are counted in ``attrs["n_outputs_skipped"]`` (and per
        stage in ``attrs["stage_n_outputs_skipped"]``), and the Dataset has only the
        rows that were reached.
    sigma_c, G0, tau : float, default 1
        The model's units.
    estimate_error : bool, default True
        Repeat the run on a coarser mesh at 10 x rtol and report the estimated
        error of each stage's response (``gdot_err_est`` under stress control,
        ``sigma_err_est`` under rate control).
    mesh_scale : float, optional
        All cell widths (and the grading ratio - 1) as a multiple of the default
        mesh's.
    per_decade, n_out, points_per_cycle : int, optional
        The densities of the default output times (above).
    reinject : bool, default True
        False drops the delta re-injection (the never-activated population P_q of
        paper Eq. 4).
    **options
        Mesh keys (``L``, ``h_min``, ``ratio``, ``h_in``, ``h_out``, ``h_zero``,
        ``near``, ``h_far``); kernel keys (``atol``, ``h0``, ``steady_tol``,
        ``steady_slope``, ``steady_hold``, ``gamma_floor``, ``wall_tol``,
        ``strain_tol``; with ``rtol``, ``integrator``: ``"ros23"``, the default, or
        ``"rodas4"`` for the stages with central faces,
        :data:`hlcreep.solver.METHODS`); the imposed-rate keys (``limiter``,
        ``gamma_atol``, ``pos_tol``); and the cost budget: ``max_cells`` (largest
        mesh, default 200000), ``max_steps`` (steps of one kernel call, default
        1000000), ``max_wall`` (kernel seconds of the whole run, every attempt
        included and summed over threads, default 600) and ``threads``, how many
        of an extrapolated attempt's solves run side by side (its meshes and step
        tolerances, :mod:`hlcreep.extrapolation`; default 2 on a machine with two
        cores or more, or what :func:`hlcreep.using_threads` set; the results are
        the same bit for bit whatever the threads).

    Returns
    -------
    xarray.Dataset
        One Dataset over the global time ``t`` (see :mod:`hlcreep.solution`): the
        response and its error estimate, a ``stage`` index per output, the final
        state ``P_final`` on the faces ``s_face``, and attributes recording the
        program (``program``, JSON), the stages' start and end times and how each
        ended (``stage_ends``), the elastic steps, the tolerances, the mesh, step
        counts and timings. The page *What a run returns* lists them with units.

    Raises
    ------
    ValueError
        Bad input, naming the stage (by index) and the field, before any work
        starts.
    hlcreep.solver.BudgetError
        A run predicted or found to exceed its budget (a RuntimeError naming the
        limit, what drives the cost and what to change). The cost is estimated
        before any work (``attrs["estimated_cells"]``, ``estimated_steps``,
        ``estimated_kernel_time``).

    Examples
    --------
    Steady flow at gdot = 0.1, a rest, creep at 0.30 until arrest, then a step up
    to 0.40 until steady flow:

    >>> import hlcreep as h
    >>> ds = h.run(0.3, h.Stationary(0.1), [
    ...     h.Rest(100.0),
    ...     h.Stress(0.30, 200.0, until="arrest"),
    ...     h.Stress(0.40, 300.0, until="steady"),
    ... ])
    >>> ds.attrs["stage_ends"]
    '["t_end", "t_end", "steady"]'
    >>> sorted(set(ds.stage.values.tolist()))
    [0, 1, 2]

    A Dataset is an initial state: the run continues it from its final state,
    time and strain.

    >>> first = h.creep(0.3, 0.28, dsigma=0.2, t_end=5.0)
    >>> more = h.run(0.3, first, [h.Stress(first.attrs["sigma_ext"], 25.0)])
    >>> float(more.t[0]) > 5.0, round(float(more.t[-1]), 6)
    (True, 30.0)
    """
    wall0 = _time.perf_counter()
    estimate_error = check_flag("estimate_error", estimate_error)
    plan = prepare(alpha, initial, stages, tol=tol, rtol=rtol, times=times, snapshots=snapshots,
                   sigma_c=sigma_c, G0=G0, tau=tau, mesh_scale=mesh_scale, per_decade=per_decade,
                   n_out=n_out, points_per_cycle=points_per_cycle, reinject=reinject, **options)
    return finish(plan, estimate_error=estimate_error, wall0=wall0)


def pinned_ends(raw, last=False):
    """{stage index: duration} of the stages of ``raw`` that an event (steady flow,
    arrest) ended, except the program's last stage unless ``last``.

    A comparison run (the companion, the time-only check of tol) runs these stages
    for the same durations instead of detecting the events itself: an event fires
    at a threshold (steady: within 1e-2 of the stationary rate), so two runs leave
    such a stage at different times, in states up to that threshold apart, and
    every later stage inherits the difference.  Creep until steady flow, then
    unloading to zero (alpha 0.3, s_d 0.28, sigma 0.42, rtol 1e-5): the estimate
    of the recovery was 2.1e-2 from the strain gathered in the ~2 tau between the
    two runs' steady stops and 1.3e-2 from the rate's tail (measured), neither of
    them an error of the solution of the program as it ran.  The meshes of an
    extrapolated run (:mod:`hlcreep.extrapolation`) pin the last stage too (``last``):
    they run the program for exactly the finest mesh's durations, so that every output
    row has all its values."""
    n = len(raw.stages) if last else len(raw.stages) - 1
    return {k: st["t_end"] - st["t_start"] for k, st in enumerate(raw.stages)
            if k < n and st["end"] in ("steady", "arrested")}


def _estimate(plan, raw, raw_c, size=None):
    """:func:`hlcreep.error_estimate.estimate` of ``raw`` against the comparison run
    ``raw_c``, in the plan's units."""
    m = plan.model
    return _est.estimate(raw, raw_c, [s.control for s in plan.program.stages],
                         {"gdot": m.rate_unit, "sigma": m.sigma_c, "gamma": m.strain_unit},
                         size=size)


def _all_done(plan, calls):
    """The futures of ``calls`` (callables without arguments) run on up to
    ``plan.budget.threads`` threads, every one of them finished (the time loop releases
    the GIL; the Python around it is ~1 ms a solve)."""
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(min(plan.budget.threads, len(calls)),
                            thread_name_prefix="hlcreep-solve") as pool:
        futures = [pool.submit(c) for c in calls]
    return futures


def side_by_side(plan, calls):
    """The results of the independent solves ``calls``, in order, on up to
    ``plan.budget.threads`` threads; the first failure is raised after every call ended."""
    if min(plan.budget.threads, len(calls)) <= 1:
        return [c() for c in calls]
    return [f.result() for f in _all_done(plan, calls)]


def _ends_at_events(plan):
    """Whether a stage of the program can end at an event (steady flow, arrest): the
    comparison runs then take the main run's durations (:func:`pinned_ends`)."""
    return any(ks.until for ks in plan.solve.kstages_at(plan.rtol))


def with_comparisons(plan, main, comparisons):
    """(main result, comparison results) of an extrapolated attempt.  ``main(layer_width,
    on_layer)`` is the finest mesh's run; ``comparisons(pinned)`` gives the other runs,
    each a callable of the layer width to start from and of the main run's final mesh
    (nested meshes merge its cells; None: the mesh it starts from), taking the stage
    durations ``pinned`` (:func:`pinned_ends` of the main run, its last stage included).
    They depend on the main run through these only.  When no stage can end at an event
    and the run has threads, they run beside the main run, each from the thinnest layer
    the main run is known to need when it starts (the width known before, or the one the
    main run refined for, ``on_layer``); those that started from another width than the
    main run's final one, or from a mesh it left (it refined for negativity), are
    redone.  Otherwise they run side by side after the main run.  Either way the
    results are those of the main run first and then the comparisons, bit for bit,
    whatever the threads (a layer a comparison found is kept for later solves only from
    the runs that are used)."""
    solve = plan.solve
    width0 = solve.layer_width
    if plan.budget.threads > 1 and not _ends_at_events(plan):
        calls = comparisons({})
        known = [width0]  # the thinnest layer the main run is known to need so far
        starts = [None] * len(calls)

        def publish(width):
            known[0] = thinner(known[0], width)

        def ahead(k):
            def run():
                starts[k] = known[0]
                return calls[k](starts[k])

            return run

        futures = _all_done(plan, [lambda: main(width0, publish)]
                            + [ahead(k) for k in range(len(calls))])
        raw = futures[0].result()
        width = thinner(width0, raw.layer_width)
        # every width halved for negativity: the mesh is not the one its width gives
        halved = raw.mesh.get("refine", 1.0) != 1.0
        rest = [f.result() if start == width and not halved else None  # as it would run after
                for start, f in zip(starts, futures[1:])]
        stale = [k for k, start in enumerate(starts) if start != width or halved]
        for k in stale:
            r = futures[k + 1].result() if futures[k + 1].exception() is None else None
            spent = r.kernel_time + r.discarded_time if r is not None else 0.0
            raw.speculative_time += spent
            plan.budget.refund(spent)  # one thread would not have run it at all
        for k, r in zip(stale, side_by_side(plan, [lambda k=k: calls[k](width, raw.grid)
                                                   for k in stale])):
            rest[k] = r
    else:
        raw = main(width0, None)
        width = thinner(width0, raw.layer_width)
        rest = side_by_side(plan, [lambda c=c: c(width, raw.grid)
                                   for c in comparisons(pinned_ends(raw, last=True))])
    solve.keep_layer(raw)
    for r in rest:
        if r is not None:
            solve.keep_layer(r)
    return raw, rest


def _solve_once(plan, rtol, scale, estimate_error):
    """The main run and, with ``estimate_error``, its companion and estimate.  One after
    the other, whatever the threads: beside the run, the companion (a third of its
    cost) gained 4-5 % (default creep and start-up), and cost up to a third more where
    the run refines for an absorbing layer and the companion has to be redone
    (sub-threshold creep to t = 1e8, measured: the two threads share a core's
    resources)."""
    raw = plan.solve(rtol, scale=scale)
    raw.companion_time = 0.0
    if not estimate_error:
        return raw, None
    r_c, coarsen = _est.companion_settings(rtol)
    raw_c = plan.solve(r_c, coarsen=coarsen, snapshots=False, keep_negative=True, scale=scale,
                       pinned=pinned_ends(raw))
    estimate = _estimate(plan, raw, raw_c)
    raw.discarded_time += raw_c.discarded_time
    raw.companion_time = raw_c.kernel_time
    raw.companion = raw_c
    return raw, estimate


def _extrapolated_once(plan, rtol, scale, estimate_error=True):
    """The Richardson-extrapolated result of the runs of the program's time scheme
    (:func:`hlcreep.extrapolation.scheme_for`: three meshes, from mesh scale ``scale``, at
    ``rtol``, and the coarsest at 10 and, with Rosenbrock23, 100 x rtol;
    :mod:`hlcreep.extrapolation`), with its estimate; the comparison takes the companion's
    place (``raw.companion``) and the time comparison is kept as ``raw.time_comparison``
    for tol's split of the error.  (``estimate_error``: :func:`_solve_once`'s signature;
    the estimate is part of an extrapolated result, and :func:`finish` does not
    extrapolate without it.)"""
    from . import extrapolation as ex

    scheme = ex.scheme_for(plan.solve.rate_stages, plan.solve.creep)

    def level(coarsen, factor, pinned):
        r = factor * rtol
        if r > 0.1:
            return lambda width, fine_grid=None: None

        def call(width, fine_grid=None):
            try:
                return plan.solve(r, coarsen=coarsen, snapshots=False, keep_negative=True,
                                  scale=scale, pinned=pinned, layer_width=width,
                                  method=scheme.method, nested=scheme.nested,
                                  fine_grid=fine_grid)
            except RuntimeError:
                if factor < ex.TIME_FACTOR ** 2 and (coarsen, factor) != ex.ROMBERG_RUN:
                    raise
                # 100 x rtol failed its own checks: the time error is kept; the fourth
                # nested mesh did: the result is X_1 with its own estimate
                return None

        return call

    fine, rest = with_comparisons(
        plan, lambda width, on_layer: plan.solve(rtol, scale=scale, layer_width=width,
                                                 on_layer=on_layer, method=scheme.method,
                                                 nested=scheme.nested),
        lambda pinned: [level(c, f, pinned) for c, f in scheme.runs[1:]])
    # one entry per run of extrapolation.ALL_RUNS, None for those the scheme does not make
    levels = [None] * len(ex.ALL_RUNS)
    for run, r in zip(scheme.runs, [fine] + list(rest)):
        levels[ex.ALL_RUNS.index(run)] = r
    ran = [r for r in levels if r is not None]
    for r in ran:
        _project_outputs(r, plan.solve.kstages_at(r.rtol), plan.solve.reinject)
    extrema, cache = None, "_step_extrema"
    if _creep_program(plan):
        g_steady = _steady_rate(plan)
        first = _extrema_of(fine, g_steady)
        # the runs of extrapolation.RUNS only: the step-located values combine as X_1
        extrema = [first] + [_extrema_of(r, g_steady, near=first) if r is not None else None
                             for r in levels[1:len(ex.RUNS)]]
    elif _startup_program(plan):
        extrema = [_overshoot_of(r) if r is not None else None for r in levels[:len(ex.RUNS)]]
        cache = "_overshoot"
    raw, comparison, timed = ex.extrapolate(levels, _est.COMPANION_DIVISOR, extrema, cache,
                                            scheme)
    raw.companion = comparison
    raw.time_comparison = timed
    # the order in rtol of the time share: what is left after removing the time error,
    # or the time error itself
    raw.time_order = scheme.residual_order if levels[4] is not None else scheme.time_order
    raw.mesh_order = scheme.refine_order
    raw.levels = ran
    raw.companion_time = sum(r.kernel_time for r in ran[1:])
    raw.discarded_time = sum(r.discarded_time for r in ran)
    estimate = _estimate(plan, raw, comparison, size=raw.error_size)
    _describe_extrapolation(estimate[1], levels, scheme)
    return raw, estimate


def _describe_extrapolation(attrs, levels, scheme):
    """The estimate's attributes of an extrapolated run (``levels``: its runs, None for one
    that did not run; ``scheme``: their time scheme): what the estimates are, and the runs'
    meshes, tolerances and steps."""
    from . import extrapolation as ex

    ran = [r for r in levels if r is not None]
    for key in [k for k in attrs if k.startswith("err_est_") and k.endswith("_description")]:
        var = key[len("err_est_"):-len("_description")]
        attrs[key] = (
            f"max over t of the estimated relative error of {var}, Richardson-extrapolated from "
            + (f"four nested meshes and two step tolerances (|R_2 - R_1| / "
               f"{ex.ROMBERG_DIVISOR:g}: mesh; " if scheme.romberg else
               f"three meshes and {len(scheme.runs) - 2} step tolerances (|X_2 - X_1| / "
               f"{scheme.mesh_divisor:g}: mesh; ")
            + ("the time error left after its removal" if scheme.corrects_time else
               f"the time error (y_4' - y_4) / {scheme.time_divisor:g}")
            + f": time; hlcreep.extrapolation), {_est.relative_to(var)}")
    q = ex.LEVEL_RATIO
    attrs.update(companion_rtol=max(r.rtol for r in ran),
                 companion_n_cells=levels[1].grid.n_cells,
                 companion_stop_reason=levels[1].stop_reason,
                 extrapolation_n_cells=np.array([r.grid.n_cells for r in ran], dtype=np.int64),
                 extrapolation_rtol=np.array([r.rtol for r in ran]),
                 extrapolation_n_steps=np.array([r.n_steps for r in ran], dtype=np.int64),
                 extrapolation_time_corrected=int(levels[4] is not None),
                 extrapolation_method=scheme.method,
                 extrapolation_nested=int(scheme.nested),
                 extrapolation_description=(
                     "the result is Richardson-extrapolated (hlcreep.extrapolation): "
                     "extrapolation_n_cells, _rtol, _n_steps of its runs on the meshes of scale "
                     f"s, {q:g} s, {q * q:g} s (and {q ** 3:g} s, nested meshes) at rtol and "
                     f"on the mesh of {q * q:g} s at "
                     f"{ex.TIME_FACTOR:g} (Rosenbrock23: and {ex.TIME_FACTOR ** 2:g}) x rtol; "
                     "extrapolation_method: their time integrator (rodas4 for programs of "
                     "imposed stress, ros23 otherwise); extrapolation_nested: 1 if the coarser "
                     f"meshes are the finest mesh's cells merged {q:g}, {q * q:g} and "
                     f"{q ** 3:g} at a time and the result is the Romberg combination of the "
                     "four (programs of imposed stress), 0 if they are the mesh policy's at "
                     "the coarser scales; "
                     "extrapolation_time_corrected: 1 if the time error was removed (0: Rodas4, "
                     f"whose time error is kept and estimated, or the run at "
                     f"{ex.TIME_FACTOR ** 2:g} x rtol failed); <v>_companion and "
                     "<name>_steps_companion are the comparison "
                     f"values X - {_est.COMPANION_DIVISOR:g} x (estimated error), not a run; the "
                     "snapshots P(s) are the finest mesh's"))


def _trace_full(plan, raw):
    """Whether a step trace of a creep run (its own or a comparison's) filled up."""
    if not _creep_program(plan):
        return False
    runs = [raw, *raw.levels, raw.companion]
    return any(r is not None and r.trace_full for r in runs)


def _has_stress(program):
    """Whether the program has a stress-controlled stage (tol's first guess for it)."""
    return any(st.control == "stress" for st in program.stages)


def _has_rate(program):
    """Whether a stage of the program imposes the rate (its extrapolated runs take
    Rosenbrock23: :func:`hlcreep.extrapolation.scheme_for`)."""
    return any(program.imposes_rate(k) for k in range(len(program)))


def _is_creep(program):
    """Whether a program is one constant-stress stage (a creep run)."""
    from .program import Stress

    return len(program.stages) == 1 and isinstance(program.stages[0], Stress)


def _creep_program(plan):
    """Whether the plan's program is one constant-stress stage (a creep run)."""
    return _is_creep(plan.program)


def _startup_program(plan):
    """Whether the program is one constant-rate stage (a start-up)."""
    from .program import Rate

    return len(plan.program.stages) == 1 and isinstance(plan.program.stages[0], Rate)


def _overshoot_of(raw):
    """(sigma_o, gamma_o) of a start-up's output rows (kernel units) as a dict, by the
    rules of :func:`hlcreep.overshoot`; computed once per run."""
    cached = getattr(raw, "_overshoot", False)
    if cached is not False:
        return cached
    from .analysis.startup_features import overshoot_values

    sel = raw.is_output
    so, go = overshoot_values(raw.t[sel], raw.column("sigma")[sel], raw.column("gamma")[sel])
    raw._overshoot = {"sigma_o": so, "gamma_o": go}
    return raw._overshoot


def _extrema_of(raw, g_steady, near=None):
    """:func:`hlcreep.analysis.creep_features.step_extrema` of a run's step trace (kernel
    units; ``g_steady`` the stationary rate of its stress), None when the trace filled
    up; computed once per run.  ``near``: the main run's, for a run that compares with
    it (a companion, a coarser mesh of an extrapolation): the same extrema are located."""
    cached = getattr(raw, "_step_extrema", False)
    if cached is not False:
        return cached
    from .analysis.creep_features import step_extrema
    from .kernels import program as kp

    tr = raw.trace
    raw._step_extrema = None if raw.trace_full else step_extrema(
        tr[:, kp.TRACE_T], tr[:, kp.TRACE_GDOT], tr[:, kp.TRACE_DLNG], tr[:, kp.TRACE_GAMMA],
        t_min=1.0, gdot_steady=g_steady, near=near)
    return raw._step_extrema


def _steady_rate(plan):
    """The stationary rate of a creep program's stress (kernel units; 0 below the yield
    stress)."""
    return abs(plan.solve.kstages_at(plan.rtol)[0].steady_target)


#: the creep observables whose estimated error joins the series' in tol's control
CONTROLLED = ("tau_m", "tau_f", "gdot_min")
#: the same for a start-up
CONTROLLED_STARTUP = ("sigma_o", "gamma_o")


def rate_is_roundoff(raw):
    """Whether a run's rate is round-off at every output: |gdot| at most the floor that
    the step control takes for it (:func:`hlcreep.kernels.rosenbrock.rate_roundoff`,
    with sum |c_i P_i| <= L Gamma), as under zero stress on a symmetric state."""
    g = np.abs(raw.column("gdot"))
    floor = RATE_ROUNDOFF * raw.grid.L * np.abs(raw.column("Gamma"))
    ok = np.isfinite(g)
    return bool(np.all(g[ok] <= floor[ok]))


def observable_error(plan, raw, other=None):
    """The largest estimated relative error of tau_m, tau_f and gdot_min of a creep run,
    located on the step traces, or of sigma_o and gamma_o of a start-up:
    |X - X_other| / COMPANION_DIVISOR / |X| against the comparison run ``other``
    (default: the run's companion); 0 for other programs or where neither run has the
    observable, inf where one has it and the other not."""
    other = raw.companion if other is None else other
    if other is None:
        return 0.0
    if _creep_program(plan):
        if rate_is_roundoff(raw) and rate_is_roundoff(other):
            return 0.0  # zero by symmetry: no extrema to locate, nothing to control
        g_steady = _steady_rate(plan)
        main = _extrema_of(raw, g_steady)
        comp = _extrema_of(other, g_steady, near=main)
        names = CONTROLLED
    elif _startup_program(plan):
        main, comp = _overshoot_of(raw), _overshoot_of(other)
        names = CONTROLLED_STARTUP
    else:
        return 0.0
    if main is None or comp is None:
        # a step trace filled up: the observables are read off the output times and
        # not checked (near sigma_y^S at tol 1e-6 the sampled tau_f was 8e-4 off)
        return math.inf
    worst = 0.0
    for k in names:
        a, b = main[k], comp[k]
        if math.isfinite(a) and math.isfinite(b) and a != 0.0:
            worst = max(worst, abs(a - b) / _est.COMPANION_DIVISOR / abs(a))
        elif math.isfinite(a) != math.isfinite(b):
            worst = math.inf
    return worst


def combined_overshoot(plan, raw):
    """sigma_o and gamma_o of an extrapolated start-up combined from its runs, and their
    comparison values, as attributes ``<name>_extrapolated`` and
    ``<name>_extrapolated_companion`` (user units; :func:`hlcreep.overshoot` uses them);
    {} for any other run."""
    if not (_startup_program(plan) and raw.levels):
        return {}
    from .analysis.startup_features import COMBINED  # the names overshoot() reads

    main, comp = _overshoot_of(raw), _overshoot_of(raw.companion)
    if main is None or comp is None:  # the coarser runs had no overshoot to combine
        return {}
    unit = {"sigma_o": plan.model.sigma_c, "gamma_o": plan.model.strain_unit}
    out = {f"{k}_extrapolated": float(main[k] * unit[k]) for k in COMBINED}
    out |= {f"{k}_extrapolated_companion": float(comp[k] * unit[k]) for k in COMBINED}
    out["overshoot_extrapolated_description"] = (
        "sigma_o, gamma_o combined from the overshoots of the extrapolation's runs "
        f"(hlcreep.extrapolation), and their comparison values X - {_est.COMPANION_DIVISOR:g} "
        "x (estimated error); hlcreep.overshoot reports them")
    return out


def step_observables(plan, raw):
    """The creep observables located on the step traces of the run and of its companion,
    as attributes ``<name>_steps`` and ``<name>_steps_companion`` in user units (a
    per-run value each: a cube of runs gets them as variables over its axes), for a
    program of one constant-stress stage (a creep run); {} otherwise or when the run's
    trace filled up."""
    from .analysis.creep_features import STEP_ESTIMATED, STEP_LOCATED

    if not _creep_program(plan):
        return {}
    g_steady = _steady_rate(plan)
    main = _extrema_of(raw, g_steady)
    if main is None:
        return {}
    comp = _extrema_of(raw.companion, g_steady, near=main) if raw.companion is not None \
        else None
    m = plan.model
    unit = {"tau_m": m.tau, "tau_f": m.tau, "gdot_min": m.rate_unit, "gdot_f": m.rate_unit,
            "gamma_f": m.strain_unit, "slope_f": 1.0}
    out = {f"{k}_steps": float(main[k] * unit[k]) for k in STEP_LOCATED}
    if comp is not None:
        out |= {f"{k}_steps_companion": float(comp[k] * unit[k]) for k in STEP_ESTIMATED}
    out["steps_description"] = (
        "<name>_steps: tau_m, gdot_min, tau_f, slope_f, gdot_f, gamma_f by hlcreep.features' "
        "rules applied to the solver's step trace (the solution at every step end, exact "
        "log-slope; units of t, gdot, gamma); <name>_steps_companion: the same of the "
        "error-estimate companion; hlcreep.features uses them where they locate the same "
        "extremum as the samples (NaN: none)")
    return out


def _errors(plan, raw, estimate):
    """(estimated error, control error) of an attempt: the estimate is the largest of the
    series' (err_est_gdot / err_est_sigma / err_est_gamma) and of tau_m, tau_f and
    gdot_min of a creep run or sigma_o and gamma_o of a start-up
    (:func:`observable_error`); the control error weighs each by
    its margin (:data:`hlcreep.accuracy.SERIES_MARGIN`, ``OBSERVABLE_MARGIN``), and tol is
    met when it is below tol."""
    from . import accuracy

    series, obs = _est.error_norm(estimate[1]), observable_error(plan, raw)
    return max(series, obs), max(accuracy.SERIES_MARGIN * series,
                                 accuracy.OBSERVABLE_MARGIN * obs)


def _attempt_cost(raw):
    """Kernel seconds of one attempt (main, companion and what they discarded)."""
    return raw.kernel_time + raw.discarded_time + raw.companion_time


def _refinement(plan, raw, rtol, scale, err, extrapolated):
    """(rtol, mesh scale, discarded kernel seconds) of the next attempt after ``raw``
    missed tol with control error ``err``: the time share of the error from the time
    comparison (an extrapolated run's own, or a time-only check at 10 x rtol on the same
    mesh), the mesh share the rest (:func:`hlcreep.accuracy.refine`)."""
    from . import accuracy
    from . import extrapolation as ex

    # no split when the time-only check fails: refine() puts it all on rtol
    e_time, spent = math.nan, 0.0
    if extrapolated:
        raw_t = raw.time_comparison
    else:
        try:
            raw_t = plan.solve(_est.companion_settings(rtol)[0], snapshots=False,
                               keep_negative=True, scale=scale, pinned=pinned_ends(raw))
        except RuntimeError:  # 10 x rtol failed its own checks
            raw_t = None
        else:
            spent = raw_t.kernel_time + raw_t.discarded_time
    if raw_t is not None:
        e_time = max(accuracy.SERIES_MARGIN * _est.error_norm(_estimate(plan, raw, raw_t)[1]),
                     accuracy.OBSERVABLE_MARGIN * observable_error(plan, raw, raw_t))
    r_next, s_next = accuracy.refine(rtol, scale, plan.tol, err, e_time,
                                     **(dict(mesh_order=raw.mesh_order, time_order=raw.time_order,
                                             shares=ex.SHARES) if extrapolated else {}))
    return r_next, s_next, spent


def finish(plan, *, estimate_error, wall0, attrs=None, protocol="run", drop=()):
    """Solve a prepared program (with its companion, and with tol refining until the
    estimate meets it, within the budget; a refinement of a single run is an
    extrapolated run when the point needs its accuracy, :func:`accuracy.switch_tol`)
    and build the Dataset."""
    import json
    import warnings

    from . import accuracy
    from . import extrapolation as ex

    budget = plan.budget
    rtol, scale = plan.rtol, plan.scale
    extrapolated = plan.tol is not None and accuracy.extrapolated(plan.tol)
    if extrapolated and not estimate_error:
        # no estimate, no extrapolation: one run at the first guess of a single run
        extrapolated = False
        rtol, scale = accuracy.first_guess(plan.tol, _has_stress(plan.program),
                                           extrapolate=False)
    solve_once = _extrapolated_once if extrapolated else _solve_once
    raw, estimate = solve_once(plan, rtol, scale, estimate_error)
    extra = {}
    if plan.tol is not None:
        attempts = [(scale, raw.grid.n_cells)]
        discarded = speculative = 0.0
        stopped_by = ""
        est_err, err = _errors(plan, raw, estimate) if estimate else (math.nan, math.nan)
        while estimate is not None and not err <= plan.tol \
                and len(attempts) <= accuracy.MAX_REFINEMENTS:
            if _trace_full(plan, raw):
                stopped_by = "max_trace"  # a refinement takes more steps still
                break
            harder = accuracy.switch_tol(plan.tol, err)
            if not extrapolated and accuracy.extrapolated(harder):
                # the point needs the accuracy of an extrapolated run: refine by one, at the
                # first guess of a tol as much tighter as this point is harder
                extrapolated, solve_once = True, _extrapolated_once
                r_next, s_next = accuracy.switch_guess(plan.tol, err, _has_stress(plan.program),
                                                       plan.solve.rate_stages, plan.solve.creep)
                cost_factor = ex.COST_PER_SINGLE_ATTEMPT  # of the next attempt, per cell-step
            else:
                r_next, s_next, spent = _refinement(plan, raw, rtol, scale, err, extrapolated)
                discarded += spent
                cost_factor = 1.0
            make_grid, base_mesh = plan.solve.grid_maker(r_next, scale=s_next)
            try:
                n_next = int(make_grid(base_mesh, count_only=True))
            except _solver.BudgetError:
                stopped_by = "max_cells"
                break  # the next mesh would exceed the budget: flagged below
            # the next attempt costs about this one times the cells ratio and the
            # steps ratio (rtol^(-1/3))
            predicted = cost_factor * _attempt_cost(raw) * n_next / raw.grid.n_cells \
                * (r_next / rtol) ** (-1.0 / 3.0)
            if predicted > budget.remaining:
                stopped_by = "max_wall"
                break
            discarded += _attempt_cost(raw)
            speculative += raw.speculative_time
            rtol, scale = r_next, s_next
            raw, estimate = solve_once(plan, rtol, scale, estimate_error)
            est_err, err = _errors(plan, raw, estimate)
            attempts.append((scale, raw.grid.n_cells))
            if math.isinf(err):
                # an observable found by some of the runs and not by others twice over
                # (a shallow minimum whose rise is at the detection threshold): refining
                # does not settle it
                stopped_by = "undecided_observable"
                break
        raw.discarded_time += discarded
        raw.speculative_time += speculative
        met = bool(err <= plan.tol) if estimate is not None else None
        extra = dict(tol=plan.tol, tol_met=-1 if met is None else int(met),
                     tol_met_description=(
                         f"1: the estimated errors are below tol with their margins "
                         f"({accuracy.SERIES_MARGIN:g} x the series', "
                         f"{accuracy.OBSERVABLE_MARGIN:g} x the creep observables'); 0: not "
                         "met within the refinements; -1: not checked (estimate_error=False)"),
                     tol_attempts=len(attempts), err_est_total=est_err,
                     err_est_total_description=(
                         "the run's estimated relative error: the largest of err_est_gdot, "
                         "err_est_sigma, err_est_gamma and (creep) err_est_observables"),
                     tol_stopped_by=stopped_by,
                     tol_stopped_by_description=(
                         "the budget that ended the refinements before tol was met (max_cells: "
                         "the next mesh would exceed it; max_wall: its predicted time would; "
                         "undecided_observable: tau_m, tau_f or gdot_min was found by some runs "
                         "and not by others, refined once already; max_trace: a step trace "
                         "filled up, the observables unchecked); "
                         "empty otherwise"),
                     attempt_mesh_scales=np.array([a[0] for a in attempts]),
                     attempt_n_cells=np.array([a[1] for a in attempts], dtype=np.int64))
        if met is False:
            limit = {"max_cells": f"the next mesh would exceed max_cells = {budget.max_cells}",
                     "max_wall": f"the next attempt would exceed max_wall = {budget.max_wall:g} s",
                     "max_trace": f"a step trace reached {_solver.TRACE_CAP} steps (the "
                     "observables could not be located on it)",
                     "undecided_observable": "an observable (tau_m, tau_f or gdot_min) is "
                     "found by some of the runs and not by others after a refinement",
                     "": f"{accuracy.MAX_REFINEMENTS} refinements"}[stopped_by]
            warnings.warn(f"{protocol} run: tol = {plan.tol:g} not met after {len(attempts)} "
                          f"attempts (estimated error {est_err:.2e} at mesh scale {scale:.3g}, "
                          f"{raw.grid.n_cells} cells; stopped: {limit}); the result is flagged "
                          "tol_met = 0", RuntimeWarning, stacklevel=3)
    elif estimate is not None:
        extra = dict(err_est_total=_errors(plan, raw, estimate)[0])
    if estimate is not None and (_creep_program(plan) or _startup_program(plan)):
        extra.update(err_est_observables=observable_error(plan, raw),
                     err_est_observables_description=(
                         "largest estimated relative error of tau_m, tau_f and gdot_min "
                         "located on the step traces (creep) or of sigma_o and gamma_o "
                         "(start-up) (|X - X_companion| / "
                         f"{_est.COMPANION_DIVISOR:g} / |X|; 0 where neither run has one, inf "
                         "where one has it and the other not, or where a trace filled up)"))
    est = plan.estimate or {}
    _project_outputs(raw, plan.solve.kstages_at(raw.rtol), plan.solve.reinject)
    extra |= _outputs_and_invariants(plan, raw)
    base = dict(program=plan.program.to_json(), initial_state=json.dumps(plan.init.describe(),
                                                                          default=float),
                mesh_scale=scale, max_cells=budget.max_cells, max_steps=budget.max_steps,
                max_wall=budget.max_wall, threads=budget.threads,
                estimated_cells=est.get("cells", -1),
                estimated_steps=est.get("steps", -1),
                estimated_kernel_time=est.get("seconds", math.nan),
                companion_kernel_time=raw.companion_time, total_kernel_time=budget.spent)
    ds = run_dataset(raw, plan.model, attrs=base | extra | step_observables(plan, raw)
                     | combined_overshoot(plan, raw) | (attrs or {}), estimate=estimate,
                     protocol=protocol, drop=drop)
    ds.attrs["wall_time"] = _time.perf_counter() - wall0
    return ds


def _outputs_and_invariants(plan, raw):
    """Attributes of what a run wrote and how well it kept its invariants: the
    requested output times it skipped because a stage ended early at an event (in
    total and per stage), the largest change of mass and mean stress in one step
    before their projection, and their errors in the final state."""
    flags = plan.solve.outputs[1]
    n_stages = len(flags)
    written = np.bincount(raw.stage[raw.is_output], minlength=n_stages)[:n_stages]
    requested = np.array([int(np.sum(f)) for f in flags], dtype=np.int64)
    skipped = np.maximum(requested - written, 0).astype(np.int64)
    mass_err, mean_err = _solver.invariant_errors(raw, plan.solve.kstages_at(raw.rtol),
                                                  plan.solve.reinject)
    return dict(
        n_outputs_requested=int(requested.sum()), n_outputs_skipped=int(skipped.sum()),
        stage_n_outputs_skipped=skipped,
        n_outputs_skipped_description=(
            "requested output times that were not written because their stage ended early at "
            "an event (steady flow or arrest, see stage_ends): the Dataset has no rows there"),
        mass_drift_step=raw.mass_drift, mean_drift_step=raw.mean_drift,
        mass_error_final=mass_err, mean_error_final=mean_err,
        invariants_description=(
            "mass_drift_step, mean_drift_step: largest change of the mass and of the imposed "
            "mean stress (relative) in one step before their projection; mass_error_final, "
            "mean_error_final: |sum h P - 1| and |sum h s P - sigma| / max(1, |sigma|) of the "
            f"final state (NaN where not an invariant); a run fails above "
            f"{_solver.INVARIANT_TOL:g} (final) or {_solver.STEP_DRIFT_TOL:g} (one step)"))


def _project_outputs(raw, kstages, reinject):
    """Project the output rows onto the invariants, as the kernel projects every step's
    end state: unit mass (the linear observables divided by the row's mass) and, under
    stress control, the mean at the imposed stress (the residual moved into the strain,
    as the kernel does).

    The rows are the dense output inside a step, a combination of its stage vectors;
    those conserve both invariants up to the round-off of the flux sums times dt, which
    the step-end projection removes but the interpolant keeps: rows of a steady flow to
    t = 1e9 (steps up to 1e8) were off by 2.4e-8 in mass and 9.6e-9 in stress while
    every step end was exact to 1e-15 (measured).  Snapshots are normalised to unit
    mass.  The kernel could do this itself when it writes a row (a hook for it: scale
    oY by 1 / oY[W_MASS] and set its mean to the forcing); then this is the identity."""
    if not reinject or raw.diag.shape[0] == 0:
        return
    from .kernels import program as kp

    d = raw.diag
    col = {name: kp.DIAG_FIELDS.index(name) for name in ("mass", "Gamma", "sigma", "s2", "K",
                                                          "gamma")}
    m = d[:, col["mass"]].copy()
    ok = np.isfinite(m) & (m > 0)
    linear = [col[name] for name in ("Gamma", "sigma", "s2", "K")]
    d[np.ix_(ok, linear)] /= m[ok, None]
    d[ok, col["mass"]] = 1.0
    for k, ks in enumerate(kstages):
        if ks.mode != "stress":
            continue
        rows = ok & (raw.stage == k)
        tr = raw.t_stage[rows]
        target = ks.offset + ks.amplitude * np.sin(ks.omega * tr + ks.phase)
        d[rows, col["gamma"]] += target - d[rows, col["sigma"]]
        d[rows, col["sigma"]] = target
    if raw.snaps.shape[0]:
        ms = raw.snaps @ raw.grid.h
        good = np.isfinite(ms) & (ms > 0)
        raw.snaps[good] /= ms[good, None]
