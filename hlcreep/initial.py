"""Initial states of a run: where the distribution of local stresses P(s) starts.

* :class:`Gaussian` ``(s_d, center)``: the quenched distribution of the paper, a
  Gaussian of width s_d (the age proxy); creep starts from it centred at the
  applied stress (P0_int shifted by sigma_ext), start-up centred at 0.
* :class:`Stationary` ``(gdot)``: the exact steady state at a constant rate
  (:mod:`hlcreep.stationary`); ``gdot = 0`` is the rest state, which exists
  with D > 0 for alpha > 1/2 only.
* :class:`Density` ``(func)``: any density given as a callable of s.
* :class:`CellAverages`: cell averages on the solver's own mesh.
* :class:`FinalState`: the end of an earlier run (a Dataset returned by any
  protocol), continued exactly: its time, strain and P with its cell faces.

Each state gives its normalised, dimensionless cell averages on a mesh
(:meth:`cell_averages`) and what the mesh policy needs to know about it
(:meth:`hints`: where it sits, how wide it is, the rates it starts with).
Densities are in user units (s in units of sigma_c's unit, P in its inverse);
meshes in units of sigma_c.
"""

import math
from dataclasses import dataclass, field

import numpy as np

from .model import check_finite

#: cell averages must carry an imposed mean to this relative accuracy
_MEAN_TOL = 1e-9


def gaussian_tails(mu, sd, cut=1.0):
    """(int_{|s|>cut} s P, int_{|s|>cut} P) for the normal density N(mu, sd^2).

    With a = (cut - mu)/sd and b = (cut + mu)/sd: mass beyond +cut is erfc(a/sqrt2)/2,
    below -cut erfc(b/sqrt2)/2, and the first moments add mu times those plus
    sd phi(a) and minus sd phi(b) (phi the standard normal density)."""
    from math import erfc, exp, pi, sqrt

    a = (cut - mu) / sd
    b = (cut + mu) / sd
    ma = 0.5 * erfc(a / sqrt(2.0))
    mb = 0.5 * erfc(b / sqrt(2.0))
    phi = lambda z: exp(-0.5 * z * z) / sqrt(2.0 * pi)  # noqa: E731
    return mu * (ma + mb) + sd * (phi(a) - phi(b)), ma + mb


def gaussian_cell_averages(faces, mu, sd):
    """Exact cell averages (Phi(z_r) - Phi(z_l)) / h of N(mu, sd^2) on cells with
    ``faces``, scaled to unit mass (:func:`hlcreep.kernels.mesh.gaussian_cell_averages`:
    each tail is differenced where it is small, so neither loses digits)."""
    from .kernels.mesh import gaussian_cell_averages as averages

    faces = np.ascontiguousarray(faces, dtype=np.float64)
    P = np.empty(faces.size - 1)
    mass = averages(faces, float(mu), float(sd), P)
    if not (math.isfinite(mass) and mass > 0.0):
        raise ValueError(f"the Gaussian N({mu:g}, {sd:g}^2) has no mass on the domain "
                         f"[{faces[0]:g}, {faces[-1]:g}] sigma_c")
    return P / mass


def _normalised(P, grid, negative_tol=0.0):
    """P checked (finite, >= -negative_tol max P, positive mass) and scaled to unit mass
    on the grid."""
    if not np.all(np.isfinite(P)):
        raise ValueError("initial density contains NaN or inf")
    if np.any(P < -negative_tol * max(float(P.max()), 0.0)):
        raise ValueError(f"initial density is negative somewhere (min {P.min():.3g}"
                         + (f", below -{negative_tol:g} max P" if negative_tol else "") + ")")
    mass = float(np.sum(P * grid.h))
    if not mass > 0:
        raise ValueError("initial density has zero mass on the domain")
    return P / mass


