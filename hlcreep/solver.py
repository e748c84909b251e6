"""Thin Python driver around the compiled finite-volume Rosenbrock23 kernel.

Chooses the mesh and domain from the tolerance and the parameters, scales user
units to the kernel's (sigma_c = G0 = tau = 1), runs :func:`hlcreep.kernels.fv.integrate`
and returns the raw time series.  Protocol functions in :mod:`hlcreep.protocols`
turn that into an xarray Dataset.
"""

import math
import time as _time
from dataclasses import dataclass, field

import numpy as np

from .grid import Grid
from .kernels import fv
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
SOLVER_VERSION = "fv-ros23-2"  # 2: limited start-up faces, Gamma atol, positivity guard

_STATUS_TEXT = {
    fv.STATUS_OK: "t_end",
    fv.STATUS_STEADY: "steady",
    fv.STATUS_ARRESTED: "arrested",
}


@dataclass
class RawSolution:
    """Time series from one kernel run (dimensionless units)."""

    t: np.ndarray
    diag: np.ndarray  # (n_out, fv.N_DIAG)
    snaps: np.ndarray  # (n_snap, n_cells)
    snap_times: np.ndarray
    grid: Grid
    stop_reason: str
    t_stop: float
    n_steps: int
    n_rejected: int
    err_est: float  # max local error estimate, relative to the tolerance (<= 1)
    err_sum: float  # sum of local error estimates, relative to the tolerance
    wall_time: float
    rtol: float
    atol: float
    P_final: np.ndarray = field(repr=False, default=None)


def check_rtol(rtol):
    if rtol is None:
        return DEFAULT_RTOL
    r = check_finite("rtol", rtol, positive=True)
    if not 1e-12 <= r <= 0.1:
        raise ValueError(f"rtol must be in [1e-12, 0.1], got {rtol!r}")
    return r


LIMITERS = {"none": fv.LIMITER_NONE, "vanleer": fv.LIMITER_VANLEER, "koren": fv.LIMITER_KOREN,
            "minmod": fv.LIMITER_MINMOD}


def limiter_code(limiter):
    """Kernel code of an advective-face limiter name (see :func:`hlcreep.kernels.fv.limited_weights`)."""
    if limiter is None:
        return fv.LIMITER_NONE
    try:
        return LIMITERS[str(limiter).lower()]
    except KeyError:
        raise ValueError(f"limiter must be one of {sorted(LIMITERS)}, got {limiter!r}") from None


def decay_length(g, D):
    """Length 1/|mu| of the steady tail P ~ exp(mu (s - 1)) beyond sigma_c,
    mu = (g - sqrt(g^2 + 4 D)) / (2 D) (DESIGN §2, Domain)."""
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
      (DESIGN §2: P ~ exp(mu (s - 1))) for the fastest rate ``g_max`` and largest
      diffusion ``D_max`` expected, and the initial distribution; beyond it the
      cells grow to ``h_far``;
    * L holds 40 decay lengths and the initial distribution (|center| + 12 s_d).

    ``scale`` overrides the mesh scale; ``coarsen`` then multiplies every width
    (h_in, h_out, and h_min unless given) and ratio - 1, after the caps that
    resolve the initial Gaussian and the tail: the error-estimate companion uses
    it, since a coarser *scale* alone leaves the capped widths unchanged and
    hides their error from the difference of the two runs.  ``refine`` multiplies
    the same way (creep runs that went negative are repeated with refine = 1/2).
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


