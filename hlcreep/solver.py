"""The solver: mesh policy, the kernel call and the refinement loop.

Works in the kernel's units (sigma_c = G0 = tau = 1).  A run is a mesh, an
initial state on it, a list of :class:`KernelStage` (the compiled form of a
loading program, :mod:`hlcreep.program`) and the output requests of each
stage; :func:`integrate` runs :func:`hlcreep.kernels.program.integrate_program`
once, :func:`solve` repeats it on refined meshes until the thinnest absorbing
layer is resolved and the density stays non-negative.
"""

import contextvars
import math
import os
import threading
import time as _time
from collections import namedtuple
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from .grid import Grid, MeshTooLarge
from .kernels import operators as ops
from .kernels import program as kp
from .model import check_finite

DEFAULT_RTOL = 1.0e-5
#: default absolute tolerance of P, per unit of rtol
ATOL_FACTOR = 1.0e-4
# The mesh is tied to the time tolerance: the scheme is second order in h on a
# *smoothly* graded mesh (ratio - 1 ~ h), so all widths and ratio - 1 scale with
# sqrt(rtol).  The shape (the widths relative to each other) was chosen by the error
# per cell over the benchmark's creep points at rtol 1e-8 against converged
# references (error x cells^2, the constant of second order): the interior, where
# the density lives, sets the rate's error in long creep regimes and near sigma_y^S
# (cells of 0.02 in |s| < 0.5 alone made it 250x larger), the outer near field does
# not (h_out 0.05 or 0.1: the same).  Against the former (2e-4, 0.02, 0.05, 0.2) at
# equal cells: 80x smaller in the long creep regime (alpha 0.3, s_d 0.22, dsigma
# 0.23), 100x near sigma_y^S, 1.4-2.2x larger in short creeps (measured).
_H_MIN_AT_DEFAULT = 4.0e-4
_H_IN_AT_DEFAULT = 0.01
_H_OUT_AT_DEFAULT = 0.1
_RATIO_M1_AT_DEFAULT = 0.2
# Programs with an imposed-rate stage keep their own (runner.RATE_H_IN, RATE_RATIO_M1
# and these): P is advected beyond sigma_c there, and the outer near field counts
_RATE_H_MIN_AT_DEFAULT = 2.0e-4
_RATE_H_OUT_AT_DEFAULT = 0.05
_H_FAR = 0.5
# Solver version: bump when the numerics change so the pipeline reruns the runs.
#: 7: the layer's cells scale with the mesh (layer_cells); 8: extrapolated programs of
#: imposed stress step by Rodas4
SOLVER_VERSION = "fv-8"
#                                   6: near-field cells for an initial Gaussian beyond sigma_c
#                                   4: mesh from the predicted layer, Péclet limit, reach
#                                   3: loading programs (stages, elastic steps, sigma'(t))

#: relative negativity min(P)/min(1, max P) beyond which a run is refined or warns
NEGATIVITY_TOL = 1.0e-12
#: the layer outside |s| = sigma_c must be resolved by this many cells of width h_min on
#: a mesh of scale 1 (the default rtol), and by more on finer ones (:func:`layer_cells`)
CELLS_PER_LAYER = 4.0
#: layers thinner than this (Gamma has collapsed: arrest) are not chased by refinement
_ELL_FLOOR = 1.0e-6
_MAX_LAYER_REFINEMENTS = 3
#: the near field's cells are refined for an initial Gaussian beyond sigma_c by at most
#: this factor
_OUT_GAUSS_REFINE = 30.0
#: rows of the step trace kept per kernel call (a creep run to t = 1e8 takes ~3e3 steps;
#: near sigma_y^S at tol 1e-5 a run takes 1-3e4; 4 MB, allocated lazily)
TRACE_CAP = 100000
#: runs that went negative are repeated on meshes halved this many times at most
_MAX_NEGATIVE_REFINEMENTS = 2

# ---- the cost budget of a run (all its attempts: refinements, companions, tol attempts)
_SPENT_LOCK = threading.Lock()
#: default largest mesh (the tol refinements stop before it; a first mesh above it
#: is refused before any work)
DEFAULT_MAX_CELLS = 200_000
#: default step limit of one kernel call (accepted and rejected steps)
DEFAULT_MAX_STEPS = 1_000_000
#: default limit on the kernel wall time of a run, all attempts together (s)
DEFAULT_MAX_WALL = 600.0
#: default number of threads of a run: the independent solves of an extrapolated
#: attempt (its three meshes and two looser step tolerances) run side by side.  Two
#: are enough: the finest mesh takes about half of the attempt's cell-steps (1 of
#: 1 + 1/2 + 1/4 + 1/4 x (0.46 + 0.22)), and more threads would wait for it
DEFAULT_THREADS = max(1, min(2, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
                             else (os.cpu_count() or 1)))
_THREADS = contextvars.ContextVar("hlcreep_threads", default=None)


def default_threads():
    """The threads of a run that does not set ``threads``: those of the innermost
    :func:`using_threads` of this context, else ``DEFAULT_THREADS``."""
    n = _THREADS.get()
    return DEFAULT_THREADS if n is None else n


@contextmanager
def using_threads(n):
    """Runs started in this context (this thread) default to ``n`` threads.

    An extrapolated run solves its meshes side by side on up to ``threads`` threads
    (default: the cores, at most 2); a caller that already keeps the cores busy (the
    pipeline's jobs, a pool of worker processes) sets 1 for the runs it starts.

    Parameters
    ----------
    n : int
        Threads per run, >= 1.

    Yields
    ------
    None
        Within the ``with`` block, runs that are not given ``threads`` use ``n``.

    Raises
    ------
    ValueError
        ``n`` is not a whole number >= 1.

    Examples
    --------
    >>> import hlcreep
    >>> with hlcreep.using_threads(1):
    ...     ds = hlcreep.creep(0.3, 0.28, dsigma=0.2, tol=1e-5)
    >>> int(ds.attrs["threads"])
    1
    """
    token = _THREADS.set(check_count("threads", n))
    try:
        yield
    finally:
        _THREADS.reset(token)


#: a kernel call on a budget first runs at most this many cell-steps (~5 s at the
#: ~30-40 ns per cell and step measured), and at most half of what is left of
#: ``max_wall`` at COST_PER_CELL_STEP; if that is not enough, the per-step cost it
#: measured decides whether the whole run fits in the rest of ``max_wall``, and the
#: run is restarted from its initial state with the steps that fit (the kernel cannot
#: be interrupted or resumed: a run that needs more is refused after the probe).  A
#: call that finishes is kept even if it ran past the limit: ``max_wall`` bounds what
#: is started, to the granularity of a probe
PROBE_CELL_STEPS = 1.5e8
#: kernel time per cell and step (s), measured 30-40 ns on one core: the a-priori
#: figure of the estimates
COST_PER_CELL_STEP = 4.0e-8

