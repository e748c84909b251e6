"""The paper's explicit scheme, as a baseline (``scheme="paper"``).

Liu, Martens & Barrat, PRL 120, 028004 (2018), supplement, section "Numerical
Implementation": the Hébraud–Lequeux model of the main text, Eqs. (1)-(3),

    dP/dt = -G0 gdot dP/ds - (1/tau) theta(|s|-sigma_c) P + Gamma delta(s) + D d2P/ds2
    Gamma = (1/tau) int_{|s|>sigma_c} P ds,  D = alpha Gamma,
    gdot  = 1/(G0 tau) int_{|s|>sigma_c} s P ds   (stress control / creep),

is solved by forward Euler on a uniform periodic grid ``s_i = -L + i ds``,
``ds = 2L/N`` (the paper: ``L = 5``, ``N = 8192``, ``dt = 1e-5``), with the
centred finite differences of the supplement (the formulas labelled ``1std``,
``2std``, ``evol``; Eqs. (S6)-(S8) counting the supplement's equations from
(S1)); see :mod:`hlcreep.kernels.paper` for the stencil.

Choices the paper leaves open (all recorded in the returned dict):

* ``theta_i = [tanh(-xi2 (s_i + sigma_c)) + tanh(xi2 (s_i - sigma_c)) + 2] / 2``
  as printed; ``xi2`` defaults to ``1/(2 ds)`` (a step about two cells wide,
  shrinking with the grid).
* ``delta_i ∝ exp(-s_i**2 / xi1**2)`` as printed, but **normalised discretely**
  (``ds * sum(delta_i) = 1``): the printed prefactor ``1/(xi1 sqrt(2 pi))``
  gives total weight ``1/sqrt(2)`` and would destroy mass. ``xi1`` defaults to
  ``2 ds``. With this normalisation the discrete operator conserves mass to
  round-off; the grid is built exactly antisymmetric (``s_{N-i} = -s_i``) so
  the source is stress-neutral and ``<s>`` is conserved up to the (tiny)
  periodic wrap-around flux.
* ``reinject=False`` gives the first-activation variant, main text Eq. (4):
  the source is dropped, ``P`` is ``P_q`` and ``Gamma``, ``D``, ``gdot`` are
  computed from ``P_q`` alone (``gdot_q``, ``D_q``); the mass decays.
  (``P_a`` of Eq. (5) is not evolved: its mass is ``1 - mass``.)

Stability: the scheme is refused before the start when
``dt > ds**2 / (2 D0)`` with ``D0 = alpha Gamma(P0)``, and stopped (with a
:class:`PaperSchemeError`, a ``RuntimeError``) at the first step where
``D(t) > ds**2 / (2 dt)``, or on blow-up (NaN/Inf, mass outside [0.5, 2] with
re-injection, or ``min P < -1e-3 max P``; the sign check runs every 16 steps).
The centred advection term is only weakly stable (``g**2 dt <= 2 D``); that
is not guarded separately, the sign/blow-up checks catch its consequences.

This scheme is the baseline for comparison, not the product: the smoothing
widths are a model error, and ``dt`` is bound by ``ds**2``.
"""

import math
import time

import numpy as np

from .kernels import paper as _k
from .model import check_finite
from .solver import DEFAULT_MAX_WALL, BudgetError, check_count

__all__ = ["run_paper_scheme", "paper_stability_limit", "paper_grid", "PaperSchemeError"]


class PaperSchemeError(RuntimeError):
    """Run stopped by the stability guard or the blow-up check.

    ``.result`` holds the dict of what was computed up to ``.t_reached``
    (outputs after that are NaN); ``.status`` is the kernel status code.
    """

    def __init__(self, msg, status, t_reached, result):
        super().__init__(msg)
        self.status = status
        self.t_reached = t_reached
        self.result = result


def paper_stability_limit(ds, D):
    """Largest stable ``dt`` of the explicit diffusion step: ``ds**2 / (2 D)``.

    Returns ``inf`` for ``D <= 0``.
    """
    ds = float(ds)
    D = float(D)
    if D <= 0.0:
        return math.inf
    return ds * ds / (2.0 * D)


