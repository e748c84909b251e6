"""Command-line interface: ``hlcreep creep|startup|first-activation|run|relaxation|recovery|
aged-creep|oscillatory|yield-stress|flow-curve|fit|warmup``.

Bad input exits non-zero with a one-line error; a run prints one progress line
when it starts and one when it ends (a default run takes milliseconds; the
paper scheme can take an hour, so its start line says what it will cost).
"""

import argparse
import inspect
import math
import os
import sys
import time

#: extensions --plot can write (matplotlib picks the format from it)
PLOT_FORMATS = (".png", ".pdf", ".svg")


class _Parser(argparse.ArgumentParser):
    """Argument errors in the one-line form of every other error (status 2)."""

    def error(self, message):
        where = self.prog.partition(" ")[2]
        self.exit(2, f"hlcreep: error: {where + ': ' if where else ''}{message}\n")


def _add_model(p):
    p.add_argument("--alpha", type=float, required=True, help="mechanical coupling alpha")
    p.add_argument("--sigma-c", type=float, default=1.0, help="local yield threshold (default 1)")
    p.add_argument("--G0", type=float, default=1.0, help="shear modulus (default 1)")
    p.add_argument("--tau", type=float, default=1.0, help="plastic relaxation time (default 1)")


def _add_numerics(p):
    p.add_argument("--tol", type=float, default=None,
                   help="relative accuracy wanted on the outputs (default 1e-3; the run refines "
                        "until its error estimate meets it)")
    p.add_argument("--rtol", type=float, default=None,
                   help="step tolerance, the expert's setting instead of --tol (no global "
                        "error control)")
    p.add_argument("--threads", type=int, default=None,
                   help="solves of an extrapolated attempt run side by side (default 2 on two "
                        "cores or more; 1 when running several hlcreep processes at once)")


def _numerics(args):
    """The solver keywords of --tol, --rtol and --threads that were given."""
    return {k: v for k, v in (("tol", args.tol), ("rtol", args.rtol), ("threads", args.threads))
            if v is not None}


def _add_creep_stress(p):
    """The imposed stress of a creep run (exactly one of the two) and its duration."""
    g = p.add_mutually_exclusive_group(required=True)
    g.add_argument("--dsigma", type=float, help="sigma_ext - sigma_y(alpha)")
    g.add_argument("--sigma-ext", type=float, help="applied stress")
    p.add_argument("--t-end", type=float, default=None,
                   help="final time, in the unit of --tau (default 1e4 tau)")


def _add_run(p, schemes=("fv", "paper")):
    p.add_argument("--s-d", type=float, required=True, help="width of the initial Gaussian (age proxy)")
    _add_numerics(p)
    if len(schemes) > 1:
        p.add_argument("--scheme", choices=schemes, default="fv",
                       help="fv: error-controlled default; paper: the paper's explicit Euler "
                            "baseline")
        p.add_argument("--N", type=int, default=None, help="paper scheme: grid points (default 8192)")
        p.add_argument("--dt", type=float, default=None, help="paper scheme: time step (default 1e-5)")
        p.add_argument("--max-wall", type=float, default=None,
                       help="paper scheme: kernel seconds the run may take (default 600); the "
                            "cost of a step is measured first and a longer run is refused "
                            "before it starts")
    else:
        p.add_argument("--scheme", choices=("fv", "paper"), default="fv",
                       help="fv only: the paper's explicit scheme has no first-activation split")
    _add_out(p)


def _add_out(p):
    p.add_argument("-o", "--output", default=None,
                   help="write the result to this netCDF file (its directory must exist)")
    p.add_argument("--plot", default=None,
                   help=f"save a plot of the run ({'/'.join(e[1:] for e in PLOT_FORMATS)})")
    p.add_argument("--force", action="store_true",
                   help="replace an existing -o / --plot file (refused otherwise)")