LIMITERS = {"none": ops.LIMITER_NONE, "vanleer": ops.LIMITER_VANLEER,
            "koren": ops.LIMITER_KOREN, "minmod": ops.LIMITER_MINMOD}

#: per-stage arrays of a compiled program, as the kernel reads them
KernelProgram = namedtuple("KernelProgram", ["mode", "offset", "amplitude", "omega", "phase",
                                             "duration", "until", "steady_target", "limiter",
                                             "gamma_atol", "pos_tol", "g_atol", "out_lo",
                                             "out_hi"])
#: output requests: stage time and snapshot slot (-1: none), sorted by stage then time
KernelOutputs = namedtuple("KernelOutputs", ["t", "snap"])
#: scalar options of the kernel
KernelOptions = namedtuple("KernelOptions", ["rtol", "atol", "h0", "max_steps", "steady_tol",
                                             "steady_slope", "steady_hold", "gamma_floor",
                                             "wall_tol", "d_extra", "fixed_dt", "strain_tol",
                                             "method"])

#: the time integrators of :func:`integrate` (``method``): Rosenbrock23
#: (:mod:`hlcreep.kernels.rosenbrock`) and Rodas4 (:mod:`hlcreep.kernels.rodas`; stages
#: with limited faces keep Rosenbrock23)
METHODS = {"ros23": kp.METHOD_ROS23, "rodas4": kp.METHOD_RODAS4}


class BudgetError(RuntimeError):
    """A run would exceed (or exceeded) its cost budget.

    ``budget`` names the option ("max_cells", "max_steps" or "max_wall"); the
    message names what drives the cost and what to change.  Raised before the
    work when the cost is predicted from the parameters (a mesh from its
    widths, a refinement from the attempt before it), else as soon as it is
    found (a kernel call out of steps or out of time)."""

    def __init__(self, message, budget):
        super().__init__(f"over budget ({budget}): {message}")
        self.budget = budget


@dataclass
class Budget:
    """The cost limits of one run and what it has spent: ``max_cells`` (cells of any
    mesh), ``max_steps`` (steps of one kernel call), ``max_wall`` (kernel wall time
    of all attempts together, seconds: summed over threads, and without the solves
    that ran ahead on a second thread and were redone, so that the threads do not
    change what a run may spend), ``threads`` (how many solves of an attempt may run
    at once); ``spent`` is that time so far."""

    max_cells: int = DEFAULT_MAX_CELLS
    max_steps: int = DEFAULT_MAX_STEPS
    max_wall: float = DEFAULT_MAX_WALL
    threads: int = 1
    spent: float = 0.0

    @classmethod
    def from_options(cls, max_cells=None, max_steps=None, max_wall=None, threads=None):
        """A budget from user options (None: the default), validated."""
        return cls(DEFAULT_MAX_CELLS if max_cells is None else check_count("max_cells", max_cells),
                   DEFAULT_MAX_STEPS if max_steps is None else check_count("max_steps", max_steps),
                   DEFAULT_MAX_WALL if max_wall is None
                   else check_finite("max_wall", max_wall, positive=True),
                   default_threads() if threads is None else check_count("threads", threads))

    def charge(self, seconds):
        """Add ``seconds`` of kernel time to ``spent`` (from any thread of the run)."""
        with _SPENT_LOCK:
            self.spent += seconds

    def refund(self, seconds):
        """Take back ``seconds`` charged by solves whose results were not used because
        another thread's result made them stale (:func:`hlcreep.runner.with_comparisons`)."""
        with _SPENT_LOCK:
            self.spent -= seconds

    @property
    def remaining(self):
        return self.max_wall - self.spent


def check_count(name, value, minimum=1):
    """An integer option (a float with an integral value is accepted; bools, strings
    and fractions are refused), at least ``minimum``."""
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if not math.isfinite(v) or v != math.floor(v):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if v < minimum:
        raise ValueError(f"{name} must be >= {minimum}, got {value!r}")
    return int(v)


@dataclass(frozen=True)
class KernelStage:
    """One stage of a program in kernel units (see :mod:`hlcreep.kernels.program`).

    ``mode``: "stress" or "rate"; the forcing is offset + amplitude sin(omega t' + phase);
    ``until``: a set of events ("steady", "arrest") that end the stage before
    ``duration``; ``steady_target``: the exact stationary value of the response
    (rate under stress control, stress under rate control) that "steady" tests;
    ``limiter``, ``gamma_atol``, ``pos_tol``: the positivity machinery of imposed
    rates; ``g_atol``: the absolute floor of the rate's error control.
    """

    mode: str
    offset: float
    duration: float
    amplitude: float = 0.0
    omega: float = 0.0
    phase: float = 0.0
    until: frozenset = frozenset()
    steady_target: float = 0.0
    limiter: str = "none"
    gamma_atol: float = 0.0
    pos_tol: float = 0.0
    g_atol: float = 0.0


@dataclass
class StageOutputs:
    """Output times of one stage, in stage time, and which of them store P."""

    times: np.ndarray
    snapshot: np.ndarray  # bool, same length


