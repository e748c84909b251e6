"""The four history scenes end to end: their sweeps, their cost, their physics.

Runs every scene's default sweep (:mod:`hlcreep.analysis.histories`) after a
warm-up (compilation and numba-cache loading excluded, as in the pipeline), times
the solver (the runs' own ``wall_time``, error-estimate companions included) and
the analysis (for figX_aging it solves too: the root find of the equivalent s_d),
and writes into ``results/benchmarks/histories/``: each scene's analysis Dataset
(netCDF), its figure (pdf, png) and ``histories.md`` with the cost table and the
numbers the scenes show.

``--check`` adds the accuracy checks behind the choices: each scene's key numbers
at rtol 1e-6 beside the default 1e-5 on a subset of points, and the fixed h_min
against the solver's own layer refinement (cost and result).

Usage: python benchmarks/histories.py [--check] [--figures-to DIR]
"""

import argparse
import json
import math
import os
import time

import numpy as np

from _common import OUTDIR

OUT = os.path.join(OUTDIR, "histories")


def _uptime():
    try:
        with open("/proc/loadavg") as fh:
            return "load average " + " ".join(fh.read().split()[:3])
    except OSError:
        return "load average unknown"


def warm_up():
    """Compile / load every kernel the scenes use (not counted)."""
    import hlcreep as h
    from hlcreep.analysis import histories as H

    for spec in (H.aging_sweep(sigma_ext=[0.42], t_w=[1.0]),
                 H.recovery_sweep(sigma_ext=[0.37], t_load=[1.0], t_recover=1.0),
                 H.relaxation_sweep(alpha=[0.3], strain=[0.1], t_relax=1.0),
                 H.laos_sweep(gamma0=[0.1], cycles=1)):
        H.run_sweep(spec)
    h.creep(0.3, 0.3, sigma_ext=0.42, estimate_error=False)


def run_scene(name):
    from hlcreep.analysis import histories as H

    spec = H.SWEEPS[name]()
    t0 = time.perf_counter()
    runs = H.run_sweep(spec)
    t_runs = time.perf_counter() - t0
    solver = sum(float(r.attrs["wall_time"]) for r in runs)
    kernel = sum(float(r.attrs["kernel_time"]) for r in runs)
    refinements = sum(int(r.attrs.get("mesh_refinements", 0)) for r in runs)
    slowest = max(runs, key=lambda r: float(r.attrs["wall_time"]))
    counted = {"n": 0, "t": 0.0}
    if name == "figX_aging":  # count the solves of the s_d root find
        orig = H._gaussian_tau_f

        def counting(*a):
            counted["n"] += 1
            t = time.perf_counter()
            try:
                return orig(*a)
            finally:
                counted["t"] += time.perf_counter() - t

        H._gaussian_tau_f = counting
    t0 = time.perf_counter()
    try:
        ds = H.ANALYSES[name](runs)
    finally:
        if name == "figX_aging":
            H._gaussian_tau_f = orig
    t_an = time.perf_counter() - t0
    cost = dict(scene=name, runs=len(runs), run_loop_s=t_runs, solver_s=solver, kernel_s=kernel,
                slowest_s=float(slowest.attrs["wall_time"]),
                slowest=json.loads(slowest.attrs["sweep_coords"]), refinements=refinements,
                analysis_s=t_an, map_solves=counted["n"], map_solver_s=counted["t"],
                cells=[int(r.attrs["n_cells"]) for r in runs],
                steps=[int(r.attrs["n_steps"]) for r in runs])
    return spec, runs, ds, cost