def _with_mean(grid, averages_at, target, shift0, what):
    """Cell averages ``averages_at(shift)`` of a density shifted so that their discrete
    mean sum h x P is exactly ``target`` (dimensionless).

    Midpoint moments of cell averages differ from the exact mean by O(h^2); an
    imposed stress must be exact, so the shift is corrected by a secant iteration.
    The mean is linear in P: the secant step taken on the cell averages themselves,
    P + (target - m1) (P - P0) / (m1 - m0), has the target mean exactly and unit
    mass; it is accepted when it keeps P >= 0 (it moves P by ~1e-8 relative), else
    the shift is updated and P re-evaluated.
    """
    x, h = grid.x, grid.h

    def mean_for(shift):
        P = averages_at(shift)
        return P, float(np.sum(h * x * P))

    s0 = shift0
    P0, m0 = mean_for(s0)
    if abs(m0 - target) < 1e-15:
        return P0
    s1 = s0 + (target - m0)
    P, m1 = mean_for(s1)
    for _ in range(6):
        if abs(m1 - target) < 1e-15 or m1 == m0:
            break
        P2 = P + ((target - m1) / (m1 - m0)) * (P - P0)
        if np.all(P2 >= 0.0):
            P = P2
            break
        s0, s1, m0, P0 = s1, s1 + (target - m1) * (s1 - s0) / (m1 - m0), m1, P
        P, m1 = mean_for(s1)
    mean = float(np.sum(h * x * P))

    def resolved():  # wider than two of its own cells
        w = h * P / np.sum(h * P)
        spread = math.sqrt(max(float(np.sum(w * (x - mean) ** 2)), 0.0))
        return spread >= 2.0 * float(np.sum(w * h))

    if abs(mean - target) > 1e-15 * max(1.0, abs(target)) and resolved():
        # A discontinuous density (a box) has cell averages that do not move with a
        # shift smaller than the quadrature's node spacing (m1 == m0 above), so the
        # secant cannot correct its O(h) mean error: move it instead by a sub-cell
        # upwind transport, exact in mass, positive, and exact in the mean (each pass
        # moves it by at most a fraction of a cell).  Not for a density narrower than
        # its cells: its shape is not represented, and it is refused below
        from .kernels.remap import subcell_shift

        P = np.array(P, dtype=np.float64)
        tmp = np.empty_like(P)
        for _ in range(50):
            d = target - float(np.sum(h * x * P))
            if abs(d) <= 1e-15 * max(1.0, abs(target)):
                break
            step = d
            while not subcell_shift(P, x, h, step, tmp):
                step *= 0.5
                if abs(step) < 1e-300:
                    break
        mean = float(np.sum(h * x * P))
    if abs(mean - target) > _MEAN_TOL * max(1.0, abs(target)):
        i = int(np.argmax(P))
        raise ValueError(
            f"the initial density cannot carry the mean stress {what} on this mesh "
            f"(best {mean:.6g} sigma_c): it is narrower than the cells where it sits "
            f"(h = {h[i]:.3g} sigma_c at s = {x[i]:.3g} sigma_c); pass a wider s_d or "
            "smaller h_in / h_out")
    return P


@dataclass(frozen=True)
class Hints:
    """What the mesh policy needs from an initial state (kernel units): its centre and
    width, its plastic rate and activity (the rates and diffusion to expect at once)."""

    center: float
    width: float
    g0: float
    Gamma0: float


class InitialState:
    """Base of the initial states: ``cell_averages(grid, sigma_c)`` and ``hints(sigma_c)``."""

    #: time and strain the run starts from (user units); a continued run carries them over
    t0 = 0.0
    gamma0 = 0.0
    #: the mesh a continued run resumes on exactly (None: the mesh policy chooses)
    grid = None
    #: True if the state is tied to one mesh (no refinement possible)
    fixed_mesh = False

    def describe(self):
        return {"type": type(self).__name__}


@dataclass(frozen=True)
class Gaussian(InitialState):
    """The paper's quenched initial state: a Gaussian N(center, s_d^2) of local stresses.

    The cell averages are exact (from the normal CDF) and the discrete mean is
    exactly ``center``, so that a creep start at ``center = sigma_ext`` carries the
    imposed stress exactly.

    Parameters
    ----------
    s_d : float
        The standard deviation (units of ``sigma_c``), > 0: the paper's proxy for
        the sample's age (a narrow Gaussian is an old, well-relaxed sample).
    center : float, default 0
        The mean (units of ``sigma_c``).

    Examples
    --------
    >>> import hlcreep
    >>> ds = hlcreep.run(0.3, hlcreep.Gaussian(0.28, center=0.42), [hlcreep.Stress(0.42, 10.0)])
    >>> round(float(ds.sigma[0]), 12)
    0.42
    """

    s_d: float
    center: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "s_d", check_finite("s_d", self.s_d, positive=True))
        object.__setattr__(self, "center", check_finite("center", self.center))

    def cell_averages(self, grid, sigma_c=1.0):
        sd = self.s_d / sigma_c
        mu = self.center / sigma_c
        return _with_mean(grid, lambda m: gaussian_cell_averages(grid.faces, m, sd),
                          mu, mu, f"{self.center:g}")

    def density(self, s):
        """The density exp(-(s - center)^2 / (2 s_d^2)) / (s_d sqrt(2 pi)) at s."""
        z = (np.asarray(s, dtype=np.float64) - self.center) / self.s_d
        return np.exp(-0.5 * z * z) / (self.s_d * math.sqrt(2.0 * math.pi))

    def hints(self, sigma_c=1.0):
        g0, G0 = gaussian_tails(self.center / sigma_c, self.s_d / sigma_c)
        return Hints(self.center / sigma_c, self.s_d / sigma_c, g0, G0)

    def extent(self, sigma_c=1.0):
        """The largest |s| (units of sigma_c) where the density is not negligible: 12 s_d
        beyond the centre (the mesh policy's span of a Gaussian)."""
        return (abs(self.center) + 12.0 * self.s_d) / sigma_c

    def describe(self):
        return {"type": "Gaussian", "s_d": self.s_d, "center": self.center}