@dataclass
class RawSolution:
    """The result of one kernel run (kernel units)."""

    t: np.ndarray  # global times of the written outputs
    stage: np.ndarray  # stage index of each output
    t_stage: np.ndarray  # time since the start of its stage
    request: np.ndarray  # index of each output among the requested ones
    n_requests: int
    diag: np.ndarray  # (n_out, N_DIAG), columns kp.DIAG_FIELDS
    is_output: np.ndarray  # bool: requested as an output time (the rest are snapshot-only)
    snaps: np.ndarray  # (n_snap, n_cells)
    snap_t: np.ndarray
    grid: Grid
    stages: list  # one dict per stage: t_start, t_end, n_steps, n_rejected, end, elastic_step
    stop_reason: str
    n_steps: int
    n_rejected: int
    err_est: float  # max local error estimate, relative to the tolerance (<= 1)
    kernel_time: float
    rtol: float
    atol: float
    P_final: np.ndarray = field(repr=False)
    method: str = "ros23"  # the time integrator (METHODS)
    t_final: float = 0.0
    gamma_final: float = 0.0
    refinements: int = 0
    ell_min: float = math.inf
    discarded_time: float = 0.0  # kernel time of the attempts a refinement discarded
    #: kernel time of comparison runs started beside this run on another thread and
    #: redone once this run found a thinner layer (not charged to the budget)
    speculative_time: float = 0.0
    mass_drift: float = 0.0  # largest change of the mass in one step (projected back)
    mean_drift: float = 0.0  # same for the imposed mean stress (relative)
    mesh: dict = field(default_factory=dict)  # the mesh options the accepted attempt used
    #: the layer width its h_min was refined for (solve's ``layer_width``), None if not
    layer_width: float | None = None
    #: the step trace (kernels.program.TRACE_FIELDS): the solution at every step end of
    #: the stress-controlled stages; ``trace_full``: it reached TRACE_CAP rows and stops there
    trace: np.ndarray = field(default_factory=lambda: np.empty((0, kp.N_TRACE)), repr=False)
    trace_full: bool = False
    #: the error-estimate companion of this run (hlcreep.runner), None without one
    companion: object = field(default=None, repr=False)
    #: an extrapolated result (hlcreep.extrapolation): the runs it combines, its time
    #: comparison, the order in rtol of its time share, and the size of its estimated
    #: error per output column; empty / None otherwise
    levels: list = field(default_factory=list, repr=False)
    time_comparison: object = field(default=None, repr=False)
    time_order: float = math.nan
    error_size: dict = field(default=None, repr=False)

    def column(self, name):
        return self.diag[:, kp.DIAG_FIELDS.index(name)]


STAGE_END_TEXT = {kp.END_DURATION: "t_end", kp.END_STEADY: "steady", kp.END_ARRESTED: "arrested",
                  kp.END_FAILED: "failed", kp.END_NOT_RUN: "not_run"}


def check_rtol(rtol):
    if rtol is None:
        return DEFAULT_RTOL
    r = check_finite("rtol", rtol, positive=True)
    if not 1e-12 <= r <= 0.1:
        raise ValueError(f"rtol must be in [1e-12, 0.1], got {rtol!r}")
    return r


def limiter_code(limiter):
    """Kernel code of an advective-face limiter name (see
    :func:`hlcreep.kernels.operators.limited_weights`)."""
    if limiter is None:
        return ops.LIMITER_NONE
    try:
        return LIMITERS[str(limiter).lower()]
    except KeyError:
        raise ValueError(f"limiter must be one of {sorted(LIMITERS)}, got {limiter!r}") from None


def decay_length(g, D):
    """Length 1/|mu| of the steady tail P ~ exp(mu (s - 1)) beyond sigma_c,
    mu = (g - sqrt(g^2 + 4 D)) / (2 D)."""
    g = abs(g)
    return (math.sqrt(g * g + 4.0 * D) + g) / 2.0


def mesh_scale(rtol):
    """Mesh scale factor for a tolerance: widths ~ sqrt(rtol / DEFAULT_RTOL), clipped."""
    return min(3.0, max(0.05, math.sqrt(rtol / DEFAULT_RTOL)))


#: steps per decade of stage time and per cycle of an oscillation at DEFAULT_RTOL (the
#: count scales like rtol^(-1/3), order 2 with an order-3 error estimate): a creep run to
#: steady flow at t ~ 1e2 takes ~200 steps, a start-up ~250, a cycle ~40 (measured);
#: a rough figure (x3 either way), for the cost estimate before a run
STEPS_PER_DECADE = 50.0
STEPS_PER_CYCLE = 40.0


def layer_cells(scale):
    """Cells of width h_min the absorbing layer needs on a mesh of scale ``scale``
    (coarsening included): ``CELLS_PER_LAYER / min(1, scale)``.

    The layer's cells belong to the mesh family like every other width.  With a fixed
    number of them, a run whose layer thins as Gamma collapses gets one h_min on every
    mesh of an extrapolated result (and on its companion), so the error of the layer
    is neither removed nor seen: sub-threshold creep (alpha 0.26, s_d 0.234, dsigma
    0.161) to t = 1e4 at tol 1e-4 was 2e-4 off in its late rate, estimated 40x low, and
    its h_min at 6 cells per layer was itself worth -1.9e-4 there (measured against
    h_min converged at 24 cells)."""
    return CELLS_PER_LAYER / min(1.0, scale)


def estimate_steps(stages, rtol, lower=False):
    """A rough step count of a program (kernel stages) at step tolerance ``rtol``: per
    stage, ``STEPS_PER_DECADE`` per decade of its duration above 1e-2 (plus one) or
    ``STEPS_PER_CYCLE`` per cycle of an oscillation, times (rtol / DEFAULT_RTOL)^(-1/3).

    The decades are an upper figure (a stage that stops at an event takes fewer, the
    count per decade varies x3); the cycles are good to ~30%.  ``lower`` returns the
    figure below which a run is not expected to get: a third of the decades' count and
    two thirds of the cycles'."""
    f = (rtol / DEFAULT_RTOL) ** (-1.0 / 3.0)
    decades = cycles = 0.0
    for ks in stages:
        if not ks.duration > 0:
            continue
        if ks.amplitude != 0.0 and ks.omega > 0.0:
            cycles += STEPS_PER_CYCLE * ks.omega * ks.duration / (2.0 * math.pi)
        else:
            decades += STEPS_PER_DECADE * (1.0 + max(0.0, math.log10(ks.duration / 1e-2)))
    if lower:
        return int(math.ceil(f * (decades / 3.0 + cycles / 1.5)))
    return int(math.ceil(f * (decades + cycles)))


#: the tail beyond sigma_c matters down to exp(-27.6) = 1e-12 of its start (the
#: negativity tolerance): the reach of the central faces' Péclet limit, in decay lengths
PECLET_TAIL_LENGTHS = 27.6


