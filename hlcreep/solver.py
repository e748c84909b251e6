"""The solver: mesh policy, the kernel call and the refinement loop.

Works in the kernel's units (sigma_c = G0 = tau = 1).  A run is a mesh, an
initial state on it, a list of :class:`KernelStage` (the compiled form of a
loading program, :mod:`hlcreep.program`) and the output requests of each
stage; :func:`integrate` runs :func:`hlcreep.kernels.program.integrate_program`
once, :func:`solve` repeats it on refined meshes until the thinnest absorbing
layer is resolved and the density stays non-negative.
"""

import math
import time as _time
from collections import namedtuple
from dataclasses import dataclass, field

import numpy as np

from .grid import Grid
from .kernels import operators as ops
from .kernels import program as kp
from .model import check_finite

DEFAULT_RTOL = 1.0e-5
#: default absolute tolerance of P, per unit of rtol
ATOL_FACTOR = 1.0e-4
# The mesh is tied to the time tolerance: the scheme is second order in h on a
# *smoothly* graded mesh (ratio - 1 ~ h), so all widths and ratio - 1 scale with
# sqrt(rtol).  Values at the default tolerance (measured: tau_f within ~5e-4 of
# the Richardson-extrapolated value for alpha=0.3, s_d=0.28, dsigma=0.2).
_H_MIN_AT_DEFAULT = 2.0e-4
_H_IN_AT_DEFAULT = 0.02
_H_OUT_AT_DEFAULT = 0.05
_RATIO_M1_AT_DEFAULT = 0.2
_H_FAR = 0.5
# Solver version: bump when the numerics change so the pipeline reruns the runs.
SOLVER_VERSION = "fv-ros23-3"  # 3: loading programs (stages, elastic steps, sigma'(t))

#: relative negativity min(P)/min(1, max P) beyond which a run is refined or warns
NEGATIVITY_TOL = 1.0e-12
#: the layer outside |s| = sigma_c must be resolved by this many cells of width h_min
CELLS_PER_LAYER = 4.0
#: layers thinner than this (Gamma has collapsed: arrest) are not chased by refinement
_ELL_FLOOR = 1.0e-6
_MAX_LAYER_REFINEMENTS = 3
#: runs that went negative are repeated on meshes halved this many times at most
_MAX_NEGATIVE_REFINEMENTS = 2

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
                                             "wall_tol", "d_extra", "fixed_dt", "strain_tol"])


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
    t_final: float = 0.0
    gamma_final: float = 0.0
    refinements: int = 0
    ell_min: float = math.inf
    discarded_time: float = 0.0  # kernel time of the attempts a refinement discarded
    mass_drift: float = 0.0  # largest change of the mass in one step (projected back)
    mean_drift: float = 0.0  # same for the imposed mean stress (relative)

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


