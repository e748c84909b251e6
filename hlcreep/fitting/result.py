"""The fit result as an xarray Dataset (CF units and long names on every variable)."""

from __future__ import annotations

import math

import numpy as np
import xarray as xr

from .._version import __version__
from ..results import netcdf_safe
from .evaluate import fd_step
from .parameters import PARAMS, units_of
from .solve import BIAS_LIMIT, CORR_LIMIT

CHI2_RED = ("reduced chi^2 = sum_k r_k^2 / (N - p), r_k the residual of point k normalised by its "
            "noise model's standard deviation, N points, p free parameters")

IDENTIFIABILITY = (
    f"identifiable = 0 when the standard error exceeds the value, when the correlation with "
    f"another free parameter exceeds {CORR_LIMIT} in magnitude in the scale-free variables "
    "(alpha, s_d/sigma_c, sigma_c, G0, tau; correlation_scaled), or when the parameter ends on "
    "a bound of the search")



def _outcome(sol, stats, free, values, fitter):
    """(success, message, bias) of a fit: the optimiser converged to a finite cost, its
    message with the parameters on a bound and those the data do not identify, and the
    largest model-error bias of the last tolerance of the fitter's ladder."""
    not_ident = [n for n in free if not stats["identifiable"][n]]
    success = bool(sol.success) and sol.status > 0 and np.isfinite(sol.cost)
    message = str(sol.message)
    if stats["at_bound"]:
        message += "; on a bound of the search: " + ", ".join(
            f"{n} = {values[n]:.4g}" for n in stats["at_bound"])
    if not_ident:
        message += "; not identifiable from these data: " + ", ".join(not_ident)
    bias = fitter.ladder[-1]["bias_max"] if fitter.ladder else 0.0
    return success, message, bias

