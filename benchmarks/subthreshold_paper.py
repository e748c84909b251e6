"""Below the static yield stress: the paper's explicit scheme against the default solver.

Liu, Martens & Barrat (PRL 120, 028004, 2018, supplement Fig. S1b) report that
creep curves below sigma_y^S "vanish exponentially in time".  This benchmark runs
one sub-threshold point (default alpha 0.4, s_d 0.26, dsigma 0.18; the direct
sigma_y^S - sigma_y there is 0.1962) with

* the paper's scheme (``hlcreep.creep(..., scheme="paper")``: explicit Euler on a
  uniform grid of N cells over [-5, 5), tanh theta and Gaussian delta about two
  cells wide) at N = 8192, dt = 1e-5 (the paper's settings) and on coarser grids
  with dt scaled like ds^2 (same dt/ds^2 as the paper), to show the trend with N;
* the default solver (sharp theta and delta, a mesh refined to follow the
  absorbing layer) at rtol 1e-6, until Gamma falls below 1e-12.

For each run it measures the decay law over the last decade of the run: the local
exponent nu = -d ln gdot / d ln t (a power law t^-nu has constant nu; an
exponential exp(-t/t_d) has nu = t/t_d, growing linearly) and the e-folding time
t_d = -1 / (d ln gdot / dt); and the width of the absorbing layer beyond sigma_c,
sqrt(alpha Gamma), against the paper scheme's cell width ds = 10/N.

Writes ``results/benchmarks/subthreshold_paper.{md,nc,png,pdf}``.

    python benchmarks/subthreshold_paper.py            # N = 1024 ... 8192, ~15 min on one core
    python benchmarks/subthreshold_paper.py --quick    # N = 1024, 2048, ~1.5 min
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import OUTDIR  # noqa: E402

import hlcreep  # noqa: E402
import hlcreep.solver  # noqa: E402,F401

PAPER_N = 8192
PAPER_DT = 1.0e-5
L_PAPER = 5.0
#: horizon of each paper-scheme run (steps = t_end / dt; ~12 us/step at N = 8192).  Not
#: beyond ~600: the density in |s| > sigma_c decays like exp(-t/tau) there, and past
#: t ~ 700 it is subnormal (< 2e-308), which slows the explicit kernel down many times
T_END = {8192: 300.0, 4096: 600.0, 2048: 600.0, 1024: 600.0}


def paper_dt(N):
    """dt at the paper's dt/ds^2 ratio (the paper: N = 8192, dt = 1e-5)."""
    return PAPER_DT * (PAPER_N / N) ** 2


def local_exponent(t, g):
    """nu = -d ln g / d ln t by centred differences on the (log-spaced) samples."""
    ok = np.isfinite(g) & (g > 0)
    t, g = t[ok], g[ok]
    x, y = np.log(t), np.log(g)
    nu = -np.gradient(y, x)
    return t, g, nu


def decay_law(t, g, frac=10.0):
    """Over the last decade t in [t_end/frac, t_end]: the power-law exponent (OLS of
    -ln g on ln t), the e-folding time (OLS of -ln g on t), the rms residual of each,
    and nu at both ends of the window."""
    t, g, nu = local_exponent(t, g)
    if t.size < 5:
        return dict(nu_start=np.nan, nu_end=np.nan, p_exp=np.nan, t_d=np.nan,
                    rms_power=np.nan, rms_exp=np.nan, window=(np.nan, np.nan))
    sel = t >= t[-1] / frac
    x, lt, y = np.log(t[sel]), t[sel], np.log(g[sel])
    cp = np.polyfit(x, y, 1)
    ce = np.polyfit(lt, y, 1)
    rp = np.sqrt(np.mean((np.polyval(cp, x) - y) ** 2))
    re = np.sqrt(np.mean((np.polyval(ce, lt) - y) ** 2))
    return dict(nu_start=float(nu[sel][0]), nu_end=float(nu[-1]), p_exp=float(-cp[0]),
                t_d=float(-1.0 / ce[0]) if ce[0] < 0 else np.inf,
                rms_power=float(rp), rms_exp=float(re), window=(float(t[sel][0]), float(t[-1])))


def run_fv(alpha, s_d, dsigma, rtol):
    t0 = time.perf_counter()
    ds = hlcreep.creep(alpha, s_d, dsigma=dsigma, t_end=1.0e8, rtol=rtol, estimate_error=False)
    return ds, time.perf_counter() - t0


