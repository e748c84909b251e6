"""The time loop over a loading program (numba): stages, forcing, events, outputs.

A program is a sequence of stages.  Each stage has a control mode and a
forcing evaluated in the stage's own time t' = t - t_start:

    value(t') = offset + amplitude sin(omega t' + phase),

the imposed stress sigma(t') under stress control (MODE_STRESS) or the
imposed rate under rate control (MODE_RATE).  Under stress control the rate
follows from the stress balance (first moment of paper Eq. 1; G0 = tau = 1)

    gdot = sigma'(t) + int_{|s|>1} s P ds,

and a stress that differs from the current mean at the start of a stage is an
instantaneous elastic step: P shifts rigidly by the difference and the strain
jumps by it (:func:`hlcreep.kernels.remap.elastic_step`).  After every step
the state is projected back onto the invariants, unit mass and (stress
control) the imposed mean, which the round-off of the flux sums would
otherwise let drift in long runs with huge steps; within an
oscillating-stress stage this also makes the elastic part of the rate exact.

A stage ends after its duration or at an event it asks for (``until``): steady
flow of its response, or arrest.  The loop writes the requested outputs by
dense output, stage by stage; outputs of a stage that ended early by an event
are skipped.
"""

import numpy as np
from numba import literally, njit, typeof, types

from .fpenv import ACTIVE as FTZ_ACTIVE
from .fpenv import FTZ_DAZ, get_fpmode, set_fpmode
from .linalg import dot
from .operators import (
    FM,
    LIMITER_NONE,
    N_W,
    W_CADV,
    W_CDIFF,
    W_G,
    W_GAMMA,
    W_K,
    W_MASS,
    W_MEAN,
    W_S2,
)
from .operators import make_geometry
from .remap import elastic_step, subcell_shift
from .rodas import CT as RODAS_CT
from .rodas import ORDER as RODAS_ORDER
from .rodas import make_rodas_work, rodas_dense, rodas_strain
from .rosenbrock import (
    dense_weights,
    goes_negative,
    initial_dt,
    make_work,
    pi_factor,
    reject_factor,
)
from . import notice
from .variants import (
    ENTRY_TEXT,
    entry_kind,
    kind_of,
    loop_rhs,
    rodas4_step,
    ros23_step,
    stage_path,
)

#: time integrators (KernelOptions.method)
METHOD_ROS23 = 0
METHOD_RODAS4 = 1

MODE_STRESS = 0
MODE_RATE = 1

#: event flags of a stage (bits of ``until``)
UNTIL_STEADY = 1
UNTIL_ARREST = 2

# return status of integrate_program()
STATUS_OK = 0  # every stage finished (by its duration or its event)
STATUS_WALL = 3  # mass reached the wall cells: domain too small
STATUS_MAX_STEPS = 4
STATUS_STEP_UNDERFLOW = 5
STATUS_NONFINITE = 6
STATUS_NEGATIVE = 7  # steps kept going negative down to the step-size floor
STATUS_STEP_OUT = 8  # an elastic step moved mass out of the domain
STATUS_STEP_UNREPRESENTABLE = 9  # the mesh cannot carry the stepped mean
STATUS_NOT_COMPILED = 10  # a stage's path is not in the kind the loop was compiled for

#: state values below this are set to zero after every step where the flush-to-zero mode
#: of :mod:`hlcreep.kernels.fpenv` is not available.  The cells beyond a thin absorbing
#: layer fall through the subnormal range and stay there (round-off keeps them at
#: +-1e-320): a sub-threshold run held 260 of its 512 cells subnormal by t = 1e8 and
#: every operation on them took a microcode assist.  Measured on x86 to t = 1e8, per cell
#: and step: 590 ns with the mode off, 79 ns with this flush, 33 ns with the mode on;
#: flushing only the subnormal values themselves left 410 ns (the products of small
#: values with small coefficients are subnormal too).  Where the mode is on, nothing is
#: flushed beyond it: setting values below 1e-200 to zero changed the dynamics of a
#: run whose Gamma collapses below 1e-200 (a mesh too coarse for its layer: 23800
#: steps instead of 15442 to t = 1e8, measured), although it moves no observable.
P_TINY = 0.0 if FTZ_ACTIVE else 1.0e-200