def build(fitter, kind, data, observables, stats, starts, extra_attrs):
    pb = fitter.pb
    sol = fitter.sol
    if kind == "flow_curve":
        tu = _time_of_rate(data["gdot"].attrs.get("units", ""))
    else:
        tu = data["t"].attrs.get("units", "")
    su = data[pb.imposed if kind == "creep" else "sigma"].attrs.get("units", "")
    free = list(pb.free)
    values, se = stats["values"], stats["se"]
    dv = {}
    for n in pb.names:
        status = "free" if n in free else "fixed"
        dv[n] = ((), float(values[n]), dict(units=units_of(n, su, tu), long_name=PARAMS[n][1],
                                            status=status))
        if n in free:
            dv[f"{n}_err"] = ((), se[n], dict(units=units_of(n, su, tu),
                                              long_name=f"standard error of {n} (linearised)"))
    if kind == "flow_curve":
        for known, other in (("G0", "tau"), ("tau", "G0")):
            if known in pb.fixed:
                v = values["G0_tau"] / pb.fixed[known]
                dv[known] = ((), pb.fixed[known], dict(units=units_of(known, su, tu),
                                                       long_name=PARAMS[known][1], status="fixed"))
                dv[other] = ((), v, dict(units=units_of(other, su, tu), long_name=PARAMS[other][1],
                                         status="derived: G0_tau / " + known))
                if "G0_tau" in free:
                    dv[f"{other}_err"] = ((), se["G0_tau"] / pb.fixed[known], dict(
                        units=units_of(other, su, tu), long_name=f"standard error of {other}"))
    else:
        rel, rel_err = fitter.s_d_rel(stats)
        dv["s_d_rel"] = ((), rel, dict(units="1", long_name="s_d / sigma_c (scale-free width)"))
        dv["s_d_rel_err"] = ((), rel_err, dict(units="1", long_name="standard error of s_d / sigma_c"))
    dv["identifiable"] = (("param",), np.array([int(stats["identifiable"][n]) for n in free], np.int8),
                          dict(units="1", long_name="whether the data determine the parameter",
                               flag_values=np.array([0, 1], np.int8),
                               flag_meanings="not_identifiable identifiable",
                               description=IDENTIFIABILITY))
    dv["correlation"] = (("param", "param2"), stats["corr"],
                         dict(units="1", long_name="correlation of the free parameters"))
    dv["correlation_scaled"] = (("param", "param2"), stats["corr_scaled"], dict(
        units="1", long_name="correlation in the scale-free variables (the s_d row is s_d/sigma_c)"))
    sy, sy_err = sigma_y_of(values, stats["cov_theta"], free)
    dv["sigma_y"] = ((), sy, dict(units=su, long_name="dynamic yield stress Sigma_y(alpha) sigma_c "
                                  "(the flow curve's limit at vanishing rate)", status="derived"))
    dv["sigma_y_err"] = ((), sy_err, dict(units=su, long_name="standard error of sigma_y (delta method)"))
    # data, model and residuals on the data's coordinates
    curves = pb.curves_out(sol.x, fitter.tol if kind != "flow_curve" else None)
    dims = data[observables[0]].dims
    normalised = pb.scatter(fitter.final_residuals)
    for o in observables:
        add_observable(dv, o, data[o], curves[o], normalised[o], fitter.specs[o],
                       stats["noise"][o], o in stats["noise_estimated_groups"])
    dv["chi2_red"] = ((), float(stats["chi2_red"]), dict(
        units="1", long_name="reduced chi^2", definition=CHI2_RED,
        description=("close to 1 by construction: noise levels estimated from the residuals"
                     if stats["noise_estimated"] else "with the given noise levels: a test of the model")))
    dv["n_points"] = ((), int(stats["n_points"]), dict(units="1", long_name="number of data points"))
    dv["dof"] = ((), int(stats["dof"]), dict(units="1", long_name="degrees of freedom N - p"))
    coords = {"param": ("param", np.array(free, dtype=object),
                        dict(long_name="free parameter")),
              "param2": ("param2", np.array(free, dtype=object), dict(long_name="free parameter"))}
    for d in dims:
        coords[d] = (d, data[d].values, dict(data[d].attrs))
    ds = xr.Dataset(dv, coords=coords)
    success, message, bias = _outcome(sol, stats, free, values, fitter)
    attrs = dict(
        kind=kind, source=data.attrs.get("source", ""), free=free,
        parameters={n: float(values[n]) for n in pb.names},
        parameter_errors={n: float(se[n]) for n in free},
        fixed={k: float(v) for k, v in pb.fixed.items()},
        observables=list(observables),
        noise_model="; ".join(
            f"{o}: {fitter.specs[o].describe(data[o].attrs.get('units', ''))}" for o in observables),
        noise_models={o: fitter.specs[o].model for o in observables},
        noise_levels={o: [math.nan if v is None else float(v) for v in stats["noise"][o]]
                      for o in observables},
        noise_estimated=int(stats["noise_estimated"]),
        success=int(success), message=message,
        n_evaluations=int(pb.ev.n_runs), n_failed_evaluations=int(pb.ev.n_failed),
        n_solver_warnings=int(pb.ev.n_warnings),
        n_function_evaluations=int(fitter.n_nfev), n_jacobian_evaluations=int(fitter.n_njev),
        n_restarts=len(starts), restarts=fitter.restarts, at_bound=list(stats["at_bound"]),
        wall_time=float(fitter.wall_time), solver_time=float(pb.ev.run_time),
        optimizer="scipy.optimize.least_squares (trf, bounds; alpha linear, scales in ln)",
        identifiability=IDENTIFIABILITY,
        hlcreep_version=__version__, Conventions="CF-1.10",
    )
    if kind == "flow_curve":
        attrs.update(
            solver_tolerance=0.0,
            solver_tolerance_description="exact stationary solution (closed form, root find to 1e-13)",
            determines=("a flow curve determines alpha, sigma_c and the product G0*tau only "
                        "(not s_d, and not G0 and tau separately)"))
    else:
        attrs.update(
            solver_tolerance=float(fitter.tol),
            solver_tolerance_description=(
                "rtol of the model runs at the optimum (estimate_error=False, outputs at the data "
                "times, no stop when steady); chosen so that the numerical error shifts no parameter by "
                f"more than {BIAS_LIMIT} standard errors (numerical_bias)"),
            tolerance_ladder=fitter.ladder, numerical_bias=float(bias),
            numerical_bias_description=(
                "max over parameters of |delta|/se, delta the linearised parameter shift caused by "
                "the change of the predictions from solver_tolerance to solver_tolerance/10"),
            fd_step=fd_step(fitter.tol),
            fd_description="forward differences in alpha (relative), ln s_d/sigma_c, "
                           "ln sigma_ext/sigma_c or ln G0 gdot tau/sigma_c (and ln t); "
                           "ln G0 and ln tau exact from the scaling where possible")
    attrs.update(extra_attrs)
    ds.attrs = {k: netcdf_safe(v) for k, v in attrs.items()}
    return ds


