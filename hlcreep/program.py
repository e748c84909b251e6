"""Loading programs: a rheological history as a list of stages.

A stage imposes either the stress or the strain rate for a while:

* :class:`Stress` ``(sigma, t, until=None)``: constant stress (creep; sigma = 0 is
  recovery).  A stress different from the current one is applied as an
  instantaneous elastic step: P shifts rigidly, the strain jumps by the
  difference / G0.
* :class:`Rate` ``(gdot, t=None, strain=None, until=None)``: constant rate
  (start-up, pre-shear), for a time or a strain increment.
* :class:`Rest` ``(t)``: zero rate, i.e. stress relaxation at fixed strain.
* :class:`OscillatoryStrain` ``(gamma0, omega, cycles)``: gamma = gamma_start +
  gamma0 sin(omega t').
* :class:`OscillatoryStress` ``(sigma0, omega, cycles, mean=0)``: sigma = mean +
  sigma0 sin(omega t'), the rate from the stress balance
  G0 gdot = dsigma/dt + (1/tau) int_{|s|>sigma_c} s P ds.

``until`` ends a stage early at an event: ``"steady"`` (the response reached the
exact stationary value of its stress or rate and stopped changing), ``"arrest"``
(the plastic activity Gamma fell below its floor and keeps falling), or both.
``t`` is then the longest the stage may run.  Times t' are counted from the
start of each stage; all values are in the user's units (those of sigma_c, G0
and tau).
"""

import json
import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from .model import check_finite
from .solver import KernelStage, StageOutputs, output_times

EVENTS = ("steady", "arrest")
#: default number of outputs per cycle of an oscillation (uniform, both ends included)
POINTS_PER_CYCLE = 64


def _events(until, index, allowed):
    if until is None:
        return frozenset()
    items = (until,) if isinstance(until, str) else tuple(until)
    for u in items:
        if u not in EVENTS:
            raise ValueError(f"stage {index}: until must be None, 'steady', 'arrest' or a tuple of "
                             f"them, got {until!r}")
        if u not in allowed:
            raise ValueError(f"stage {index}: until={u!r} is not possible for this stage")
    return frozenset(items)


def check_times(name, values, lo=None, hi=None):
    """``values`` as a float array of strictly increasing, finite times within [lo, hi]
    (user units); a ValueError naming ``name`` otherwise.

    Unsorted or repeated times are refused rather than sorted and merged (a list in
    the wrong order is a mistake to report), and so are strings and booleans
    (``np.asarray(["1", "2"], float)`` would convert them)."""
    raw = np.asarray(values, dtype=object).ravel() if not isinstance(values, np.ndarray) \
        else values.ravel()
    if raw.dtype.kind in "bUSO" and raw.size:
        for v in raw.tolist():
            if isinstance(v, (bool, np.bool_, str, bytes)) or v is None:
                raise ValueError(f"{name} must be real numbers, got {v!r} in {name}")
    try:
        t = np.asarray(raw, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be real numbers, got {values!r}") from None
    if not np.all(np.isfinite(t)):
        raise ValueError(f"{name} must be finite (NaN or inf given)")
    if t.size > 1:
        d = np.diff(t)
        if not np.all(d > 0):
            i = int(np.flatnonzero(~(d > 0))[0])
            what = "repeats" if d[i] == 0 else "is below"
            raise ValueError(f"{name} must be strictly increasing: {name}[{i + 1}] = {t[i + 1]:g} "
                             f"{what} {name}[{i}] = {t[i]:g} (sort them and drop repeats)")
    tol = lambda x: 1e-12 * max(1.0, abs(x))  # noqa: E731
    if lo is not None and t.size and t[0] < lo - tol(lo):
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}] (the program's span), got "
                         f"{t[0]:g}")
    if hi is not None and t.size and t[-1] > hi + tol(hi):
        raise ValueError(f"{name} must lie in [{lo:g}, {hi:g}] (the program's span), got "
                         f"{t[-1]:g}")
    if lo is not None and hi is not None:
        t = np.clip(t, lo, hi)
    return t


def _num(index, name, value, **kw):
    if isinstance(value, (bool, np.bool_)) or isinstance(value, str):
        raise ValueError(f"stage {index}: {name} must be a real number, got {value!r}")
    try:
        return check_finite(name, value, **kw)
    except ValueError as exc:
        raise ValueError(f"stage {index}: {exc}") from None


