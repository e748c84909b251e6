"""Cost of the time loop per cell and step, creep against start-up, and the steps of a
sub-threshold tail.

    python benchmarks/kernel_profile.py [--repeat 7] [--quick]

1. Per cell and step: the thread CPU time of the compiled time loop
   (``hlcreep.kernels.program.run``, rerun on the inputs of the run's final kernel
   call) divided by cells x (accepted + rejected steps), the best of ``--repeat``,
   for the default creep run (alpha 0.3, s_d 0.28, dsigma 0.2, to steady flow) and
   the default start-up (alpha 0.2, s_d 0.26, gdot 1e-2, to strain 5), both
   without the error-estimate companion, and benchmark case c (alpha 0.4, s_d 0.26,
   dsigma 0.2, to t = 800) at rtol 1e-6 on one mesh (scale 0.1) with each time
   integrator, Rosenbrock23 and Rodas4 (``integrator``).  Beside
   them the pieces of a step timed alone at a mid-run state of each (ns per cell
   per call, best of ``--repeat`` blocks of calls): the right-hand side and the
   tridiagonal Jacobian with central and with limited faces, the whole
   Rosenbrock step, the positivity check.
2. The sub-threshold tail, creep(0.4, 0.26, dsigma=0.18) at rtol 1e-5 (mesh
   scale 1) without the arrest stop: steps in each decade of t (from runs to
   t_end = 10^k), and the calls to t = 1e8 with and without the arrest stop: wall
   time (error estimate included) and the kernel work of all their kernel calls.
   ``--defaults`` adds the same at the revision's default numerics (its global
   error control, where it has one, may repeat the run on finer meshes: minutes),
   ``--floor`` the same with the arrest-level floor of the error control of
   Gamma and the rate wired in (:func:`arrest_level_floor`: a proposal, patched
   into the runner here).

Timings on a shared machine are only comparable within one run: the load
(``os.getloadavg``) is printed with the table.  Writes
results/benchmarks/kernel_profile.md.
"""

import argparse
import contextlib
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import OUTDIR  # noqa: E402

import hlcreep  # noqa: E402

CREEP = dict(alpha=0.3, s_d=0.28, dsigma=0.2)
STARTUP = dict(alpha=0.2, s_d=0.26, gdot=1e-2)
SUB = dict(alpha=0.4, s_d=0.26, dsigma=0.18)


def creep_run(**kw):
    return hlcreep.creep(CREEP["alpha"], CREEP["s_d"], dsigma=CREEP["dsigma"], **kw)


def startup_run(**kw):
    return hlcreep.startup(STARTUP["alpha"], STARTUP["s_d"], STARTUP["gdot"], **kw)


def sub_run(**kw):
    return hlcreep.creep(SUB["alpha"], SUB["s_d"], dsigma=SUB["dsigma"], **kw)


def _last_kernel_call(fn):
    """Arguments of the last kernel call (hlcreep.kernels.program.run) that fn() makes:
    the final run on the final mesh (refinements and companions come first or are
    off)."""
    from hlcreep.kernels import program as kp

    calls = []
    orig = kp.run

    def spy(*args):
        calls.append(tuple(np.array(a) if isinstance(a, np.ndarray) else a for a in args))
        return orig(*args)

    kp.run = spy
    try:
        fn()
    finally:
        kp.run = orig
    return calls[-1]


def per_cell_step(fn, repeat):
    """(ns per cell and step, cells, steps, rejected, best kernel ms) of the final
    kernel run of fn(), rerun ``repeat`` times on copies of its inputs and timed in
    thread CPU time (the time the thread waits for a core is left out)."""
    from hlcreep.kernels import program as kp

    args = _last_kernel_call(fn)
    best = np.inf
    stats = None
    for _ in range(repeat + 1):
        a = tuple(x.copy() if isinstance(x, np.ndarray) else x for x in args)
        t0 = time.thread_time()
        kp.run(*a)
        best = min(best, time.thread_time() - t0)
        stats = a[15][0]  # run_stats
    n = args[0].size
    steps, rej = int(stats["n_steps"]), int(stats["n_rejected"])
    return best / (n * (steps + rej)) * 1e9, n, steps, rej, best * 1e3


def mid_state(kind):
    """(geometry, P, rate, Gamma, limiter, closure, alpha) at a mid-run state of the
    default creep (t = 5) or start-up (t = 150; t = 5 for "startup early", where
    two thirds of the faces are limited) run, on its own mesh."""
    from hlcreep.grid import Grid
    from hlcreep.kernels import operators as ops

    if kind == "creep":
        alpha = CREEP["alpha"]
        ds = creep_run(t_end=10.0, snapshots=[5.0], estimate_error=False)
    else:  # "startup" at t = 150 (few faces limited), "startup early" at t = 5 (most)
        alpha = STARTUP["alpha"]
        ds = startup_run(t_end=200.0, snapshots=[5.0 if kind == "startup early" else 150.0],
                         estimate_error=False)
    g = Grid.from_faces(ds.s_face.values)
    P = np.array(ds.P.values[0])
    geo = ops.make_geometry(g.x, g.h, g.theta, 1, alpha)
    Gam = float(geo.b @ P)
    if kind == "creep":
        return geo, P, float(geo.c @ P) / float(geo.h @ P), Gam, ops.LIMITER_NONE, 1, alpha
    return geo, P, STARTUP["gdot"], Gam, ops.LIMITER_VANLEER, 0, alpha