# how a stage ended
END_DURATION = 0
END_STEADY = 1
END_ARRESTED = 2
END_FAILED = 3
END_NOT_RUN = 4

#: columns of an output row
DIAG_FIELDS = ("t", "stage", "gdot", "gamma", "Gamma", "mass", "sigma", "s2", "K", "p_min",
               "dlngdot_dlnt")
(DIAG_T, DIAG_STAGE, DIAG_GDOT, DIAG_GAMMA_STRAIN, DIAG_GAMMA, DIAG_MASS, DIAG_MEAN, DIAG_S2,
 DIAG_K, DIAG_PMIN, DIAG_DLNG) = range(len(DIAG_FIELDS))
N_DIAG = len(DIAG_FIELDS)
#: the step trace: one row at the start of every stress-controlled stage and at the end
#: of each of its accepted steps, the computed solution itself (the output rows are its
#: dense-output interpolants).  Extrema of the rate and its log-slope are located on it
#: (:mod:`hlcreep.analysis.creep_features`): the solver's steps are short where the rate
#: changes fast, where a fixed output grid is not (the slope peak of a creep run near
#: sigma_y^S is ~3 samples wide at 200 per decade: tau_f moved by 2e-2 between 50 and
#: 1000 per decade, measured).
TRACE_FIELDS = ("t", "stage", "gdot", "dlngdot_dlnt", "gamma")
(TRACE_T, TRACE_STAGE, TRACE_GDOT, TRACE_DLNG, TRACE_GAMMA) = range(len(TRACE_FIELDS))
N_TRACE = len(TRACE_FIELDS)

#: statistics of a run (one record)
RUN_STATS = np.dtype([("n_steps", np.int64), ("n_rejected", np.int64), ("t_reached", np.float64),
                      ("err_max", np.float64), ("dt_last", np.float64), ("n_out", np.int64),
                      ("gamma_final", np.float64), ("failed_stage", np.int64),
                      ("mass_drift", np.float64), ("mean_drift", np.float64),
                      ("n_trace", np.int64)])
#: statistics of each stage (one record per stage)
STAGE_STATS = np.dtype([("t_start", np.float64), ("t_end", np.float64), ("n_steps", np.int64),
                        ("n_rejected", np.int64), ("end", np.int64), ("elastic_step", np.float64),
                        ("t_steady", np.float64)])


@njit(cache=True, fastmath=FM)
def forcing(prog, k, tr):
    """(value, d value/dt', d^2 value/dt'^2) of stage k at stage time tr."""
    amp = prog.amplitude[k]
    if amp == 0.0:
        return prog.offset[k], 0.0, 0.0
    w = prog.omega[k]
    ph = w * tr + prog.phase[k]
    s = np.sin(ph)
    return prog.offset[k] + amp * s, amp * w * np.cos(ph), -amp * w * w * s


@njit(cache=True, fastmath=FM)
def explicit_rate(prog, k, tr):
    """(g_e, dg_e/dt) at stage time tr: sigma' and sigma'' under stress control,
    the imposed rate and its derivative under rate control."""
    v, d1, d2 = forcing(prog, k, tr)
    if prog.mode[k] == MODE_STRESS:
        return d1, d2
    return v, d1