class Stage:
    """Base of the stages.  ``control`` is "stress" or "rate"."""

    control = "stress"

    def describe(self):
        return {"type": type(self).__name__, **{k: v for k, v in asdict(self).items()
                                                 if v is not None}}

    def checked(self, index):
        """The stage with validated fields (ValueError naming stage ``index`` and the field)."""
        raise NotImplementedError

    def default_times(self, tau, per_decade, n_out, points_per_cycle):
        """Default output times in stage time (user units): log-spaced, ``per_decade``
        per decade from 1e-2 tau (the grid every run shares, so cubes combine exactly)."""
        if not self.duration > 0:
            return np.zeros(1)
        return output_times(self.duration / tau, per_decade) * tau


@dataclass(frozen=True)
class Stress(Stage):
    """A stage of constant imposed stress (creep; ``sigma = 0`` is recovery).

    A stress different from the current mean starts the stage with an
    instantaneous elastic step: every local stress moves by the step and the
    strain jumps by the step divided by G0.

    Parameters
    ----------
    sigma : float
        The imposed stress (units of ``sigma_c``).
    t : float
        The stage's duration (units of ``tau``), >= 0.
    until : str or sequence of str, optional
        End the stage early at an event: ``"steady"`` (the response within 1e-2
        of its exact stationary value and flat, held for a factor 3 in time),
        ``"arrest"`` (the plastic activity dies out), or both.

    See Also
    --------
    hlcreep.run : runs a list of stages.

    Examples
    --------
    >>> import hlcreep
    >>> ds = hlcreep.run(0.3, hlcreep.Gaussian(0.28),
    ...                  [hlcreep.Stress(0.42, 1e3, until="steady")])
    >>> ds.attrs["stage_ends"]
    '["steady"]'
    """
    sigma: float
    t: float
    until: object = None
    control = "stress"

    def checked(self, index):
        sigma = _num(index, "sigma", self.sigma)
        t = _num(index, "t", self.t, nonnegative=True)
        until = _events(self.until, index, EVENTS)
        return Stress(sigma, t, tuple(sorted(until)) or None)

    @property
    def duration(self):
        return self.t

    def kernel_stage(self, model, rtol):
        from .stationary import gdot_of_sigma

        sig = self.sigma / model.sigma_c
        a = model.alpha_reduced
        target = 0.0
        if sig != 0.0 and (a >= 0.5 or abs(sig) > _yield_nd(a)):
            target = math.copysign(gdot_of_sigma(a, abs(sig)), sig)
        return KernelStage("stress", sig, self.t / model.tau, until=_until(self.until),
                           steady_target=target)


@dataclass(frozen=True)
class Rate(Stage):
    """A stage of constant imposed strain rate (start-up, pre-shear).

    Parameters
    ----------
    gdot : float
        The imposed strain rate (units of ``1/tau``).
    t : float, optional
        The stage's duration (units of ``tau``).
    strain : float, optional
        The strain to shear to instead of a duration (``t = strain / |gdot|``);
        give exactly one of ``t`` and ``strain``.
    until : str or sequence of str, optional
        ``"steady"`` ends the stage at steady flow (the stress within 1e-2 of
        its exact stationary value, held for a factor 3 in time); under
        ``gdot = 0`` only ``"arrest"`` is allowed.

    Examples
    --------
    >>> import hlcreep
    >>> su = hlcreep.run(0.2, hlcreep.Gaussian(0.26), [hlcreep.Rate(0.01, strain=1.5)])
    >>> round(float(su.gamma[-1]), 6)
    1.5
    """
    gdot: float
    t: float = None
    strain: float = None
    until: object = None
    control = "rate"

    def checked(self, index):
        gdot = _num(index, "gdot", self.gdot)
        if (self.t is None) == (self.strain is None):
            raise ValueError(f"stage {index}: give exactly one of t and strain")
        if self.strain is not None:
            strain = _num(index, "strain", self.strain, positive=True)
            if gdot == 0.0:
                raise ValueError(f"stage {index}: strain = {self.strain!r} asks for a strain end "
                                 "under zero rate (gdot = 0): give t instead")
            t = strain / abs(gdot)
        else:
            strain = None
            t = _num(index, "t", self.t, nonnegative=True)
        allowed = ("steady",) if gdot != 0.0 else ("arrest",)
        until = _events(self.until, index, allowed)
        return Rate(gdot, t=t, strain=strain, until=tuple(sorted(until)) or None)

    @property
    def duration(self):
        return self.t

    def default_times(self, tau, per_decade, n_out, points_per_cycle):
        """``n_out`` times uniform in time (and strain) under a nonzero rate."""
        if self.gdot == 0.0 or not self.t > 0:
            return Stage.default_times(self, tau, per_decade, n_out, points_per_cycle)
        return np.linspace(0.0, self.t, n_out + 1)[1:]

    def kernel_stage(self, model, rtol):
        g = self.gdot / model.rate_unit
        target = 0.0
        if g != 0.0:
            from .stationary import stationary_state

            target = math.copysign(stationary_state(model.alpha_reduced, abs(g))["sigma"], g)
        return KernelStage("rate", g, self.t / model.tau, until=_until(self.until),
                           steady_target=target)

    def describe(self):
        d = {"type": "Rate", "gdot": self.gdot, "t": self.t}
        if self.strain is not None:
            d["strain"] = self.strain
        if self.until:
            d["until"] = self.until
        return d