def default_grid(alpha, rtol, *, s_d=0.3, center=0.0, g_max=0.0, D_max=None, L=None,
                 h_min=None, ratio=None, h_in=None, h_out=None, h_zero=None, near=None,
                 h_far=None, scale=None, coarsen=1.0, refine=1.0, reach=None, ell_layer=None,
                 peclet=None, max_cells=None, count_only=False, fixed=None, rate_shape=False,
                 initial_out=False):
    """Mesh and domain chosen from the tolerance and the parameters (dimensionless).

    * widths and ratio - 1 scale like sqrt(rtol / DEFAULT_RTOL) (second order in h);
    * h_in and h_out resolve the initial Gaussian (<= s_d / 6; h_out even where the
      steady layer is wider when ``initial_out``: the initial state lies within s_d of
      |s| = 1 or beyond);
    * the near field outside |s| = 1 spans 12 decay lengths of the steady tail
      (P ~ exp(mu (s - 1))) for the fastest rate ``g_max`` and largest
      diffusion ``D_max`` expected, and the initial distribution; beyond it the
      cells grow to ``h_far``;
    * L holds 40 decay lengths and the initial distribution (|center| + 12 s_d);
      with ``reach`` (the farthest |s| the density can get to during the program:
      the initial distribution moved by every strain the program can impose) the
      tail is cut there: a start-up at gdot = 1e3 to strain 5 needs L = 15, not the
      40 decay lengths (4e4) of its steady tail;
    * ``ell_layer``, the thinnest absorbing layer predicted (steady states of the
      program's rates and stresses, the initial state), caps h_min at
      ``ell_layer / layer_cells(scale * coarsen)``, so the first attempt resolves it (an
      unresolved layer made a start-up at gdot = 1e-8 take 7.5e3 steps and 6.8e3
      rejections where the resolved one takes 290);
    * ``peclet = (width, extent, gdot, D)``: under stress control the faces are central, and
      oscillate where the cell Péclet number gdot h / D exceeds 2; h_in, h_out and
      h_zero are capped at ``width`` = 2 D / gdot (the steady flows of the
      program's stresses) and the near field reaches ``extent`` (creep at
      sigma_ext = 30 went negative on every mesh the halving refinement could
      afford, and stays positive with these caps).

    ``rate_shape``: the h_min and h_out of programs with an imposed-rate stage.

    ``scale`` overrides the mesh scale; ``coarsen`` then multiplies every width
    (h_in, h_out, and h_min unless given) and ratio - 1, after the caps that
    resolve the initial Gaussian and the tail: the error-estimate companion uses
    it, since a coarser *scale* alone leaves the capped widths unchanged and
    hides their error from the difference of the two runs.  The layer cap comes
    after it with the cells of the coarsened scale (:func:`layer_cells`: the
    layer's cells belong to the family too); the Péclet cap after it as is (it
    keeps the companion positive, not accurate).  ``refine`` then multiplies every
    width and ratio - 1 (runs that went negative are repeated with refine = 1/2).

    The number of cells is computed before the mesh is built
    (:func:`hlcreep.grid.graded_cells`); above ``max_cells`` (default
    ``DEFAULT_MAX_CELLS``) a :class:`BudgetError` names what drives it.  With
    ``count_only`` the number is returned instead of the mesh.  ``fixed``: the mesh
    keys the user set (default: all given); the others may be tightened by the caps.
    """
    if scale is None:
        scale = mesh_scale(rtol)
    D_ = alpha if D_max is None else D_max
    ell = decay_length(g_max, D_)
    # the keys the user fixed (default: every one given); the others are policy values
    # that the Péclet cap may tighten
    user = set(fixed) if fixed is not None else {
        k for k, v in dict(L=L, near=near, h_in=h_in, h_out=h_out, h_min=h_min).items()
        if v is not None}
    tail = 40.0 * ell if reach is None else min(40.0 * ell, max(reach - 1.0, 0.0))
    if L is None:
        L = max(15.0, 1.0 + tail, abs(center) + 12.0 * s_d + 1.0)
    pe_width, pe_extent, pe_g, pe_D = (tuple(peclet) + (math.nan, math.nan))[:4] \
        if peclet is not None else (math.inf, 0.0, math.nan, math.nan)
    h_min_given = h_min is not None  # by the user or by the layer refinement: kept
    if h_min is None:
        h_min = (_RATE_H_MIN_AT_DEFAULT if rate_shape else _H_MIN_AT_DEFAULT) * scale
    if h_in is None:
        h_in = min(_H_IN_AT_DEFAULT * scale, s_d / 6.0)
    if h_out is None:
        h_out = (_RATE_H_OUT_AT_DEFAULT if rate_shape else _H_OUT_AT_DEFAULT) * scale
        # the near field resolves an initial Gaussian whose bulk lies beyond sigma_c (s_d
        # 0.024 centred at 1.6 in cells of 0.1 reached the domain wall by t = 2.4), down
        # to 1/_OUT_GAUSS_REFINE of its width (the whole near field takes it: a narrower
        # one is refused as narrower than its cells)
        h_out = min(h_out, max(s_d / 6.0, h_out / _OUT_GAUSS_REFINE) if initial_out
                    else max(s_d / 6.0, ell / 4.0))
    # the Péclet cap binds where a width it may tighten exceeds it (after coarsening)
    pe_binds = any(k not in user and w * coarsen > pe_width
                   for k, w in (("h_in", h_in), ("h_out", h_out)))
    if near is None:
        near_tail = 12.0 * ell if reach is None else min(12.0 * ell, max(reach - 1.0, 0.0))
        if pe_binds:
            near_tail = max(near_tail, pe_extent)
        near = min(L - 1.0, max(2.0, near_tail, abs(center) + 8.0 * s_d - 1.0))
    if ratio is None:
        ratio = 1.0 + min(0.3, _RATIO_M1_AT_DEFAULT * scale)
    if h_far is None:
        h_far = max(_H_FAR, h_out)
    h_in_gauss = h_in == s_d / 6.0 and "h_in" not in user
    if coarsen != 1.0:
        h_in, h_out = coarsen * h_in, coarsen * h_out
        if not h_min_given:
            h_min = coarsen * h_min
        ratio = 1.0 + min(0.5, (ratio - 1.0) * coarsen)
        h_far = max(h_far, h_out)
    if ell_layer is not None and ell_layer > _ELL_FLOOR and not h_min_given:
        h_min = min(h_min, ell_layer / layer_cells(scale * coarsen))
    pe_capped = False
    if pe_width < math.inf:
        if "h_in" not in user and h_in > pe_width:
            h_in, pe_capped = pe_width, True
        if "h_out" not in user and h_out > pe_width:
            h_out, pe_capped = pe_width, True
    h_zero_pe = h_zero is None and pe_capped
    if h_zero_pe:
        h_zero = pe_width / 4.0  # the kink of the re-injection at s = 0
    if refine != 1.0:
        h_in, h_out = refine * h_in, refine * h_out
        if not h_min_given:
            h_min = refine * h_min
        if h_zero_pe:
            h_zero = refine * h_zero
        ratio = 1.0 + min(0.5, (ratio - 1.0) * refine)
        h_far = max(h_far, h_out)
    h_min = min(h_min, h_in, h_out)
    if h_zero is not None and h_zero >= h_in:
        h_zero = None
    limit = DEFAULT_MAX_CELLS if max_cells is None else max_cells
    from .grid import segment_cells

    n_in = 2 * segment_cells(1.0, h_min, ratio, h_in, h_start=h_zero)
    n_out = 2 * segment_cells(L - 1.0, h_min, ratio, h_out, near=near, h_far=h_far)
    if n_in + n_out > limit:
        raise BudgetError(_mesh_driver(n_in, n_out, limit, s_d=s_d, h_in=h_in, h_out=h_out,
                                       h_min=h_min, near=near, L=L, ell=ell, g_max=g_max, D=D_,
                                       scale=scale, user=user, h_in_gauss=h_in_gauss,
                                       pe_capped=pe_capped, pe_width=pe_width,
                                       pe_extent=pe_extent, pe_g=pe_g, pe_D=pe_D), "max_cells")
    if count_only:
        return n_in + n_out
    try:
        return Grid.graded(L=L, h_min=h_min, ratio=ratio, h_in=h_in, h_out=h_out, h_zero=h_zero,
                           near=near, h_far=h_far, max_cells=max(limit, n_in + n_out) * 2)
    except MeshTooLarge as exc:  # the estimate is good to a few per cent: not reached
        raise BudgetError(str(exc), "max_cells") from None


