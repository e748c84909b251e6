"""Joint fits of several data sets of one sample: creep, start-up and flow curves together.

Every data set is its own problem (:mod:`hlcreep.fitting.problems`) in its own
parametrisation; the joint problem maps one vector of *global* parameters onto
each: alpha, sigma_c, G0 and tau are shared; s_d is shared or, with
``per_dataset=("s_d",)``, one per data set (``s_d_<i>``, i the data set's place
in the list: each preparation its own age); a flow curve takes G0_tau = G0 tau.
The Jacobian follows by the chain rule (the maps are linear in the internal
variables: alpha, and the logarithms of the scales), so no extra model runs.

Each observable of each data set is its own noise group (its own noise model
and level: different instruments, geometries or protocols).
"""

from __future__ import annotations

import numpy as np

from ..curves import KINDS, curves_from_dataset
from .parameters import KIND_PARAMS, is_log, _check_value

#: the parameters that may differ between data sets
PER_DATASET = ("s_d",)


def kind_of(ds, index):
    """The kind of a Dataset: ``attrs["kind"]`` where given, else from its variables and dims."""
    k = ds.attrs.get("kind")
    if k is not None:
        if k not in KINDS:
            raise ValueError(f"data set {index}: attrs['kind'] = {k!r} is not one of {', '.join(KINDS)}")
        return k
    dims = {n: tuple(ds[n].dims) for n in ds.data_vars}
    if any(d == ("sigma_ext", "t") for n, d in dims.items() if n in ("gdot", "gamma")):
        return "creep"
    if dims.get("sigma") == ("gdot", "t"):
        return "startup"
    if dims.get("sigma") == ("gdot",):
        return "flow_curve"
    raise ValueError(f"data set {index}: cannot tell its kind (no attrs['kind']; variables "
                     f"{', '.join(f'{n}{d}' for n, d in dims.items()) or 'none'}): creep needs gdot or "
                     "gamma over (sigma_ext, t), start-up sigma over (gdot, t), a flow curve sigma over (gdot,)")


def global_names(kinds, per_dataset):
    """Names of the global parameters, in order, and for each data set its map
    {sub-problem name: global name or the tuple of global names whose ln-sum it is}."""
    per_dataset = tuple(per_dataset or ())
    for n in per_dataset:
        if n not in PER_DATASET:
            raise ValueError(f"per_dataset: {n!r} cannot differ between data sets of one sample "
                             f"(allowed: {', '.join(PER_DATASET)})")
    dynamic = [k != "flow_curve" for k in kinds]
    if not any(dynamic):
        names = ["alpha", "sigma_c", "G0_tau"]
        return names, [{"alpha": "alpha", "sigma_c": "sigma_c", "G0_tau": "G0_tau"} for _ in kinds]
    names = ["alpha"]
    if "s_d" in per_dataset:
        names += [f"s_d_{i}" for i, d in enumerate(dynamic) if d]
    else:
        names.append("s_d")
    names += ["sigma_c", "G0", "tau"]
    maps = []
    for i, k in enumerate(kinds):
        if k == "flow_curve":
            maps.append({"alpha": "alpha", "sigma_c": "sigma_c", "G0_tau": ("G0", "tau")})
        else:
            maps.append({"alpha": "alpha", "s_d": f"s_d_{i}" if "s_d" in per_dataset else "s_d",
                         "sigma_c": "sigma_c", "G0": "G0", "tau": "tau"})
    return names, maps


def resolve_joint(names, free, fixed, x0):
    """Check free / fixed / x0 against the global names (messages name the parameter)."""
    free = tuple(names) if free is None else tuple(free)
    fixed = dict(fixed or {})
    x0 = dict(x0 or {})
    for n in free:
        if n not in names:
            raise ValueError(f"free: {n!r} is not a parameter of this joint fit "
                             f"(parameters: {', '.join(names)})")
    if len(set(free)) != len(free):
        raise ValueError(f"free: a parameter is listed twice ({', '.join(free)})")
    if not free:
        raise ValueError("free: no parameter to fit")
    for n, v in list(fixed.items()):
        if n not in names:
            raise ValueError(f"fixed: {n!r} is not a parameter of this joint fit "
                             f"(parameters: {', '.join(names)})")
        if n in free:
            raise ValueError(f"{n!r} is both free and fixed")
        fixed[n] = _check_value(f"fixed {n}", n, v)
    missing = [n for n in names if n not in free and n not in fixed]
    if missing:
        raise ValueError(f"{', '.join(missing)} neither free nor fixed: list them in free or give "
                         "their values in fixed")
    for n, v in list(x0.items()):
        if n not in free:
            raise ValueError(f"x0: {n!r} is not a free parameter (free: {', '.join(free)})")
        x0[n] = _check_value(f"x0 {n}", n, v)
    return free, fixed, x0