@dataclass(frozen=True)
class Rest(Stage):
    """A stage at rest: zero strain rate at fixed strain (stress relaxation).

    Parameters
    ----------
    t : float
        The stage's duration (units of ``tau``).
    until : str or sequence of str, optional
        ``"arrest"`` ends the rest when the plastic activity has died out.

    Examples
    --------
    >>> import hlcreep
    >>> ds = hlcreep.run(0.3, hlcreep.Stationary(0.1), [hlcreep.Rest(100.0)])
    >>> 0.1 < float(ds.sigma[-1]) < float(ds.sigma[0])     # a residual stress
    True
    """
    t: float
    until: object = None
    control = "rate"
    gdot = 0.0

    def checked(self, index):
        t = _num(index, "t", self.t, nonnegative=True)
        until = _events(self.until, index, ("arrest",))
        return Rest(t, tuple(sorted(until)) or None)

    @property
    def duration(self):
        return self.t

    def kernel_stage(self, model, rtol):
        return KernelStage("rate", 0.0, self.t / model.tau, until=_until(self.until))


def _cycles_stage(index, omega, cycles):
    w = _num(index, "omega", omega, positive=True)
    if isinstance(cycles, (bool, np.bool_)):
        raise ValueError(f"stage {index}: cycles must be a positive number, got {cycles!r}")
    c = _num(index, "cycles", cycles, positive=True)
    return w, c


@dataclass(frozen=True)
class OscillatoryStrain(Stage):
    """A stage of imposed sinusoidal strain, gamma = gamma_start + gamma0 sin(omega t').

    t' is the time since the stage started. Outputs are uniform in time, an
    integer number per cycle, as :func:`hlcreep.analysis.oscillation.cycle_moduli`
    needs.

    Parameters
    ----------
    gamma0 : float
        The strain amplitude, > 0.
    omega : float
        The angular frequency (units of ``1/tau``), > 0.
    cycles : float
        The number of cycles, > 0.

    See Also
    --------
    hlcreep.oscillatory : the preset, which also returns G', G'' per cycle.

    Examples
    --------
    >>> import hlcreep
    >>> ds = hlcreep.run(0.6, hlcreep.Stationary(0.0),
    ...                  [hlcreep.OscillatoryStrain(1e-3, 1.0, 2)])
    >>> ds.attrs["stage_ends"]
    '["t_end"]'
    """
    gamma0: float
    omega: float
    cycles: float
    control = "rate"

    def checked(self, index):
        g0 = _num(index, "gamma0", self.gamma0, positive=True)
        w, c = _cycles_stage(index, self.omega, self.cycles)
        return OscillatoryStrain(g0, w, c)

    @property
    def duration(self):
        return 2.0 * math.pi * self.cycles / self.omega

    def default_times(self, tau, per_decade, n_out, points_per_cycle):
        """``points_per_cycle`` uniform times per cycle, both ends included (the
        harmonics of a cycle are then exact trapezoidal sums)."""
        n = max(1, int(round(self.cycles * points_per_cycle)))
        return np.arange(n + 1) * (self.duration / n)

    def kernel_stage(self, model, rtol):
        # gdot = gamma0 omega cos(omega t') = gamma0 omega sin(omega t' + pi/2)
        w = self.omega * model.tau
        amp = self.gamma0 / model.strain_unit * w
        return KernelStage("rate", 0.0, self.duration / model.tau, amplitude=amp, omega=w,
                           phase=math.pi / 2.0)


