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


def _as_list(x, n, what):
    """One entry per data set: a list is per data set; anything else (a tuple is a mixed
    model's (s_rel, s_abs)) applies to every data set."""
    if isinstance(x, list):
        if len(x) != n:
            raise ValueError(f"{what}: a list needs one entry per data set ({n}), got {len(x)}")
        return list(x)
    return [x] * n


def _load_all(data):
    import os

    from ..curves import read_curves, guess_kind

    if not isinstance(data, (list, tuple)):
        data = [data]
    if not data:
        raise ValueError("data: give at least one data set")
    from ..exports import kinds_in, read_export, sniff

    expanded = []
    for d in data:
        if isinstance(d, (str, os.PathLike)):
            if sniff(os.fspath(d)) is not None:
                # an export with several kinds of step is several data sets
                expanded += [read_export(d, k) for k in kinds_in(d)]
            else:
                expanded.append(read_curves(d, kind=guess_kind(d)))
        else:
            expanded.append(d)
    out = []
    for i, d in enumerate(expanded):
        if not hasattr(d, "data_vars"):
            raise ValueError(f"data set {i}: expected an xarray Dataset or a file path, got "
                             f"{type(d).__name__}")
        k = kind_of(d, i)
        out.append((k, check_dataset(d, k, i)))
    return out


def _units(datasets):
    """Common (stress units, time units) of the data sets; refused if they differ."""
    from .result import _time_of_rate

    su, tu = [], []
    for i, (k, d) in enumerate(datasets):
        if k == "creep":
            su.append((i, d["sigma_ext"].attrs["units"]))
            tu.append((i, d["t"].attrs["units"]))
        elif k == "startup":
            su.append((i, d["sigma"].attrs["units"]))
            tu.append((i, d["t"].attrs["units"]))
        else:
            su.append((i, d["sigma"].attrs["units"]))
            tu.append((i, _time_of_rate(d["gdot"].attrs["units"])))
    for what, lst in (("stress", su), ("time", tu)):
        ref = lst[0]
        for i, u in lst[1:]:
            if u != ref[1]:
                raise ValueError(f"data set {i}: {what} units {u!r} differ from data set {ref[0]}'s "
                                 f"{ref[1]!r}; convert one of them")
    return su[0][1], tu[0][1]