class JointProblem:
    """Several problems with shared parameters (the interface of :class:`Problem`)."""

    kind = "joint"

    def __init__(self, subs, maps, names, free, fixed, labels):
        self.subs = subs
        self.maps = maps
        self.names = tuple(names)
        self.free = tuple(free)
        self.fixed = dict(fixed)
        self.labels = list(labels)
        self.observables = ()
        self.Y = np.concatenate([s.Y for s in subs])
        groups, self.group_names, self.log = [], [], {}
        for s, lab in zip(subs, labels):
            groups.append(s.group + len(self.group_names))
            for o in s.observables:
                g = f"{lab}_{o}"
                self.group_names.append(g)
                self.log[g] = s.log[o]
        self.group = np.concatenate(groups)
        self.n_points = {g: int(np.sum(self.group == i)) for i, g in enumerate(self.group_names)}
        self.exact = all(s.exact for s in subs)
        self._slices = np.cumsum([0] + [s.Y.size for s in subs])
        # d theta_sub / d theta_global for each sub-problem (constant: the maps are linear)
        self._A = []
        for s, mp in zip(subs, maps):
            A = np.zeros((len(s.free), len(self.free)))
            for a, sn in enumerate(s.free):
                src = mp[sn]
                for gn in (src if isinstance(src, tuple) else (src,)):
                    if gn in self.free:
                        A[a, self.free.index(gn)] = 1.0
            self._A.append(A)

    # ------------------------------------------------------------------ parameters
    def params(self, theta):
        p = dict(self.fixed)
        for name, th in zip(self.free, theta):
            p[name] = float(np.exp(th)) if is_log(name) else float(th)
        return p

    def theta(self, values):
        return np.array([np.log(values[n]) if is_log(n) else float(values[n]) for n in self.free])

    def sub_values(self, p, i):
        """All parameters of sub-problem i (its names) from the global values ``p``."""
        out = {}
        for sn, src in self.maps[i].items():
            out[sn] = (float(np.prod([p[g] for g in src])) if isinstance(src, tuple) else p[src])
        return out

    def _sub_theta(self, theta, i):
        return self.subs[i].theta(self.sub_values(self.params(theta), i))

    # ------------------------------------------------------------------ fit space
    def predictions(self, theta, tol=None):
        return np.concatenate([s.predictions(self._sub_theta(theta, i), tol)
                               for i, s in enumerate(self.subs)])

    def model_values(self, theta, tol=None):
        return np.concatenate([s.model_values(self._sub_theta(theta, i), tol)
                               for i, s in enumerate(self.subs)])

    def jacobian(self, theta, tol=None):
        return np.vstack([s.jacobian(self._sub_theta(theta, i), tol) @ self._A[i]
                          for i, s in enumerate(self.subs)])

    def part(self, flat, i):
        """The entries of sub-problem i in a vector in the order of ``self.Y``."""
        return flat[self._slices[i]:self._slices[i + 1]]


def sub_fixed_free(kind, mp, free, fixed):
    """A sub-problem's free names (those that depend on a free global parameter) and
    the fixed values of the rest."""
    sub_free, sub_fixed = [], {}
    for sn in KIND_PARAMS[kind]:
        src = mp[sn]
        srcs = src if isinstance(src, tuple) else (src,)
        if any(g in free for g in srcs):
            sub_free.append(sn)
        else:
            sub_fixed[sn] = float(np.prod([fixed[g] for g in srcs]))
    return tuple(sub_free), sub_fixed


def check_dataset(ds, kind, index):
    """The Dataset in the layout of :func:`hlcreep.read_curves` (refused otherwise, naming it)."""
    try:
        return curves_from_dataset(ds, kind)
    except ValueError as exc:
        raise ValueError(f"data set {index} ({ds.attrs.get('source', kind)}): {exc}") from None