def _read_program(path, alpha=None):
    """(alpha, initial, stages, options) from a program file (YAML or JSON):

        alpha: 0.3
        initial: {type: Stationary, gdot: 0.1}     # or Gaussian {s_d, center}, or {file: run.nc}
        stages:
          - {type: Rest, t: 10}
          - {type: Stress, sigma: 0.35, t: 1000, until: [steady, arrest]}
        options: {sigma_c: 1, G0: 1, tau: 1}       # any keyword of hlcreep.run
    """
    import yaml

    import hlcreep

    with open(path) as fh:
        doc = yaml.safe_load(fh)
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: a program file is a mapping with alpha, initial and stages")
    unknown = set(doc) - {"alpha", "initial", "stages", "options"}
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {sorted(unknown)}; expected alpha, initial, "
                         "stages, options")
    alpha = doc.get("alpha") if alpha is None else alpha
    if alpha is None:
        raise ValueError(f"{path}: alpha is missing (give it in the file or with --alpha)")
    init = doc.get("initial")
    if not isinstance(init, dict):
        raise ValueError(f"{path}: initial must be a mapping, e.g. {{type: Gaussian, s_d: 0.28}}")
    if "file" in init:
        initial = hlcreep.open_results(init["file"])
    else:
        kinds = {"Gaussian": hlcreep.Gaussian, "Stationary": hlcreep.Stationary}
        kind = init.get("type")
        if kind not in kinds:
            raise ValueError(f"{path}: initial type must be one of {sorted(kinds)} (or give "
                             f"file: <run.nc>), got {kind!r}")
        try:
            initial = kinds[kind](**{k: v for k, v in init.items() if k != "type"})
        except TypeError as exc:
            raise ValueError(f"{path}: initial: {exc}") from None
    stages = doc.get("stages")
    if not isinstance(stages, list):
        raise ValueError(f"{path}: stages must be a list of stages")
    options = doc.get("options") or {}
    if not isinstance(options, dict):
        raise ValueError(f"{path}: options must be a mapping")
    from .model import check_finite

    return check_finite("alpha", alpha, positive=True), initial, stages, options