def add_observable(dv, o, data, fit, normalised, spec, levels, estimated, prefix="", dims=None):
    """Data, fit, residual, normalised residual and noise levels of observable ``o`` into ``dv``.

    The residual is ln(data/fit) for a relative noise model and data - fit
    otherwise; the normalised residual is the residual divided by the point's
    standard deviation (what the fit squares and sums)."""
    u = data.attrs.get("units", "")
    dims = dims or data.dims
    rel = spec.model == "relative"
    dv[f"{prefix}{o}"] = (dims, data.values, dict(data.attrs, long_name=data.attrs.get(
        "long_name", o) + " (data)"))
    dv[f"{prefix}{o}_fit"] = (dims, fit, dict(units=u, long_name=f"{o} of the fitted model"))
    with np.errstate(invalid="ignore", divide="ignore"):
        res = np.log(data.values / fit) if rel else data.values - fit
    dv[f"{prefix}{o}_residual"] = (dims, res, dict(
        units="1" if rel else u, long_name=(f"ln({o}_data / {o}_fit)" if rel else f"{o}_data - {o}_fit"),
        noise_model=spec.model))
    dv[f"{prefix}{o}_residual_normalised"] = (dims, normalised, dict(
        units="1", long_name=f"residual of {o} / its standard deviation ({spec.model} noise)",
        noise_model=spec.model))
    how = ", estimated from the residuals" if estimated and not spec.given else ", given"
    rel_v, abs_v = levels
    if spec.model in ("relative", "mixed"):
        dv[f"{prefix}noise_{o}"] = ((), float(rel_v), dict(
            units="1", long_name=f"relative noise s_rel of {o}" + how, noise_model=spec.model))
    if spec.model == "absolute":
        dv[f"{prefix}noise_{o}"] = ((), float(abs_v), dict(
            units=u, long_name=f"absolute noise s_abs of {o}" + how, noise_model=spec.model))
    if spec.model == "mixed":
        dv[f"{prefix}noise_{o}_floor"] = ((), float(abs_v), dict(
            units=u, long_name=f"absolute floor s_abs of the noise of {o}" + how,
            noise_model=spec.model))


def _time_of_rate(u):
    u = str(u).strip()
    for pre in ("1/", "/"):
        if u.startswith(pre):
            return u[len(pre):]
    return u[:-2] if u.endswith("-1") else ""


def summary(ds):
    """One line per parameter: value +- error (flags), for printing."""
    lines = []
    for n in list(ds["param"].values) + [n for n in ("alpha", "s_d", "sigma_c", "G0", "tau", "G0_tau",
                                                     "sigma_y")
                                         if n in ds and n not in ds["param"].values]:
        v = float(ds[n])
        u = ds[n].attrs.get("units", "")
        u = "" if u == "1" else u
        if f"{n}_err" in ds:
            e = float(ds[f"{n}_err"])
            flag = ""
            if n in ds["param"].values and not int(ds["identifiable"].sel(param=n)):
                flag = "  NOT IDENTIFIABLE"
            elif n not in ds["param"].values:
                flag = f"  ({ds[n].attrs.get('status', '')})"
            if f"{n}_lo" in ds:
                flag += (f"  [{float(ds[f'{n}_lo']):.5g}, {float(ds[f'{n}_hi']):.5g}] profile interval "
                         "(the analogue of +-2 SE)")
            lines.append(f"{n:8s} = {v:.5g} +- {e:.2g} {u}".rstrip() + flag)
        else:
            lines.append(f"{n:8s} = {v:.5g} {u} ({ds[n].attrs.get('status', 'fixed')})")
    if "s_d_rel" in ds and math.isfinite(float(ds["s_d_rel"])):
        lines.append(f"s_d/sigma_c = {float(ds['s_d_rel']):.4g} +- {float(ds['s_d_rel_err']):.2g}")
    return "\n".join(lines)