@dataclass(frozen=True)
class OscillatoryStress(Stage):
    """A stage of imposed sinusoidal stress, sigma = mean + sigma0 sin(omega t').

    t' is the time since the stage started; a ``mean`` different from the current
    stress starts the stage with an elastic step.

    Parameters
    ----------
    sigma0 : float
        The stress amplitude (units of ``sigma_c``), > 0.
    omega : float
        The angular frequency (units of ``1/tau``), > 0.
    cycles : float
        The number of cycles, > 0.
    mean : float, default 0
        The mean stress (units of ``sigma_c``).

    Examples
    --------
    >>> import hlcreep
    >>> ds = hlcreep.run(0.6, hlcreep.Stationary(0.0),
    ...                  [hlcreep.OscillatoryStress(1e-3, 1.0, 2)])
    >>> float(abs(ds.sigma).max()) <= 1e-3 + 1e-12
    True
    """
    sigma0: float
    omega: float
    cycles: float
    mean: float = 0.0
    control = "stress"

    def checked(self, index):
        s0 = _num(index, "sigma0", self.sigma0, positive=True)
        w, c = _cycles_stage(index, self.omega, self.cycles)
        mean = _num(index, "mean", self.mean)
        return OscillatoryStress(s0, w, c, mean)

    @property
    def duration(self):
        return 2.0 * math.pi * self.cycles / self.omega

    default_times = OscillatoryStrain.default_times

    def kernel_stage(self, model, rtol):
        w = self.omega * model.tau
        amp = self.sigma0 / model.sigma_c
        # the rate's error is controlled relative to its own scale: it crosses zero
        # twice a cycle, where a purely relative test would demand steps of 0
        return KernelStage("stress", self.mean / model.sigma_c, self.duration / model.tau,
                           amplitude=amp, omega=w, g_atol=rtol * amp * w)


STAGE_TYPES = {cls.__name__: cls for cls in (Stress, Rate, Rest, OscillatoryStrain,
                                             OscillatoryStress)}


def _until(until):
    return frozenset((until,) if isinstance(until, str) else (until or ()))


def _yield_nd(a):
    from .stationary import yield_stress

    return yield_stress(a)


def stage_from_dict(d, index=0):
    """A stage from its description, e.g. {"type": "Stress", "sigma": 0.4, "t": 100}."""
    if not isinstance(d, dict) or "type" not in d:
        raise ValueError(f"stage {index}: a stage is a mapping with a 'type' "
                         f"(one of {sorted(STAGE_TYPES)}), got {d!r}")
    cls = STAGE_TYPES.get(d["type"])
    if cls is None:
        raise ValueError(f"stage {index}: unknown stage type {d['type']!r}; "
                         f"known: {sorted(STAGE_TYPES)}")
    fields = {k: v for k, v in d.items() if k != "type"}
    try:
        return cls(**fields)
    except TypeError as exc:
        raise ValueError(f"stage {index}: {exc}") from None