def _parser():
    ap = _Parser(prog="hlcreep", description=__doc__.splitlines()[0])
    from ._version import __version__

    ap.add_argument("--version", action="version", version=f"hlcreep {__version__}")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("creep", help="creep run (imposed stress)")
    _add_model(p)
    _add_run(p)
    _add_creep_stress(p)

    p = sub.add_parser("first-activation", help="creep run with the first-activation split (Eqs. 4-5)")
    _add_model(p)
    _add_run(p, schemes=("fv",))
    _add_creep_stress(p)

    p = sub.add_parser("startup", help="start-up run (imposed strain rate)")
    _add_model(p)
    _add_run(p)
    p.add_argument("--gdot", type=float, required=True, help="imposed strain rate")
    p.add_argument("--strain-end", type=float, default=5.0, help="final strain (default 5)")

    p = sub.add_parser("run", help="a loading program from a YAML/JSON file (format: the docs, The command line)")
    p.add_argument("program", help="file with alpha, initial and stages (YAML or JSON)")
    p.add_argument("--alpha", type=float, default=None, help="override the file's alpha")
    _add_numerics(p)
    _add_out(p)

    p = sub.add_parser("relaxation", help="start-up to a strain, then rest (stress relaxation)")
    _add_model(p)
    p.add_argument("--s-d", type=float, required=True, help="width of the initial Gaussian")
    p.add_argument("--gdot", type=float, required=True, help="rate of the start-up")
    p.add_argument("--strain", type=float, required=True, help="strain at which the rest starts")
    p.add_argument("--t-relax", type=float, required=True, help="duration of the rest [tau]")
    _add_numerics(p)
    _add_out(p)

    p = sub.add_parser("recovery", help="creep for a loading time, then the stress removed")
    _add_model(p)
    p.add_argument("--s-d", type=float, required=True, help="width of the initial Gaussian")
    p.add_argument("--sigma", type=float, required=True, help="applied stress")
    p.add_argument("--t-load", type=float, required=True, help="loading time [tau]")
    p.add_argument("--t-recover", type=float, required=True, help="recovery time [tau]")
    _add_numerics(p)
    _add_out(p)

    p = sub.add_parser("aged-creep", help="steady pre-shear, rest t_w, then creep")
    _add_model(p)
    p.add_argument("--sigma", type=float, required=True, help="creep stress")
    p.add_argument("--gdot-pre", type=float, required=True, help="rate of the pre-shear")
    p.add_argument("--t-w", type=float, required=True, help="waiting time at rest [tau]")
    p.add_argument("--t-pre", type=float, default=None,
                   help="pre-shear duration from a Gaussian (default: the steady state)")
    p.add_argument("--s-d", type=float, default=None, help="Gaussian width (with --t-pre)")
    p.add_argument("--t-creep", type=float, default=None,
                   help="longest creep time, in the unit of --tau (default 1e4 tau)")
    _add_numerics(p)
    _add_out(p)

    p = sub.add_parser("oscillatory", help="oscillatory shear: G', G'' per cycle")
    _add_model(p)
    amp = p.add_mutually_exclusive_group(required=True)
    amp.add_argument("--gamma0", type=float, help="strain amplitude (strain control)")
    amp.add_argument("--sigma0", type=float, help="stress amplitude (stress control)")
    p.add_argument("--omega", type=float, required=True, help="angular frequency [1/tau]")
    p.add_argument("--cycles", type=float, required=True, help="number of cycles")
    p.add_argument("--s-d", type=float, default=None,
                   help="start from a Gaussian of this width (default: the rest state, alpha > 1/2, "
                        "or the steady state at --gdot-pre)")
    p.add_argument("--gdot-pre", type=float, default=None, help="start from the steady state at this rate")
    _add_numerics(p)
    _add_out(p)

    p = sub.add_parser("yield-stress", help="dynamic yield stress sigma_y(alpha) (exact)")
    p.add_argument("--alpha", type=float, required=True,
                   help="mechanical coupling alpha (< sigma_c^2 / 2 for a yield stress)")
    p.add_argument("--sigma-c", type=float, default=1.0, help="local yield threshold (default 1)")

    p = sub.add_parser("flow-curve", help="exact stationary flow curve sigma(gdot)")
    _add_model(p)
    p.add_argument("--gdot-min", type=float, default=1e-8,
                   help="smallest strain rate, in the units of the model (default 1e-8)")
    p.add_argument("--gdot-max", type=float, default=10.0,
                   help="largest strain rate (default 10)")
    p.add_argument("--n", type=int, default=81,
                   help="number of rates, log-spaced from --gdot-min to --gdot-max (default 81)")
    _add_out(p)

    _add_fit(sub)
    _add_warmup(sub)
    return ap


# ----------------------------------------------------------------------------- warmup
WARMUP_DESCRIPTION = """\
Compile the numba kernels of every solver path into numba's on-disk cache by
running tiny runs of each, one after the other, and print one line per path with
its time and how many functions it compiled (none: they were in the cache).

The first process that runs a path compiles it (about a minute for all paths);
every later process loads the cache in about a second. Run this once per machine
(or per node, container image or cluster worker) before starting several hlcreep
processes at once, so that they do not all compile the same kernels side by side.
The cache lives in __pycache__ beside the kernel sources, or in NUMBA_CACHE_DIR if
set (a directory on a shared filesystem serves every node that sees it).
Concurrent warm-ups on one cache queue behind a lock; the later ones only load.
"""


def _add_warmup(sub):
    from .workflow.warmup import DEFAULT_PATHS, PATHS

    p = sub.add_parser("warmup", help="compile the numba kernels once, before work "
                                      "(per machine or cluster worker)",
                       description=WARMUP_DESCRIPTION,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--paths", nargs="+", default=None, metavar="NAME", choices=list(PATHS),
                   help=f"warm only these paths (default: {' '.join(DEFAULT_PATHS)}; "
                        f"also: {' '.join(n for n in PATHS if n not in DEFAULT_PATHS)})")
    p.add_argument("--list", action="store_true", help="list the paths and exit")
    p.add_argument("--marker", default=None, metavar="FILE",
                   help="after success, write this JSON file (atomically) with the cache key "
                        "and the times: the pipeline's proof that the cache is warm")


