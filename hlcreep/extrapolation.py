"""Richardson-extrapolated runs: the scheme of tight tolerances.

Both errors of a run are smooth in their parameters.  The mesh error is second
order in the mesh scale with a smooth next term: over the tolerance benchmark's
creep points at rtol 1e-8, halving every width and ``ratio - 1`` divides the error
of gdot(t) by 3.8-4.1, and the extrapolation of two such meshes is 5-40x closer to
a converged reference than the finer of them (case a at mesh scale 0.1: 4.7e-5
raw, 1.2e-6 extrapolated).  The time error follows the step tolerance as
rtol^(2/3) (:data:`TIME_ORDER`), and it does not depend on the mesh: its estimate
from two step tolerances agreed to 3 digits between mesh scales 0.1 and 0.4
(cases a, b, e, d, point h), and removing it left 1/5-1/80 of it (measured on one
mesh against rtol 1e-10).  So at tol < ``EXTRAPOLATE_BELOW`` a run solves its
program on three meshes of one family (scale s, 2s, 4s: ``LEVEL_RATIO``) at one
step tolerance r, and twice more on the coarsest at ``TIME_FACTOR`` r and
``TIME_FACTOR``^2 r.  Per output, with y_1, y_2, y_4 the three meshes and y_4',
y_4'' the looser step tolerances (D = 10^(2/3) - 1 = 3.64):

    e_t  = (y_4' - y_4) / D,   e_t' = (y_4'' - y_4') / D    time errors at r, 10 r
    X_1  = y_1 + (y_1 - y_2) / 3,  X_2 = y_2 + (y_2 - y_4) / 3   mesh-extrapolated
    X    = X_1 - e_t                                         the result
    e_mesh = (X_2 - X_1) / 7                                 mesh error, if third order
    e_time = ((y_4' - e_t') - (y_4 - e_t)) / 9               what is left of the time
                                                             error, if ~ rtol
    e_mesh + e_time                                          the estimated error

(measured: |X_2 - X_1| / 7 was 0.6-1.3x the true mesh error at mesh scale 0.2,
and the residual estimate 0.5-1.6x the residual time error).  Without y_4'' (a run
at 100 r that failed its own checks) the time error is not removed and e_t is its
estimate.  That is the scheme of Rosenbrock23 (:data:`ROS23`), which programs with a
stage of imposed rate keep.  Programs of imposed stress step by Rodas4
(:data:`RODAS4`, :func:`scheme_for`), whose time error is ~ rtol itself: they make
the first four runs with D = 10 - 1 = 9, keep the time error and take e_t as its
estimate, at a step tolerance that puts it well inside tol.  The coarser meshes of a creep
run (one constant-stress stage; other programs keep the mesh policy's) are
the finest mesh's cells merged two, four and eight at a time
(:meth:`hlcreep.grid.Grid.coarsened`; the mesh policy's own coarser meshes do not nest,
and their X_1 kept an irregular third-order error): the expansion of the mesh error
then has the same coefficients on every level, X_1 is fourth order, and a fourth mesh
y_8 (scale 8 s, at r) removes that term too:

    R_1 = X_1 + (X_1 - X_2) / 15,  R_2 = X_2 + (X_2 - X_3) / 15,  X_3 = y_4 + (y_4 - y_8) / 3
    X   = R_1                                                    the result
    e_mesh = (R_2 - R_1) / 31                                    mesh error, if fifth order

(measured: R_1 fell 30-62x per halving of the scale, and |R_2 - R_1| / 31 was
1.0-2.3x its true error: :data:`ROMBERG_ORDER`).  Both shares are estimates of the
error with its sign, so their sum is the estimate.  The result carries a comparison
series ``X - COMPANION_DIVISOR e`` in the place of the companion run (``<v>_companion``,
``<name>_steps_companion``), so every estimate downstream, |X - X_companion| / COMPANION_DIVISOR, is
|e_mesh + e_time|, and the comparison has the shape of the error, which the
position of an extremum needs (:mod:`hlcreep.error_estimate`).  The series' own
estimates (``<v>_err_est``, tol's control) take |e_mesh| + |e_time|, which cannot
cancel.  A creep run's step-located observables (tau_m, tau_f, ...) and a start-up's
sigma_o and gamma_o are combined the same way from the runs' values (X_1, not R_1: a
step-located value carries its locator's error, which (R_2 - R_1) / 31 divides away),
with |e_mesh| + |e_time| too; the coarser runs look for the finest run's extrema.  tol's
control splits the two shares (:func:`hlcreep.accuracy.refine` with the scheme's
``refine_order``).  Where the coarser meshes have no value (a row they did not reach,
an extremum they do not have), the finest mesh's value is kept with its second-order
estimate (y_2 - y_1) / 3; where only y_8 has none, X_1 with (X_2 - X_1) / 15.  The
snapshots P(s) are the finest mesh's.
"""