def _mesh_driver(n_in, n_out, limit, *, s_d, h_in, h_out, h_min, near, L, ell, g_max, D, scale,
                 user, h_in_gauss, pe_capped, pe_width, pe_extent, pe_g, pe_D):
    """The message of a mesh over budget: its size, what makes it that large, what to change."""
    head = f"the mesh would have ~{n_in + n_out:.3g} cells, more than max_cells = {limit:g} " \
           "(lengths in units of sigma_c): "
    if user:
        tail = f"; the mesh keys {sorted(user)} were given: widen them, or raise max_cells"
    else:
        tail = "; or raise max_cells"
    if pe_capped:
        why = (f"under stress control the central faces need cells of at most 2 D / gdot = "
               f"{pe_width:.3g} (cell Péclet number <= 2 in the steady flow, D = alpha Gamma) "
               f"over {pe_extent:.3g} beyond sigma_c (the tail down to 1e-12; steady flow at "
               f"gdot = {pe_g:.3g} sigma_c / (G0 tau) with D = {pe_D:.3g} sigma_c^2 / tau): lower "
               "the imposed stress or raise alpha (both raise D / gdot)")
    elif n_in >= n_out and h_in_gauss:
        why = (f"{n_in:.3g} interior cells of h_in = s_d / 6 = {h_in:.3g} resolve the initial "
               f"distribution of width s_d = {s_d:.3g}: start from a wider one (s_d >~ "
               f"{12.0 / limit:.2g} fits the budget)")
    elif n_in >= n_out:
        why = (f"{n_in:.3g} interior cells of h_in = {h_in:.3g} (mesh scale {scale:.3g}, from "
               "tol / rtol / mesh_scale): loosen tol or rtol, or raise mesh_scale")
    elif near >= 2.0 and 12.0 * ell >= near * 0.99:
        why = (f"{n_out:.3g} cells of h_out = {h_out:.3g} span the near field of 12 decay lengths "
               f"({near:.3g}, domain L = {L:.3g}) of the steady tail at the fastest rate the "
               f"program can reach (gdot = {g_max:.3g} in units sigma_c / (G0 tau), D = {D:.3g}): "
               "impose a smaller rate or stress, or a shorter rate stage (the domain follows "
               "the strain it imposes)")
    else:
        why = (f"{n_out:.3g} cells of h_out = {h_out:.3g} over the domain L = {L:.3g} beyond "
               f"sigma_c (h_min = {h_min:.3g}, mesh scale {scale:.3g}): loosen tol or rtol, or "
               "raise mesh_scale")
    return head + why + tail


def output_times(t_end, per_decade=50, t_min=1.0e-2):
    """Default log-spaced output grid t_k = 10**(k / per_decade), t_min <= t_k <= t_end.

    Every run with the same ``per_decade`` shares grid points, so cubes combine exactly.
    """
    k0 = math.ceil(round(math.log10(t_min) * per_decade, 9))
    k1 = math.floor(round(math.log10(t_end) * per_decade, 9))
    t = 10.0 ** (np.arange(k0, k1 + 1) / per_decade)
    if t.size == 0 or t[-1] < t_end * (1 - 1e-12):
        t = np.append(t, t_end)
    return t


def compile_program(stages, outputs):
    """(KernelProgram, KernelOutputs, snapshot stage/time lists) from KernelStages and
    their StageOutputs."""
    n = len(stages)
    if len(outputs) != n:
        raise ValueError("one StageOutputs per stage is required")
    mode = np.array([kp.MODE_STRESS if s.mode == "stress" else kp.MODE_RATE for s in stages],
                    dtype=np.int64)
    f = lambda name: np.array([float(getattr(s, name)) for s in stages])  # noqa: E731
    until = np.array([(kp.UNTIL_STEADY if "steady" in s.until else 0)
                      | (kp.UNTIL_ARREST if "arrest" in s.until else 0) for s in stages],
                     dtype=np.int64)
    limiter = np.array([limiter_code(s.limiter) for s in stages], dtype=np.int64)
    t_parts, snap_parts, lo, hi = [], [], [], []
    n_out = n_snap = 0
    for o in outputs:
        tk = np.asarray(o.times, dtype=np.float64).ravel()
        sk = np.asarray(o.snapshot, dtype=bool).ravel()
        order = np.argsort(tk, kind="stable")
        tk, sk = tk[order], sk[order]
        slots = np.full(tk.size, -1, dtype=np.int64)
        # snapshot slots numbered in (stage, time) order
        slots[sk] = n_snap + np.arange(int(sk.sum()))
        n_snap += int(sk.sum())
        lo.append(n_out)
        n_out += tk.size
        hi.append(n_out)
        t_parts.append(tk)
        snap_parts.append(slots)
    prog = KernelProgram(mode, f("offset"), f("amplitude"), f("omega"), f("phase"), f("duration"),
                         until, f("steady_target"), limiter, f("gamma_atol"), f("pos_tol"),
                         f("g_atol"), np.array(lo, dtype=np.int64), np.array(hi, dtype=np.int64))
    outs = KernelOutputs(np.concatenate(t_parts) if t_parts else np.zeros(0),
                         np.concatenate(snap_parts) if snap_parts else np.zeros(0, np.int64))
    return prog, outs, n_snap