def default_grid(alpha, rtol, *, s_d=0.3, center=0.0, g_max=0.0, D_max=None, L=None,
                 h_min=None, ratio=None, h_in=None, h_out=None, h_zero=None, near=None,
                 h_far=None, scale=None, coarsen=1.0, refine=1.0):
    """Mesh and domain chosen from the tolerance and the parameters (dimensionless).

    * widths and ratio - 1 scale like sqrt(rtol / DEFAULT_RTOL) (second order in h);
    * h_in and h_out resolve the initial Gaussian (<= s_d / 6);
    * the near field outside |s| = 1 spans 12 decay lengths of the steady tail
      (P ~ exp(mu (s - 1))) for the fastest rate ``g_max`` and largest
      diffusion ``D_max`` expected, and the initial distribution; beyond it the
      cells grow to ``h_far``;
    * L holds 40 decay lengths and the initial distribution (|center| + 12 s_d).

    ``scale`` overrides the mesh scale; ``coarsen`` then multiplies every width
    (h_in, h_out, and h_min unless given) and ratio - 1, after the caps that
    resolve the initial Gaussian and the tail: the error-estimate companion uses
    it, since a coarser *scale* alone leaves the capped widths unchanged and
    hides their error from the difference of the two runs.  ``refine`` multiplies
    the same way (runs that went negative are repeated with refine = 1/2).
    """
    if scale is None:
        scale = mesh_scale(rtol)
    ell = decay_length(g_max, alpha if D_max is None else D_max)
    if L is None:
        L = max(15.0, 1.0 + 40.0 * ell, abs(center) + 12.0 * s_d + 1.0)
    if near is None:
        near = min(L - 1.0, max(2.0, 12.0 * ell, abs(center) + 8.0 * s_d - 1.0))
    h_min_given = h_min is not None  # by the user or by the layer refinement: kept
    if h_min is None:
        h_min = _H_MIN_AT_DEFAULT * scale
    if h_in is None:
        h_in = min(_H_IN_AT_DEFAULT * scale, s_d / 6.0)
    if h_out is None:
        h_out = min(_H_OUT_AT_DEFAULT * scale, max(s_d / 6.0, ell / 4.0))
    if ratio is None:
        ratio = 1.0 + min(0.3, _RATIO_M1_AT_DEFAULT * scale)
    if h_far is None:
        h_far = max(_H_FAR, h_out)
    coarsen = coarsen * refine
    if coarsen != 1.0:
        h_in, h_out = coarsen * h_in, coarsen * h_out
        if not h_min_given:
            h_min = coarsen * h_min
        ratio = 1.0 + min(0.5, (ratio - 1.0) * coarsen)
        h_far = max(h_far, h_out)
    h_min = min(h_min, h_in, h_out)
    return Grid.graded(L=L, h_min=h_min, ratio=ratio, h_in=h_in, h_out=h_out, h_zero=h_zero,
                       near=near, h_far=h_far)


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
    t_all, snap_all, lo, hi = [], [], [], []
    n_snap = 0
    snap_stage, snap_trel = [], []
    for k, o in enumerate(outputs):
        tk = np.asarray(o.times, dtype=np.float64)
        sk = np.asarray(o.snapshot, dtype=bool)
        order = np.argsort(tk, kind="stable")
        tk, sk = tk[order], sk[order]
        slots = np.full(tk.size, -1, dtype=np.int64)
        for i in np.flatnonzero(sk):
            slots[i] = n_snap
            snap_stage.append(k)
            snap_trel.append(tk[i])
            n_snap += 1
        lo.append(len(t_all))
        t_all.extend(tk.tolist())
        snap_all.extend(slots.tolist())
        hi.append(len(t_all))
    prog = KernelProgram(mode, f("offset"), f("amplitude"), f("omega"), f("phase"), f("duration"),
                         until, f("steady_target"), limiter, f("gamma_atol"), f("pos_tol"),
                         f("g_atol"), np.array(lo, dtype=np.int64), np.array(hi, dtype=np.int64))
    outs = KernelOutputs(np.array(t_all, dtype=np.float64), np.array(snap_all, dtype=np.int64))
    return prog, outs, n_snap


def integrate(P0, grid, alpha, stages, outputs, *, gamma0=0.0, t0=0.0, reinject=True,
              rtol=DEFAULT_RTOL, atol=None, h0=0.0, max_steps=1_000_000, steady_tol=1.0e-2,
              steady_slope=1.0e-4, steady_hold=3.0, gamma_floor=1.0e-12, wall_tol=1.0e-10,
              d_extra=0.0, fixed_dt=0.0, theta=None, is_output=None, strain_tol=1.0e-4):
    """Run the kernel once on dimensionless inputs; raise RuntimeError on a failed run.

    ``stages``: list of :class:`KernelStage`; ``outputs``: one :class:`StageOutputs`
    per stage; ``is_output`` (optional, one bool array per stage): which output
    times are time-series outputs (the others are snapshot-only).
    ``strain_tol``: the arrest event's bound on the strain still to come of a
    converging power-law tail (0: Gamma floor only; see kernels.program).
    ``theta`` overrides the yield indicator of the grid and ``d_extra`` adds a
    constant diffusion (both only for tests: theta = 0, g = 0 and d_extra > 0 is
    the pure diffusion equation); ``fixed_dt`` > 0 takes constant steps.
    """
    prog, outs, n_snap = compile_program(stages, outputs)
    n_out = outs.t.size
    diag = np.full((n_out, kp.N_DIAG), np.nan)
    snaps = np.full((n_snap, grid.n_cells), np.nan)
    run_stats = np.zeros(1, dtype=kp.RUN_STATS)
    run_stats[0]["failed_stage"] = -1
    stage_stats = np.zeros(len(stages), dtype=kp.STAGE_STATS)
    P = np.array(P0, dtype=np.float64, copy=True)
    if atol is None:
        atol = ATOL_FACTOR * rtol
    th = grid.theta if theta is None else np.asarray(theta, dtype=np.float64)
    opts = KernelOptions(float(rtol), float(atol), float(h0), int(max_steps), float(steady_tol),
                         float(steady_slope), float(steady_hold), float(gamma_floor),
                         float(wall_tol), float(d_extra), float(fixed_dt), float(strain_tol))
    t_start = _time.perf_counter()
    status = kp.run(P, float(gamma0), float(t0), grid.x, grid.h, th, grid.faces,
                    int(bool(reinject)), float(alpha), prog, outs, opts, diag, snaps, run_stats,
                    stage_stats)
    kernel_time = _time.perf_counter() - t_start
    rs = run_stats[0]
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
        kernel_time=kernel_time, rtol=float(rtol), atol=float(atol), P_final=P,
        t_final=float(rs["t_reached"]), gamma_final=float(rs["gamma_final"]),
        mass_drift=float(rs["mass_drift"]), mean_drift=float(rs["mean_drift"]))