from dataclasses import dataclass, replace

import numpy as np

#: tol below which a run is extrapolated (above it, one run and its companion: the
#: coarsest runs leave the asymptotic range; near sigma_y^S at tol 1e-2, case c, the
#: extrapolated gdot(t) was 0.37 off with an estimate of 1.8e-3, measured)
EXTRAPOLATE_BELOW = 3.0e-4
#: widths and ratio - 1 grow by this factor from one mesh to the next
LEVEL_RATIO = 2.0
#: the time estimate's step tolerance, per rtol
TIME_FACTOR = 10.0
#: the global time error ~ rtol^TIME_ORDER: the step controller holds the local error
#: of the second-order step (~ dt^3) at rtol, so dt ~ rtol^(1/3) and the error ~ dt^2.
#: Measured on one mesh against rtol 1e-10, rtol 3e-6 to 3e-9: the error of gdot(t),
#: gamma(t), tau_m, tau_f and sigma_o falls by 4.4-4.9 per decade (10^(2/3) = 4.6), the
#: steps grow by 2.1-2.2 (benchmark cases a, b, d and point h)
TIME_ORDER = 2.0 / 3.0
#: first guess of the mesh scale: the extrapolated error ~ MESH_CONSTANT scale^3 (with
#: the control's margin, benchmark case a and points e-h meet tol 1e-5 at the first
#: mesh, scale 0.105; the long creep regime of case b needs 0.05).  Start-ups: the mesh
#: share of their estimate is small (case d at tol 1e-5: 1/40 of it), so their meshes
#: are 1.6x coarser; 2.5x coarser let true / estimated reach 3.7 (point j, tol 1e-4)
MESH_CONSTANT = 8.6e-3
RATE_MESH_CONSTANT = 2.1e-3
#: what is left of the time error once e_t is removed ~ rtol^RESIDUAL_ORDER: measured
#: (same points) 5-19x per decade of rtol
RESIDUAL_ORDER = 1.0
#: first guess of the step tolerance: the residual time error ~ TIME_CONSTANT rtol, with
#: the control's margin brought to SHARES[0] tol.  Measured at mesh scale 0.1, rtol 1e-6:
#: 0.9 (case a), 2.7 (point e) and 7.3 (case b's long creep regime) on gdot(t); 1.5 left
#: point h's tau_m (a shallow minimum) just above tol 1e-5 and cost it a refinement.
#: Start-ups: 0.4-0.6 on sigma(t) (case d, point j), but gamma_o, the position of a
#: flat maximum, carries the dense output's time error (1.3 tol off at 0.4)
TIME_CONSTANT = 2.0
RATE_TIME_CONSTANT = 1.5
#: fractions of tol a refinement brings the time and the mesh error to
SHARES = (0.4, 0.5)
#: kernel time of an extrapolated attempt per cell-step of a run and its companion on
#: its finest mesh: the five runs cost 1 + 1/2 + 1/4 + 1/4 10^(-1/3) + 1/4 100^(-1/3) =
#: 1.9 runs, the companion (10 x rtol, a mesh coarser by sqrt 10) 0.15.  Rodas4's five
#: runs cost 1 + 1/2 + 1/4 + 1/4 10^(-1/4) + 1/8 = 2.0 of its runs, and one of them about what
#: a Rosenbrock23 run costs at the same rtol (2.3x the cost per step, 0.36-0.5x the
#: steps: case c on 1,206-3,590 cells), so the one constant serves both
COST_PER_SINGLE_ATTEMPT = 1.9 / 1.15
#: divisors of the estimates: 2^3 - 1 (third-order extrapolated error over a mesh ratio
#: of 2), TIME_FACTOR^TIME_ORDER - 1 (the time error), TIME_FACTOR^RESIDUAL_ORDER - 1
#: (what is left of it)
MESH_DIVISOR = LEVEL_RATIO ** 3 - 1.0
TIME_DIVISOR = TIME_FACTOR ** TIME_ORDER - 1.0
RESIDUAL_DIVISOR = TIME_FACTOR ** RESIDUAL_ORDER - 1.0
#: the runs of an extrapolated result: (mesh coarsening, rtol factor)
RUNS = ((1.0, 1.0), (LEVEL_RATIO, 1.0), (LEVEL_RATIO ** 2, 1.0),
        (LEVEL_RATIO ** 2, TIME_FACTOR), (LEVEL_RATIO ** 2, TIME_FACTOR ** 2))
