"""Direct static yield stress: search timing, direct vs fitted, convergence, power law.

Tiers (each writes its markdown table, netCDF and plot under results/benchmarks/):

* ``table`` (default, ~3 min on one core): for alpha 0.2, 0.3, 0.4 at s_d 0.22,
  0.28, 0.34, :func:`hlcreep.static_yield_point` at tol 1e-4 (search time, runs,
  bracket, numerical error, beta_s with sigma_y^S fixed) beside the pipeline's
  three-parameter fit (creep runs dsigma 0.12 ... 0.40 step 0.02 at rtol 1e-5,
  t_end 1e4, :func:`hlcreep.fit_static_yield`), their difference, and the local
  exponent nu of the arrested runs' tails.  -> ``static_yield_table.{md,nc}``
* ``convergence`` (~10 min): sigma_y^S at tol 2e-5 for (0.4, 0.26), (0.3, 0.28),
  (0.3, 0.22) on a ladder of meshes (rtol 1e-4, mesh_scale 1 ... 0.1), of rtol at
  one mesh (1e-3 ... 1e-6) and at the solver's default mesh for rtol 1e-5, 1e-6;
  the reference is the finest mesh (its error ~2e-6 by the measured mesh_scale^2
  law), and the default search (tol 1e-4) is compared with it.
  -> ``static_yield_convergence.{md,nc,png}``
* ``overshoot`` (~1 min, after ``table``): the zero-rate overshoot sigma_o^S of
  start-up (fit over gdot 1e-3 ... 10^-0.5) beside the direct sigma_y^S.
  -> ``static_yield_overshoot.md``
* ``figures`` (~2 min, after ``table``): fig2c, fig2d, figX_static_yield, figS1b,
  figS2d drawn with the direct values (creep and start-up sweeps at the pipeline's
  default settings made here).  -> ``static_yield_<scene>.{png,pdf}``
* ``deep`` (~20 min): the same nine points at tol 1e-5, so that tau_f is measured
  from sigma_ext - sigma_y^S = 1e-4 to 1e-1 (three decades, 16 stresses); the
  figure figX_power_law from it.  -> ``static_yield_power_law.{md,nc,png,pdf}``

    python benchmarks/static_yield.py                 # table
    python benchmarks/static_yield.py convergence
    python benchmarks/static_yield.py deep
    python benchmarks/static_yield.py all

Run it on one core (``taskset -c 0``): times are wall times of one process.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
import xarray as xr

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import OUTDIR  # noqa: E402

import hlcreep  # noqa: E402
from hlcreep.analysis import decode_flag  # noqa: E402

ALPHAS = (0.2, 0.3, 0.4)
SDS = (0.22, 0.28, 0.34)
CASES = ((0.4, 0.26), (0.3, 0.28), (0.3, 0.22))
DSIGMA_SWEEP = np.round(np.arange(0.12, 0.40 + 1e-9, 0.02), 10)


def _load():
    return os.getloadavg()[0]


def _warm():
    hlcreep.creep(0.3, 0.28, dsigma=0.2)


def fitted(alpha, s_d):
    """The pipeline's three-parameter fit over its dsigma sweep (rtol 1e-5, t_end 1e4)."""
    sy = hlcreep.yield_stress(alpha)
    tau = []
    for d in DSIGMA_SWEEP:
        f = hlcreep.features(hlcreep.creep(alpha, s_d, dsigma=float(d), t_end=1e4, rtol=1e-5))
        tau.append(float(f.tau_f))
    da = xr.DataArray(np.array(tau), dims="dsigma", coords={"dsigma": DSIGMA_SWEEP})
    return hlcreep.fit_static_yield(da, sy, min_points=4), da