@dataclass(frozen=True)
class Density(InitialState):
    """A user-given initial density ``func(s)``.

    The density is averaged over the cells and normalised to unit mass.

    Parameters
    ----------
    func : callable
        ``func(s)`` -> density, vectorised over an array of stresses ``s`` (units
        of ``sigma_c``).
    shift : float, default 0
        Evaluate ``func(s - shift)`` instead.
    mean : float, optional
        If given, the discrete mean is set to exactly this value.
    width : float, optional
        The smallest feature the mesh must resolve (units of ``sigma_c``; default
        0.3): cells are at most ``width / 6`` wide where the density sits.

    Examples
    --------
    >>> import numpy as np, hlcreep
    >>> box = hlcreep.Density(lambda s: (np.abs(s) < 0.5).astype(float), mean=0.3, width=0.1)
    >>> ds = hlcreep.run(0.3, box, [hlcreep.Stress(0.3, 10.0)])
    >>> round(float(ds.sigma[0]), 12)
    0.3
    """

    func: object
    shift: float = 0.0
    mean: float = None
    width: float = None

    def __post_init__(self):
        if not callable(self.func):
            raise ValueError("Density needs a callable P0(s)")
        object.__setattr__(self, "shift", check_finite("shift", self.shift))
        if self.mean is not None:
            object.__setattr__(self, "mean", check_finite("mean", self.mean))
        if self.width is not None:
            object.__setattr__(self, "width", check_finite("width", self.width, positive=True))

    def cell_averages(self, grid, sigma_c=1.0):
        def at(shift):
            return grid.cell_average(lambda s: self.func(s * sigma_c - shift * sigma_c) * sigma_c)

        if self.mean is None:
            return _normalised(at(self.shift / sigma_c), grid)
        # normalise before taking the mean: the secant acts on unit-mass averages
        norm = lambda sh: _normalised(at(sh), grid)  # noqa: E731
        return _with_mean(grid, norm, self.mean / sigma_c, self.shift / sigma_c, f"{self.mean:g}")

    def hints(self, sigma_c=1.0):
        """Plastic rate and activity by quadrature of the density (to size the domain)."""
        shift = self.shift / sigma_c
        s = np.linspace(min(-1.0, shift) - 5.2, max(1.0, shift) + 5.2, 8001)
        p = np.asarray(self.func((s - shift) * sigma_c), dtype=np.float64)
        if p.shape != s.shape:
            raise ValueError(f"initial: the density P0(s) must return one value per s "
                             f"(an array of shape {s.shape} for s of that shape), got shape "
                             f"{p.shape}")
        p = np.where(np.isfinite(p), p, 0.0)
        if np.any(p < 0.0):
            k = int(np.argmin(p))
            raise ValueError(f"initial density is negative somewhere (P0 = {p[k]:.3g} at "
                             f"s = {(s[k] - shift) * sigma_c:.4g})")
        out = np.abs(s) > 1.0
        mass = np.trapezoid(p, s)
        width = 0.3 if self.width is None else self.width / sigma_c
        if not mass > 0:
            return Hints(shift, width, 0.0, 1.0)
        g0 = float(np.trapezoid(np.where(out, s * p, 0.0), s) / mass)
        G0 = float(np.trapezoid(np.where(out, p, 0.0), s) / mass)
        return Hints(shift, width, g0, G0)

    def describe(self):
        d = {"type": "Density", "func": getattr(self.func, "__name__", "callable"),
             "shift": self.shift}
        if self.width is not None:
            d["width"] = self.width
        return d