#: the fourth mesh of a Romberg result (nested meshes): y_8, scale 8 s at rtol
ROMBERG_RUN = (LEVEL_RATIO ** 3, 1.0)
#: every run an extrapolated result may have, in the order :func:`extrapolate` takes them
ALL_RUNS = RUNS + (ROMBERG_RUN,)
_P = LEVEL_RATIO ** 2 - 1.0  # 3: the second-order extrapolation's divisor
_Q = LEVEL_RATIO ** 4 - 1.0  # 15: the fourth-order one's (nested meshes)


@dataclass(frozen=True)
class ExtrapolationScheme:
    """How an extrapolated run is made and combined: the kernel ``method``
    (:data:`hlcreep.solver.METHODS`), the ``runs`` (:data:`RUNS` or the first four of
    them), the order of the time error in rtol and its divisor ``TIME_FACTOR^order - 1``,
    the order of what is left once it is removed (NaN: it is not removed), the first
    guess's ``time_constant`` (time error ~ constant x rtol, or what is left of it);
    whether the coarser meshes are the finest mesh's cells merged (``nested``), the order
    of the extrapolated mesh error in the mesh scale (``mesh_order``) and the first
    guess's ``mesh_constant`` (that error ~ constant x scale^mesh_order, with the
    control's margins), at most ``max_scale``; the ``hardness_exponent`` of the mesh of a
    point refined from a single run (:func:`hlcreep.accuracy.switch_tol`), and the order a
    refinement takes the mesh error to fall with (``refine_order``:
    :func:`hlcreep.accuracy.refine`)."""

    method: str
    runs: tuple
    time_order: float
    time_divisor: float
    residual_order: float
    time_constant: float
    nested: bool = False
    mesh_order: float = 3.0
    mesh_constant: float = MESH_CONSTANT
    hardness_exponent: float = 1.0
    max_scale: float = 3.0
    refine_order: float = 3.0

    @property
    def corrects_time(self):
        """Whether the run at 100 x rtol removes the time error (else e_t is the estimate)."""
        return RUNS[4] in self.runs

    @property
    def romberg(self):
        """Whether the result is the Romberg R_1 of four nested meshes (else X_1)."""
        return ROMBERG_RUN in self.runs

    @property
    def mesh_divisor(self):
        """The divisor of X's mesh estimate (X_2 - X_1) / divisor: 2^4 - 1 on nested meshes
        (fourth order), 2^3 - 1 otherwise."""
        return _Q if self.nested else MESH_DIVISOR


