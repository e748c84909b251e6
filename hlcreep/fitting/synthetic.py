"""Synthetic measured curves from the model at known parameters, with seeded noise.

Used by the sample data file, the coverage benchmark and the tests; also handy
to try a fit set-up before measuring.  The curves are the model's (tight
tolerance, no early stop) at exactly the requested times, in the layout of
:func:`hlcreep.read_curves`; noise is multiplicative Gaussian for gdot and gamma,
``y = y_model (1 + noise e)``, and additive for sigma, ``y = y_model + noise e``,
with e ~ N(0, 1) independent per point.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

from .._version import __version__

#: tolerance of the synthetic curves: their numerical error (creep ~1e-6, start-up ~4e-7
#: of sigma_c) is far below any noise; start-up at 1e-8 would cost ~2 s per curve
TOL_SYNTHETIC = 1.0e-8
TOL_SYNTHETIC_STARTUP = 1.0e-7


def synthetic_creep(params, sigma_ext, t, *, noise=0.0, seed=None, tol=TOL_SYNTHETIC,
                    stress_units="Pa", time_units="s"):
    """Creep curves gdot(t) and gamma(t) (elastic step included) at stresses ``sigma_ext``.

    ``params``: alpha (dimensionless), s_d, sigma_c, G0, tau in user units."""
    p = {k: float(params[k]) for k in ("alpha", "s_d", "sigma_c", "G0", "tau")}
    from ..protocols import creep

    sigma_ext = np.asarray(sigma_ext, float)
    t = np.asarray(t, float)
    sc, G0, tau = p["sigma_c"], p["G0"], p["tau"]
    gdot = np.empty((sigma_ext.size, t.size))
    gamma = np.empty_like(gdot)
    for i, s in enumerate(sigma_ext):
        ds = creep(p["alpha"], p["s_d"] / sc, sigma_ext=s / sc, times=t / tau, t_end=t[-1] / tau,
                   rtol=tol, estimate_error=False, stop_on_steady=False, stop_on_arrest=False)
        gdot[i] = ds["gdot"].values * sc / (G0 * tau)
        gamma[i] = (ds["gamma"].values + s / sc) * sc / G0
    rng = np.random.default_rng(seed)
    if noise:
        gdot = gdot * (1.0 + noise * rng.standard_normal(gdot.shape))
        gamma = gamma * (1.0 + noise * rng.standard_normal(gamma.shape))
    ru = f"1/{time_units}"
    return _dataset("creep", {"gdot": (gdot, ru, "shear rate"),
                              "gamma": (gamma, "1", "shear strain since the stress step (elastic step included)")},
                    {"sigma_ext": (sigma_ext, stress_units, "imposed shear stress"),
                     "t": (t, time_units, "time since the stress step")}, p, noise, seed, tol,
                    stress_units, time_units)


def synthetic_startup(params, gdot, t, *, noise=0.0, seed=None, tol=TOL_SYNTHETIC_STARTUP,
                      stress_units="Pa", time_units="s", relative=False, floor=0.0):
    """Start-up curves sigma(t) at imposed rates ``gdot``; ``t`` is one time array for all
    rates or a list of one array per rate (the Dataset then holds their union).

    Noise: ``sigma_model + noise e`` (absolute, the default) or, with
    ``relative=True``, ``sigma_model (1 + noise e1) + floor e2`` (relative accuracy
    plus the floor of the torque resolution)."""
    p = {k: float(params[k]) for k in ("alpha", "s_d", "sigma_c", "G0", "tau")}
    from ..protocols import startup

    gdot = np.asarray(gdot, float)
    ts = [np.asarray(t, float)] * gdot.size if np.ndim(t[0]) == 0 else [np.asarray(x, float) for x in t]
    t_all = np.unique(np.concatenate(ts))
    sc, G0, tau = p["sigma_c"], p["G0"], p["tau"]
    sigma = np.full((gdot.size, t_all.size), np.nan)
    rng = np.random.default_rng(seed)
    for i, (g, ti) in enumerate(zip(gdot, ts)):
        ds = startup(p["alpha"], p["s_d"] / sc, G0 * g * tau / sc, times=ti / tau, t_end=ti[-1] / tau,
                     rtol=tol, estimate_error=False)
        y = ds["sigma"].values * sc
        if relative:
            y = y * (1.0 + noise * rng.standard_normal(y.shape))
            if floor:
                y = y + floor * rng.standard_normal(y.shape)
        elif noise:
            y = y + noise * rng.standard_normal(y.shape)
        sigma[i, np.searchsorted(t_all, ti)] = y
    return _dataset("startup", {"sigma": (sigma, stress_units, "shear stress")},
                    {"gdot": (gdot, f"1/{time_units}", "imposed shear rate"),
                     "t": (t_all, time_units, "time since the start of shear")}, p, noise, seed,
                    tol, stress_units, time_units)


def synthetic_flow_curve(params, gdot, *, noise=0.0, seed=None, stress_units="Pa", time_units="s",
                         relative=False, floor=0.0):
    """Exact steady stresses sigma(gdot) (params: alpha, sigma_c and G0_tau, or G0 and tau).

    Noise: ``sigma_model + noise e`` (absolute, the default) or, with
    ``relative=True``, ``sigma_model (1 + noise e1) + floor e2`` (a rheometer's
    relative accuracy plus the absolute floor of its torque resolution), e, e1,
    e2 ~ N(0, 1) independent."""
    from ..stationary import stationary_state

    a, sc = float(params["alpha"]), float(params["sigma_c"])
    gt = float(params["G0_tau"]) if "G0_tau" in params else float(params["G0"]) * float(params["tau"])
    gdot = np.asarray(gdot, float)
    sigma = np.array([stationary_state(a, gt * g / sc)["sigma"] * sc for g in gdot])
    rng = np.random.default_rng(seed)
    if relative:
        sigma = sigma * (1.0 + noise * rng.standard_normal(sigma.shape))
        if floor:
            sigma = sigma + floor * rng.standard_normal(sigma.shape)
    elif noise:
        sigma = sigma + noise * rng.standard_normal(sigma.shape)
    ds = _dataset("flow_curve", {"sigma": (sigma, stress_units, "steady shear stress")},
                  {"gdot": (gdot, f"1/{time_units}", "imposed shear rate")},
                  dict(alpha=a, sigma_c=sc, G0_tau=gt), noise, seed, 0.0, stress_units, time_units)
    if relative:
        ds.attrs["noise_model"] = ("y = y_model (1 + noise e1) + noise_floor e2, e1, e2 ~ N(0, 1)"
                                   if floor else "multiplicative: y = y_model (1 + noise e), e ~ N(0, 1)")
        ds.attrs["noise_floor"] = float(floor)
    return ds


def _dataset(kind, data, coords, params, noise, seed, tol, su, tu):
    dims = tuple(coords)
    ds = xr.Dataset(
        {k: (dims, v, {"units": u, "long_name": ln}) for k, (v, u, ln) in data.items()},
        coords={k: (k, v, {"units": u, "long_name": ln}) for k, (v, u, ln) in coords.items()})
    ds.attrs.update(kind=kind, source="synthetic", time_units=tu, stress_units=su,
                    true_parameters=str({k: float(v) for k, v in params.items()}),
                    noise=float(noise), seed=-1 if seed is None else int(seed),
                    noise_model=("multiplicative: y = y_model (1 + noise e)" if kind == "creep"
                                 else "additive: y = y_model + noise e") + ", e ~ N(0, 1)",
                    solver_rtol=float(tol), hlcreep_version=__version__, Conventions="CF-1.10")
    return ds


def write_curves_csv(ds, path, header=()):
    """Write curves in the long format :func:`hlcreep.read_curves` reads (6 significant digits).

    ``header``: comment lines written first (without the leading ``#``)."""
    kind = ds.attrs["kind"]
    lines = [f"# {h}" if h else "#" for h in header]
    if kind == "flow_curve":
        cols = [("gdot", ds["gdot"].values), ("sigma", ds["sigma"].values)]
        lines.append(",".join(f"{n} [{ds[n].attrs['units']}]" for n, _ in cols))
        for row in zip(*(v for _, v in cols)):
            lines.append(",".join(f"{x:.6g}" for x in row))
    else:
        lev = "sigma_ext" if kind == "creep" else "gdot"
        meas = [n for n in ("gdot", "gamma", "sigma") if n in ds.data_vars]
        names = ["t", lev, *meas]
        lines.append(",".join(f"{n} [{ds[n].attrs['units']}]" for n in names))
        for i, level in enumerate(ds[lev].values):
            for k, t in enumerate(ds["t"].values):
                vals = [ds[n].values[i, k] for n in meas]
                if not np.all(np.isfinite(vals)):
                    continue
                lines.append(",".join(f"{x:.6g}" for x in (t, level, *vals)))
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")
    return path
