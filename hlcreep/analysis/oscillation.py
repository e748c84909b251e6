"""Oscillatory shear: moduli per cycle, higher harmonics, and the energy balance.

For an oscillation of angular frequency omega, write the strain and stress of
one cycle through their complex first-harmonic amplitudes,
gamma(t) = Im(g1 e^{i omega t}) + ..., sigma(t) = Im(s1 e^{i omega t}) + ...,
with (x sampled uniformly at N points per cycle, theta_j = 2 pi j / N)

    Re x1 = (2/N) sum_j x_j sin theta_j,     Im x1 = (2/N) sum_j x_j cos theta_j,

the trapezoidal rule, exact for a periodic signal band-limited below N/2.  Then
G* = G' + i G'' = s1 / g1.  A strain that drifts over a cycle (stress control
with creep flow, or a transient) and the stress are detrended by the straight
line through the cycle's end values before their harmonics are taken, so that
a transient slow on the scale of a cycle does not leak into them.  I3/I1 = |x3| / |x1| of the
response (the stress under strain control, the strain under stress control)
measures the nonlinearity (LAOS).

Energy balance (from the second moment of paper Eq. 1): with the stored
elastic energy E = <s^2> / (2 G0) and K = int_{|s|>sigma_c} (s^2 - 2 alpha) P ds,

    sigma gdot = dE/dt + K / (2 G0 tau),

so over any interval the work int sigma dgamma equals the change of E plus the
dissipated energy int K / (2 G0 tau) dt; over a periodic cycle dE = 0.
"""

import math

import numpy as np
import xarray as xr


def _detrended(x):
    """x minus the straight line through its first and last values: removes a drift
    (creep flow under stress control) and a transient that is slow on the scale of
    the cycle (the rest state's slowest mode decays over ~100 tau) to second order
    in its decay over the cycle."""
    return x - x[0] - (x[-1] - x[0]) * np.arange(x.size) / (x.size - 1)


def _harmonic(x, n):
    N = x.size
    th = 2.0 * np.pi * np.arange(N) / N
    return (2.0 / N) * (np.sum(x * np.sin(n * th)) + 1j * np.sum(x * np.cos(n * th)))