#: Rosenbrock23 (second order): its time error is removed and what is left estimated
ROS23 = ExtrapolationScheme("ros23", RUNS, TIME_ORDER, TIME_DIVISOR, RESIDUAL_ORDER,
                            TIME_CONSTANT)
#: Rodas4's global time error is first order in rtol, ~ rtol itself.  Measured on the
#: creep of benchmark case c on one mesh (1,206 cells) against rtol 1e-10: the error of
#: gdot(t) is 0.80, 0.75, 0.80, 0.72, 0.77 x rtol at rtol 1e-4 .. 1e-8 (10.7, 9.4, 11.1,
#: 9.4 per decade), that of gamma(t) 0.36-1.1 x rtol, in 144-1,461 steps (Rosenbrock23:
#: 286-5,567 steps for 6.3e-3 - 2.3e-5).  So its time error is estimated from the run at
#: 10 x rtol alone, e_t = (y_4' - y_4) / 9, and kept (the run at 100 x rtol is not made).
#: The first guess's constant: at tol 1e-5 (rtol 2e-6) the time share of the control
#: error, its margin included, was 0.06-0.47 rtol at cases a, b and points e-h and 2.6
#: rtol near sigma_y^S (case c, whose mesh needs refining anyway); 0.5 puts the first at
#: 0.03-0.2 tol, within the share of SHARES[0] = 0.4 tol beside the mesh's
RODAS4_TIME_ORDER = 1.0
RODAS4_TIME_CONSTANT = 0.5
#: the extrapolated mesh error on nested meshes is fourth order: the second-order
#: error's expansion has the same coefficients on every level, and its third-order term
#: vanishes.  Measured on the creep of cases a, b, c and points e-h at rtol 1e-9 against
#: the references, mesh scales 0.4 / 0.2 / 0.1: X_1 fell 15-17x from 0.4 to 0.2 at a, b,
#: e-h, and |X_2 - X_1| / 15 was 0.64-1.03 x its true error at 0.2; at case c (near
#: sigma_y^S) X_1 was 4.7e-4, 2.9e-5, 1.5e-6 at 0.2, 0.1, 0.05, where the meshes of
#: :func:`hlcreep.solver.default_grid`, whose cells do not nest (a segment's count jumps
#: by whole cells and its widths are rescaled to fill it), gave 2.5e-3, 4.0e-4, 3.8e-5
#: and fell irregularly (X_1 2.3-14x per halving).  So a fourth mesh (8 s) removes that
#: error too: R_1 = X_1 + (X_1 - X_2) / 15 fell 30-62x per halving (orders 5-6), and
#: R_2 - R_1 (R_2 the same one level coarser) estimates it.  Measured (same runs): R_1 at
#: scale 0.4 was 1.6e-8 (a), 5.4e-7 (b), 7.7e-8 (e), 1.9e-8 (h) off, against X_1's
#: 1.4e-6 - 4.7e-6, and |R_2 - R_1| / 31 (fifth order) 1.0-1.9 x that; at c, 5.4e-5 and
#: 8.7e-7 at 0.2 and 0.1 (X_1: 5.8e-4, 2.9e-5), estimated 2.3x and 1.5x high
ROMBERG_ORDER = 5.0
ROMBERG_DIVISOR = LEVEL_RATIO ** ROMBERG_ORDER - 1.0
#: a refinement takes it to fall with the sixth power of the scale, the upper end of the
#: orders measured: case c at tol 1e-5 estimated 1.8e-2 at scale 0.4 (far above R's
#: asymptotic range there), and the fifth power took it to 0.078 (4,640 cells, 2.7e-6
#: with its margins), the sixth to 0.10 (3,536 cells, 4.4e-6, 0.12 against 0.16 s); a
#: point where the order is 5 may take one attempt more
ROMBERG_REFINE_ORDER = 6.0
#: the first guess: |R_2 - R_1| / 31 with the control's margins ~ C scale^5, C 2.5e-4 at
#: the points above (case b's 5.4e-7 at 0.4 is 5.3e-5 scale^5, the others 1.6e-6 -
#: 7.5e-6), and at most NESTED_MAX_SCALE (the range measured: the coarsest mesh 8 x 0.4)
ROMBERG_MESH_CONSTANT = 2.5e-4
NESTED_MAX_SCALE = 0.4
#: a point whose single run estimated err / tol x the typical error is taken to have a
#: Romberg constant (err / tol)^2 x the typical one.  Near sigma_y^S (case c), whose single
#: run is 142 x off at tol 1e-3 and whose R_1 leaves its asymptotic range above scale
#: ~0.2, exponents 1.5 / 1.75 / 2 took 3 / 3 / 2 attempts at tol 1e-3 (0.13-0.17 /
#: 0.22-0.23 / 0.082-0.086 s) and 2 / 2 / 2 at tol 1e-2 (0.056-0.069 / 0.094-0.12 /
#: 0.091-0.095 s), measured; the default tol decides
NESTED_HARDNESS_EXPONENT = 2.0
#: the finest mesh's segments hold multiples of this many cells (four levels)
NEST_FACTOR = int(LEVEL_RATIO ** 3)
#: other programs of imposed stress (recovery, stress steps, oscillating stress) keep
#: Rodas4 on the mesh policy's meshes and X_1 of three (the scheme before the meshes
#: nested).  On nested meshes a recovery (alpha 0.3, s_d 0.28, sigma 0.62 for 20 tau,
#: then 0 for 50) was 9.2e-6 off in its decaying recoil at tol 1e-5 with R_1, estimated
#: 3.1x low (X_1 fell 8-9x per level there, not 16x), and 1.1e-5 with X_1 of three,
#: estimated 1.9x low; on the policy's meshes 3.0e-6, estimated 3.5e-6 (each against the
#: same scheme at tol / 30, measured)
RODAS4_POLICY_MESHES = ExtrapolationScheme("rodas4", RUNS[:4], RODAS4_TIME_ORDER,
                                           TIME_FACTOR ** RODAS4_TIME_ORDER - 1.0,
                                           float("nan"), RODAS4_TIME_CONSTANT)