@njit(cache=True, fastmath=FM)
def write_row(o, gam, pmin, g, dge, stress, alpha, d_extra, t, tr, stage, row):
    """One output row from the observables ``o`` (= W.Y) of a state Y.

    d ln g / d ln t' (stress control only; t' the stage time) is t' (c.f(Y) +
    sigma'') / g with c.f(Y) from the weight rows (see observable_weights):
    -c.Y + g (Adv^T c).Y + D (Diff^T c).Y, D = alpha Gamma.
    """
    Gam = o[W_GAMMA]
    dlng = np.nan
    if stress and g != 0.0:
        D = alpha * Gam + d_extra
        dlng = tr * (-o[W_G] + g * o[W_CADV] + D * o[W_CDIFF] + dge) / g
    row[DIAG_T] = t
    row[DIAG_STAGE] = stage
    row[DIAG_GDOT] = g
    row[DIAG_GAMMA_STRAIN] = gam
    row[DIAG_GAMMA] = Gam
    row[DIAG_MASS] = o[W_MASS]
    row[DIAG_MEAN] = o[W_MEAN]
    row[DIAG_S2] = o[W_S2]
    row[DIAG_K] = o[W_K]
    row[DIAG_PMIN] = pmin
    row[DIAG_DLNG] = dlng


@njit(cache=True, fastmath=FM)
def record_trace(trace, n_tr, t, stage, g, dlng, gam):
    """Append a row to the step trace (``TRACE_FIELDS``) unless it is full; the new count."""
    if n_tr >= trace.shape[0]:
        return n_tr
    row = trace[n_tr]
    row[TRACE_T] = t
    row[TRACE_STAGE] = stage
    row[TRACE_GDOT] = g
    row[TRACE_DLNG] = dlng
    row[TRACE_GAMMA] = gam
    return n_tr + 1


@njit(cache=True, fastmath=FM)
def apply_weights(W, v, out):
    """out[k] = W[k, :] . v for every observable row k."""
    for k in range(N_W):
        out[k] = dot(W[k], v)


@njit(cache=True, fastmath=FM)
def apply_weights3(W, v1, v2, v3, o1, o2, o3):
    """W.v1, W.v2, W.v3 row by row: each row is one vectorised pass with three
    accumulators (6x faster than accumulating all rows cell by cell)."""
    n = v1.shape[0]
    for k in range(N_W):
        a1 = 0.0
        a2 = 0.0
        a3 = 0.0
        for i in range(n):
            w = W[k, i]
            a1 += w * v1[i]
            a2 += w * v2[i]
            a3 += w * v3[i]
        o1[k] = a1
        o2[k] = a2
        o3[k] = a3


@njit(cache=True, fastmath=FM)
def steady_now(y, y_steady, rate_of_y, tr, opts):
    """The steady-flow test: y within steady_tol of its exact stationary value and
    |d ln y / d ln t'| below steady_slope."""
    if y_steady == 0.0 or y == 0.0:
        return False
    return abs(y / y_steady - 1.0) < opts.steady_tol and abs(tr * rate_of_y / y) < opts.steady_slope


@njit(cache=True, fastmath=FM)
def min_and_finite(P):
    pmin = P[0]
    ok = True
    for i in range(P.shape[0]):
        v = P[i]
        if v < pmin:
            pmin = v
        if not np.isfinite(v):
            ok = False
    return pmin, ok