def paper_grid(N, L, xi1, xi2, sigma_c):
    """Grid and smoothed coefficients ``(s, ds, theta, delta)`` of the scheme.

    ``s_i = (i - N/2) ds = -L + i ds`` (exactly antisymmetric); ``theta_i`` the
    printed tanh step; ``delta_i ∝ exp(-s_i**2/xi1**2)`` with ``ds sum delta = 1``.
    """
    ds = 2.0 * L / N
    s = (np.arange(N, dtype=np.float64) - 0.5 * N) * ds
    theta = 0.5 * (np.tanh(-xi2 * (s + sigma_c)) + np.tanh(xi2 * (s - sigma_c)) + 2.0)
    delta = np.exp(-(s / xi1) ** 2)
    delta /= ds * delta.sum()
    return s, ds, theta, delta


def _pos_finite(name, x):
    return check_finite(name, x, positive=True)


def run_paper_scheme(alpha, P0, *, protocol="creep", gdot=None, t_end, times,
                     N=8192, dt=1e-5, L=5.0, xi1=None, xi2=None, sigma_c=1.0,
                     G0=1.0, tau=1.0, reinject=True, max_wall=None, max_steps=None):
    """Run the paper's explicit Euler scheme (see the module docstring).

    Parameters
    ----------
    alpha : float
        Mechanical coupling, ``D = alpha Gamma`` (``>= 0``).
    P0 : callable
        ``P0(s) -> density`` (vectorised); evaluated on the grid and normalised
        to unit discrete mass ``ds * sum(P)``. Negative, NaN/Inf values or zero
        mass are refused.
    protocol : {"creep", "startup"}
        Stress control (``gdot`` from Eq. (3), ``<s>`` fixed by ``P0``) or rate
        control (``gdot`` imposed, then required).
    t_end : float
        Final time; the run takes ``ceil(t_end/dt)`` steps (``round`` when
        ``t_end/dt`` is an integer to round-off).
    times : array_like
        Non-decreasing output times in ``(0, t_end]``; quantities are linearly
        interpolated between the two steps that bracket each time.
    N, dt, L : grid size (int >= 16), time step, half-width of ``[-L, L)``.
    xi1, xi2 : float, optional
        Source width and step steepness; defaults ``2 ds`` and ``1/(2 ds)``.
    sigma_c, G0, tau : threshold, modulus, yield time.
    reinject : bool
        False: first-activation variant (Eq. 4), no source.
    max_wall : float, optional
        Kernel seconds the run may take (default
        :data:`hlcreep.solver.DEFAULT_MAX_WALL`).  The cost of a step is measured on
        a short probe first, and a run whose ``n_steps`` times that exceeds
        ``max_wall`` is refused before it starts.
    max_steps : int, optional
        At most this many steps (default: no limit but ``max_wall``).

    Returns
    -------
    dict with arrays ``t, gdot, gamma, Gamma, D, sigma, mass`` (at ``times``),
    the final ``P`` and ``s``, and ``n_steps``, ``wall_time`` (kernel call only,
    compilation excluded), ``N``, ``dt``, ``L``, ``ds``, ``xi1``, ``xi2``,
    ``status`` and the other run parameters.

    Raises
    ------
    ValueError
        Invalid input, or ``dt > ds**2/(2 alpha Gamma(P0))`` (stability).
    hlcreep.solver.BudgetError
        The run needs more than ``max_steps`` steps, or more than ``max_wall``
        seconds at the measured cost of a step.
    PaperSchemeError (a RuntimeError)
        Stability violated during the run, or blow-up.
    """
    # ---- validation ------------------------------------------------------
    if isinstance(N, bool) or not isinstance(N, (int, np.integer)):
        raise ValueError(f"N must be an int >= 16, got {N!r}")
    N = int(N)
    if N < 16:
        raise ValueError(f"N must be an int >= 16, got {N}")
    dt = _pos_finite("dt", dt)
    L = _pos_finite("L", L)
    sigma_c = _pos_finite("sigma_c", sigma_c)
    if not L > sigma_c:
        raise ValueError(f"L must exceed sigma_c (L={L!r}, sigma_c={sigma_c!r})")
    G0 = _pos_finite("G0", G0)
    tau = _pos_finite("tau", tau)
    try:
        alpha = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f"alpha must be a real number, got {alpha!r}") from None
    if not (math.isfinite(alpha) and alpha >= 0.0):
        raise ValueError(f"alpha must be finite and >= 0, got {alpha!r}")
    t_end = _pos_finite("t_end", t_end)
    ds = 2.0 * L / N
    xi1 = 2.0 * ds if xi1 is None else _pos_finite("xi1", xi1)
    xi2 = 1.0 / (2.0 * ds) if xi2 is None else _pos_finite("xi2", xi2)
    if protocol == "creep":
        if gdot is not None:
            raise ValueError("gdot must be None for protocol='creep' (it is computed)")
        is_creep, gdot_imp = 1, 0.0
    elif protocol == "startup":
        if gdot is None:
            raise ValueError("gdot is required for protocol='startup'")
        gdot_imp = check_finite("gdot", gdot)
        is_creep = 0
    else:
        raise ValueError(f"protocol must be 'creep' or 'startup', got {protocol!r}")
    t_out = np.array(times, dtype=np.float64).ravel()
    if t_out.size == 0:
        raise ValueError("times must not be empty")
    if not np.all(np.isfinite(t_out)):
        raise ValueError("times must be finite")
    if np.any(t_out <= 0.0) or np.any(t_out > t_end):
        raise ValueError(f"times must lie in (0, t_end] = (0, {t_end!r}]")
    if np.any(np.diff(t_out) < 0.0):
        raise ValueError("times must be sorted (non-decreasing)")
    if not callable(P0):
        raise ValueError("P0 must be a callable P0(s) -> density")

    # ---- grid, coefficients, initial state -------------------------------
    s, ds, theta, delta = paper_grid(N, L, xi1, xi2, sigma_c)
    stheta = s * theta
    P = np.array(P0(s), dtype=np.float64)
    if P.shape != s.shape:
        raise ValueError(f"P0(s) must return an array of shape {s.shape}, got {P.shape}")
    if not np.all(np.isfinite(P)):
        raise ValueError("P0 has NaN or Inf values on the grid")
    if np.any(P < 0.0):
        raise ValueError("P0 has negative values on the grid")
    mass0 = ds * P.sum()
    if not mass0 > 0.0:
        raise ValueError("P0 has zero mass on the grid")
    P /= mass0
    P = np.ascontiguousarray(P)

    st0, _, _, _ = _k.functionals(P, theta, stheta, s)
    Gamma0 = ds * st0 * (1.0 / tau)   # the kernel's exact arithmetic
    D0 = alpha * Gamma0
    dt_lim = paper_stability_limit(ds, D0)
    if dt > dt_lim:
        raise ValueError(
            f"explicit-scheme stability violated before the start: dt={dt:.6g} > "
            f"ds^2/(2 D0) = {dt_lim:.6g} with ds={ds:.6g}, D0 = alpha*Gamma(P0) = {D0:.6g}"
        )

    n_steps = int(round(t_end / dt))
    if n_steps * dt < t_end * (1.0 - 1e-12):
        n_steps = int(math.ceil(t_end / dt))
    n_steps = max(n_steps, 1)
    max_wall = DEFAULT_MAX_WALL if max_wall is None else check_finite("max_wall", max_wall,
                                                                      positive=True)
    if max_steps is not None and n_steps > check_count("max_steps", max_steps):
        raise BudgetError(f"the paper scheme needs {n_steps} steps of dt = {dt:.3g} to t_end = "
                          f"{t_end:.4g}, more than max_steps = {max_steps}: raise max_steps, "
                          "or shorten t_end or take a larger dt", "max_steps")

    K = t_out.size
    outs = [np.full(K, np.nan) for _ in range(6)]

    if not _k.run_explicit.signatures:        # compile / load from cache, untimed
        _k.run_explicit(P.copy(), s, theta, stheta, delta, ds, dt, 0, t_out[:0],
                        alpha, tau, G0, is_creep, gdot_imp, int(bool(reinject)),
                        *[o[:0] for o in outs])
    # the cost of a step, measured on a probe of ~1e6 cell-steps (a few ms), before a
    # run of up to 1e9 steps commits to hours
    probe = min(n_steps, max(16, 1_000_000 // N))
    w0 = time.perf_counter()
    _k.run_explicit(P.copy(), s, theta, stheta, delta, ds, dt, probe, t_out[:0], alpha, tau,
                    G0, is_creep, gdot_imp, int(bool(reinject)), *[o[:0] for o in outs])
    per_step = (time.perf_counter() - w0) / probe
    predicted = per_step * n_steps
    if predicted > max_wall:
        raise BudgetError(
            f"the paper scheme needs {n_steps:.3g} steps of dt = {dt:.3g} on N = {N} cells to "
            f"t_end = {t_end:.4g}: about {predicted:.3g} s at the measured "
            f"{per_step * 1e6:.3g} us a step, over max_wall = {max_wall:g} s; raise max_wall, "
            "or shorten t_end, take a larger dt or a smaller N", "max_wall")
    w0 = time.perf_counter()
    status, n_done, t_reached = _k.run_explicit(
        P, s, theta, stheta, delta, ds, dt, n_steps, t_out, alpha, tau, G0,
        is_creep, gdot_imp, int(bool(reinject)), *outs)
    wall = time.perf_counter() - w0

    res = dict(
        t=t_out, gdot=outs[0], gamma=outs[1], Gamma=outs[2], D=outs[3],
        sigma=outs[4], mass=outs[5], P=P, s=s,
        n_steps=int(n_done), wall_time=wall, N=N, dt=dt, L=L, ds=ds,
        xi1=xi1, xi2=xi2, status=int(status), t_reached=float(t_reached),
        scheme="paper", protocol=protocol, alpha=alpha,
        gdot_imposed=(gdot_imp if not is_creep else None), sigma_c=sigma_c,
        G0=G0, tau=tau, reinject=bool(reinject), t_end=t_end,
        dt_stability_limit0=dt_lim, predicted_wall=predicted, max_wall=max_wall,
    )
    if status == _k.STATUS_UNSTABLE:
        D_now = alpha * (ds * _k.functionals(P, theta, stheta, s)[0] * (1.0 / tau))
        raise PaperSchemeError(
            f"explicit-scheme stability violated at t={t_reached:.6g} (step {n_done}): "
            f"D={D_now:.6g} > ds^2/(2 dt) = {ds * ds / (2 * dt):.6g} "
            f"(dt={dt:.6g}, ds={ds:.6g}); reduce dt or coarsen the grid",
            status, t_reached, res)
    if status == _k.STATUS_BLOWUP:
        raise PaperSchemeError(
            f"explicit scheme blew up in the step after t={t_reached:.6g} (step {n_done}): "
            f"NaN/Inf, mass outside [{_k.MASS_MIN}, {_k.MASS_MAX}] or min P < -{_k.NEG_TOL} max P "
            f"(dt={dt:.6g}, ds={ds:.6g})",
            status, t_reached, res)
    return res


PAPER_OPTIONS = ("N", "dt", "L", "xi1", "xi2", "max_wall", "max_steps")

PAPER_METHOD = ("explicit Euler, uniform periodic grid, central differences, tanh theta, "
                "normalised Gaussian delta (paper supplement)")


def paper_dataset(model, density, protocol, *, gdot=None, shift=0.0, t_end, times, attrs,
                  options, wall0):
    """Run the paper's scheme for a creep (density shifted by ``shift``, user units) or a
    start-up (imposed ``gdot``, kernel units) and return it as a Dataset like the
    default solver's (user units, CF attributes)."""
    import xarray as xr

    from .results import annotate

    unknown = set(options) - set(PAPER_OPTIONS)
    if unknown:
        raise ValueError(f"unknown option(s) for scheme='paper': {sorted(unknown)}; "
                         f"allowed: {sorted(PAPER_OPTIONS)}")
    m = model

    def P0(s):  # dimensionless stress -> density in the same units
        return density(s * m.sigma_c - shift) * m.sigma_c

    r = run_paper_scheme(m.alpha_reduced, P0, protocol=protocol, gdot=gdot,
                         t_end=t_end / m.tau, times=np.asarray(times) / m.tau, **options)
    ds = xr.Dataset(
        {"gdot": ("t", np.asarray(r["gdot"]) * m.rate_unit),
         "gamma": ("t", np.asarray(r["gamma"]) * m.strain_unit),
         "Gamma": ("t", np.asarray(r["Gamma"]) / m.tau),
         "D": ("t", np.asarray(r["D"]) * m.sigma_c**2 / m.tau),
         "sigma": ("t", np.asarray(r["sigma"]) * m.sigma_c),
         "mass": ("t", np.asarray(r["mass"]))},
        coords={"t": np.asarray(r["t"]) * m.tau})
    ds.attrs.update(m.attrs())
    ds.attrs.update(attrs)
    ds.attrs.update(
        protocol=protocol, scheme="paper", method=PAPER_METHOD,
        N=int(r["N"]), dt=float(r["dt"]) * m.tau, L=float(r["L"]) * m.sigma_c,
        xi1=float(r["xi1"]) * m.sigma_c, xi2=float(r["xi2"]) / m.sigma_c,
        n_steps=int(r["n_steps"]), stop_reason="t_end", t_stop=t_end,
        max_wall=float(r["max_wall"]), predicted_kernel_time=float(r["predicted_wall"]),
        kernel_time=float(r["wall_time"]), wall_time=time.perf_counter() - wall0)
    return annotate(ds)