def _main_warmup(args):
    from .workflow import warmup

    if args.list:
        for name, path in warmup.PATHS.items():
            print(f"{name:<17} {'default' if path.default else 'extra  '}  {path.description}")
        return 0
    key = warmup.warmup_key()
    print(f"warmup key {key}, numba cache {warmup.cache_dir()}", flush=True)
    t0 = time.perf_counter()
    try:
        results = warmup.warm_up(args.paths, echo=lambda line: print(line, flush=True))
    except Exception as exc:  # a path that fails is a broken install: say which
        print(f"hlcreep: error: warm-up failed: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
    print(f"warmup total {time.perf_counter() - t0:.2f} s, "
          f"{sum(r.compiled for r in results)} functions compiled", flush=True)
    if args.marker:
        warmup.write_marker(args.marker, key, results)
    return 0


# ----------------------------------------------------------------------------- fit
def _add_fit(sub):
    p = sub.add_parser("fit", help="fit the model to measured curves (CSV, TRIOS or Anton Paar exports)",
                       description="Fit the HL model to measured creep, start-up or flow curves "
                                   "(docs/fitting.md). 'hlcreep fit KIND FILE' fits one data set; "
                                   "'hlcreep fit FILE FILE ...' (or KIND FILE FILE ...) fits several "
                                   "data sets of one sample together, the kind of each read off "
                                   "its columns (hlcreep.fit).")
    p.add_argument("inputs", nargs="+", metavar="[KIND] FILE",
                   help="optional kind (creep, startup, flow-curve), then one or more data files "
                        "(long-format CSV, TRIOS text export, Anton Paar CSV export)")
    p.add_argument("--free", nargs="+", default=None, metavar="NAME",
                   help="free parameters (default: alpha s_d sigma_c G0 tau; "
                        "flow curve: alpha sigma_c G0_tau)")
    p.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                   help="fix a parameter (user units); repeatable")
    p.add_argument("--x0", action="append", default=[], metavar="NAME=VALUE",
                   help="starting value of a free parameter; repeatable")
    p.add_argument("--observable", nargs="+", default=None, metavar="NAME",
                   help="creep: gdot (default), gamma, or both")
    p.add_argument("--noise-model", default=None, metavar="MODEL",
                   help="noise model of every observable: relative, absolute or mixed, or "
                        "OBS=MODEL[,OBS=MODEL] (default: relative for creep and flow curves, mixed "
                        "for start-up)")
    p.add_argument("--noise", default=None, metavar="LEVEL",
                   help="known noise level: relative (e.g. 0.03) or absolute (stress units) by the "
                        "noise model; mixed: S_REL,S_ABS (e.g. 0.02,0.5). Default: estimated")
    p.add_argument("--per-dataset", nargs="*", default=[], metavar="NAME",
                   help="joint fits: parameters with one value per data set (s_d)")
    p.add_argument("--profile", action="store_true",
                   help="profile-likelihood intervals for strongly correlated or poorly identified "
                        "parameters (costly for creep and start-up)")
    p.add_argument("--tol", type=float, default=None,
                   help="solver accuracy of the model runs (default: chosen by the fit)")
    p.add_argument("--units", action="append", default=[], metavar="COLUMN=UNIT",
                   help="units of a column that has none in the header; repeatable")
    p.add_argument("--no-elastic-step", action="store_true",
                   help="creep: the measured strain does not include the elastic step sigma/G0")
    p.add_argument("-o", "--output", default=None,
                   help="write the fit result to this netCDF file (its directory must exist)")
    p.add_argument("--plot", default=None,
                   help="save the plot of data, fit and residuals "
                        f"({'/'.join(e[1:] for e in PLOT_FORMATS)})")
    p.add_argument("--force", action="store_true",
                   help="replace an existing -o / --plot file (refused otherwise)")


def _pairs(items, option, number=True):
    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip() or not value.strip():
            raise ValueError(f"{option} expects NAME=VALUE, got {item!r}")
        if number:
            try:
                out[name.strip()] = float(value)
            except ValueError:
                raise ValueError(f"{option} {name.strip()}: {value!r} is not a number") from None
        else:
            out[name.strip()] = value.strip()
    return out