def run_joint(data, *, free, fixed, x0, per_dataset, observable, tol, noise, noise_model,
              elastic_step, n_starts, max_nfev, compare, profile=False):
    """The body of :func:`hlcreep.fit`."""
    import time

    from . import start as _start
    from .api import _observables
    from .evaluate import Evaluator
    from .noise import resolve as resolve_noise
    from .problems import CreepProblem, FlowCurveProblem, StartupProblem
    from .result import build_joint
    from .solve import Fitter

    t0 = time.perf_counter()
    datasets = _load_all(data)
    n = len(datasets)
    kinds = [k for k, _ in datasets]
    su, tu = _units(datasets)
    names, maps = global_names(kinds, per_dataset)
    free, fixed, x0 = resolve_joint(names, free, fixed, x0)
    if tol is not None:
        tol = float(tol)
        if not 1e-10 <= tol <= 1e-2:
            raise ValueError(f"tol must lie in [1e-10, 1e-2], got {tol!r}")
    models = _as_list(noise_model, n, "noise_model")
    levels = _as_list(noise, n, "noise")
    ev = Evaluator()
    subs, specs, labels = [], {}, []
    for i, (k, d) in enumerate(datasets):
        lab = f"d{i}"
        labels.append(lab)
        if k == "creep":
            obs = observable or ("gdot" if "gdot" in d else "gamma")
        else:
            obs = "sigma"
        obs = _observables(d, k, obs)
        sp = resolve_noise(k, obs, models[i], levels[i], prefix=f"data set {i} ")
        for o, v in sp.items():
            specs[f"{lab}_{o}"] = v
        sub_free, sub_fixed = sub_fixed_free(k, maps[i], free, fixed)
        if not sub_free:
            raise ValueError(f"data set {i} ({k}) depends on no free parameter; leave it out")
        log = {o: v.log_space for o, v in sp.items()}
        if k == "creep":
            pb = CreepProblem(d, obs, sub_free, sub_fixed, elastic_step=elastic_step, evaluator=ev,
                              log_space=log)
        elif k == "startup":
            pb = StartupProblem(d, obs, sub_free, sub_fixed, evaluator=ev, log_space=log)
        else:
            pb = FlowCurveProblem(d, obs, sub_free, sub_fixed, evaluator=ev, log_space=log)
        for o, m in pb.n_points.items():
            if m == 0:
                raise ValueError(f"data set {i}: column {o!r} has no finite points")
        subs.append(pb)
    jp = JointProblem(subs, maps, names, free, fixed, labels)
    if jp.Y.size <= len(free):
        raise ValueError(f"the data sets have {jp.Y.size} points together, not more than the "
                         f"{len(free)} free parameters ({', '.join(free)})")
    starts = _joint_starts(jp, kinds, free, fixed, x0, ev, n_starts, _start)
    if not starts:
        raise ValueError("no starting values could be read off the data; give x0=")
    scales = {nm: starts[0][nm] for nm in free if nm != "alpha"}
    fitter = Fitter(jp, noise=specs, tol=tol, scales=scales, max_nfev=max_nfev)
    fitter.run(starts)
    fitter.wall_time = time.perf_counter() - t0
    stats = fitter.statistics()
    ds = build_joint(fitter, datasets, labels, stats, starts, su, tu, per_dataset,
                     elastic_step=elastic_step)
    if profile:
        from .profile import attach_profiles

        attach_profiles(ds, fitter, stats, None if profile is True else profile)
    if compare:
        from .compare import attach_comparison

        fc = [f"d{i}_sigma" for i, k in enumerate(kinds) if k == "flow_curve"]
        attach_comparison(ds, datasets, fitter, stats, fc[0] if fc else None)
    ds.attrs["wall_time"] = float(time.perf_counter() - t0)
    return ds


def _joint_starts(jp, kinds, free, fixed, x0, ev, n_starts, _start):
    """Candidate starts: read off the first creep (else start-up, else flow-curve) data
    set, its parameters spread over the global ones, scored on the joint residuals."""
    order = ([i for i, k in enumerate(kinds) if k == "creep"]
             + [i for i, k in enumerate(kinds) if k == "startup"]
             + [i for i, k in enumerate(kinds) if k == "flow_curve"])
    i = order[0]
    sub = jp.subs[i]
    k = kinds[i]
    mp = jp.maps[i]
    known = dict(fixed) | dict(x0)
    sub_known = {}
    for sn, src in mp.items():
        srcs = src if isinstance(src, tuple) else (src,)
        if all(g in known for g in srcs):
            sub_known[sn] = float(np.prod([known[g] for g in srcs]))
    sub_fixed = {sn: v for sn, v in sub_known.items() if sn in sub.fixed}
    sub_x0 = {sn: v for sn, v in sub_known.items() if sn in sub.free}
    cands = {"creep": _start.creep_candidates, "startup": _start.startup_candidates,
             "flow_curve": _start.flow_curve_candidates}[k]
    sub_starts = cands(sub, sub_fixed, sub_x0, ev, n_best=max(n_starts, 3))
    out = []
    for sp in sub_starts:
        g = dict(fixed)
        for sn, src in mp.items():
            if isinstance(src, tuple):
                continue
            if src not in fixed:
                g[src] = sp[sn]
        for nm in jp.names:
            if nm.startswith("s_d_") and nm not in g:
                g[nm] = sp.get("s_d", next(v for kk, v in g.items() if kk.startswith("s_d")))
        if "G0_tau" in jp.names and "G0_tau" not in g:
            g["G0_tau"] = sp["G0_tau"]
        g.update(x0)
        if any(nm not in g for nm in jp.names):
            continue
        out.append(g)
    scored = []
    for g in out:
        _start._score(scored, jp, g, _start.TOL_CANDIDATES)
    return [c[1] for c in sorted(scored, key=lambda c: c[0])[:max(n_starts, 1)]]