@dataclass(frozen=True, eq=False)
class CellAverages(InitialState):
    """Cell averages on the solver's own mesh (the run's mesh must have that many cells)."""

    values: np.ndarray
    fixed_mesh = True

    def cell_averages(self, grid, sigma_c=1.0):
        P = np.array(self.values, dtype=np.float64) * sigma_c
        if P.shape != (grid.n_cells,):
            raise ValueError(
                f"initial density array has shape {P.shape}, expected ({grid.n_cells},) "
                "cell averages on the solver grid (pass a callable to let hlcreep average it)")
        return _normalised(P, grid)

    def hints(self, sigma_c=1.0):
        return Hints(0.0, 0.3, 0.0, 1.0)

    def describe(self):
        return {"type": "CellAverages", "n_cells": int(np.size(self.values))}


@dataclass(frozen=True)
class Stationary(InitialState):
    """The exact steady state at the constant strain rate ``gdot``.

    ``gdot > 0`` gives the flowing state of :func:`hlcreep.stationary_state`,
    averaged over the cells in closed form. ``gdot = 0`` gives the rest state,
    which for alpha > 1/2 is stationary with D > 0 (below 1/2 any frozen
    distribution is at rest and none is singled out)::

        P = A (1 + (1 - abs(s))/sqrt(D))  inside,   A exp(-(abs(s) - 1)/sqrt(D))  beyond,
        A = sqrt(D) / (2 alpha),   alpha = 1/2 + sqrt(D) + D,

    from D P'' = 0 inside with the kink D [P']_0 = -Gamma, D P'' = P outside,
    continuity of P and P' at the threshold, unit mass and D = alpha Gamma.

    Parameters
    ----------
    gdot : float
        The strain rate (user units, ``1/tau``), >= 0.
    model : HLModel, optional
        The model (alpha and units); :func:`hlcreep.run` binds it.

    Examples
    --------
    >>> import hlcreep
    >>> ds = hlcreep.run(0.3, hlcreep.Stationary(0.1), [hlcreep.Rate(0.1, t=10.0)])
    >>> exact = hlcreep.stationary_state(0.3, 0.1)["sigma"]
    >>> abs(float(ds.sigma[-1]) / exact - 1) < 1e-3
    True
    """

    gdot: float
    model: object = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "gdot", check_finite("gdot", self.gdot, nonnegative=True))

    def bind(self, model):
        a = model.alpha_reduced
        if self.gdot == 0.0 and not a > 0.5:
            raise ValueError(
                f"Stationary(gdot=0): the rest state is unique only for alpha/sigma_c^2 > 1/2 "
                f"(got {a:g}); below, every frozen distribution is at rest: start from a "
                "Gaussian or a stationary flowing state instead")
        return Stationary(self.gdot, model)

    def _nd_rate(self):
        return self.gdot / self.model.rate_unit

    def rest_D(self):
        """D of the rest state: the positive root of D + sqrt(D) = alpha - 1/2."""
        q = self.model.alpha_reduced - 0.5
        r = (-1.0 + math.sqrt(1.0 + 4.0 * q)) / 2.0  # sqrt(D)
        return r * r

    def cell_averages(self, grid, sigma_c=1.0):
        m = self.model
        if self.gdot > 0.0:
            from .stationary import stationary_cell_averages

            P = stationary_cell_averages(m.alpha_reduced, self._nd_rate(), grid.faces)
            return _normalised(P, grid)
        D = self.rest_D()
        r = math.sqrt(D)
        A = r / (2.0 * m.alpha_reduced)
        f = grid.faces

        def primitive(s):  # int_0^s P for s >= 0
            s = np.asarray(s, dtype=np.float64)
            inner = A * (np.minimum(s, 1.0) + (np.minimum(s, 1.0) - 0.5 * np.minimum(s, 1.0) ** 2) / r)
            outer = np.where(s > 1.0, A * r * -np.expm1(-(s - 1.0) / r), 0.0)
            return inner + outer

        F = np.sign(f) * primitive(np.abs(f))
        return _normalised(np.diff(F) / grid.h, grid)

    def hints(self, sigma_c=1.0):
        if self.gdot > 0.0:
            from .stationary import stationary_state

            st = stationary_state(self.model.alpha_reduced, self._nd_rate())
            return Hints(st["sigma"], 0.3, self._nd_rate(), st["Gamma"])
        D = self.rest_D()
        return Hints(0.0, 0.3, 0.0, D / self.model.alpha_reduced)

    def extent(self, sigma_c=1.0):
        """The largest |s| (units of sigma_c) where the density is not negligible: 40 decay
        lengths of its tail beyond the threshold."""
        from .solver import decay_length

        h = self.hints(sigma_c)
        return 1.0 + 40.0 * decay_length(h.g0, self.model.alpha_reduced * h.Gamma0)

    def describe(self):
        return {"type": "Stationary", "gdot": self.gdot}