class Program:
    """A validated list of stages and what follows from it: kernel stages, output
    times, the machine-readable description."""

    def __init__(self, stages):
        if isinstance(stages, Stage) or isinstance(stages, dict):
            stages = [stages]
        try:
            stages = list(stages)
        except TypeError:
            raise ValueError("stages must be a list of stages (Stress, Rate, Rest, "
                             "OscillatoryStrain, OscillatoryStress)") from None
        if not stages:
            raise ValueError("stages must not be empty")
        checked = []
        for i, s in enumerate(stages):
            if isinstance(s, dict):
                s = stage_from_dict(s, i)
            if not isinstance(s, Stage):
                raise ValueError(f"stage {i}: unknown stage type {type(s).__name__}; known: "
                                 f"{sorted(STAGE_TYPES)}")
            checked.append(s.checked(i))
        self.stages = checked

    def __len__(self):
        return len(self.stages)

    @property
    def durations(self):
        return np.array([s.duration for s in self.stages])

    def nominal_starts(self, t0=0.0):
        """Stage start times if every stage runs its full duration."""
        return t0 + np.concatenate([[0.0], np.cumsum(self.durations)[:-1]])

    def describe(self):
        return [s.describe() for s in self.stages]

    def to_json(self):
        return json.dumps(self.describe(), sort_keys=True)

    def imposes_rate(self, k):
        """True for a stage that imposes a nonzero rate (fronts advected while D ~ 0)."""
        s = self.stages[k]
        return s.control == "rate" and not isinstance(s, Rest) and \
            (isinstance(s, OscillatoryStrain) or s.gdot != 0.0)

    def kernel_stages(self, model, rtol, rate_options):
        """KernelStages; ``rate_options`` (limiter, gamma_atol, pos_tol) apply to the
        stages that impose a nonzero rate."""
        out = []
        for k, s in enumerate(self.stages):
            ks = s.kernel_stage(model, rtol)
            if rate_options and self.imposes_rate(k):
                ks = replace(ks, **rate_options)
            out.append(ks)
        return out

    def outputs(self, model, *, times=None, snapshots=(), t0=0.0, per_decade=50, n_out=1000,
                points_per_cycle=POINTS_PER_CYCLE):
        """One :class:`~hlcreep.solver.StageOutputs` per stage (kernel units), and the
        per-stage flags of which times are time-series outputs.

        ``times`` and ``snapshots`` are global times (user units), strictly increasing
        within the program's nominal span (:func:`check_times`), each assigned to
        the stage whose nominal interval [start, start + duration) holds it (the last
        stage also takes its end); a stage that ended early at an event starts the
        next one earlier, and that stage's requests keep their offsets from its
        start; without ``times`` every stage has its default grid:
        log-spaced (``per_decade`` per decade from 1e-2 tau) under constant stress and
        at rest, ``n_out`` uniform points under a constant rate, ``points_per_cycle``
        per cycle of an oscillation.
        """
        tau = model.tau
        starts = self.nominal_starts(t0)
        ends = starts + self.durations
        n = len(self.stages)

        def assign(ts):
            ts = np.asarray(ts, dtype=np.float64).ravel()
            k = np.searchsorted(starts, ts, side="right") - 1
            k = np.clip(k, 0, n - 1)
            return k, ts - starts[k]

        # (stage, stage time, is a time-series output) of every request, as arrays: a
        # loop over 681 requests cost 0.4 ms, a tenth of a short creep run (measured)
        parts = []
        if times is None:
            for k, s in enumerate(self.stages):
                tk = np.asarray(s.default_times(tau, per_decade, n_out, points_per_cycle),
                                dtype=np.float64).ravel()
                parts.append((np.full(tk.size, k), tk, np.ones(tk.size, bool)))
        else:
            t = check_times("times", times, t0, ends[-1])
            if t.size == 0:
                raise ValueError("times must not be empty (None gives the default grid)")
            k, tr = assign(t)
            parts.append((k, np.maximum(tr, 0.0), np.ones(t.size, bool)))
        snap = check_times("snapshots", () if snapshots is None else snapshots, t0, ends[-1])
        if snap.size:
            k, tr = assign(snap)
            parts.append((k, np.maximum(tr, 0.0), np.zeros(snap.size, bool)))
        req_k = np.concatenate([p[0] for p in parts]) if parts else np.zeros(0, np.int64)
        req_t = np.concatenate([p[1] for p in parts]) if parts else np.zeros(0)
        req_out = np.concatenate([p[2] for p in parts]) if parts else np.zeros(0, bool)
        result, flags = [], []
        for k in range(n):
            sel = req_k == k
            tk = req_t[sel]
            out = req_out[sel]
            # one row per distinct time: an output if any request there is, a snapshot
            # if any request there is one
            tu, inv = np.unique(tk, return_inverse=True)
            is_out = np.zeros(tu.size, dtype=bool)
            is_snap = np.zeros(tu.size, dtype=bool)
            np.logical_or.at(is_out, inv, out)
            np.logical_or.at(is_snap, inv, ~out)
            result.append(StageOutputs(tu / tau, is_snap))
            flags.append(is_out)
        return result, flags