def _failure_text(status, rs, grid, max_steps, stage_stats):
    t = float(rs["t_reached"])
    k = int(rs["failed_stage"])
    where = f" in stage {k}" if len(stage_stats) > 1 and k >= 0 else ""
    reasons = {
        kp.STATUS_WALL: (f"mass reached the domain wall at t = {t:.4g}{where}: the domain "
                         f"is too small, increase L (now L = {grid.L:g} sigma_c)"),
        kp.STATUS_MAX_STEPS: f"step limit max_steps = {max_steps} reached at t = {t:.4g}{where}",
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
    }
    return reasons.get(status, f"kernel failed with status {status}")


#: the invariants at the end of a run must hold to this (relative)
INVARIANT_TOL = 1.0e-9
#: a single step may move an invariant by this much before its projection: round-off
#: times dt reaches ~3e-8 at dt = 1e8 (measured); more means a leak, not round-off
STEP_DRIFT_TOL = 1.0e-6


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
          keep_negative=False, **kernel_opts):
    """Run the kernel, refining the mesh until the run is resolved.

    ``make_grid(mesh)`` builds the mesh from mesh options, ``make_P0(grid)`` the
    initial cell averages on it.  The absorbing layer's width is only known after
    a run (it follows Gamma(t)), so a run whose layer got thinner than
    ``CELLS_PER_LAYER`` cells of width h_min is repeated on a mesh with a smaller
    h_min (at most a few times; not when the user fixed h_min or ``refine`` is
    off).  A run that went negative (central faces on a coarse interior under a
    fast front) is repeated with every width halved, at most twice, then fails
    naming the cause unless ``keep_negative`` (the error-estimate companion,
    whose own positivity nobody sees); only programs with a stress-controlled
    stage (central faces) are refined so, since imposed rates have
    their own positivity machinery.
    Returns the RawSolution with ``refinements``, ``ell_min`` and
    ``discarded_time`` filled in.
    """
    mesh = dict(mesh_opts)
    # only stress-controlled stages keep central faces everywhere; imposed rates
    # have their own positivity guard (limited faces and step rejection)
    central_faces = any(s.mode == "stress" for s in stages)
    layer_refinements = 0
    negative_refinements = 0
    discarded = 0.0
    while True:
        grid = make_grid(mesh)
        raw = integrate(make_P0(grid), grid, alpha, stages, outputs, **kernel_opts)
        ell = thinnest_layer(raw, alpha)
        h_min = float(grid.h.min())
        layer_ok = (not refine or "h_min" in mesh_opts or h_min <= ell / CELLS_PER_LAYER
                    or layer_refinements >= _MAX_LAYER_REFINEMENTS)
        if not layer_ok:
            mesh["h_min"] = ell / (1.5 * CELLS_PER_LAYER)
            layer_refinements += 1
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
        return raw