@dataclass(frozen=True, eq=False)
class FinalState(InitialState):
    """The final state of an earlier run, to continue it: P_final on the faces
    s_face (user units), and the time and strain it ended at."""

    faces: np.ndarray
    P: np.ndarray
    t0: float = 0.0
    gamma0: float = 0.0
    source: dict = field(default_factory=dict)

    @classmethod
    def from_dataset(cls, ds, model):
        missing = [v for v in ("P_final", "s_face") if v not in ds.variables]
        if missing or "t_final" not in ds.attrs:
            raise ValueError(
                "initial: the Dataset has no stored final state (variables P_final, s_face and "
                "attribute t_final); only runs of hlcreep.run and its presets with the fv scheme "
                "can be continued")
        for name in ("alpha", "sigma_c", "G0", "tau"):
            v = float(ds.attrs.get(name, math.nan))
            if not math.isclose(v, getattr(model, name), rel_tol=1e-12):
                raise ValueError(f"initial: the Dataset was run with {name} = {v:g}, this run "
                                 f"has {name} = {getattr(model, name):g}")
        return cls(np.asarray(ds["s_face"].values, dtype=np.float64),
                   np.asarray(ds["P_final"].values, dtype=np.float64),
                   float(ds.attrs["t_final"]), float(ds.attrs.get("gamma_final", 0.0)),
                   {"protocol": ds.attrs.get("protocol", ""), "t_final": float(ds.attrs["t_final"])})

    @property
    def grid(self):
        from .grid import Grid

        return Grid.from_faces(self.faces / self._sigma_c)

    _sigma_c = 1.0

    def bind(self, model):
        out = FinalState(self.faces, self.P, self.t0, self.gamma0, self.source)
        object.__setattr__(out, "_sigma_c", model.sigma_c)
        return out

    def cell_averages(self, grid, sigma_c=1.0):
        # A run's own solution may dip below zero by round-off where the density has
        # decayed to nothing: Rosenbrock23's stability function R(z) is negative for
        # z < -2.41, so a sink cell far out in a tail, stepped with dt > 2.4 tau,
        # overshoots its own ~1e-50 by its own size (14 of 27 default creep runs ended
        # with minima of -1e-255 ... -1e-50).  The solver accepts its states down to
        # -NEGATIVITY_TOL max P, and a continuation takes them as they are.
        from .solver import NEGATIVITY_TOL

        src = self.faces / sigma_c
        P = self.P * sigma_c
        if src.shape == grid.faces.shape and np.array_equal(src, grid.faces):
            return _normalised(P.copy(), grid, NEGATIVITY_TOL)
        from .kernels.remap import remap

        out = np.empty(grid.n_cells)
        remap(src, P, grid.faces, out)
        return _normalised(out, grid, NEGATIVITY_TOL)

    def hints(self, sigma_c=1.0):
        f = self.faces / sigma_c
        x = 0.5 * (f[1:] + f[:-1])
        h = np.diff(f)
        P = self.P * sigma_c
        mass = float(np.sum(h * P))
        mean = float(np.sum(h * x * P)) / mass
        width = math.sqrt(max(float(np.sum(h * (x - mean) ** 2 * P)) / mass, 1e-6))
        out = np.abs(x) > 1.0
        return Hints(mean, width, float(np.sum((h * x * P)[out])) / mass,
                     float(np.sum((h * P)[out])) / mass)

    def describe(self):
        return {"type": "FinalState", **self.source, "t0": self.t0}


def as_initial_state(initial, model):
    """An :class:`InitialState` from what :func:`hlcreep.run` accepts: a state, a
    callable P0(s), an array of cell averages, or a Dataset to continue."""
    import xarray as xr

    if isinstance(initial, xr.Dataset):
        return FinalState.from_dataset(initial, model).bind(model)
    if isinstance(initial, (Stationary, FinalState)):
        return initial.bind(model)
    if isinstance(initial, InitialState):
        return initial
    if callable(initial):
        return Density(initial)
    if isinstance(initial, (list, tuple, np.ndarray)):
        return CellAverages(np.asarray(initial, dtype=np.float64))
    raise ValueError(f"initial must be an initial state (Gaussian, Stationary, ...), a callable "
                     f"P0(s), cell averages or a Dataset to continue, got {type(initial).__name__}")