def cycle_moduli(ds, *, control, omega, stage=None, periodic_tol=1e-4):
    """G', G'', abs(G*), I3/I1, work and dissipation of every complete cycle of an oscillation.

    Also finds the cycle from which the response is periodic (G* changing by less
    than ``periodic_tol`` from cycle to cycle).

    Parameters
    ----------
    ds : xarray.Dataset
        A run whose oscillatory stage has outputs uniform in time with an integer
        number per cycle (the default of :func:`hlcreep.run`).
    control : {"strain", "stress"}
        Which of the two was imposed.
    omega : float
        The angular frequency, in the ``1/tau`` units of the run.
    stage : int, optional
        The oscillatory stage (default the last).
    periodic_tol : float, default 1e-4
        The relative change of G* per cycle below which the response is periodic.

    Returns
    -------
    xarray.Dataset
        Over ``cycle``: ``G_storage``, ``G_loss``, ``G_abs``, ``I3_I1``, ``work``,
        ``dissipated``, ``elastic_change``, ``change``; attribute
        ``periodic_from_cycle`` (-1: not reached).

    Examples
    --------
    >>> import hlcreep
    >>> osc = hlcreep.oscillatory(0.3, hlcreep.Gaussian(0.26), gamma0=1.0, omega=1.0, cycles=4)
    >>> cm = hlcreep.cycle_moduli(osc, control="strain", omega=1.0)
    >>> cm.attrs["periodic_from_cycle"], round(float(cm.G_storage[-1]), 3)
    (3, 0.707)
    """
    if control not in ("strain", "stress"):
        raise ValueError(f"control must be 'strain' or 'stress', got {control!r}")
    k = int(ds.stage.max()) if stage is None else int(stage)
    on = (ds.stage == k).values
    t0 = float(np.asarray(ds.attrs["stage_start_times"]).ravel()[k])
    t = ds.t.values[on] - t0
    period = 2.0 * math.pi / float(omega)
    if t.size < 3:
        raise ValueError("the oscillatory stage has fewer than 3 outputs")
    dt = float(np.median(np.diff(t)))
    ppc = int(round(period / dt))
    if ppc < 8 or abs(ppc * dt - period) > 1e-6 * period:
        raise ValueError("the oscillatory stage's outputs are not uniform with an integer number "
                         "per cycle (>= 8); run it with its default output times")
    n_cycles = (t.size - 1) // ppc
    sig = ds.sigma.values[on]
    gam = ds.gamma.values[on]
    gd = ds.gdot.values[on]
    K = ds.K.values[on]
    s2 = ds.s2.values[on]
    G0 = float(ds.attrs.get("G0", 1.0))
    tau = float(ds.attrs.get("tau", 1.0))
    cols = {name: np.full(n_cycles, np.nan) for name in
            ("G_storage", "G_loss", "G_abs", "I3_I1", "work", "dissipated", "elastic_change")}
    for n in range(n_cycles):
        a, b = n * ppc, (n + 1) * ppc
        g = _detrended(gam[a:b + 1])
        s = _detrended(sig[a:b + 1])
        s1, g1 = _harmonic(s[:-1], 1), _harmonic(g[:-1], 1)
        G = s1 / g1
        resp = s if control == "strain" else g
        r1, r3 = _harmonic(resp[:-1], 1), _harmonic(resp[:-1], 3)
        cols["G_storage"][n] = G.real
        cols["G_loss"][n] = G.imag
        cols["G_abs"][n] = abs(G)
        cols["I3_I1"][n] = abs(r3) / abs(r1)
        tt = t[a:b + 1]
        cols["work"][n] = np.trapezoid(sig[a:b + 1] * gd[a:b + 1], tt)
        cols["dissipated"][n] = np.trapezoid(K[a:b + 1], tt) / (2.0 * G0 * tau)
        cols["elastic_change"][n] = (s2[b] - s2[a]) / (2.0 * G0)
    G = cols["G_storage"] + 1j * cols["G_loss"]
    change = np.full(n_cycles, np.nan)
    change[1:] = np.abs(np.diff(G)) / np.abs(G[1:])
    settled = np.r_[False, change[1:] < periodic_tol]
    # the periodic state: from the first cycle after which every change stays below tol
    later_ok = np.flip(np.logical_and.accumulate(np.flip(settled)))
    periodic_from = int(np.argmax(later_ok)) if later_ok.any() else -1
    cols["change"] = change
    meta = {
        "change": ("1", "relative change of G* from the previous cycle, |G*_n - G*_(n-1)| / |G*_n|"),
        "G_storage": ("sigma_c", "storage modulus G' of the cycle (first harmonic)"),
        "G_loss": ("sigma_c", "loss modulus G'' of the cycle (first harmonic)"),
        "G_abs": ("sigma_c", "magnitude of the complex modulus |G*| of the cycle"),
        "I3_I1": ("1", "third- to first-harmonic amplitude ratio of the response"),
        "work": ("sigma_c", "work per unit volume over the cycle, int sigma dgamma"),
        "dissipated": ("sigma_c", "dissipated energy over the cycle, int K / (2 G0 tau) dt"),
        "elastic_change": ("sigma_c", "change of the stored elastic energy <s^2>/(2 G0) over the cycle"),
    }
    out = xr.Dataset({name: ("cycle", v, {"units": meta[name][0], "long_name": meta[name][1]})
                      for name, v in cols.items()},
                     coords={"cycle": ("cycle", np.arange(n_cycles),
                                       {"units": "1", "long_name": "cycle index"})})
    out.attrs.update(periodic_from_cycle=periodic_from, periodic_tol=periodic_tol,
                     periodic_description=(
                         "first cycle from which G* changes by less than periodic_tol "
                         "(relative) from each cycle to the next; -1: not reached"))
    return out