def integrate(P0, grid, alpha, stages, outputs, *, gamma0=0.0, t0=0.0, reinject=True,
              rtol=DEFAULT_RTOL, atol=None, h0=0.0, max_steps=None, steady_tol=1.0e-2,
              steady_slope=1.0e-4, steady_hold=3.0, gamma_floor=1.0e-12, wall_tol=1.0e-10,
              d_extra=0.0, fixed_dt=0.0, theta=None, is_output=None, budget=None,
              strain_tol=1.0e-4, method="ros23"):
    """Run the kernel once on dimensionless inputs; raise RuntimeError on a failed run.

    ``stages``: list of :class:`KernelStage`; ``outputs``: one :class:`StageOutputs`
    per stage; ``is_output`` (optional, one bool array per stage): which output
    times are time-series outputs (the others are snapshot-only).
    ``strain_tol``: the arrest event's bound on the strain still to come of a
    converging power-law tail (0: Gamma floor only; see kernels.program).
    ``method``: the time integrator, a key of :data:`METHODS`.
    ``theta`` overrides the yield indicator of the grid and ``d_extra`` adds a
    constant diffusion (both only for tests: theta = 0, g = 0 and d_extra > 0 is
    the pure diffusion equation); ``fixed_dt`` > 0 takes constant steps.

    ``budget`` (a :class:`Budget`; default: the default limits) bounds the call:
    at most ``max_steps`` steps (``max_steps`` given here overrides the budget's),
    and the kernel time charged to ``budget.spent`` stays within ``max_wall``: the
    call first runs at most ``PROBE_CELL_STEPS`` cell-steps; a run that needs more
    is restarted from P0 with the steps that the measured cost per step fits in the
    rest of ``max_wall`` (the probe's time is reported as discarded), and a
    :class:`BudgetError` is raised when those are not enough.
    """
    budget = Budget() if budget is None else budget
    max_steps = budget.max_steps if max_steps is None else check_count("max_steps", max_steps)
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    prog, outs, n_snap = compile_program(stages, outputs)
    n_out = outs.t.size
    if atol is None:
        atol = ATOL_FACTOR * rtol
    th = grid.theta if theta is None else np.asarray(theta, dtype=np.float64)
    n = grid.n_cells

    def call(limit):
        diag = np.full((n_out, kp.N_DIAG), np.nan)
        snaps = np.full((n_snap, n), np.nan)
        trace = np.empty((TRACE_CAP, kp.N_TRACE))
        run_stats = np.zeros(1, dtype=kp.RUN_STATS)
        run_stats[0]["failed_stage"] = -1
        stage_stats = np.zeros(len(stages), dtype=kp.STAGE_STATS)
        P = np.array(P0, dtype=np.float64, copy=True)
        opts = KernelOptions(float(rtol), float(atol), float(h0), int(limit), float(steady_tol),
                             float(steady_slope), float(steady_hold), float(gamma_floor),
                             float(wall_tol), float(d_extra), float(fixed_dt), float(strain_tol),
                             METHODS[method])
        t_start = _time.perf_counter()
        status = kp.run(P, float(gamma0), float(t0), grid.x, grid.h, th, grid.faces,
                        int(bool(reinject)), float(alpha), prog, outs, opts, diag, snaps,
                        trace, run_stats, stage_stats)
        elapsed = _time.perf_counter() - t_start
        budget.charge(elapsed)
        return status, P, diag, snaps, trace, run_stats, stage_stats, elapsed

    if not budget.remaining > 0:
        raise BudgetError(f"no kernel time left of max_wall = {budget.max_wall:g} s before a run "
                          f"on {n} cells; raise max_wall", "max_wall")
    # the probe fits in half of what is left at the a-priori cost per cell-step
    cell_steps = min(PROBE_CELL_STEPS, 0.5 * budget.remaining / COST_PER_CELL_STEP)
    probe = min(max_steps, max(100, int(cell_steps / n)))
    status, P, diag, snaps, trace, run_stats, stage_stats, kernel_time = call(probe)
    discarded = 0.0
    if status == kp.STATUS_MAX_STEPS and probe < max_steps:
        rs = run_stats[0]
        attempts = int(rs["n_steps"] + rs["n_rejected"])
        per_step = kernel_time / max(attempts, 1)
        affordable = int(budget.remaining / per_step)
        if affordable <= probe:
            raise BudgetError(
                f"{attempts} steps on {n} cells took {kernel_time:.3g} s and reached t = "
                f"{float(rs['t_reached']):.4g} tau of the program; at "
                f"{per_step * 1e3:.3g} ms a step the {max(budget.remaining, 0.0):.3g} s left of "
                f"max_wall = {budget.max_wall:g} s allow no more: raise max_wall, or make the "
                "run cheaper (a looser tol / rtol, a coarser mesh, a shorter program)", "max_wall")
        discarded = kernel_time
        limit = min(max_steps, affordable)
        status, P, diag, snaps, trace, run_stats, stage_stats, kernel_time = call(limit)
        if status == kp.STATUS_MAX_STEPS and limit < max_steps:
            rs = run_stats[0]
            raise BudgetError(
                f"the run needs more than the {limit} steps that fit in max_wall = "
                f"{budget.max_wall:g} s ({n} cells, {kernel_time / limit * 1e3:.3g} ms a step; "
                f"t = {float(rs['t_reached']):.4g} tau of the program reached): raise "
                "max_wall, or make the run cheaper (a looser tol / rtol, a coarser mesh, a "
                "shorter program)", "max_wall")
    rs = run_stats[0]
    if status == kp.STATUS_MAX_STEPS:
        raise BudgetError(_failure_text(status, rs, grid, max_steps, stage_stats), "max_steps")
    if status != kp.STATUS_OK:
        raise RuntimeError(_failure_text(status, rs, grid, max_steps, stage_stats))
    _check_invariants(P, grid, stages, rs, stage_stats, reinject)
    written = np.isfinite(diag[:, kp.DIAG_T])
    stage_idx = diag[written, kp.DIAG_STAGE].astype(np.int64)
    if is_output is None:
        flag = np.ones(n_out, dtype=bool)
    else:
        flag = np.concatenate([np.asarray(a, dtype=bool)[np.argsort(o.times, kind="stable")]
                               for a, o in zip(is_output, outputs)]) if n_out else np.ones(0, bool)
    snap_written = outs.snap[written]
    snap_written = snap_written[snap_written >= 0]
    snap_rows = np.flatnonzero(written & (outs.snap >= 0))
    stage_list = [dict(t_start=float(s["t_start"]), t_end=float(s["t_end"]),
                       n_steps=int(s["n_steps"]), n_rejected=int(s["n_rejected"]),
                       end=STAGE_END_TEXT[int(s["end"])], elastic_step=float(s["elastic_step"]))
                  for s in stage_stats]
    last_run = [s for s in stage_list if s["end"] != "not_run"]
    return RawSolution(
        t=diag[written, kp.DIAG_T], stage=stage_idx, t_stage=outs.t[written],
        request=np.flatnonzero(written), n_requests=n_out,
        diag=diag[written], is_output=flag[written], snaps=snaps[snap_written],
        snap_t=diag[snap_rows, kp.DIAG_T], grid=grid, stages=stage_list,
        stop_reason=last_run[-1]["end"] if last_run else "t_end",
        n_steps=int(rs["n_steps"]), n_rejected=int(rs["n_rejected"]), err_est=float(rs["err_max"]),
        kernel_time=kernel_time, rtol=float(rtol), atol=float(atol), P_final=P, method=method,
        t_final=float(rs["t_reached"]), gamma_final=float(rs["gamma_final"]),
        mass_drift=float(rs["mass_drift"]), mean_drift=float(rs["mean_drift"]),
        discarded_time=discarded, trace=trace[:int(rs["n_trace"])].copy(),
        trace_full=int(rs["n_trace"]) >= TRACE_CAP)