def _noise_args(args):
    """--noise-model and --noise -> (noise_model, noise) for the fit functions."""
    model = args.noise_model
    if model is not None and "=" in model:
        model = _pairs(model.split(","), "--noise-model", False)
    noise = args.noise
    if noise is not None:
        parts = noise.split(",")
        try:
            vals = [float(x) for x in parts]
        except ValueError:
            raise ValueError(f"--noise: {noise!r} is not a number (or S_REL,S_ABS)") from None
        if len(vals) > 2:
            raise ValueError(f"--noise: {noise!r}: give one level, or S_REL,S_ABS for a mixed model")
        noise = vals[0] if len(vals) == 1 else tuple(vals)
    return model, noise


def _fit(args):
    """Run ``hlcreep fit``; returns the result Dataset."""
    import hlcreep
    from .fitting import summary

    inputs = list(args.inputs)
    kinds = ("creep", "startup", "flow-curve", "flow_curve")
    kind = inputs.pop(0).replace("-", "_") if inputs[0] in kinds else None
    if not inputs:
        raise ValueError("no data file given (hlcreep fit [KIND] FILE [FILE ...])")
    model, noise = _noise_args(args)
    kw = dict(fixed=_pairs(args.fix, "--fix"), x0=_pairs(args.x0, "--x0"), noise=noise,
              noise_model=model, tol=args.tol)
    if args.free is not None:
        kw["free"] = tuple(args.free)
    if args.observable is not None:
        kw["observable"] = tuple(args.observable)
    units = _pairs(args.units, "--units", False)
    joint = kind is None or len(inputs) > 1
    label = " ".join(args.inputs)
    if joint:
        if args.per_dataset:
            kw["per_dataset"] = tuple(args.per_dataset)
        kw["elastic_step"] = not args.no_elastic_step
        kw["profile"] = args.profile
        data = [hlcreep.read_curves(f, kind=kind, units=units or None) for f in inputs] if kind else inputs
        if units and not kind:
            raise ValueError("--units needs the kind (hlcreep fit KIND FILE ...)")
        fn = hlcreep.fit
    else:
        if args.per_dataset:
            raise ValueError("--per-dataset applies to joint fits of several files only")
        data = hlcreep.read_curves(inputs[0], kind=kind, units=units or None)
        if kind == "creep":
            kw["elastic_step"] = not args.no_elastic_step
        elif args.no_elastic_step:
            raise ValueError("--no-elastic-step applies to creep fits only")
        if args.profile:
            kw["profile"] = True
        fn = {"creep": hlcreep.fit_creep, "startup": hlcreep.fit_startup,
              "flow_curve": hlcreep.fit_flow_curve}[kind]
    t0 = time.perf_counter()
    print(f"hlcreep fit {label} ...", file=sys.stderr, flush=True)
    ds = fn(data, **kw)
    a = ds.attrs
    print(summary(ds))
    if "model_comparison" in a:
        print(f"model comparison: {a['model_comparison']}")
    print(f"hlcreep fit {label}: {'converged' if a['success'] else 'NOT converged'} in "
          f"{time.perf_counter() - t0:.1f} s ({a['n_evaluations']} model runs, "
          f"{a['n_function_evaluations']} optimiser steps; {a['message']})",
          file=sys.stderr, flush=True)
    return ds


def _main_fit(args):
    try:
        output, plot = _check_targets(args)
        ds = _fit(args)
        if output:
            _write(ds, output, args.force)
        if plot:
            from .plotting.fit import save_fit_plot

            save_fit_plot(ds, plot)
            print(f"wrote {args.plot}", file=sys.stderr)
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"hlcreep: error: {exc}", file=sys.stderr)
        return 2
    return 0 if ds.attrs["success"] else 1