def _loops():
    """Compiled loops over the pieces; the signatures of older revisions (rhs without
    the face-weight array, the Jacobian from P) are accepted so that the same script
    measures a base revision."""
    import inspect

    from numba import njit

    from hlcreep.kernels import operators as ops
    from hlcreep.kernels import rosenbrock as ros

    # the pieces run in the time loop's floating-point mode: flush-to-zero where the
    # revision sets it (hlcreep.kernels.fpenv), IEEE subnormals where it does not
    try:
        from hlcreep.kernels import fpenv

        @njit
        def mode_on():
            old = fpenv.get_fpmode()
            fpenv.set_fpmode(old | fpenv.FTZ_DAZ)
            return old

        @njit
        def mode_off(old):
            fpenv.set_fpmode(old)
    except ImportError:
        @njit
        def mode_on():
            return 0

        @njit
        def mode_off(old):
            pass

    new_api = "am" in inspect.signature(ops.rhs.py_func).parameters
    if new_api:
        @njit
        def rhs_loop(P, g, Gam, alpha, geo, lim, out, am, n):
            m = mode_on()
            for _ in range(n):
                ops.rhs(P, g, Gam, alpha, 0.0, geo, lim, out, am)
            mode_off(m)

        @njit
        def jac_loop(P, g, D, hd, geo, lim, am, lo, di, up, n):
            m = mode_on()
            for _ in range(n):
                ops.build_M(g, D, hd, geo, lim, am, lo, di, up)
            mode_off(m)
    else:
        @njit
        def rhs_loop(P, g, Gam, alpha, geo, lim, out, am, n):
            for _ in range(n):
                ops.rhs(P, g, Gam, alpha, 0.0, geo, lim, out)

        @njit
        def jac_loop(P, g, D, hd, geo, lim, am, lo, di, up, n):
            for _ in range(n):
                ops.build_M(g, D, hd, geo, lim, P, lo, di, up)

    @njit
    def step_loop(P, Gam, g, dt, alpha, geo, lim, closure, rtol, atol, gatol, wk, n):
        m = mode_on()
        err = 0.0
        for _ in range(n):
            ge = 0.0 if closure else g
            err = ros.step(P, 0.0, Gam, g, g, dt, alpha, 0.0, geo, lim, closure, closure, ge, ge,
                           0.0, rtol, atol, gatol, 0.0, wk)[0]
        mode_off(m)
        return err

    @njit
    def neg_loop(P, Pn, k1, k2, dt, n):
        m = mode_on()
        c = 0
        for _ in range(n):
            c += ros.goes_negative(P, Pn, k1, k2, dt, 1e-12)
        mode_off(m)
        return c

    return new_api, rhs_loop, jac_loop, step_loop, neg_loop


def _best(f, k, repeat):
    """Best thread CPU time per call of f(k) (k calls), over ``repeat`` blocks."""
    f(1)
    b = np.inf
    for _ in range(repeat):
        t0 = time.thread_time()
        f(k)
        b = min(b, time.thread_time() - t0)
    return b / k