def run_paper(alpha, s_d, dsigma, N, step_cells=None):
    from hlcreep.paper_scheme import PaperSchemeError

    dt = paper_dt(N)
    extra = {} if step_cells is None else {"xi2": 1.0 / (step_cells * 2 * L_PAPER / N)}
    t_end = T_END.get(N, 1.0e3)
    times = hlcreep.solver.output_times(t_end, 50)
    t0 = time.perf_counter()
    status = "t_end"
    try:
        # the long explicit runs are what this benchmark measures: no wall budget
        ds = hlcreep.creep(alpha, s_d, dsigma=dsigma, t_end=t_end, times=times, scheme="paper",
                           N=N, dt=dt, L=L_PAPER, max_wall=1e9, **extra)
    except PaperSchemeError as err:  # keep what was computed before the guard stopped it
        import xarray as xr

        r = err.result
        ds = xr.Dataset({k: ("t", np.asarray(r[k])) for k in ("gdot", "Gamma", "gamma")},
                        coords={"t": np.asarray(r["t"])})
        status = f"stopped at t={err.t_reached:.4g}: {err}"
    return ds, time.perf_counter() - t0, dt, t_end, status


def layer_crossing(t, Gamma, alpha, width):
    """First time at which the layer width sqrt(alpha Gamma) falls below ``width``."""
    ok = np.isfinite(Gamma) & (Gamma > 0)
    ell = np.sqrt(alpha * Gamma[ok])
    below = np.flatnonzero(ell < width)
    return float(t[ok][below[0]]) if below.size else np.nan


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--alpha", type=float, default=0.4)
    ap.add_argument("--s-d", type=float, default=0.26)
    ap.add_argument("--dsigma", type=float, default=0.18)
    ap.add_argument("--rtol", type=float, default=1.0e-6, help="default solver's rtol")
    ap.add_argument("--N", type=int, nargs="*", default=None,
                    help="paper-scheme grid sizes (default 1024 2048 4096 8192)")
    ap.add_argument("--quick", action="store_true", help="N = 1024, 2048 only")
    ap.add_argument("--step-cells", type=float, default=None,
                    help="width of the tanh step of theta in cells, xi2 = 1/(width ds) "
                         "(default: the scheme's 2 cells, xi2 = 1/(2 ds)); 0.01 is a sharp step")
    ap.add_argument("--out", default=OUTDIR)
    args = ap.parse_args(argv)
    Ns = args.N or ([1024, 2048] if args.quick else [1024, 2048, 4096, 8192])
    a, s, d = args.alpha, args.s_d, args.dsigma
    os.makedirs(args.out, exist_ok=True)
    load = os.getloadavg()
    hlcreep.creep(0.3, 0.28, dsigma=0.2)  # compile / load the numba cache, untimed
    hlcreep.creep(a, s, dsigma=d, t_end=1.0, scheme="paper", N=64, dt=1e-3)

    fv, w_fv = run_fv(a, s, d, args.rtol)
    rows = []
    t_fv, g_fv = fv.t.values, fv.gdot.values
    law = decay_law(t_fv, g_fv)
    rows.append(dict(scheme=f"default (sharp), rtol {args.rtol:g}", N=fv.attrs["n_cells"],
                     ds=fv.attrs["h_min"], dt="adaptive", t_end=fv.attrs["t_stop"],
                     wall=w_fv, status=fv.attrs["stop_reason"], law=law, t_cross=np.nan,
                     g_at=dict()))
    curves = {"default": (t_fv, g_fv, fv.Gamma.values)}
    for N in Ns:
        ds_p, w, dt, t_end, status = run_paper(a, s, d, N, args.step_cells)
        t, g, G = ds_p.t.values, ds_p.gdot.values, ds_p.Gamma.values
        cell = 2 * L_PAPER / N
        law = decay_law(t, g)
        label = "paper (explicit, smoothed)" if args.step_cells is None else \
            f"paper, theta step {args.step_cells:g} cells"
        rows.append(dict(scheme=label, N=N, ds=cell, dt=dt, t_end=t_end,
                         wall=w, status=status, law=law,
                         t_cross=layer_crossing(t_fv, fv.Gamma.values, a, cell)))
        curves[f"paper N={N}"] = (t, g, G)
        print(f"N={N}: {w:.1f} s, law {law}", flush=True)

    # gdot of each scheme at common times, against the default solver
    probe = [10.0, 100.0, 300.0, 1e3, 1e4]
    lines = [
        f"# Sub-threshold creep: paper scheme vs default solver (alpha {a:g}, s_d {s:g}, "
        f"dsigma {d:g})", "",
        f"Command: `python benchmarks/subthreshold_paper.py {' '.join(sys.argv[1:] if argv is None else argv)}`; "
        f"load average at start {load[0]:.2f} (2 cores).", "",
        "Decay law over the last decade of each run: nu = -d ln gdot/d ln t at its start "
        "and end (a power law keeps nu constant, an exponential has nu = t/t_d); the OLS "
        "power-law exponent and e-folding time over that decade with their rms residuals "
        "in ln gdot; t_cross: when the default solver's layer width sqrt(alpha Gamma) "
        "falls below the paper scheme's cell width ds = 10/N.", "",
        "| scheme | N (cells) | ds (h_min) | dt | run to t | wall [s] | window | nu start | nu end "
        "| power-law exponent (rms) | e-folding time (rms) | t_cross |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        law = r["law"]
        dt_txt = r["dt"] if isinstance(r["dt"], str) else f"{r['dt']:.3g}"
        lines.append(
            f"| {r['scheme']} | {r['N']} | {r['ds']:.3g} | {dt_txt} "
            f"| {r['t_end']:.3g} ({r['status'][:40]}) | {r['wall']:.1f} "
            f"| [{law['window'][0]:.3g}, {law['window'][1]:.3g}] | {law['nu_start']:.3f} "
            f"| {law['nu_end']:.3f} | {law['p_exp']:.3f} ({law['rms_power']:.2g}) "
            f"| {law['t_d']:.4g} ({law['rms_exp']:.2g}) | {r['t_cross']:.3g} |")
    lines += ["", "gdot at fixed times (ratio to the default solver in brackets):", "",
              "| t | " + " | ".join(curves) + " |", "|---|" + "---|" * len(curves)]
    for tp in probe:
        vals = []
        g0 = np.interp(np.log(tp), np.log(t_fv), np.log(np.where(g_fv > 0, g_fv, np.nan)))
        for name, (t, g, _) in curves.items():
            if tp > t[np.isfinite(g)].max() or tp < t.min():
                vals.append("")
                continue
            ok = np.isfinite(g) & (g > 0)
            gv = np.exp(np.interp(np.log(tp), np.log(t[ok]), np.log(g[ok])))
            vals.append(f"{gv:.3e} ({gv / np.exp(g0):.3g})")
        lines.append(f"| {tp:g} | " + " | ".join(vals) + " |")
    md = "\n".join(lines) + "\n"
    with open(os.path.join(args.out, "subthreshold_paper.md"), "w") as fh:
        fh.write(md)
    print(md)

    import xarray as xr

    data = {}
    for name, (t, g, G) in curves.items():
        key = name.replace(" ", "_").replace("=", "")
        data[f"gdot_{key}"] = xr.DataArray(g, dims=f"t_{key}", coords={f"t_{key}": t},
                                           attrs=dict(units="1/tau", long_name=f"strain rate, {name}",
                                                      description="creep strain rate"))
        data[f"Gamma_{key}"] = xr.DataArray(G, dims=f"t_{key}", coords={f"t_{key}": t},
                                            attrs=dict(units="1/tau", long_name=f"yield rate, {name}",
                                                       description="Gamma = int_{|s|>1} P ds / tau"))
    out = xr.Dataset(data, attrs=dict(alpha=a, s_d=s, dsigma=d, rtol=args.rtol,
                                      command=" ".join(["benchmarks/subthreshold_paper.py"] + (argv or sys.argv[1:]))))
    for name in out.coords:
        out[name].attrs.update(units="tau", long_name="time")
    out.to_netcdf(os.path.join(args.out, "subthreshold_paper.nc"))

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 3.8), layout="constrained")
    for i, (name, (t, g, G)) in enumerate(curves.items()):
        tt, gg, nu = local_exponent(t, g)
        style = dict(color="k", lw=1.6) if name == "default" else dict(color=f"C{i}", lw=0.9)
        ax.loglog(tt, gg, label=name, **style)
        ax2.semilogx(tt, nu, **style)
    tt = np.geomspace(10, 1e6, 2)
    ax.loglog(tt, 3e-4 * tt**-2.0 * 10, "k:", lw=0.8, label=r"$\propto t^{-2}$")
    ax.set_xlabel(r"$t\ [\tau]$")
    ax.set_ylabel(r"$\dot\gamma\ [1/\tau]$")
    ax.set_ylim(1e-14, 1e-1)
    ax.legend(fontsize=7, frameon=False)
    ax.set_title(rf"$\alpha={a:g}$, $s_d={s:g}$, $\Delta\sigma={d:g}$ (below $\sigma_y^S$)",
                 fontsize=9)
    ax2.axhline(2.0, color="0.6", lw=0.6, ls=":")
    ax2.set_ylim(0, 4)
    ax2.set_xlabel(r"$t\ [\tau]$")
    ax2.set_ylabel(r"$\nu=-d\ln\dot\gamma/d\ln t$")
    for ext in ("png", "pdf"):
        fig.savefig(os.path.join(args.out, f"subthreshold_paper.{ext}"), dpi=150,
                    metadata={"CreationDate": None} if ext == "pdf" else {"Software": None})
    return rows


if __name__ == "__main__":
    main()