# ----------------------------------------------------------------------------- output files
def _check_target(path, option, force, extensions=None):
    """The file to write for ``option`` (checked before any work): its directory exists
    and is writable; an existing file is replaced only with --force, and only if it is
    a regular file (a symlink is followed to its target, which must be one); anything
    else (a directory, a device, a pipe) is refused.  ``extensions``: allowed suffixes."""
    if extensions is not None:
        ext = os.path.splitext(path)[1].lower()
        if ext not in extensions:
            raise ValueError(f"{option} {path}: the file name must end in one of "
                             f"{', '.join(extensions)} (got {ext or 'no extension'!r})")
    target = os.path.realpath(path) if os.path.islink(path) else os.path.abspath(path)
    if os.path.lexists(target) or os.path.islink(path):
        import stat

        try:
            mode = os.stat(target).st_mode
        except FileNotFoundError:  # a dangling symlink: write its target
            mode = None
        if mode is not None and not stat.S_ISREG(mode):
            raise ValueError(f"{option} {path}: exists and is not a regular file (a directory, "
                             "a device or a pipe); refusing to write to it")
        if mode is not None and not force:
            raise ValueError(f"{option} {path}: the file exists; pass --force to replace it")
    directory = os.path.dirname(target)
    if not os.path.isdir(directory):
        raise ValueError(f"{option} {path}: directory {os.path.dirname(path) or '.'} does not "
                         "exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise ValueError(f"{option} {path}: directory {os.path.dirname(path) or '.'} is not "
                         "writable")
    return target


def _check_targets(args):
    """(netCDF path, plot path) of the command, checked before the solve (None if not asked)."""
    out = getattr(args, "output", None)
    plot = getattr(args, "plot", None)
    force = getattr(args, "force", False)
    out = _check_target(out, "-o", force) if out else None
    plot = _check_target(plot, "--plot", force, PLOT_FORMATS) if plot else None
    if out and plot and out == plot:
        raise ValueError(f"-o and --plot name the same file {args.output}")
    return out, plot


def _write(ds, target, force):
    """Write the netCDF file to the checked target (:func:`_check_target`: an existing
    regular file only with --force).  A writer that takes ``overwrite=`` is told;
    one that does not replaces the file atomically by its rename, so nothing is
    unlinked beforehand (a failed write leaves the old file in place)."""
    import inspect

    from .results import write_netcdf

    if "overwrite" in inspect.signature(write_netcdf).parameters:
        write_netcdf(ds, target, overwrite=force)
    else:
        write_netcdf(ds, target)
    print(f"wrote {target}", file=sys.stderr)


def _plot(ds, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5, 3.8), constrained_layout=True)
    a = ds.attrs
    if a.get("protocol") == "startup":
        ax.plot(ds.gamma, ds.sigma)
        ax.set_xlabel(r"strain $\gamma$")
        ax.set_ylabel(r"stress $\sigma$ [$\sigma_c$]")
        ax.set_title(rf"start-up $\alpha$={a['alpha']:g}, $s_d$={a['s_d']:g}, "
                     rf"$\dot\gamma$={a['gdot']:g}", fontsize=9)
    else:
        ax.loglog(ds.t, ds.gdot, label=r"$\dot\gamma$")
        if "gdot_q" in ds:
            ax.loglog(ds.t, ds.gdot_q, "--", label=r"$\dot\gamma_q$")
            ax.legend()
        ax.set_xlabel(r"$t$ [$\tau$]")
        ax.set_ylabel(r"$\dot\gamma$ [$1/\tau$]")
        ax.set_title(rf"creep $\alpha$={a['alpha']:g}, $s_d$={a['s_d']:g}, "
                     rf"$\Delta\sigma$={a['dsigma']:.3g} ({a['stop_reason']})", fontsize=9)
        if "gamma" in ds:
            ins = ax.inset_axes([0.16, 0.56, 0.33, 0.33])
            ins.loglog(ds.t, ds.gamma, lw=1)
            ins.set_xlabel(r"$t$", fontsize=7)
            ins.set_ylabel(r"$\gamma$", fontsize=7)
            ins.tick_params(labelsize=6)
    fig.savefig(path, metadata={"CreationDate": None} if str(path).endswith(".pdf") else None)
    plt.close(fig)