def sigma_y_of(values, cov, free):
    """The dynamic yield stress sigma_y = Sigma_y(alpha) sigma_c and its standard error.

    Sigma_y(alpha) is the scale-free yield stress of the exact flow curve
    (:func:`hlcreep.yield_stress`; zero for alpha >= 1/2); the error by the
    delta method in (alpha, ln sigma_c), d Sigma_y/d alpha by central differences."""
    from ..stationary import yield_stress

    a, sc = values["alpha"], values["sigma_c"]
    if not a < 0.5:
        return 0.0, math.nan
    sy = yield_stress(a) * sc
    h = 1e-6
    dsy = (yield_stress(min(a + h, 0.4999999)) - yield_stress(a - h)) / (2 * h) * sc
    g = np.zeros(len(free))
    if "alpha" in free:
        g[free.index("alpha")] = dsy
    if "sigma_c" in free:
        g[free.index("sigma_c")] = sy  # d sigma_y / d ln sigma_c
    with np.errstate(invalid="ignore"):
        var = float(g @ cov @ g) if np.all(np.isfinite(cov[np.ix_(g != 0, g != 0)])) else math.inf
    return float(sy), math.sqrt(var) if var >= 0 else math.nan


def _parameter_block(fitter, stats, names, su, tu, long_names):
    """The parameter variables shared by every result layout."""
    free = list(fitter.pb.free)
    values, se = stats["values"], stats["se"]
    dv = {}
    for n in names:
        status = "free" if n in free else "fixed"
        base = "s_d" if n.startswith("s_d_") else n
        dv[n] = ((), float(values[n]), dict(units=units_of(base, su, tu), long_name=long_names.get(
            n, PARAMS[base][1]), status=status))
        if n in free:
            dv[f"{n}_err"] = ((), se[n], dict(units=units_of(base, su, tu),
                                              long_name=f"standard error of {n} (linearised)"))
    dv["identifiable"] = (("param",), np.array([int(stats["identifiable"][n]) for n in free], np.int8),
                          dict(units="1", long_name="whether the data determine the parameter",
                               flag_values=np.array([0, 1], np.int8),
                               flag_meanings="not_identifiable identifiable",
                               description=IDENTIFIABILITY))
    dv["correlation"] = (("param", "param2"), stats["corr"],
                         dict(units="1", long_name="correlation of the free parameters"))
    dv["correlation_scaled"] = (("param", "param2"), stats["corr_scaled"], dict(
        units="1", long_name="correlation in the scale-free variables (the s_d rows are s_d/sigma_c)"))
    if "alpha" in values and "sigma_c" in values:
        sy, sy_err = sigma_y_of(values, stats["cov_theta"], free)
        dv["sigma_y"] = ((), sy, dict(units=su, long_name="dynamic yield stress Sigma_y(alpha) sigma_c "
                                      "(the flow curve's limit at vanishing rate)", status="derived"))
        dv["sigma_y_err"] = ((), sy_err, dict(units=su, long_name="standard error of sigma_y (delta method)"))
    return dv