def table(out):
    _warm()
    load0 = _load()
    rows, cubes, fits = [], [], []
    false_arrests = 0
    nus = []
    for a in ALPHAS:
        for s in SDS:
            t0 = time.perf_counter()
            pt = hlcreep.static_yield_point(a, s, include_runs=True)
            wall = time.perf_counter() - t0
            st = decode_flag(pt.status.isel(alpha=0, s_d=0)).item()
            runs = pt.isel(alpha=0, s_d=0)
            oc = decode_flag(runs.run_outcome).values
            stop = decode_flag(runs.run_stop_reason).values
            stage = decode_flag(runs.run_stage).values
            arr = (oc == "arrested") & (stop == "arrested") & (stage == "main")
            nus += list(runs.run_nu_end.values[arr])
            false_arrests += int(np.sum((oc == "fluidised") & np.isfinite(runs.run_t_arrest_rule.values)))
            f3, _ = fitted(a, s)
            sy = float(runs.sigma_y)
            S = float(runs.sigma_y_s)
            rows.append(dict(
                alpha=a, s_d=s, status=st, S=S - sy, lo=float(runs.sigma_y_s_lo) - sy,
                hi=float(runs.sigma_y_s_hi) - sy, err=float(runs.sigma_y_s_err_num),
                search=float(runs.search_time), total=wall, n_runs=int(runs.n_runs),
                beta_d=float(runs.beta_s_direct), beta_d_err=float(runs.beta_s_direct_err),
                beta_d_sys=float(runs.beta_s_direct_err_sys),
                bloc=(np.nanmin(runs.beta_local.values), np.nanmax(runs.beta_local.values)),
                S_fit=float(f3.sigma_y_s) - sy, S_fit_err=float(f3.sigma_y_s_err),
                beta_fit=float(f3.beta_s), beta_fit_err=float(f3.beta_s_err),
                nu_arr=(np.nanmin(runs.run_nu_end.values[arr]) if arr.any() else np.nan,
                        np.nanmax(runs.run_nu_end.values[arr]) if arr.any() else np.nan)))
            print(rows[-1], flush=True)
            cubes.append(pt.drop_dims("run"))
            fits.append(f3.expand_dims(alpha=[a], s_d=[s]))
    load1 = _load()
    cube = xr.combine_by_coords(cubes, combine_attrs="drop_conflicts", join="outer")
    fit_cube = xr.combine_by_coords(fits, combine_attrs="drop_conflicts", join="outer")
    cube.to_netcdf(os.path.join(out, "static_yield_table.nc"))
    fit_cube.to_netcdf(os.path.join(out, "static_yield_table_fits.nc"))
    nus = np.array(nus)
    lines = [
        "# Direct vs fitted static yield stress", "",
        f"Command: `python benchmarks/static_yield.py table`; load average {load0:.2f} at start, "
        f"{load1:.2f} at end (2 cores; this process on one).", "",
        "Direct: `hlcreep.static_yield_point(alpha, s_d)` (tol 1e-4, rtol 1e-4, mesh_scale 0.3; "
        "bracket (lo, hi] of sigma_ext - sigma_y; err = numerical-error estimate). Fit: "
        "three-parameter `fit_static_yield` over creep runs dsigma 0.12-0.40 (step 0.02, "
        "rtol 1e-5, t_end 1e4), +- its standard error. beta_s direct: two-parameter OLS with "
        "sigma_y^S fixed to the direct value over 12 stresses 1e-3 ... 1e-1 above it "
        "(+- OLS error, +- systematic from sigma_y^S); beta_local: range of the local exponent "
        "there. Times: search / search + 12 power-law runs (s).", "",
        "| alpha | s_d | status | sigma_y^S - sigma_y direct (lo, hi] | err_num | fit | fit - direct "
        "(in fit errors) | beta_s direct | beta_s fit | beta_local range | runs | time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        d = r["S_fit"] - r["S"]
        lines.append(
            f"| {r['alpha']:g} | {r['s_d']:g} | {r['status']} | {r['S']:.5f} ({r['lo']:.5f}, "
            f"{r['hi']:.5f}] | {r['err']:.1e} | {r['S_fit']:.5f} +- {r['S_fit_err']:.5f} "
            f"| {d:+.5f} ({d / r['S_fit_err']:+.1f}) | {r['beta_d']:.3f} +- {r['beta_d_err']:.3f} "
            f"+- {r['beta_d_sys']:.3f} | {r['beta_fit']:.3f} +- {r['beta_fit_err']:.3f} "
            f"| {r['bloc'][0]:.3f}-{r['bloc'][1]:.3f} | {r['n_runs']} | {r['search']:.1f} / "
            f"{r['total']:.1f} |")
    lines += ["",
              f"Sub-threshold tails: nu = -d ln gdot/d ln t at the Gamma floor of the "
              f"{nus.size} main-level arrested runs of the searches (all within ~1e-3 below "
              f"sigma_y^S): median {np.median(nus):.4f}, range {nus.min():.4f} - {nus.max():.4f}.",
              "",
              f"Fluidised runs on which the converging-tail arrest rule would have fired "
              f"(finite t_arrest_rule): {false_arrests}.",
              "",
              f"Search times: max {max(r['search'] for r in rows):.1f} s, median "
              f"{np.median([r['search'] for r in rows]):.1f} s."]
    md = "\n".join(lines) + "\n"
    with open(os.path.join(out, "static_yield_table.md"), "w") as fh:
        fh.write(md)
    print(md)
    return cube, fit_cube


LADDER = (
    [("mesh", dict(rtol=1e-4, mesh_scale=ms)) for ms in (1.0, 0.5, 0.3, 0.2, 0.14, 0.1)]
    + [("rtol", dict(rtol=r, mesh_scale=0.3)) for r in (1e-3, 1e-5, 1e-6)]
    + [("rtol-driven mesh", dict(rtol=r)) for r in (1e-5, 1e-6)]
)


def convergence(out, tol=2e-5):
    _warm()
    load0 = _load()
    res = {}
    for a, s in CASES:
        sy = hlcreep.yield_stress(a)
        t0 = time.perf_counter()
        dflt = hlcreep.static_yield_stress(a, s)
        res[(a, s, "default tol 1e-4")] = (float(dflt.sigma_y_s) - sy, float(dflt.sigma_y_s_bracket),
                                           float(dflt.sigma_y_s_err_num), time.perf_counter() - t0,
                                           decode_flag(dflt.status).item(), dflt.attrs["mesh_scale"],
                                           dflt.attrs["rtol"])
        for kind, kw in LADDER:
            t0 = time.perf_counter()
            r = hlcreep.static_yield_stress(a, s, tol=tol, **kw)
            res[(a, s, f"{kind} {kw}")] = (float(r.sigma_y_s) - sy, float(r.sigma_y_s_bracket),
                                           float(r.sigma_y_s_err_num), time.perf_counter() - t0,
                                           decode_flag(r.status).item(), r.attrs["mesh_scale"],
                                           r.attrs["rtol"])
            print(a, s, kind, kw, res[(a, s, f"{kind} {kw}")], flush=True)
    load1 = _load()
    import json

    with open(os.path.join(out, "static_yield_convergence.json"), "w") as fh:
        json.dump({"load": [load0, load1], "tol": tol,
                   "rows": [[list(k), list(v)] for k, v in res.items()]}, fh, indent=1)
    return render_convergence(out)


def render_convergence(out):
    """The convergence table and plot from static_yield_convergence.json."""
    import json

    with open(os.path.join(out, "static_yield_convergence.json")) as fh:
        data = json.load(fh)
    load0, load1 = data["load"]
    tol = data["tol"]
    res = {tuple(k): tuple(v) for k, v in data["rows"]}
    lines = ["# How the direct sigma_y^S moves with the solver tolerance and the mesh", "",
             f"Command: `python benchmarks/static_yield.py convergence`; load average "
             f"{load0:.2f} at start, {load1:.2f} at end (2 cores; this process on one, the "
             "other core and the machine shared).", "",
             f"Searches at tol {tol:g} (bracket width) except the default row (tol 1e-4). "
             "Reference: the finest mesh (mesh_scale 0.1, rtol 1e-4), whose mesh error is "
             "~1.6e-4 x 0.1^2 = 2e-6 by the measured law and whose bisection leaves +-1e-5; "
             "the Richardson extrapolation in mesh_scale^2 of mesh_scale 0.14 and 0.1 is "
             "given beside it (it amplifies the bisection's +-1e-5).", ""]
    summary = []
    cases = sorted({k[:2] for k in res}, key=lambda c: [tuple(x) for x in CASES].index(tuple(c)))
    for a, s in cases:
        s14 = res[(a, s, f"mesh {dict(rtol=1e-4, mesh_scale=0.14)}")][0]
        s10 = res[(a, s, f"mesh {dict(rtol=1e-4, mesh_scale=0.1)}")][0]
        rich = s10 + (s10 - s14) * 0.1**2 / (0.14**2 - 0.1**2)
        ref = s10
        lines += [f"## alpha {a:g}, s_d {s:g}: reference sigma_y^S - sigma_y = {ref:.6f} "
                  f"(Richardson {rich:.6f})", "",
                  "| settings | rtol | mesh_scale | sigma_y^S - sigma_y | bracket | err_num "
                  "(estimate) | minus reference | status | time [s] |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for key, v in res.items():
            if key[:2] != (a, s):
                continue
            lines.append(f"| {key[2]} | {v[6]:g} | {v[5]:.3g} | {v[0]:.6f} | {v[1]:.1e} | "
                         f"{v[2]:.1e} | {v[0] - ref:+.1e} | {v[4]} | {v[3]:.1f} |")
        d = res[(a, s, "default tol 1e-4")]
        summary.append((a, s, d[0], ref, d[0] - ref, d[3]))
        lines.append("")
    lines += ["## Default search (tol 1e-4) against the reference", "",
              "| alpha | s_d | default | reference | difference | search time [s] |",
              "|---|---|---|---|---|---|"]
    for a, s, d, ref, diff, w in summary:
        lines.append(f"| {a:g} | {s:g} | {d:.6f} | {ref:.6f} | {diff:+.1e} | {w:.1f} |")
    md = "\n".join(lines) + "\n"
    with open(os.path.join(out, "static_yield_convergence.md"), "w") as fh:
        fh.write(md)
    print(md)

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(4.8, 3.6), layout="constrained")
    for i, (a, s) in enumerate(cases):
        ref = [x for x in summary if x[:2] == (a, s)][0][3]
        ms, dv = [], []
        for key, v in res.items():
            if key[:2] == (a, s) and key[2].startswith("mesh") and v[5] > 0.1:
                ms.append(v[5])
                dv.append(abs(v[0] - ref))
        ax.loglog(ms, np.maximum(dv, 1e-7), "o-", color=f"C{i}", label=rf"$\alpha={a:g}, s_d={s:g}$")
    mm = np.array([0.1, 1.0])
    ax.loglog(mm, 1.6e-4 * mm**2, "k:", lw=0.8, label=r"$1.6\times10^{-4}\,$mesh_scale$^2$")
    ax.axhline(1e-4, color="0.6", lw=0.6, ls="--")
    ax.set_xlabel("mesh_scale (rtol 1e-4)")
    ax.set_ylabel(r"$|\sigma_y^S - \sigma_y^S$(mesh_scale 0.1)$|$")
    ax.legend(fontsize=7, frameon=False)
    fig.savefig(os.path.join(out, "static_yield_convergence.png"), dpi=150, metadata={"Software": None})
    return res


def deep(out, tol=1e-5):
    _warm()
    load0 = _load()
    pts = []
    lines = ["# The power law above the direct sigma_y^S over three decades", "",
             "", "", "| alpha | s_d | sigma_y^S - sigma_y | bracket | err_num | beta_s direct | "
             "beta_local min - max | dsigma_s range | time [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for a in ALPHAS:
        for s in SDS:
            t0 = time.perf_counter()
            pt = hlcreep.static_yield_point(a, s, tol=tol, n_power=16, x_lo=1e-4)
            w = time.perf_counter() - t0
            p = pt.isel(alpha=0, s_d=0)
            bl = p.beta_local.values
            x = p.dsigma_s.values
            lines.append(f"| {a:g} | {s:g} | {float(p.sigma_y_s_minus_sigma_y):.6f} | "
                         f"{float(p.sigma_y_s_bracket):.1e} | {float(p.sigma_y_s_err_num):.1e} | "
                         f"{float(p.beta_s_direct):.3f} +- {float(p.beta_s_direct_err):.3f} | "
                         f"{np.nanmin(bl):.3f} - {np.nanmax(bl):.3f} | {np.nanmin(x):.1e} - "
                         f"{np.nanmax(x):.1e} | {w:.0f} |")
            print(lines[-1], flush=True)
            pts.append(pt)
    load1 = _load()
    lines[2] = (f"Command: `python benchmarks/static_yield.py deep`; tol {tol:g}, 16 stresses from "
                f"1e-4 to 1e-1 above sigma_y^S; load average {load0:.2f} at start, {load1:.2f} at end.")
    cube = xr.combine_by_coords(pts, combine_attrs="drop_conflicts", join="outer")
    cube.to_netcdf(os.path.join(out, "static_yield_power_law.nc"))
    md = "\n".join(lines) + "\n"
    with open(os.path.join(out, "static_yield_power_law.md"), "w") as fh:
        fh.write(md)
    print(md)
    from hlcreep.plotting import plot_scene, save_figure

    fits = None
    fp = os.path.join(out, "static_yield_table_fits.nc")
    if os.path.exists(fp):
        fits = xr.open_dataset(fp).load()
    scene = {"sweeps": [{"protocol": "static_yield", "alpha": list(ALPHAS), "s_d": list(SDS)}]}
    fig = plot_scene("figX_power_law", static_yield=cube, scene=scene, fits=fits)
    save_figure(fig, os.path.join(out, "static_yield_power_law.pdf"),
                os.path.join(out, "static_yield_power_law.png"))
    return cube


def overshoot(out):
    """sigma_o^S (start-up overshoot extrapolated to gdot -> 0, fit_overshoot over the
    figS2c rates 1e-3 ... 10^-0.5) beside the direct sigma_y^S of the table tier."""
    _warm()
    load0 = _load()
    cube = xr.open_dataset(os.path.join(out, "static_yield_table.nc")).load()
    rates = 10.0 ** np.arange(-3.0, -0.5 + 1e-9, 0.5)
    lines = ["# Zero-rate stress overshoot against the direct static yield stress", "",
             "", "sigma_o^S: `fit_overshoot` (sigma_o = sigma_o^S + B gdot^n) over start-up "
             "runs at gdot = 1e-3 ... 10^-0.5 (step 10^0.5, default rtol, strain 5); "
             "direct: `static_yield_point` (tol 1e-4). All values minus sigma_y.", "",
             "| alpha | s_d | s_d/(sigma_c - sigma_y) | sigma_y^S direct | sigma_o^S | "
             "sigma_o^S - sigma_y^S | n |", "|---|---|---|---|---|---|---|"]
    for a in ALPHAS:
        for s in SDS:
            so = []
            for g in rates:
                so.append(float(hlcreep.overshoot(hlcreep.startup(a, s, float(g))).sigma_o))
            fo = hlcreep.fit_overshoot(xr.DataArray(np.array(so), dims="gdot",
                                                    coords={"gdot": rates}))
            sy = hlcreep.yield_stress(a)
            S = float(cube.sigma_y_s.sel(alpha=a, s_d=s))
            oS = float(fo.sigma_o_s)
            lines.append(f"| {a:g} | {s:g} | {s / (1 - sy):.3f} | {S - sy:.5f} | {oS - sy:.5f} "
                         f"+- {float(fo.sigma_o_s_err):.5f} | {oS - S:+.5f} | {float(fo.n):.2f} |")
            print(lines[-1], flush=True)
    lines[2] = (f"Command: `python benchmarks/static_yield.py overshoot` (after the table tier); "
                f"load average {load0:.2f} at start, {_load():.2f} at end.")
    md = "\n".join(lines) + "\n"
    with open(os.path.join(out, "static_yield_overshoot.md"), "w") as fh:
        fh.write(md)
    print(md)


def _creep_cube(alpha_sd, dsigmas, t_end=1e4):
    """Per-run creep results over (alpha, s_d, dsigma) as the pipeline's cube holds them."""
    runs = []
    for a, s in alpha_sd:
        for d in dsigmas:
            ds = hlcreep.creep(a, s, dsigma=float(d), t_end=t_end, rtol=1e-5, estimate_error=False)
            one = ds[["gdot", "dlngdot_dlnt", "gamma", "Gamma"]]
            per = {k: ((), ds.attrs[k]) for k in ("stop_reason", "gdot_steady", "sigma_y")}
            runs.append(one.assign(per).expand_dims(alpha=[a], s_d=[s], dsigma=[float(d)]))
    return xr.combine_by_coords(runs, join="outer", combine_attrs="drop", data_vars="minimal")


def figures(out):
    """fig2c, fig2d, figX_static_yield, figS1b, figS2d with the direct values, from the
    table tier's static-yield cube and creep / start-up sweeps made here (the pipeline's
    inputs at its default settings)."""
    from hlcreep import analysis
    from hlcreep.plotting import plot_scene, save_figure

    _warm()
    syc = xr.open_dataset(os.path.join(out, "static_yield_table.nc")).load()
    cube = _creep_cube([(a, s) for a in ALPHAS for s in SDS], DSIGMA_SWEEP)
    feat = analysis.features(cube)
    sy = xr.DataArray([hlcreep.yield_stress(a) for a in ALPHAS], dims="alpha",
                      coords={"alpha": list(ALPHAS)}, attrs=dict(units="sigma_c", long_name="sigma_y"))
    fits = analysis.fit_static_yield(feat.tau_f, sy)
    fits["sigma_y"] = sy
    rates = 10.0 ** np.arange(-3.0, -0.5 + 1e-9, 0.5)
    so = np.array([[[float(hlcreep.overshoot(hlcreep.startup(a, s, float(g))).sigma_o)
                     for g in rates] for s in SDS] for a in ALPHAS])
    fo = analysis.fit_overshoot(xr.DataArray(so, dims=("alpha", "s_d", "gdot"),
                                             coords={"alpha": list(ALPHAS), "s_d": list(SDS),
                                                     "gdot": rates}))
    fits = xr.merge([fits, fo[["sigma_o_s", "sigma_o_s_err"]]], combine_attrs="drop_conflicts")
    fits = analysis.merge_direct(fits, syc)
    sweep = {"protocol": "creep", "alpha": list(ALPHAS), "s_d": list(SDS),
             "dsigma": [float(d) for d in DSIGMA_SWEEP]}
    scenes = {
        "fig2c": {"sweeps": [dict(sweep, alpha=[0.3])], "plot": {"panel_alpha": 0.3}},
        "fig2d": {"sweeps": [sweep]},
        "figX_static_yield": {"sweeps": [sweep]},
        "figS2d": {"sweeps": [sweep, {"protocol": "startup", "alpha": list(ALPHAS),
                                      "s_d": list(SDS), "gdot": list(rates)}]},
    }
    for name, scene in scenes.items():
        fig = plot_scene(name, creep_features=feat, fits=fits, scene=scene, static_yield=syc)
        save_figure(fig, os.path.join(out, f"static_yield_{name}.pdf"),
                    os.path.join(out, f"static_yield_{name}.png"))
    d1 = np.round(np.arange(0.10, 0.28 + 1e-9, 0.02), 10)
    c1 = _creep_cube([(0.4, 0.26)], d1)
    pt = hlcreep.static_yield_point(0.4, 0.26, n_power=0)
    f1 = analysis.fit_static_yield(analysis.features(c1).tau_f, hlcreep.yield_stress(0.4))
    f1["sigma_y"] = xr.full_like(f1.sigma_y_s, hlcreep.yield_stress(0.4))
    f1 = analysis.merge_direct(f1, pt)
    fig = plot_scene("figS1b", creep=c1, fits=f1, scene={"sweeps": [
        {"protocol": "creep", "alpha": [0.4], "s_d": [0.26], "dsigma": [float(d) for d in d1]}]})
    save_figure(fig, os.path.join(out, "static_yield_figS1b.pdf"),
                os.path.join(out, "static_yield_figS1b.png"))
    fits.to_netcdf(os.path.join(out, "static_yield_fits_direct.nc"))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("tier", nargs="?", default="table",
                    choices=["table", "convergence", "deep", "overshoot", "figures", "all",
                             "render-convergence"])
    ap.add_argument("--out", default=OUTDIR)
    args = ap.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)
    if args.tier in ("table", "all"):
        table(args.out)
    if args.tier in ("convergence", "all"):
        convergence(args.out)
    if args.tier in ("overshoot", "all"):
        overshoot(args.out)
    if args.tier in ("figures", "all"):
        figures(args.out)
    if args.tier == "render-convergence":
        render_convergence(args.out)
    if args.tier in ("deep", "all"):
        deep(args.out)


if __name__ == "__main__":
    main()