def _paper_opts(args):
    return {k: v for k, v in (("N", args.N), ("dt", args.dt),
                              ("max_wall", getattr(args, "max_wall", None))) if v is not None}


def _paper_cost(args, opts):
    """What a paper-scheme run will cost, for its start line: the steps to t_end and the
    budget the run checks them against."""
    from .paper_scheme import run_paper_scheme
    from .protocols import T_END_TAU
    from .solver import DEFAULT_MAX_WALL

    sig = inspect.signature(run_paper_scheme).parameters
    N = opts.get("N", sig["N"].default)
    dt = opts.get("dt", sig["dt"].default) * args.tau
    if args.command == "startup":
        t_end = args.strain_end / args.gdot  # as hlcreep.startup takes it
    else:
        t_end = args.t_end if args.t_end is not None else T_END_TAU * args.tau
    return (f" (N = {N}, dt = {dt:.3g}: {math.ceil(t_end / dt):.3g} steps to t = {t_end:.4g}; "
            f"refused at once if a measured step says it exceeds max_wall = "
            f"{opts.get('max_wall', DEFAULT_MAX_WALL):g} s)")


def _run(args):
    import hlcreep

    if args.command == "yield-stress":
        print(f"{hlcreep.yield_stress(args.alpha, sigma_c=args.sigma_c):.15g}")
        return None
    if args.command in ("run", "relaxation", "recovery", "aged-creep", "oscillatory"):
        return _run_program(args, hlcreep)
    units = dict(sigma_c=args.sigma_c, G0=args.G0, tau=args.tau)
    if args.command == "flow-curve":
        import numpy as np

        from .model import check_finite

        if not args.n >= 1:
            raise ValueError(f"--n must be >= 1 (the number of rates), got {args.n}")
        lo = check_finite("--gdot-min", args.gdot_min, positive=True)
        hi = check_finite("--gdot-max", args.gdot_max, positive=True)
        if not lo < hi and not (args.n == 1 and lo == hi):
            raise ValueError(f"--gdot-min ({lo:g}) must be below --gdot-max ({hi:g})")
        ds = hlcreep.flow_curve(args.alpha, np.geomspace(lo, hi, args.n), **units)
        print(ds[["sigma", "Gamma"]].to_dataframe().to_string())
        return ds
    if args.command == "first-activation" and args.scheme != "fv":
        raise ValueError("--scheme paper: first-activation is implemented for the fv scheme "
                         "only (the paper's explicit scheme has no split into never-activated "
                         "and activated sites); drop --scheme")
    opts = _paper_opts(args) if args.scheme == "paper" else {}
    if args.scheme != "paper" and (getattr(args, "N", None) is not None
                                   or getattr(args, "dt", None) is not None):
        raise ValueError("--N and --dt apply to --scheme paper only")
    t0 = time.perf_counter()
    cost = _paper_cost(args, opts) if args.scheme == "paper" else ""
    print(f"hlcreep {args.command}: alpha={args.alpha:g} s_d={args.s_d:g} scheme={args.scheme}"
          f"{cost} ...", file=sys.stderr, flush=True)
    if args.command == "startup":
        ds = hlcreep.startup(args.alpha, args.s_d, args.gdot, strain_end=args.strain_end,
                             scheme=args.scheme, **_numerics(args), **units, **opts)
    else:
        fn = hlcreep.creep if args.command == "creep" else hlcreep.first_activation
        ds = fn(args.alpha, args.s_d, dsigma=args.dsigma, sigma_ext=args.sigma_ext,
                t_end=args.t_end, scheme=args.scheme, **_numerics(args), **units, **opts)
    a = ds.attrs
    print(f"hlcreep {args.command}: done in {time.perf_counter() - t0:.3f} s "
          f"(stop: {a.get('stop_reason')}, t_stop={a.get('t_stop', float('nan')):.4g}, "
          f"steps: {a.get('n_steps')}, cells: {a.get('n_cells', a.get('N'))}){_accuracy(a)}",
          file=sys.stderr, flush=True)
    return ds