def build_joint(fitter, datasets, labels, stats, starts, su, tu, per_dataset, elastic_step=True):
    """The result Dataset of a joint fit (:func:`hlcreep.fit`)."""
    jp = fitter.pb
    sol = fitter.sol
    free = list(jp.free)
    values, se = stats["values"], stats["se"]
    long_names = {n: f"{PARAMS['s_d'][1]} of data set {n[4:]}" for n in jp.names if n.startswith("s_d_")}
    dv = _parameter_block(fitter, stats, jp.names, su, tu, long_names)
    for n in jp.names:
        if n == "s_d" or n.startswith("s_d_"):
            rel, rel_err = fitter.s_d_rel(stats, n)
            dv[f"{n}_rel"] = ((), rel, dict(units="1", long_name=f"{n} / sigma_c (scale-free width)"))
            dv[f"{n}_rel_err"] = ((), rel_err, dict(units="1", long_name=f"standard error of {n} / sigma_c"))
    if "G0" in jp.names and "tau" in jp.names:
        gt = values["G0"] * values["tau"]
        cov = stats["cov_theta"]
        idx = [free.index(n) for n in ("G0", "tau") if n in free]
        var = float(cov[np.ix_(idx, idx)].sum()) if idx else 0.0
        dv["G0_tau"] = ((), gt, dict(units=units_of("G0_tau", su, tu), long_name=PARAMS["G0_tau"][1],
                                     status="derived: G0 tau"))
        dv["G0_tau_err"] = ((), gt * math.sqrt(var) if var >= 0 else math.nan, dict(
            units=units_of("G0_tau", su, tu), long_name="standard error of G0_tau (delta method)"))
    coords = {"param": ("param", np.array(free, dtype=object), dict(long_name="free parameter")),
              "param2": ("param2", np.array(free, dtype=object), dict(long_name="free parameter"))}
    info = []
    for i, ((kind, data), lab, pb) in enumerate(zip(datasets, labels, jp.subs)):
        th = jp._sub_theta(sol.x, i)
        curves = pb.curves_out(th, fitter.tol if not pb.exact else None)
        normalised = pb.scatter(jp.part(fitter.final_residuals, i))
        for o in pb.observables:
            g = f"{lab}_{o}"
            dims = tuple(f"{lab}_{d}" for d in data[o].dims)
            add_observable(dv, o, data[o], curves[o], normalised[o], fitter.specs[g],
                           stats["noise"][g], g in stats["noise_estimated_groups"],
                           prefix=f"{lab}_", dims=dims)
        for d in data[pb.observables[0]].dims:
            coords[f"{lab}_{d}"] = (f"{lab}_{d}", data[d].values, dict(data[d].attrs))
        info.append(dict(prefix=f"{lab}_", kind=kind, source=str(data.attrs.get("source", "")),
                         observables=list(pb.observables), n_points=int(pb.Y.size)))
    dv["chi2_red"] = ((), float(stats["chi2_red"]), dict(
        units="1", long_name="reduced chi^2", definition=CHI2_RED,
        description=("close to 1 by construction: noise levels estimated from the residuals"
                     if stats["noise_estimated"] else "with the given noise levels: a test of the model")))
    dv["n_points"] = ((), int(stats["n_points"]), dict(units="1", long_name="number of data points"))
    dv["dof"] = ((), int(stats["dof"]), dict(units="1", long_name="degrees of freedom N - p"))
    ds = xr.Dataset(dv, coords=coords)
    success, message, bias = _outcome(sol, stats, free, values, fitter)
    units = {o: datasets[i][1][o].attrs.get("units", "") for i, pb in enumerate(jp.subs)
             for o in pb.observables}
    attrs = dict(
        kind="joint", free=free, per_dataset=list(per_dataset or ()),
        datasets=info, source="; ".join(d["source"] for d in info),
        parameters={n: float(values[n]) for n in jp.names},
        parameter_errors={n: float(se[n]) for n in free},
        fixed={k: float(v) for k, v in jp.fixed.items()},
        shared=("alpha, sigma_c, G0 and tau are shared by every data set; s_d is "
                + ("one per creep or start-up data set (s_d_<i>)" if "s_d" in (per_dataset or ())
                   else "shared") + "; a flow curve determines alpha, sigma_c and G0*tau only"),
        noise_model="; ".join(f"{g}: {sp.describe(units[g.split('_', 1)[1]])}"
                              for g, sp in fitter.specs.items()),
        noise_models={g: sp.model for g, sp in fitter.specs.items()},
        noise_levels={g: [math.nan if v is None else float(v) for v in stats["noise"][g]]
                      for g in fitter.specs},
        noise_estimated=int(stats["noise_estimated"]),
        success=int(success), message=message,
        n_evaluations=int(jp.subs[0].ev.n_runs), n_failed_evaluations=int(jp.subs[0].ev.n_failed),
        n_function_evaluations=int(fitter.n_nfev), n_jacobian_evaluations=int(fitter.n_njev),
        n_reweights=int(fitter.reweights),
        n_restarts=len(starts), restarts=fitter.restarts, at_bound=list(stats["at_bound"]),
        wall_time=float(fitter.wall_time), solver_time=float(jp.subs[0].ev.run_time),
        optimizer="scipy.optimize.least_squares (trf, bounds; alpha linear, scales in ln)",
        identifiability=IDENTIFIABILITY,
        solver_tolerance=float(fitter.tol), tolerance_ladder=fitter.ladder, numerical_bias=float(bias),
        elastic_step=int(elastic_step),
        time_units=tu, stress_units=su,
        hlcreep_version=__version__, Conventions="CF-1.10",
    )
    ds.attrs = {k: netcdf_safe(v) for k, v in attrs.items()}
    return ds