def _failure_text(status, rs, grid, max_steps, stage_stats):
    t = float(rs["t_reached"])
    k = int(rs["failed_stage"])
    where = f" in stage {k}" if len(stage_stats) > 1 and k >= 0 else ""
    reasons = {
        kp.STATUS_WALL: (f"mass reached the domain wall at t = {t:.4g}{where}: the domain "
                         f"is too small, increase L (now L = {grid.L:g} sigma_c)"),
        kp.STATUS_MAX_STEPS: (f"step limit max_steps = {max_steps} reached at t = {t:.4g} tau{where} "
                              f"({grid.n_cells} cells): raise max_steps, or make the run cheaper "
                              "(a looser tol / rtol, a shorter program)"),
        kp.STATUS_STEP_UNDERFLOW: (f"time step underflow at t = {t:.4g}{where}: the problem "
                                   "is too stiff or the tolerance too tight for this mesh"),
        kp.STATUS_NONFINITE: f"the solution became non-finite at t = {t:.4g}{where}",
        kp.STATUS_NEGATIVE: (f"negative density at t = {t:.4g}{where}: steps went below "
                             f"-{NEGATIVITY_TOL:g} max P down to the step-size floor (time step "
                             "underflow); the mesh under-resolves a front, refine h_in/h_min"),
        kp.STATUS_STEP_OUT: (f"the stress step at the start of stage {k} moves mass out of the "
                             f"domain (L = {grid.L:g} sigma_c): the step is too large for it, "
                             "increase L"),
        kp.STATUS_STEP_UNREPRESENTABLE: (
            f"the stress step at the start of stage {k} cannot be represented on this mesh: "
            "the density is narrower than the cells it moves into; refine h_in / h_out"),
        kp.STATUS_NOT_COMPILED: (f"stage {k} takes a path that the compiled loop it ran on "
                                 "does not hold (an internal error: please report it)"),
    }
    return reasons.get(status, f"kernel failed with status {status}")


#: the invariants at the end of a run must hold to this (relative)
INVARIANT_TOL = 1.0e-9
#: a single step may move an invariant by this much before its projection: round-off
#: times dt reaches ~3e-8 at dt = 1e8 at alpha 0.3, and 1.4e-6 in the fast flow of alpha
#: 0.05, sigma 1.45 (its initial state perturbed by 1e-15 - 1e-12 relative, 13 runs to
#: t = 1e9, measured); more means a leak, not round-off (mass at the wall is caught
#: before, by the kernel)
STEP_DRIFT_TOL = 1.0e-5


def invariant_errors(raw, stages, reinject=True):
    """(mass error, mean-stress error) of a run's final state against their exact
    values: |sum h P - 1| (NaN without re-injection, whose mass decays) and, when the
    last stage imposes the stress, |sum h x P - sigma(t_end)| / max(1, |sigma|) (NaN
    otherwise)."""
    g, P = raw.grid, raw.P_final
    mass = abs(float(np.sum(g.h * P)) - 1.0) if reinject else math.nan
    last = stages[-1]
    mean = math.nan
    if last.mode == "stress" and reinject and raw.stages[-1]["end"] != "not_run":
        tr = raw.stages[-1]["t_end"] - raw.stages[-1]["t_start"]
        target = last.offset + last.amplitude * math.sin(last.omega * tr + last.phase)
        mean = abs(float(np.sum(g.h * g.x * P)) - target) / max(1.0, abs(target))
    return mass, mean


def _check_invariants(P, grid, stages, rs, stage_stats, reinject):
    """Mass (with re-injection) and, after a stress-controlled stage, the mean of the
    final state against their exact values; the largest change of either in one step
    before its projection.  A violation fails the run (RuntimeError): a number with a
    broken invariant is not returned."""
    problems = []
    if reinject:
        mass = float(np.sum(grid.h * P))
        if not abs(mass - 1.0) <= INVARIANT_TOL:
            problems.append(f"mass {mass:.12g} (exact 1)")
        if not rs["mass_drift"] <= STEP_DRIFT_TOL:
            problems.append(f"mass moved by {rs['mass_drift']:.2e} in one step")
    last = stages[-1]
    if last.mode == "stress" and reinject:
        tr = float(stage_stats[-1]["t_end"] - stage_stats[-1]["t_start"])
        target = last.offset + last.amplitude * math.sin(last.omega * tr + last.phase)
        mean = float(np.sum(grid.h * grid.x * P))
        if not abs(mean - target) <= INVARIANT_TOL * max(1.0, abs(target)):
            problems.append(f"mean stress {mean:.12g} (imposed {target:.12g})")
        if not rs["mean_drift"] <= STEP_DRIFT_TOL:
            problems.append(f"mean stress moved by {rs['mean_drift']:.2e} in one step")
    if problems:
        raise RuntimeError("invariant drift: " + "; ".join(problems) + " (the discrete operator "
                           "conserves them; a drift means mass left the domain or a bug)")


def negativity(raw):
    """min P / min(1, max P) over a run (0 if never negative): relative, and at most
    1e-12 absolute for max P < 1 -- the one definition that the refinement, the
    warning and the stress test compare with -NEGATIVITY_TOL."""
    p_min = float(np.nanmin(raw.column("p_min"))) if raw.diag.shape[0] else 0.0
    p_max = float(np.nanmax(np.abs(raw.P_final))) if raw.P_final is not None else 1.0
    return min(0.0, p_min) / min(1.0, p_max) if p_max > 0 else 0.0