def _accuracy(a):
    """What tol's control did, for the done line ("" without tol)."""
    if "tol" not in a:
        return ""
    met = {1: "met", 0: "NOT met", -1: "not checked"}.get(int(a.get("tol_met", -1)), "?")
    why = f" ({a['tol_stopped_by']})" if a.get("tol_stopped_by") else ""
    return (f"; tol {a['tol']:g} {met}{why}, estimated error {a.get('err_est_total', float('nan')):.2g}"
            f" after {a.get('tol_attempts', 1)} attempt(s)")


def _run_program(args, hlcreep):
    t0 = time.perf_counter()
    print(f"hlcreep {args.command}: ...", file=sys.stderr, flush=True)
    if args.command == "run":
        alpha, initial, stages, options = _read_program(args.program, args.alpha)
        numerics = _numerics(args)
        if "tol" in numerics or "rtol" in numerics:  # the command line's accuracy replaces
            options = {k: v for k, v in options.items() if k not in ("tol", "rtol")}
        options = options | numerics
        ds = hlcreep.run(alpha, initial, stages, **options)
    else:
        units = dict(sigma_c=args.sigma_c, G0=args.G0, tau=args.tau) | _numerics(args)
        if args.command == "relaxation":
            ds = hlcreep.relaxation(args.alpha, args.s_d, args.gdot, args.strain, args.t_relax,
                                    **units)
        elif args.command == "recovery":
            ds = hlcreep.recovery(args.alpha, args.s_d, args.sigma, args.t_load, args.t_recover,
                                  **units)
        elif args.command == "aged-creep":
            ds = hlcreep.aged_creep(args.alpha, args.sigma, gdot_pre=args.gdot_pre, t_pre=args.t_pre,
                                    t_w=args.t_w, s_d=args.s_d, t_creep=args.t_creep, **units)
        else:
            if args.s_d is not None:
                initial = hlcreep.Gaussian(args.s_d)
            else:
                initial = hlcreep.Stationary(args.gdot_pre or 0.0)
            ds = hlcreep.oscillatory(args.alpha, initial, gamma0=args.gamma0, sigma0=args.sigma0,
                                     omega=args.omega, cycles=args.cycles, **units)
    a = ds.attrs
    print(f"hlcreep {args.command}: done in {time.perf_counter() - t0:.3f} s "
          f"(stages ended: {a.get('stage_ends')}, steps: {a.get('n_steps')}, "
          f"cells: {a.get('n_cells')}){_accuracy(a)}", file=sys.stderr, flush=True)
    if args.command == "oscillatory":
        print(ds[["G_storage", "G_loss", "I3_I1"]].to_dataframe().to_string())
    return ds


def _plot_any(ds, path):
    if ds.attrs.get("protocol") == "oscillatory":
        from .plotting.programs import plot_lissajous

        fig = plot_lissajous(ds)
    else:
        from .plotting.programs import plot_program

        fig = plot_program(ds)
    fig.savefig(path, metadata={"CreationDate": None} if str(path).endswith(".pdf") else None)
    import matplotlib.pyplot as plt

    plt.close(fig)


def main(argv=None):
    args = _parser().parse_args(argv)
    if args.command == "fit":
        return _main_fit(args)
    if args.command == "warmup":
        return _main_warmup(args)
    try:
        output, plot = _check_targets(args)
        ds = _run(args)
        if ds is not None:
            if output:
                _write(ds, output, args.force)
            if plot:
                args.plot = plot
                if args.command == "flow-curve":
                    import matplotlib

                    matplotlib.use("Agg")
                    import matplotlib.pyplot as plt

                    fig, ax = plt.subplots(figsize=(5, 3.8), constrained_layout=True)
                    ax.semilogx(ds.gdot, ds.sigma)
                    ax.set_xlabel(r"$\dot\gamma$ [$1/\tau$]")
                    ax.set_ylabel(r"$\sigma$ [$\sigma_c$]")
                    fig.savefig(args.plot)
                    plt.close(fig)
                elif args.command in ("creep", "startup", "first-activation"):
                    _plot(ds, args.plot)
                else:
                    _plot_any(ds, args.plot)
                print(f"wrote {args.plot}", file=sys.stderr)
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"hlcreep: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