#: creep runs: nested meshes and their Romberg result (the measurements above)
RODAS4 = replace(RODAS4_POLICY_MESHES, runs=RUNS[:4] + (ROMBERG_RUN,), nested=True,
                 mesh_order=ROMBERG_ORDER, mesh_constant=ROMBERG_MESH_CONSTANT,
                 hardness_exponent=NESTED_HARDNESS_EXPONENT, max_scale=NESTED_MAX_SCALE,
                 refine_order=ROMBERG_REFINE_ORDER)


def scheme_for(rate_stages, creep=True):
    """The :class:`ExtrapolationScheme` of an extrapolated program: Rodas4 on nested meshes
    and their Romberg result for a creep run (one constant-stress stage, ``creep``:
    :data:`RODAS4`), Rodas4 on the mesh policy's meshes for other programs of imposed
    stress only (:data:`RODAS4_POLICY_MESHES`); Rosenbrock23 on them when a stage imposes
    the rate (its limited faces have no exact Jacobian, which Rodas4's order needs:
    :mod:`hlcreep.kernels.rodas`, and their error is not smooth in the mesh:
    :attr:`hlcreep.runner._Solve.nests`)."""
    return ROS23 if rate_stages else RODAS4 if creep else RODAS4_POLICY_MESHES


#: output columns that are extrapolated (the rest are the finest mesh's: the time and
#: stage of a row, its mass (1 after the projection) and the smallest density)
COLUMNS = ("gdot", "gamma", "Gamma", "sigma", "s2", "K", "dlngdot_dlnt")