@njit(cache=True, nogil=True, fastmath=FM)
def integrate_program(P, gam, t, xc, hc, theta, faces, reinject, alpha, prog, outs, opts, diag,
                      snaps, trace, run_stats, stage_stats, fpmode, kind):
    """Integrate the HL equation through every stage of ``prog`` from time t.

    P : (N,) cell averages, overwritten with the final state; gam : initial strain.
    geo : :class:`~hlcreep.kernels.operators.Geometry`; faces : the N+1 cell faces.
    prog : :class:`~hlcreep.solver.KernelProgram` (per-stage arrays).
    outs : output requests (stage, stage time, snapshot slot or -1), sorted by
        stage then time, with the index range of each stage in prog.out_lo/out_hi;
        row j of ``diag`` (``DIAG_FIELDS``) belongs to request j.
    trace : (cap, N_TRACE) rows of the step trace (``TRACE_FIELDS``), filled up to cap;
        the count is ``run_stats[0].n_trace``.
    opts : :class:`~hlcreep.solver.KernelOptions`; ``opts.method`` METHOD_RODAS4 steps the
        stages with central faces by Rodas4 (``rk``: its work arrays,
        :mod:`hlcreep.kernels.rodas`), the others by Rosenbrock23.
    run_stats, stage_stats : records of ``RUN_STATS`` / ``STAGE_STATS``.
    kind : the stage paths compiled (:mod:`hlcreep.kernels.variants`), a compile-time
        constant; a stage outside it fails the run with STATUS_NOT_COMPILED.

    Returns the status code (STATUS_*).
    """
    literally(kind)
    geo = make_geometry(xc, hc, theta, reinject, alpha)
    wk = make_work(P.shape[0])
    rk = make_rodas_work(P.shape[0] if opts.method == METHOD_RODAS4 else 1)
    set_fpmode(fpmode | FTZ_DAZ)
    n = P.shape[0]
    x, h, b, c = geo.x, geo.h, geo.b, geo.c
    W = geo.W
    # namedtuple fields are hoisted into locals: read inside a cell loop, each access
    # took a reference (atomic incref/decref per cell, measured 15x slower steps)
    F0, F2, Pn, k1, k2, tmp, tmp2 = wk.F0, wk.F2, wk.Pn, wk.k1, wk.k2, wk.tmp, wk.tmp2
    amP, amN = wk.amP, wk.amN
    oP, o1, o2, oY = wk.oP, wk.o1, wk.o2, wk.oY
    o3 = np.empty(N_W)
    ges = np.zeros(7)  # Rodas4: the explicit rate at its stage times and at the step's end
    Dv, H1, H2 = rk.D, rk.H1, rk.H2
    out_t, out_snap = outs.t, outs.snap
    n_stages = prog.mode.shape[0]
    n_steps = 0
    n_rej = 0
    err_max = 0.0
    dt = 0.0
    status = STATUS_OK
    d_extra = opts.d_extra
    for k in range(n_stages):
        stage_stats[k].end = END_NOT_RUN
    pending = 0.0  # an elastic step not yet applied to P
    mass_invariant = geo.e0[geo.i0p] != 0.0  # without re-injection (P_q) mass decays
    norm = 1 if mass_invariant else 0
    mass_drift = 0.0  # largest change of an invariant in one step, before its projection
    mean_drift = 0.0
    n_tr = 0
    for k in range(n_stages):
        stress = prog.mode[k] == MODE_STRESS
        closure = 1 if stress else 0
        lim = prog.limiter[k]
        rodas = opts.method == METHOD_RODAS4 and lim == LIMITER_NONE
        if stage_path(stress, rodas) & kind == 0:
            status = STATUS_NOT_COMPILED
            stage_stats[k].end = END_FAILED
            run_stats[0].failed_stage = k
            break
        duration = prog.duration[k]
        t_start = t
        t_stop = t_start + duration
        stage_stats[k].t_start = t_start
        stage_stats[k].elastic_step = 0.0
        stage_stats[k].t_steady = -1.0
        steps0 = n_steps
        rej0 = n_rej
        # ---- stage start: elastic step to the imposed stress.  A step is applied to P
        # only when time is about to pass: consecutive steps of zero-duration stages
        # compose exactly (a step up and straight back down is the identity).
        if stress:
            val, _, _ = forcing(prog, k, 0.0)
            dsig = val - (dot(W[W_MEAN], P) + pending)
            if abs(dsig) > 1e-14 * max(1.0, abs(val)):
                pending += dsig
                gam += dsig
                stage_stats[k].elastic_step = dsig
                if abs(pending) <= 1e-14 * max(1.0, abs(val)):
                    pending = 0.0  # steps that cancel (to round-off) are no step
        Ps = P
        if pending != 0.0:
            if duration > 0.0 or k == n_stages - 1:
                code = elastic_step(P, faces, x, h, pending, tmp, tmp2)
                pending = 0.0
            else:  # the shifted state, for this stage's outputs only
                Ps = wk.Ps
                for i in range(n):
                    Ps[i] = P[i]
                code = elastic_step(Ps, faces, x, h, pending, tmp, tmp2)
            if code != 0:
                status = STATUS_STEP_OUT if code == 1 else STATUS_STEP_UNREPRESENTABLE
                stage_stats[k].end = END_FAILED
                run_stats[0].failed_stage = k
                break
        ge, dge = explicit_rate(prog, k, 0.0)
        Gam = dot(b, Ps)
        g = (ge + dot(c, Ps)) / (dot(h, Ps) if mass_invariant else 1.0) if stress else ge
        loop_rhs(kind, Ps, g, Gam, alpha, d_extra, geo, lim, F0, amP)
        F0g = g
        if stress:
            n_tr = record_trace(trace, n_tr, t, k, g, 0.0, gam)
        if opts.fixed_dt > 0.0:
            dt = opts.fixed_dt
        elif opts.h0 > 0.0:
            dt = opts.h0
        else:
            # at least 1e-12 t: a stage starting late (a stress step at t = 300) must not
            # begin below the step-size floor 1e-14 t, which reads as an underflow
            dt = max(initial_dt(Ps, F0, h, geo.hsum, opts.rtol, opts.atol, duration),
                     min(1e-12 * t, duration))
        pmin_cur, _ = min_and_finite(Ps)
        j = prog.out_lo[k]
        j_end = prog.out_hi[k]
        # outputs at the start of the stage (after its elastic step)
        while j < j_end and out_t[j] <= 0.0:
            apply_weights(W, Ps, oY)
            write_row(oY, gam, pmin_cur, g, dge, stress, alpha, d_extra, t, 0.0, k, diag[j])
            if out_snap[j] >= 0:
                for i in range(n):  # a loop: a row assignment lowers to generic code
                    snaps[out_snap[j], i] = Ps[i]
            j += 1
        neg_step = False
        err_prev = 1.0
        t_steady = -1.0
        t_tail = 1.0  # start of the converging tail (no decision before t' = 10 tau)
        end = END_DURATION
        g_atol = prog.g_atol[k]
        gamma_atol = prog.gamma_atol[k]
        pos_tol = prog.pos_tol[k]
        until = prog.until[k]
        osc = prog.amplitude[k] != 0.0
        y_steady = prog.steady_target[k]
        while t < t_stop:
            if n_steps + n_rej >= opts.max_steps:
                status = STATUS_MAX_STEPS
                break
            if dt < 1e-14 * max(t, 1e-2):
                status = STATUS_NEGATIVE if neg_step else STATUS_STEP_UNDERFLOW
                break
            last = False
            if t + dt >= t_stop:
                dt = t_stop - t
                last = True
            tr = t - t_start
            ge_new, _ = explicit_rate(prog, k, tr + dt)
            if rodas:
                for q in range(6):
                    v_q, _ = explicit_rate(prog, k, tr + RODAS_CT[q] * dt)
                    ges[q] = v_q
                ges[6] = ge_new
                err, Gamn, gn, gamn, k1g, k2g, mass_n, mean_n, pmin_new, pmax_new, y_min = \
                    rodas4_step(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, closure, norm,
                                ges, dge, opts.rtol, opts.atol, gamma_atol, g_atol, wk, rk)
            else:
                ge_half, _ = explicit_rate(prog, k, tr + 0.5 * dt)
                err, Gamn, gn, gamn, k1g, k2g, mass_n, mean_n, pmin_new, pmax_new, y_min = \
                    ros23_step(kind, P, gam, Gam, g, F0g, dt, alpha, d_extra, geo, lim, closure,
                               norm, ge_half, ge_new, dge, opts.rtol, opts.atol, gamma_atol,
                               g_atol, wk)
            neg_step = False
            if pos_tol > 0.0 and err <= 1.0:
                if rodas:  # the step's end only (no parabola to scan)
                    neg_step = pmin_new < -pos_tol * min(1.0, max(0.0, pmax_new))
                elif stress:
                    neg_step = goes_negative(P, Pn, k1, k2, dt, pos_tol)
                else:  # the same test from the step's own pass (goes_negative)
                    neg_step = y_min < -pos_tol * min(1.0, max(0.0, pmax_new))
                if neg_step:
                    err = 4.0  # reject: shrink the step (fac ~ 0.57) and retry
            if not np.isfinite(err):
                err = 1e10  # treat as a rejected step: shrink and retry
            if opts.fixed_dt > 0.0:
                err = 0.0
            if err > 1.0:
                n_rej += 1
                dt = dt * (reject_factor(err, RODAS_ORDER) if rodas else reject_factor(err))
                continue
            # ---- accepted: dense output for the outputs in (t, t + dt]
            t_new = t_stop if last else t + dt
            # a non-finite cell makes the mass sum h.Pn non-finite (no finite density
            # overflows it): the step's own sum replaces a scan of Pn
            finite = np.isfinite(mass_n)
            # p_min of an output: the smaller of the two step-end states around it
            # (the computed solution; an O(n) sweep of the interpolant per output
            # cost as much as the rest of the output)
            pmin = min(pmin_cur, pmin_new)
            if j < j_end and t_start + out_t[j] <= t_new:
                if rodas:
                    apply_weights(W, P, oP)
                    apply_weights3(W, Dv, H1, H2, o1, o2, o3)
                else:
                    apply_weights3(W, P, k1, k2, oP, o1, o2)
            while j < j_end and t_start + out_t[j] <= t_new:
                t_out = t_start + out_t[j]
                th = (t_out - t) / dt
                if th > 1.0:
                    th = 1.0
                if rodas:
                    a0, a1, a2 = rodas_dense(th)
                    for q in range(N_W):
                        oY[q] = oP[q] + a0 * o1[q] + a1 * o2[q] + a2 * o3[q]
                    gam_out = rodas_strain(gam, gamn, rk.kg, th)
                else:
                    w1, w2 = dense_weights(th)
                    a1 = dt * w1
                    a2 = dt * w2
                    for q in range(N_W):
                        oY[q] = oP[q] + a1 * o1[q] + a2 * o2[q]
                    gam_out = gam + dt * (w1 * k1g + w2 * k2g)
                ge_out, dge_out = explicit_rate(prog, k, out_t[j])
                g_out = (ge_out + oY[W_G]) / (oY[W_MASS] if mass_invariant else 1.0) \
                    if stress else ge_out
                write_row(oY, gam_out, pmin, g_out, dge_out, stress, alpha, d_extra, t_out,
                          out_t[j], k, diag[j])
                if out_snap[j] >= 0:
                    if rodas:
                        for i in range(n):
                            snaps[out_snap[j], i] = P[i] + a0 * Dv[i] + a1 * H1[i] + a2 * H2[i]
                    else:
                        for i in range(n):
                            snaps[out_snap[j], i] = P[i] + a1 * k1[i] + a2 * k2[i]
                j += 1
            dGam = Gamn - Gam
            t = t_new
            if P_TINY > 0.0:
                for i in range(n):
                    v = Pn[i]
                    P[i] = v if abs(v) >= P_TINY else 0.0
            else:
                for i in range(n):
                    P[i] = Pn[i]
            for i in range(n):
                F0[i] = F2[i]
            if lim != LIMITER_NONE:  # the face weights at the new P, for the next Jacobian
                for i in range(n):
                    amP[i] = amN[i]
            gam = gamn
            Gam = Gamn
            g = gn
            F0g = gn
            # Projection onto the invariants (Hairer, Lubich & Wanner, Geometric
            # Numerical Integration, IV.4): mass 1 (with re-injection) and, under stress
            # control, the mean at the imposed stress.  The discrete operator conserves
            # both, but the round-off of its flux sums (~1e-16 of the fluxes) is not
            # damped by W in those directions and enters multiplied by dt: in steady flow
            # with dt ~ 1e7 it drifted the mass by 8e-9 and the mean by 2e-5 over
            # t = 1e9.  Within an oscillating-stress stage the residual is also the
            # quadrature error of sigma' (O(dt^3)), moved into the elastic strain.
            projected = False
            if mass_invariant:
                mass_drift = max(mass_drift, abs(mass_n - 1.0))
            if mass_invariant and abs(mass_n - 1.0) > 1e-13:
                scale = 1.0 / mass_n
                for i in range(n):
                    P[i] *= scale
                mean_n *= scale
                projected = True
            if stress and mass_invariant:  # without re-injection the mean is no invariant
                sig_t, _, _ = forcing(prog, k, t - t_start)
                resid = sig_t - mean_n
                if not osc:
                    mean_drift = max(mean_drift, abs(resid) / max(1.0, abs(sig_t)))
                if abs(resid) > 1e-13 * max(1.0, abs(sig_t)) and subcell_shift(P, x, h, resid, tmp):
                    gam += resid
                    projected = True
            if projected:
                Gam = dot(b, P)
                g = (ge_new + dot(c, P)) / (dot(h, P) if mass_invariant else 1.0) \
                    if stress else ge_new
                F0g = g
                loop_rhs(kind, P, g, Gam, alpha, d_extra, geo, lim, F0, amP)
            ge, dge = explicit_rate(prog, k, t - t_start)
            n_steps += 1
            tr = t - t_start
            cF = 0.0
            hP = 1.0
            if stress:  # c.F (the rate's time derivative) and h.P, read by every monitor
                cF = dot(c, F0)
                hP = dot(h, P)
            if stress and g != 0.0 and n_tr < trace.shape[0]:
                # d ln g / d ln t' at the step's end: g = (sigma' + c.P) / mass, the mass
                # constant (with re-injection), so dg/dt = (sigma'' + c.F) / mass
                dlng_end = tr * (dge + cF) / (g * (hP if mass_invariant else 1.0))
                n_tr = record_trace(trace, n_tr, t, k, g, dlng_end, gam)
            if err > err_max:
                err_max = err
            # ---- monitors and events
            pmin_cur = pmin_new
            if not finite or not np.isfinite(gam):
                status = STATUS_NONFINITE
                break
            if h[0] * abs(P[0]) + h[n - 1] * abs(P[n - 1]) > opts.wall_tol:
                status = STATUS_WALL
                break
            if (until & UNTIL_STEADY) and tr > 1.0:
                if stress:
                    y, dy = g, cF
                else:
                    y, dy = dot(W[W_MEAN], P), dot(W[W_MEAN], F0)
                if steady_now(y, y_steady, dy, tr, opts):
                    if t_steady < 0.0:
                        t_steady = tr
                    elif tr >= opts.steady_hold * t_steady:
                        end = END_STEADY
                        break
                else:
                    t_steady = -1.0
            # Gamma == 0 exactly (no site beyond sigma_c in double precision: s_d 0.02
            # at dsigma -0.008) freezes P for good; it ran to t_end, never 'falling'
            if (until & UNTIL_ARREST) and opts.gamma_floor > 0.0 and Gam < opts.gamma_floor \
                    and (dGam < 0.0 or Gam == 0.0) and tr > 1.0:
                end = END_ARRESTED
                break
            if (until & UNTIL_ARREST) and stress and opts.strain_tol > 0.0 and g > 0.0:
                # the converging tail: nu = -d ln g / d ln t' > 1 (the strain converges)
                # with Gamma falling, held for a decade, and the remaining strain of the
                # power law, g t' / (nu - 1), below strain_tol (sigma_c / G0)
                nu = -tr * cF / (g * hP)
                if nu <= 1.0 or dGam > 0.0:
                    t_tail = tr
                elif tr >= 10.0 * t_tail and g * tr / (nu - 1.0) < opts.strain_tol:
                    end = END_ARRESTED
                    break
            if opts.fixed_dt > 0.0:
                dt = opts.fixed_dt
            else:
                e_use = max(err, 1e-10)
                dt = dt * (pi_factor(e_use, err_prev, RODAS_ORDER) if rodas
                           else pi_factor(e_use, err_prev))
                err_prev = e_use
        stage_stats[k].t_end = t
        stage_stats[k].n_steps = n_steps - steps0
        stage_stats[k].n_rejected = n_rej - rej0
        stage_stats[k].t_steady = t_steady
        if status != STATUS_OK:
            stage_stats[k].end = END_FAILED
            run_stats[0].failed_stage = k
            break
        stage_stats[k].end = end
    run_stats[0].n_steps = n_steps
    run_stats[0].n_rejected = n_rej
    run_stats[0].t_reached = t
    run_stats[0].err_max = err_max
    run_stats[0].dt_last = dt
    run_stats[0].gamma_final = gam
    run_stats[0].mass_drift = mass_drift
    run_stats[0].mean_drift = mean_drift
    run_stats[0].n_trace = n_tr
    written = 0
    for k in range(n_stages):
        for q in range(prog.out_lo[k], prog.out_hi[k]):
            if np.isfinite(diag[q, DIAG_T]):
                written += 1
    run_stats[0].n_out = written
    set_fpmode(fpmode)
    return status