def pieces(kind, repeat, calls=2000):
    """ns per cell and call of the pieces of a step at a mid-run state (thread CPU
    time, so the time the thread waits for a core on a loaded machine is left out),
    in the floating-point mode of the revision's time loop."""
    from hlcreep.kernels import operators as ops
    from hlcreep.kernels import rosenbrock as ros

    new_api, rhs_loop, jac_loop, step_loop, neg_loop = _loops()
    geo, P, g, Gam, lim, closure, alpha = mid_state(kind)
    n = P.size
    D = alpha * Gam
    out, lo, di, up = (np.empty(n) for _ in range(4))
    wk = ros.make_work(n)
    am = np.empty(n)
    if new_api:
        ops.rhs(P, g, Gam, alpha, 0.0, geo, lim, wk.F0, wk.amP)
        am[:] = wk.amP
    else:
        ops.rhs(P, g, Gam, alpha, 0.0, geo, lim, wk.F0)
    dt = 0.5
    rtol = 1e-5
    atol = 1e-4 * rtol
    gatol = atol if closure == 0 else 0.0
    res = {}
    lims = [ops.LIMITER_NONE] + ([lim] if lim != ops.LIMITER_NONE else [])
    for L in lims:
        tag = "central" if L == ops.LIMITER_NONE else "limited"
        res[f"rhs ({tag})"] = _best(lambda k: rhs_loop(P, g, Gam, alpha, geo, L, out, am, k),
                                    calls, repeat) / n * 1e9
        res[f"Jacobian ({tag})"] = _best(lambda k: jac_loop(P, g, D, 0.1, geo, L, am, lo, di, up, k),
                                         calls, repeat) / n * 1e9
    res["step"] = _best(lambda k: step_loop(P, Gam, g, dt, alpha, geo, lim, closure, rtol, atol,
                                            gatol, wk, k), max(1, calls // 10), repeat) / n * 1e9
    if lim != ops.LIMITER_NONE:
        res["goes_negative (separate scan)"] = _best(
            lambda k: neg_loop(P, wk.Pn, wk.k1, wk.k2, dt, k), calls, repeat) / n * 1e9
    return n, res


def tail_steps(decades, **kw):
    """Steps taken in each decade [10^(k-1), 10^k] of the sub-threshold run (kernel steps
    of the final run, i.e. on the mesh the layer refinement chose for that t_end)."""
    rows = []
    prev = 0
    for k in range(0, decades + 1):
        ds = sub_run(t_end=10.0 ** k, stop_on_arrest=False, stop_on_steady=False,
                     estimate_error=False, **kw)
        n = int(ds.attrs["n_steps"])
        rows.append((k, n, n - prev, int(ds.attrs["n_rejected"]), float(ds.gdot[-1]),
                     float(ds.Gamma[-1])))
        prev = n
    return rows


class KernelCalls:
    """Counts every kernel call (hlcreep.kernels.program.run) while active: the calls,
    their steps and their thread CPU time (refinements and companions included)."""

    def __enter__(self):
        from hlcreep.kernels import program as kp

        self.kp, self.orig = kp, kp.run
        self.calls, self.steps, self.cpu = 0, 0, 0.0

        def counted(*args):
            t0 = time.thread_time()
            status = self.orig(*args)
            self.cpu += time.thread_time() - t0
            self.calls += 1
            rs = args[15][0]  # run_stats
            self.steps += int(rs["n_steps"]) + int(rs["n_rejected"])
            return status

        kp.run = counted
        return self

    def __exit__(self, *exc):
        self.kp.run = self.orig


def wall(fn, repeat):
    """(best wall ms, Dataset, kernel calls, kernel steps, kernel CPU ms of that call) of fn();
    a call of more than 2 s is timed once."""
    with KernelCalls() as kc:
        t0 = time.perf_counter()
        ds = fn()
        first = time.perf_counter() - t0
    best = (first, ds, kc.calls, kc.steps, kc.cpu)
    for _ in range(repeat if first < 2.0 else 0):
        with KernelCalls() as kc:
            t0 = time.perf_counter()
            ds = fn()
            w = time.perf_counter() - t0
        if w < best[0]:
            best = (w, ds, kc.calls, kc.steps, kc.cpu)
    w, ds, calls, steps, cpu = best
    return w * 1e3, ds, calls, steps, cpu * 1e3


@contextlib.contextmanager
def arrest_level_floor():
    """The proposed wiring (hlcreep.runner, not in the package): stress-controlled
    stages control the errors of Gamma and of the rate relative to their size down to
    the arrest level, absolutely below it: gamma_atol = g_atol = r * gamma_floor
    (1e-12) at step tolerance r.  Patched into the runner's stage factory here."""
    from dataclasses import replace

    from hlcreep import runner

    init = runner._Solve.__init__

    def patched(self, *args, **kwargs):
        init(self, *args, **kwargs)
        base = self.kstages_at

        def kstages_at(r):
            floor = r * float(self.kernel_opts.get("gamma_floor", 1e-12))
            return [replace(ks, gamma_atol=max(ks.gamma_atol, floor), g_atol=max(ks.g_atol, floor))
                    if ks.mode == "stress" else ks for ks in base(r)]

        self.kstages_at = kstages_at

    runner._Solve.__init__ = patched
    try:
        yield
    finally:
        runner._Solve.__init__ = init


def sub_section(lines, decades, repeat, numerics, label):
    lines += [f"### {label}", "",
              "| t_end | steps in the decade | total steps | rejected | gdot(t_end) | Gamma(t_end) |",
              "|---|---|---|---|---|---|"]
    for k, n, dn, rej, gd, G in tail_steps(decades, **numerics):
        lines.append(f"| 1e{k} | {dn} | {n} | {rej} | {gd:.3e} | {G:.3e} |")
    lines += ["", "| call (error estimate included) | wall ms | kernel CPU ms | kernel calls | "
              "kernel steps (all calls) | steps of the run | stop |", "|---|---|---|---|---|---|---|"]
    t_end = 10.0 ** decades
    for what, kw in (("no arrest stop", dict(stop_on_arrest=False)), ("arrest stop", {})):
        ms, ds, calls, steps, cpu = wall(lambda: sub_run(t_end=t_end, **numerics, **kw), repeat)
        lines.append(f"| to t = {t_end:g}, {what} | {ms:.1f} | {cpu:.1f} | {calls} | {steps} | "
                     f"{int(ds.attrs['n_steps'])} | {ds.attrs['stop_reason']} at "
                     f"{float(ds.attrs['t_final']):.3g} |")
    lines += [""]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="repetitions, best taken (default 7)")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions, tail to 1e6 only")
    ap.add_argument("--defaults", action="store_true",
                    help="also the sub-threshold calls at the revision's default numerics")
    ap.add_argument("--floor", action="store_true",
                    help="also the sub-threshold calls with the arrest-level floor wired in")
    args = ap.parse_args(argv)
    repeat = 3 if args.quick else args.repeat
    lines = [f"# Kernel profile (load average at start {os.getloadavg()[0]:.2f}, "
             f"best of {repeat})", ""]
    lines += ["## Per cell and step (thread CPU time / (cells x (steps + rejected)))", "",
              "| run | cells | steps | rejected | kernel ms (CPU) | ns per cell and step |",
              "|---|---|---|---|---|---|"]
    costs = {}
    for name, fn in (("creep (0.3, 0.28, dsigma 0.2)", lambda: creep_run(estimate_error=False)),
                     ("start-up (0.2, 0.26, gdot 1e-2)", lambda: startup_run(estimate_error=False)),
                     ("sub-threshold (0.4, 0.26, dsigma 0.18), rtol 1e-5, to arrest",
                      lambda: sub_run(t_end=1e8, rtol=1e-5, estimate_error=False)),
                     *((f"case c (0.4, 0.26, dsigma 0.2), rtol 1e-6, mesh scale 0.1, {m}",
                        lambda m=m: hlcreep.creep(0.4, 0.26, dsigma=0.2, t_end=800.0, rtol=1e-6,
                                                  mesh_scale=0.1, estimate_error=False,
                                                  stop_on_steady=False, stop_on_arrest=False,
                                                  integrator=m))
                       for m in ("ros23", "rodas4"))):
        c, n, s, r, ms = per_cell_step(fn, repeat)
        costs[name] = c
        lines.append(f"| {name} | {n} | {s} | {r} | {ms:.2f} | {c:.1f} |")
    a, b, _, ros, rodas = list(costs.values())
    lines += ["", f"start-up / creep per cell and step: {b / a:.2f}; Rodas4 / Rosenbrock23 "
              f"(case c): {rodas / ros:.2f}", ""]
    lines += ["## Pieces of a step at a mid-run state (ns per cell and call, thread CPU time)", "",
              "| piece | creep (t = 5) | start-up (t = 150) | start-up (t = 5) |",
              "|---|---|---|---|"]
    nc, pc = pieces("creep", repeat)
    ns, ps = pieces("startup", repeat)
    _, pe = pieces("startup early", repeat)
    for key in sorted(set(pc) | set(ps), key=lambda k: list(ps).index(k) if k in ps else 99):
        fmt = lambda d: f"{d[key]:.2f}" if key in d else ""  # noqa: E731
        lines.append(f"| {key} | {fmt(pc)} | {fmt(ps)} | {fmt(pe)} |")
    lines += ["", f"(cells: creep {nc}, start-up {ns})", ""]
    decades = 6 if args.quick else 8
    lines += ["## Sub-threshold tail: creep(0.4, 0.26, dsigma=0.18)", "",
              "Steps per decade: runs to t_end = 10^k without the arrest stop or the estimate "
              "(the final run's steps); calls: best wall time, and the kernel work of all "
              "its kernel calls (layer refinement, companion, tol refinements).", ""]
    sub_section(lines, decades, repeat, dict(rtol=1e-5), "rtol = 1e-5 (mesh scale 1)")
    if args.defaults:
        sub_section(lines, decades, repeat, {}, "the revision's default numerics")
    if args.floor:
        with arrest_level_floor():
            sub_section(lines, decades, repeat, dict(rtol=1e-5),
                        "rtol = 1e-5 with the arrest-level floor (proposed wiring)")
            if args.defaults:
                sub_section(lines, decades, repeat, {},
                            "default numerics with the arrest-level floor (proposed wiring)")
    lines.append(f"load average at end {os.getloadavg()[0]:.2f}")
    text = "\n".join(lines) + "\n"
    os.makedirs(OUTDIR, exist_ok=True)
    with open(os.path.join(OUTDIR, "kernel_profile.md"), "w") as fh:
        fh.write(text)
    print(text)


if __name__ == "__main__":
    main()