def combine(y1, y2, y4, y4t, y4tt, divisor, signed=True, sizes=False,
            time_divisor=TIME_DIVISOR, mesh_divisor=MESH_DIVISOR, y8=np.nan):
    """(X, X - divisor e, X - divisor e_time) from the values of the five runs (arrays or
    floats, NaN where a run has no value; module docstring): the result, the comparison
    value whose difference from it is ``divisor`` x its estimated error e_mesh + e_time,
    and the same for the time share alone.  ``signed`` False: |e_mesh| + |e_time| with the
    sign of e_mesh instead (a single value, where the two shares could cancel by chance
    and no shape is needed: the step-located observables).  Without y4'' the time error is
    kept and estimated by e_t; without y4 or y4', X = y1 with the estimate
    (y2 - y1) / 3; without y2 there is no estimate (NaN).  ``sizes``: also return
    |e_mesh| + |e_time|, the size of the estimated error.  ``time_divisor``,
    ``mesh_divisor``: the :class:`ExtrapolationScheme`'s (D and 7 above).  ``y8``: the
    fourth mesh's value (nested meshes): X is then R_1 = X_1 + (X_1 - X_2) / 15 and
    e_mesh = (R_2 - R_1) / 31 (:data:`ROMBERG_DIVISOR`), R_2 the same from y2, y4, y8;
    where it is NaN, X_1 with (X_2 - X_1) / ``mesh_divisor``."""
    y1, y2, y4, y4t, y4tt, y8 = (np.asarray(v, dtype=float)
                                 for v in (y1, y2, y4, y4t, y4tt, y8))
    with np.errstate(invalid="ignore"):
        e_t = (y4t - y4) / time_divisor
        residual = ((y4t - (y4tt - y4t) / time_divisor) - (y4 - e_t)) / RESIDUAL_DIVISOR
        corrected = np.isfinite(residual)
        x = y1 + (y1 - y2) / _P
        x2 = y2 + (y2 - y4) / _P
        e_mesh = (x2 - x) / mesh_divisor
        r1 = x + (x - x2) / _Q
        r2 = x2 + (x2 - (y4 + (y4 - y8) / _P)) / _Q
        romberg = np.isfinite(r2) & np.isfinite(r1)
        x = np.where(romberg, r1, x)
        e_mesh = np.where(romberg, (r2 - r1) / ROMBERG_DIVISOR, e_mesh)
        x = np.where(corrected, x - e_t, x)
        e_time = np.where(corrected, residual, e_t)
        # both shares are estimates of the error with its sign: the comparison then has the
        # shape of the error, which the position of an extremum needs (gamma_o of a
        # start-up was estimated 7x low with |e_mesh| + |e_time|)
        size = np.abs(e_mesh) + np.abs(e_time)
        e = e_mesh + e_time if signed else np.where(e_mesh < 0.0, -1.0, 1.0) * size
        full = np.isfinite(e)
        x = np.where(full, x, y1)
        e = np.where(full, e, (y2 - y1) / _P)
        size = np.where(full, size, np.abs(e))
        e_time = np.where(full, e_time, 0.0)
    if not signed:
        e_time = np.abs(e_time) * np.where(e < 0.0, -1.0, 1.0)
    out = (x, x - divisor * e, x - divisor * e_time)
    return out + (size,) if sizes else out


#: step-located values of two meshes further apart than this (relative) are taken to
#: locate different extrema (a shallow minimum whose rise is near the detection
#: threshold is found on some meshes only, and the maximum of the log-slope after it
#: moves to another feature): they are not combined
SAME_EXTREMUM_RTOL = 0.1


def _same_extremum(fine, other):
    """``other`` if it is within SAME_EXTREMUM_RTOL of the finest mesh's value, else NaN
    (without a value on the finest mesh, its own)."""
    if np.isfinite(fine) and np.isfinite(other) and \
            abs(other - fine) > SAME_EXTREMUM_RTOL * abs(fine):
        return np.nan
    return other