def program_kind(prog, method):
    """The kind (:mod:`hlcreep.kernels.variants`) of a KernelProgram run by ``method``
    (METHOD_ROS23 or METHOD_RODAS4)."""
    return kind_of(prog.mode, prog.limiter, method == METHOD_RODAS4, MODE_STRESS, LIMITER_NONE)


@njit(cache=True)
def _fpmode():
    return get_fpmode()


@njit(cache=True)
def _restore_fpmode(mode):
    set_fpmode(mode)


def run(P, gam, t, x, h, theta, faces, reinject, alpha, prog, outs, opts, diag, snaps, trace,
        run_stats, stage_stats):
    """Entry point from Python: runs :func:`integrate_program` compiled for the smallest
    entry kind (:data:`hlcreep.kernels.variants.ENTRY_KINDS`) that holds the program's
    stage paths, with subnormals flushed to zero (:mod:`hlcreep.kernels.fpenv`); the
    caller's floating-point mode is restored on every exit, an exception from the
    compiled code included.  The geometry and the work arrays are built in compiled
    code (boxing their namedtuples into Python objects cost ~0.1 ms a run)."""
    mode = _fpmode()
    args = (P, gam, t, x, h, theta, faces, reinject, alpha, prog, outs, opts, diag, snaps, trace,
            run_stats, stage_stats, mode)
    try:
        kind = entry_kind(program_kind(prog, opts.method))
        with notice.part(*ENTRY_TEXT[kind]):
            loop = compiled_loop(kind, args)
        return loop(*args, kind)
    finally:
        _restore_fpmode(mode)