def thinnest_layer(raw, alpha):
    """Smallest width of the absorbing layer beyond |s| = 1 over the relevant part of a run.

    The layer decays like exp(mu (s - 1)), width 1/|mu| = (sqrt(g^2 + 4D) + |g|)/2
    with D = alpha Gamma; once a run arrests, its layer collapses and no longer
    matters, so widths below ``_ELL_FLOOR`` are ignored.
    """
    Gam = raw.column("Gamma")
    g = raw.column("gdot")
    ell = 0.5 * (np.sqrt(g * g + 4.0 * alpha * np.maximum(Gam, 0.0)) + np.abs(g))
    ell = ell[np.isfinite(ell) & (ell > _ELL_FLOOR)]
    return float(ell.min()) if ell.size else math.inf


def solve(make_grid, make_P0, alpha, stages, outputs, *, mesh_opts, refine=True,
          keep_negative=False, budget=None, layer_width=None, mesh_scale=1.0, on_layer=None,
          **kernel_opts):
    """Run the kernel, refining the mesh until the run is resolved.

    ``make_grid(mesh)`` builds the mesh from mesh options, ``make_P0(grid)`` the
    initial cell averages on it.  The absorbing layer's width is only known after
    a run (it follows Gamma(t)), so a run whose layer got thinner than
    :func:`layer_cells` (``mesh_scale``: the mesh's scale, coarsening included) cells of
    width h_min is repeated on a mesh with a smaller h_min (at most a few times; not when
    the user fixed h_min or ``refine`` is off).  A run that went negative (central faces
    on a coarse interior under a fast front) is repeated with every width halved, at
    most twice, then fails naming the cause unless ``keep_negative`` (the
    error-estimate companion, whose own positivity nobody sees); only programs with a
    stress-controlled stage (central faces) are refined so, since imposed rates have
    their own positivity machinery.

    Every attempt is charged to ``budget`` (:class:`Budget`): a refinement whose
    mesh exceeds ``max_cells``, or whose cost predicted from the attempt before it
    (kernel time x cells ratio) exceeds what is left of ``max_wall``, raises a
    :class:`BudgetError` naming the refinement and its cause before it starts.
    Returns the RawSolution with ``refinements``, ``ell_min``, ``layer_width`` and
    ``discarded_time`` (the kernel time of every discarded attempt, the probes of
    :func:`integrate` included) filled in.  ``layer_width``: the layer an earlier solve
    of the same program refined its h_min for (a property of the solution, not of the
    mesh): the first attempt starts from the h_min of this mesh's cells per layer, not
    fixing it.  ``on_layer(width)``, if given, is called each time h_min is refined for
    a layer, before the rerun (comparison runs on another thread start from it).
    """
    budget = Budget() if budget is None else budget
    cells_per_layer = layer_cells(mesh_scale)
    mesh = dict(mesh_opts)
    width = None  # the layer width h_min is set for (returned as it is, not from h_min)
    if layer_width is not None and "h_min" not in mesh:
        width = layer_width
        mesh["h_min"] = width / cells_per_layer
    # only stress-controlled stages keep central faces everywhere; imposed rates
    # have their own positivity guard (limited faces and step rejection)
    central_faces = any(s.mode == "stress" for s in stages)
    layer_refinements = 0
    negative_refinements = 0
    discarded = 0.0
    grid = make_grid(mesh)
    while True:
        raw = integrate(make_P0(grid), grid, alpha, stages, outputs, budget=budget,
                        **kernel_opts)
        discarded += raw.discarded_time
        ell = thinnest_layer(raw, alpha)
        h_min = float(grid.h.min())
        layer_ok = (not refine or "h_min" in mesh_opts or h_min <= ell / cells_per_layer
                    or layer_refinements >= _MAX_LAYER_REFINEMENTS)
        if not layer_ok:
            width = ell / 1.5
            mesh["h_min"] = width / cells_per_layer
            layer_refinements += 1
            if on_layer is not None:
                on_layer(width)
            grid = _next_grid(make_grid, mesh, raw, budget,
                              f"the absorbing layer beyond sigma_c got {ell:.3g} thin (sigma_c "
                              f"units; Gamma collapsed toward arrest) and needs cells of "
                              f"h_min = {mesh['h_min']:.3g}")
            discarded += raw.kernel_time
            continue
        neg = negativity(raw)
        if neg < -NEGATIVITY_TOL and refine and central_faces:
            # Central (stress-conserving) faces oscillate under a fast front on a
            # coarse interior.  Halving every width removes it (measured: alpha 0.05,
            # s_d 0.02, dsigma 1.5: -7.9e-3 -> 0, faster).
            if negative_refinements < _MAX_NEGATIVE_REFINEMENTS:
                mesh["refine"] = 0.5 * mesh.get("refine", 1.0)
                negative_refinements += 1
                grid = _next_grid(make_grid, mesh, raw, budget,
                                  f"the density went negative (min P / max P = {neg:.2e}: "
                                  "central faces under a fast front) and every width is halved")
                discarded += raw.kernel_time
                continue
            if not keep_negative:
                raise RuntimeError(
                    f"negative density (min P / max P = {neg:.2e}) after "
                    f"{negative_refinements} mesh refinements: a front is under-resolved; "
                    "pass a smaller mesh_scale (or h_in / h_out)")
        raw.ell_min = ell
        raw.refinements = layer_refinements + negative_refinements
        raw.discarded_time = discarded
        raw.mesh = dict(mesh)
        raw.layer_width = width
        return raw


def _next_grid(make_grid, mesh, raw, budget, why):
    """The mesh of a refinement, refused (BudgetError) if it exceeds ``max_cells`` or
    its predicted cost what is left of ``max_wall``."""
    try:
        grid = make_grid(mesh)
    except BudgetError as exc:
        raise BudgetError(f"refinement after {raw.grid.n_cells} cells: {why}; "
                          + str(exc).split(": ", 1)[1], exc.budget) from None
    predicted = raw.kernel_time * grid.n_cells / raw.grid.n_cells
    if predicted > budget.remaining:
        raise BudgetError(
            f"refinement to {grid.n_cells} cells: {why}; predicted {predicted:.3g} s from the "
            f"attempt on {raw.grid.n_cells} cells ({raw.kernel_time:.3g} s), but "
            f"{max(budget.remaining, 0.0):.3g} s are left of max_wall = {budget.max_wall:g} s: "
            "raise max_wall, or make the run cheaper (a looser tol / rtol)", "max_wall")
    return grid