def physics(name, ds):
    """Lines of numbers the scene shows."""
    out = []
    f = lambda x: f"{float(x):.4g}"  # noqa: E731
    if name == "figX_aging":
        tw = ds.t_w.values
        for s in ds.sigma_ext.values:
            d = ds.sel(sigma_ext=s)
            tf = d.tau_f.values
            ok = np.isfinite(tf)
            sd = d.s_d_equivalent.values
            exps = d.aging_exponent_tau_f.values
            out.append(
                f"sigma_ext = {s:g}: tau_f = {f(tf[ok][0])} (t_w = {tw[ok][0]:g}) -> {f(tf[ok][-1])} "
                f"(t_w = {tw[ok][-1]:g}), ratio {tf[ok][-1] / tf[ok][0]:.3f}; max d ln tau_f/d ln t_w "
                f"= {np.nanmax(exps):.3f} at t_w = {tw[np.nanargmax(exps)]:g}, "
                f"{exps[-1]:.1e} at t_w = {tw[-1]:g}; no tau_f for t_w < {tw[ok][0]:g}; "
                f"s_d_equivalent {np.nanmax(sd):.4f} -> {sd[np.isfinite(sd)][-1]:.4f}; "
                f"gdot at t' = 1e-2 / gdot_inf = {float(d.gdot_start[-1] / d.gdot_inf[-1]):.3f} "
                f"(t_w = {tw[-1]:g})")
        sr = ds.sigma_residual.isel(sigma_ext=0).values
        plateau = sr[-1]
        sel = (tw >= 10) & (tw <= 1e3)
        p = np.polyfit(np.log(tw[sel]), np.log(sr[sel] - plateau), 1)[0] if sel.sum() > 1 else math.nan
        out.append("residual stress: " + ", ".join(f"{v:.4f} (t_w={t:g})" for t, v in zip(tw, sr))
                   + f"; sigma_res - sigma_res(1e4) ~ t_w^{p:.2f} over 10 <= t_w <= 1e3")
    elif name == "figX_recovery":
        for s in ds.sigma_ext.values:
            d = ds.sel(sigma_ext=s)
            out.append(
                f"sigma = {s:g} (tau_f of the loading {f(d.tau_f_loading)}): t_load "
                + ", ".join(f"{t:g}: gamma_load {f(gl)}, gamma_r {f(gr)}, delayed {dl:+.2e} "
                            f"({100 * fr:.2f}% of the creep strain), change last decade {ch:.1e}"
                            for t, gl, gr, dl, fr, ch in zip(
                                d.t_load.values, d.gamma_load.values, d.gamma_recovered_final.values,
                                d.gamma_delayed_final.values, d.delayed_fraction.values,
                                d.final_change.values)))
    elif name == "figX_relaxation":
        for a in ds.alpha.values:
            d = ds.sel(alpha=a)
            out.append(
                f"alpha = {a:g}: pre-strain " + ", ".join(
                    f"{g:g}: sigma_stop {s0:.4f}, residual {sr:.4g}, relaxed {100 * fr:.1f}%, "
                    f"t_half {th:.3g}, last-decade change {ch:.1e}, Gamma_end {G:.1e}"
                    for g, s0, sr, fr, th, ch, G in zip(
                        d.strain.values, d.sigma_start.values, d.sigma_residual.values,
                        d.relaxed_fraction.values, d.t_half.values, d.sigma_change.values,
                        d.Gamma_final.values)))
    elif name == "figX_laos":
        for a in ds.alpha.values:
            d = ds.sel(alpha=a)
            lin = complex(float(d.G_storage_linear), float(d.G_loss_linear))
            small = complex(float(d.G_storage_last[0]), float(d.G_loss_last[0]))
            out.append(
                f"alpha = {a:g}: small-amplitude limit G* = {lin.real:.5f} + {lin.imag:.5f}i "
                f"({d.linear_flag.attrs['flag_meanings'].split()[int(d.linear_flag)]}); at gamma0 = "
                f"{float(d.gamma0[0]):g}: {small.real:.5f} + {small.imag:.5f}i (|diff|/|G| = "
                f"{abs(small - lin) / abs(lin):.1e}); crossover G' = G'' at gamma0 = "
                f"{f(d.gamma0_crossover)}; G' / G'' / I3/I1 / periodic-from by gamma0: " + ", ".join(
                    f"{g:g}: {gs:.4g}/{gl:.3g}/{i3:.2g}/{int(pc)}" for g, gs, gl, i3, pc in zip(
                        d.gamma0.values, d.G_storage_last.values, d.G_loss_last.values,
                        d.I3_I1_last.values, d.periodic_from_cycle.values)))
    return out