def _rows(raw, other):
    """The columns of ``other`` on the rows of ``raw`` (NaN where it has no such row):
    rows match by output request, as the companion's do."""
    row_of_request = np.full(other.n_requests, -1, dtype=np.int64)
    row_of_request[other.request] = np.arange(other.request.size)
    row = row_of_request[raw.request]
    out = np.full(raw.diag.shape, np.nan)
    out[row >= 0] = other.diag[row[row >= 0]]
    return out


def extrapolate(levels, divisor, extrema=None, cache="_step_extrema", scheme=ROS23):
    """(result, comparison, time comparison) RawSolutions from the runs ``levels`` (one per
    :data:`ALL_RUNS`, their outputs projected; None for a run that failed or that the scheme
    does not make; missing trailing ones are None): the result has the
    finest run's rows with the :data:`COLUMNS` combined, the comparisons those of
    :func:`combine` (no snapshots).  ``extrema``: the observables of each run (dicts, or
    None: a creep run's step-located extrema, a start-up's overshoot), combined the same
    way and cached on the three results under ``cache``, as
    :func:`hlcreep.runner._extrema_of` and ``_overshoot_of`` keep them.  ``scheme``: the
    :class:`ExtrapolationScheme` the runs were made with."""
    from .kernels import program as kp

    levels = (list(levels) + [None] * len(ALL_RUNS))[:len(ALL_RUNS)]
    fine = levels[0]
    cols = [kp.DIAG_FIELDS.index(c) for c in COLUMNS]
    d = [fine.diag] + [_rows(fine, r) if r is not None else np.full(fine.diag.shape, np.nan)
                       for r in levels[1:]]
    out = [fine.diag.copy() for _ in range(3)]
    sizes = {}
    for name, c in zip(COLUMNS, cols):
        *y, y8 = (di[:, c] for di in d)
        *values, sizes[name] = combine(*y, divisor, sizes=True,
                                       time_divisor=scheme.time_divisor,
                                       mesh_divisor=scheme.mesh_divisor, y8=y8)
        for o, v in zip(out, values):
            o[:, c] = v
    no_snaps = np.empty((0, fine.snaps.shape[1] if fine.snaps.ndim == 2 else 0))
    result = replace(fine, diag=out[0])
    # |e_mesh| + |e_time| per row and column, the size of the estimate: the comparison's
    # difference, with signs, can cancel (near sigma_y^S at the steep rise the two shares
    # did, and the estimate was 6x low)
    result.error_size = sizes
    comparison = replace(fine, diag=out[1], snaps=no_snaps, snap_t=np.empty(0))
    timed = replace(fine, diag=out[2], snaps=no_snaps, snap_t=np.empty(0))
    if extrema is not None:
        if any(e is None for e in extrema[:2]):
            ex = (extrema[0], None, None)
        else:
            nan = {k: np.nan for k in extrema[0]}
            # X_1 and its estimate, not the Romberg R_1 of the fourth mesh: a step-located
            # value carries the locator's error (its steps differ from mesh to mesh), which
            # (R_2 - R_1) / 31 divides away (tau_m of case a at tol 1e-5: 1.1e-7 off,
            # estimated 2.9e-8 with R_1; 1.9e-7 with X_1, measured)
            ex4 = [e if e is not None else nan for e in extrema[2:5]]  # the coarsest mesh's
            ex = tuple({} for _ in range(3))
            for k in extrema[0]:
                vals = [_same_extremum(extrema[0][k], e[k]) for e in (extrema[1], *ex4)]
                for dct, v in zip(ex, combine(extrema[0][k], *vals, divisor, signed=False,
                                              time_divisor=scheme.time_divisor,
                                              mesh_divisor=scheme.mesh_divisor)):
                    dct[k] = float(v)
        for r, e in zip((result, comparison, timed), ex):
            setattr(r, cache, e)
    return result, comparison, timed