def integrate(P0, grid, alpha, *, creep, g_imposed=0.0, reinject=True, t_end, times,
              snapshot_times=(), rtol=DEFAULT_RTOL, atol=None, h0=0.0, max_steps=1_000_000,
              steady_g=0.0, steady_tol=1.0e-2, steady_slope=1.0e-4, steady_hold=3.0, gamma_floor=1.0e-12,
              wall_tol=1.0e-10, upwind_pe=0.0, d_extra=0.0, fixed_dt=0.0, theta=None,
              limiter="none", gamma_atol=0.0, pos_tol=0.0):
    """Run the kernel on dimensionless inputs; raise RuntimeError on a failed run.

    ``theta`` overrides the yield indicator of the grid and ``d_extra`` adds a
    constant diffusion (both only for tests: theta = 0, g = 0 and d_extra > 0 is
    the pure diffusion equation); ``fixed_dt`` > 0 takes constant steps.

    Imposed rate only (ignored in creep): ``limiter`` ("none", "vanleer", "koren",
    "minmod") limits the advective faces whose central value could make P negative
    (:func:`hlcreep.kernels.fv.limited_weights`); ``gamma_atol`` is an absolute
    tolerance of Gamma in the step control (0: relative only); ``pos_tol`` > 0 rejects
    steps that take P below -pos_tol min(1, max P) (an error names the cause if that
    drives the step to the floor).
    """
    times = np.asarray(times, dtype=np.float64)
    snapshot_times = np.asarray(sorted(snapshot_times), dtype=np.float64)
    all_t = np.union1d(times, snapshot_times) if snapshot_times.size else np.unique(times)
    all_t = all_t[(all_t >= 0) & (all_t <= t_end)]
    snap_idx = np.full(all_t.size, -1, dtype=np.int64)
    for k, ts in enumerate(snapshot_times):
        snap_idx[np.searchsorted(all_t, ts)] = k
    diag = np.full((all_t.size, fv.N_DIAG), np.nan)
    snaps = np.full((snapshot_times.size, grid.n_cells), np.nan)
    stats = np.zeros(8)
    P = np.array(P0, dtype=np.float64, copy=True)
    if atol is None:
        atol = ATOL_FACTOR * rtol
    t0 = _time.perf_counter()
    status = fv.integrate(
        P, grid.x, grid.h, grid.theta if theta is None else np.asarray(theta, dtype=np.float64),
        float(alpha), int(creep), float(g_imposed), int(reinject),
        float(t_end), all_t, snap_idx, snaps, float(rtol), float(atol), float(h0), int(max_steps),
        float(steady_g), float(steady_tol), float(steady_slope), float(steady_hold), float(gamma_floor), float(wall_tol),
        float(upwind_pe), float(d_extra), float(fixed_dt), diag, stats, limiter_code(limiter),
        float(gamma_atol), float(pos_tol))
    wall = _time.perf_counter() - t0
    t_reached = float(stats[2])
    if status not in _STATUS_TEXT:
        reasons = {
            fv.STATUS_WALL: (f"mass reached the domain wall at t = {t_reached:.4g}: the domain "
                             f"is too small, increase L (now L = {grid.L:g} sigma_c)"),
            fv.STATUS_MAX_STEPS: (f"step limit max_steps = {max_steps} reached at t = {t_reached:.4g}"),
            fv.STATUS_STEP_UNDERFLOW: (f"time step underflow at t = {t_reached:.4g}: the problem "
                                       "is too stiff or the tolerance too tight for this mesh"),
            fv.STATUS_NONFINITE: f"the solution became non-finite at t = {t_reached:.4g}",
            fv.STATUS_NEGATIVE: (f"negative density at t = {t_reached:.4g}: steps went below "
                                 f"-{pos_tol:g} max P down to the step-size floor (time step "
                                 "underflow); the mesh under-resolves a front, refine h_in/h_min"),
        }
        raise RuntimeError(reasons.get(status, f"kernel failed with status {status}"))
    n_written = int(stats[6])
    keep = slice(0, n_written)
    written_t = all_t[keep]
    # only the requested output times go into the time series
    is_out = np.isin(written_t, times) if snapshot_times.size else slice(None)
    snap_written = snap_idx[keep]
    snap_written = snap_written[snap_written >= 0]
    return RawSolution(
        t=written_t[is_out], diag=diag[keep][is_out], snaps=snaps[snap_written],
        snap_times=snapshot_times[snap_written], grid=grid, stop_reason=_STATUS_TEXT[status],
        t_stop=t_reached, n_steps=int(stats[0]), n_rejected=int(stats[1]), err_est=float(stats[4]),
        err_sum=float(stats[3]), wall_time=wall, rtol=float(rtol), atol=float(atol), P_final=P)