def check(lines):
    """Accuracy behind the choices (see the module docstring)."""
    from hlcreep.analysis import histories as H

    lines += ["", "## Checks", ""]
    # 1. fixed h_min vs the solver's own layer refinement
    lines += ["Fixed h_min = 1e-6 against the default mesh with layer refinement "
              "(same point, same rtol; wall time includes the error-estimate companion):", "",
              "| run | default: wall, refinements, result | h_min 1e-6: wall, result |",
              "|---|---|---|"]
    cases = [
        ("recovery sigma 0.27, t_load 10", "recovery",
         dict(alpha=0.3, s_d=0.28, sigma=0.27, t_load=10.0, t_recover=1e3),
         lambda d: d.attrs["gamma_recovered"]),
        ("relaxation alpha 0.3, strain 0.1", "relaxation",
         dict(alpha=0.3, s_d=0.28, gdot=0.1, strain=0.1, t_relax=1e3),
         lambda d: d.attrs["sigma_residual"]),
        ("aged creep sigma 0.42, t_w 1e4", "aged_creep",
         dict(alpha=0.3, sigma=0.42, gdot_pre=0.1, t_w=1e4),
         lambda d: H.tau_f_of_run(H.stage_dataset(d))),
    ]
    for label, prot, kw, value in cases:
        a = H.run_point(prot, kw)
        b = H.run_point(prot, kw | {"h_min": 1e-6})
        lines.append(f"| {label} | {a.attrs['wall_time']:.3f} s, {a.attrs['mesh_refinements']}, "
                     f"{value(a):.7g} | {b.attrs['wall_time']:.3f} s, {value(b):.7g} |")
    lo = H.run_point("oscillatory", dict(alpha=0.3, initial={"type": "Gaussian", "s_d": 0.28},
                                         gamma0=0.3, omega=0.1, cycles=4))
    lo6 = H.run_point("oscillatory", dict(alpha=0.3, initial={"type": "Gaussian", "s_d": 0.28},
                                          gamma0=0.3, omega=0.1, cycles=4, h_min=1e-6))
    lines.append(f"| oscillation alpha 0.3, gamma0 0.3 (G'' last cycle) | {lo.attrs['wall_time']:.3f} s, "
                 f"{lo.attrs['mesh_refinements']}, {float(lo.G_loss[-1]):.5g} | "
                 f"{lo6.attrs['wall_time']:.3f} s, {float(lo6.G_loss[-1]):.5g} |")
    # 2. key numbers at rtol 1e-6
    lines += ["", "Key numbers at the default rtol 1e-5 and at 1e-6 (relative difference):", "",
              "| quantity | rtol 1e-5 | rtol 1e-6 | rel. diff |", "|---|---|---|---|"]

    def row(label, f):
        v5, v6 = f(None), f(1e-6)
        lines.append(f"| {label} | {v5:.6g} | {v6:.6g} | {abs(v5 - v6) / abs(v6):.1e} |")

    def aged(rtol, tw, sig):
        d = H.run_point("aged_creep", dict(alpha=0.3, sigma=sig, gdot_pre=0.1, t_w=tw, rtol=rtol,
                                           h_min=1e-6))
        return d

    # t_w = 1e3, not 1e4: at rtol 1e-6 the creep step after a rest of 1e4 fails (below)
    for sig, tw in ((0.42, 1e3), (0.52, 1.0)):
        row(f"aged tau_f, sigma {sig}, t_w {tw:g}",
            lambda r, sig=sig, tw=tw: H.tau_f_of_run(H.stage_dataset(aged(r, tw, sig))))
    row("residual stress, t_w 1e3", lambda r: aged(r, 1e3, 0.42).attrs["sigma_residual"])
    target = H.tau_f_of_run(H.stage_dataset(aged(None, 1e3, 0.42)))
    row("equivalent s_d, sigma 0.42, t_w 1e3",
        lambda r: float(H.equivalent_s_d([target], alpha=0.3, sigma_ext=0.42,
                                         creep_kw={"rtol": r} if r else None)[0][0]))
    row("recovered strain, sigma 0.47, t_load 100 (delayed part)",
        lambda r: H.run_point("recovery", dict(alpha=0.3, s_d=0.28, sigma=0.47, t_load=100.0,
                                               t_recover=1e3, h_min=1e-6, rtol=r))
        .attrs["gamma_recovered"] - 0.47)
    row("residual stress alpha 0.3, strain 1",
        lambda r: H.run_point("relaxation", dict(alpha=0.3, s_d=0.28, gdot=0.1, strain=1.0,
                                                 t_relax=1e3, h_min=1e-6, rtol=r))
        .attrs["sigma_residual"])

    def osc(r, alpha, init, g0, what):
        d = H.run_point("oscillatory", dict(alpha=alpha, initial=init, gamma0=g0, omega=0.1,
                                            cycles=4, rtol=r))
        return float(d[what][-1])

    gauss, rest = {"type": "Gaussian", "s_d": 0.28}, {"type": "Stationary", "gdot": 0.0}
    row("G' alpha 0.3, gamma0 0.5", lambda r: osc(r, 0.3, gauss, 0.5, "G_storage"))
    row("G'' alpha 0.3, gamma0 0.5", lambda r: osc(r, 0.3, gauss, 0.5, "G_loss"))
    row("G'' alpha 0.3, gamma0 0.1", lambda r: osc(r, 0.3, gauss, 0.1, "G_loss"))
    row("G' alpha 0.6, gamma0 0.2", lambda r: osc(r, 0.6, rest, 0.2, "G_storage"))
    try:
        aged(1e-6, 1e4, 0.42)
        lines += ["", "aged creep sigma 0.42, t_w 1e4 at rtol 1e-6: runs."]
    except RuntimeError as exc:
        lines += ["", f"aged creep sigma 0.42, t_w 1e4 at rtol 1e-6 fails: {exc}"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="accuracy checks behind the choices")
    ap.add_argument("--figures-to", default=None, help="also write the png figures here")
    args = ap.parse_args()
    from hlcreep.analysis import histories as H
    from hlcreep.plotting import plot_scene, save_figure
    from hlcreep.results import write_netcdf

    os.makedirs(OUT, exist_ok=True)
    lines = ["# History scenes: cost and physics", "",
             f"Measured with `python benchmarks/histories.py` ({_uptime()} at the start, 2 cores "
             "shared); one process, one run at a time, after a warm-up (compilation and the numba "
             "cache load excluded). solver: sum of the runs' wall_time (error-estimate companion "
             "included); kernel: time in the kernel; analysis: building the scene's Dataset (for "
             "figX_aging it includes the root find of the equivalent s_d, which solves).", "",
             "| scene | runs | solver [s] | kernel [s] | slowest run [s] | layer refinements "
             "| cells | steps (median, max) | analysis [s] | of which solving |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    t0 = time.perf_counter()
    warm_up()
    warm = time.perf_counter() - t0
    physics_lines, total = [], 0.0
    for name in H.SWEEPS:
        spec, runs, ds, c = run_scene(name)
        total += c["solver_s"] + c["map_solver_s"]
        lines.append(
            f"| {name} | {c['runs']} | {c['solver_s']:.2f} | {c['kernel_s']:.2f} | "
            f"{c['slowest_s']:.2f} ({', '.join(f'{k} {v:g}' for k, v in c['slowest'].items())}) | "
            f"{c['refinements']} | {min(c['cells'])}-{max(c['cells'])} | "
            f"{int(np.median(c['steps']))}, {max(c['steps'])} | {c['analysis_s']:.2f} | "
            + (f"{c['map_solves']} creep runs, {c['map_solver_s']:.2f} s" if c["map_solves"] else "-")
            + " |")
        write_netcdf(ds, os.path.join(OUT, f"{name}.nc"))
        fig = plot_scene(name, **{name.removeprefix("figX_"): ds}, scene=spec)
        png = os.path.join(OUT, f"{name}.png")
        save_figure(fig, os.path.join(OUT, f"{name}.pdf"), png)
        if args.figures_to:
            fig = plot_scene(name, **{name.removeprefix("figX_"): ds}, scene=spec)
            save_figure(fig, os.path.join(OUT, f"{name}_small.pdf"),
                        os.path.join(args.figures_to, f"{name}.png"), dpi=90)
        physics_lines += [f"### {name}", ""] + [f"* {x}" for x in physics(name, ds)] + [""]
        print(name, "done", flush=True)
    lines += ["", f"Total solver time of the four scenes: {total:.1f} s (one core; warm-up "
              f"{warm:.1f} s not counted).", "", "## Physics", ""] + physics_lines
    if args.check:
        check(lines)
    lines.append(f"\n({_uptime()} at the end.)")
    with open(os.path.join(OUT, "histories.md"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