def compiled_loop(kind, args):
    """The machine code of :func:`integrate_program` for ``args`` (without the kind) and
    the constant ``kind``, compiled or loaded from the cache on first use; it takes
    ``*args, kind``.

    Called straight, not through the dispatcher: the kind is a literal argument, which
    the dispatcher would re-derive on every call (``numba.literally``: ~30 ms a call,
    measured), and a compiled wrapper per kind linked the whole loop a second time
    (its LLVM optimisation took 9 of the 60 s of a cold first creep, measured).  The
    entry is looked up by a key of the arguments' Python types, array layouts and
    dtypes (~20 us): numba's ``typeof`` of the 18 arguments took ~300 us a call."""
    key = (kind,) + tuple(_type_key(a) for a in args)
    entry = _ENTRIES.get(key)
    if entry is None:
        sig = tuple(typeof(a) for a in args) + (types.literal(kind),)
        cres = integrate_program.overloads.get(sig)
        if cres is None:
            integrate_program.compile(sig)
            cres = integrate_program.overloads[sig]
        entry = _ENTRIES[key] = cres.entry_point
    return entry


_ENTRIES = {}


def _type_key(a):
    """What numba's type of an argument depends on: an array's dtype, dimensions and
    layout flags, a tuple's type and fields, a scalar's Python type."""
    if isinstance(a, np.ndarray):
        f = a.flags
        return (a.dtype, a.ndim, f.c_contiguous, f.f_contiguous, f.writeable, f.aligned)
    if isinstance(a, tuple):
        return (type(a),) + tuple(_type_key(v) for v in a)
    return type(a)
