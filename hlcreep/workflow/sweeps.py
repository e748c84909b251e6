"""Sweep expansion, option merging, naming and batching: a validated config -> a :class:`Plan`.

* Every scene's sweeps are expanded (explicit lists, ``{start, stop, step}`` or
  ``{log10_start, log10_stop, log10_step}``, both ends included) and the values
  named (:meth:`hlcreep.workflow.protocols.Axis.label`).  A listed value the name
  cannot carry, or two distinct values with one name, are refused: a point is
  identified by its file name, so they would silently share results.  Log
  ranges are quantised to the name (10**-2.5 runs as 3.1623e-03).
* A point used by several sweeps runs once, with their options merged by the
  rule each option declares (largest t_end, smallest rtol, equal scheme...).
* The points of a protocol are grouped into *batches*: one row of a sweep
  (all axes fixed but the last) is one batch, split into parts of at most
  ``runs.batch_size`` points.  A batch is one job and one file in the store.
* Paper-scheme points are costed before anything runs: above
  ``limits.paper_scheme_core_hours`` the plan is refused, below it a warning
  gives the estimate.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field

from .config import ConfigError
from .protocols import PROTOCOLS

RUNS_DIR = "results/runs"
LOGS_DIR = "results/logs"


def expand_values(spec, key):
    """An explicit list, {start, stop, step} or {log10_start, log10_stop, log10_step}."""
    if isinstance(spec, (list, tuple)):
        return [float(v) for v in spec]
    if "step" in spec:
        a, b, h, log = spec["start"], spec["stop"], spec["step"], False
    else:
        a, b, h, log = spec["log10_start"], spec["log10_stop"], spec["log10_step"], True
    n = (b - a) / h
    if n < -1e-9 or abs(n - round(n)) > 1e-6:
        raise ConfigError(key, f"range {spec} does not contain its stop value")
    vals = [a + k * h for k in range(int(round(n)) + 1)]
    return [10.0**v for v in vals] if log else vals


def axis_values(axis, spec, key):
    """Expanded, checked and quantised values of one axis of one sweep (sorted)."""
    vals = expand_values(spec, key)
    is_list = isinstance(spec, (list, tuple))
    labels = {}
    for i, v in enumerate(vals):
        if not math.isfinite(v):
            raise ConfigError(f"{key}[{i}]" if is_list else key, f"{v} is not finite")
        if (is_list or axis.scale == "lin") and not axis.representable(v):
            where = f"{key}[{i}]" if is_list else key
            raise ConfigError(
                where, f"{v!r} is finer than the file-name resolution of {axis.name} "
                f"({axis.resolution}: it would be named {axis.label(v)} and share the results "
                f"of {axis.quantise(v)!r}); round it")
        lab = axis.label(v)
        if lab in labels and labels[lab] != v and not math.isclose(labels[lab], v, rel_tol=1e-12):
            raise ConfigError(
                key, f"values {labels[lab]!r} and {v!r} have the same file name {lab} "
                f"(resolution {axis.resolution})")
        labels[lab] = v
    return sorted({axis.quantise(v) for v in vals})


def merge_options(protocol, old, new, where):
    """Options of a point shared by two sweeps, by each option's merge rule."""
    out = dict(old)
    for k, v in new.items():
        if v is None:
            continue
        if out.get(k) is None:
            out[k] = v
            continue
        rule = protocol.option(k).merge
        if rule == "max":
            out[k] = max(out[k], v)
        elif rule == "min":
            out[k] = min(out[k], v)
        elif out[k] != v:
            raise ConfigError(where, f"conflicting {k!r} for a point shared with another sweep "
                              f"({out[k]!r} vs {v!r})")
    return out


@dataclass
class Batch:
    """One job of the run stage: the points of one row (part) of one protocol."""

    protocol: str
    name: str
    points: list  # [(coords tuple, options dict)], sorted

    @property
    def path(self):
        return f"{RUNS_DIR}/{self.protocol}/{self.name}.nc"

    def spec(self, store):
        """What the batch computes, as JSON-able data (its digest is the job's params)."""
        return {
            "protocol": self.protocol,
            "points": [[list(c), o] for c, o in self.points],
            "store": store,
        }

    def digest(self, store):
        blob = json.dumps(self.spec(store), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:20]


def point_key(protocol, coords, opts, store, version):
    """Identity of one stored point: parameters, options, store format and code version."""
    blob = json.dumps([protocol, list(coords), opts, store, version], sort_keys=True,
                      separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass
class Plan:
    """The expanded config: scenes, points per protocol, batches, products."""

    scenes: dict
    points: dict
    batches: dict
    store: dict
    options: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)

    # -------------------------------------------------------------- runs
    def batch_files(self, protocol):
        return [b.path for b in self.batches.get(protocol, {}).values()]

    def batch(self, protocol, name):
        try:
            return self.batches[protocol][name]
        except KeyError:
            raise KeyError(f"no batch {name!r} of protocol {protocol!r} in this config") from None

    def batch_of_path(self, path):
        parts = str(path).replace("\\", "/")
        head = f"{RUNS_DIR}/"
        i = parts.find(head)
        if i < 0 or not parts.endswith(".nc"):
            raise KeyError(path)
        protocol, name = parts[i + len(head):-3].split("/", 1)
        return self.batch(protocol, name)

    def store_spec(self, protocol):
        """What the store keeps of one protocol's runs (part of every point key)."""
        p = PROTOCOLS[protocol]
        chosen = self.store.get("variables", {}).get(protocol)
        variables = list(chosen if chosen is not None else p.store)
        required = list(variables if chosen is not None else (p.store_required or p.store))
        return {"dtype": self.store.get("dtype", "float32"), "variables": variables,
                "required": required,
                "float64": [v for v in p.store_float64 if v in variables],
                "summaries": [v for v in p.summaries if v not in variables]}

    def n_points(self, protocol=None):
        if protocol is None:
            return sum(len(v) for v in self.points.values())
        return len(self.points.get(protocol, {}))

    # -------------------------------------------------------------- products
    def available(self, product):
        """Whether a product (``cube:<protocol>``, ``analysis:<name>``) can be built."""
        return _available(product, self.points)

    @staticmethod
    def path(product):
        kind, name = product.split(":", 1)
        return {"cube": f"results/cubes/{name}.nc",
                "analysis": f"results/analysis/{name}.nc"}[kind]

    def analysis_inputs(self, name):
        from .analyses import ANALYSES

        a = ANALYSES[name]
        return {k: self.path(p) for k, p in a.inputs.items() if self.available(p)}

    def scene_inputs(self, scene):
        from .scenes import SCENES

        s = SCENES[scene]
        return {k: self.path(p) for k, p in s.inputs.items() if self.available(p)}

    def products(self):
        """Everything ``snakemake`` builds by default: figures, cubes, analyses."""
        from .analyses import ANALYSES

        out = [f"results/figures/{s}.{ext}" for s in self.scenes for ext in ("pdf", "png")]
        out += [self.path(f"cube:{p}") for p in PROTOCOLS if self.points.get(p)]
        out += [self.path(f"analysis:{a}") for a in ANALYSES if self.available(f"analysis:{a}")]
        return out


def _paper_cost(protocol, points):
    p = PROTOCOLS[protocol]
    if p.cost is None:
        return 0.0, 0
    sec, n = 0.0, 0
    for coords, opts in points.items():
        if opts.get("scheme") == "paper":
            sec += p.cost(dict(zip(p.axis_names, coords)), opts)
            n += 1
    return sec, n


def plan(cfg):
    """Expand a validated config (:func:`hlcreep.workflow.config.load`) into a :class:`Plan`."""
    from .scenes import SCENES

    defaults = {name: {**p.defaults, **cfg.get("defaults", {}).get(name, {})}
                for name, p in PROTOCOLS.items()}
    points = {name: {} for name in PROTOCOLS}
    origin = {name: {} for name in PROTOCOLS}  # first sweep that asked for a point
    scenes = {}
    for sname, scene in cfg["scenes"].items():
        sweeps = []
        for i, sw in enumerate(scene["sweeps"]):
            p = PROTOCOLS[sw["protocol"]]
            where = f"scenes.{sname}.sweeps[{i}]"
            axes = {a.name: axis_values(a, sw[a.name], f"{where}.{a.name}") for a in p.axes}
            opts = dict(defaults[p.name])
            opts.update({k: sw[k] for k in p.option_names if k in sw})
            keys = [()]
            for a in p.axes:
                keys = [k + (v,) for k in keys for v in axes[a.name]]
            table = points[p.name]
            for k in keys:
                if k in table:
                    table[k] = merge_options(p, table[k], opts, f"{where} and {origin[p.name][k]}")
                else:
                    table[k] = dict(opts)
                    origin[p.name][k] = where
            sweeps.append({"protocol": p.name, **axes})
        missing = [k for k, prod in SCENES[sname].inputs.items()
                   if k not in SCENES[sname].optional and not _available(prod, points)]
        if missing:
            raise ConfigError(f"scenes.{sname}", f"the scene needs {missing}, which no sweep of "
                              "the config provides (add a sweep of the protocol it is built from)")
        scenes[sname] = {"sweeps": sweeps, "plot": dict(scene.get("plot", {}))}

    runs = cfg.get("runs", {})
    store = {"dtype": runs.get("dtype", "float32"), "variables": runs.get("variables", {})}
    batch_size = int(runs.get("batch_size", 64))
    batches = {}
    for name, table in points.items():
        batches[name] = _batches(PROTOCOLS[name], table, batch_size)

    warnings = []
    limit_h = float(cfg.get("limits", {}).get("paper_scheme_core_hours", 1.0))
    total, n_total = 0.0, 0
    for name in PROTOCOLS:
        sec, n = _paper_cost(name, points[name])
        total, n_total = total + sec, n_total + n
    if n_total:
        msg = (f"{n_total} point(s) use scheme 'paper' (the paper's explicit Euler, "
               f"N = 8192, dt = 1e-5): about {total / 3600:.3g} core-hours")
        if total > limit_h * 3600:
            raise ConfigError("scheme", f"{msg}, over the limit limits.paper_scheme_core_hours = "
                              f"{limit_h:g}; use scheme 'fv' or raise the limit")
        warnings.append(msg)
    return Plan(scenes=scenes, points=points, batches=batches, store=store,
                options=dict(runs), warnings=warnings)


def _available(product, points):
    kind, name = product.split(":", 1)
    if kind == "cube":
        return bool(points.get(name))
    from .analyses import ANALYSES

    a = ANALYSES[name]
    req = [p for k, p in a.inputs.items() if k not in a.optional]
    opt = [p for k, p in a.inputs.items() if k in a.optional]
    return all(_available(p, points) for p in req) and (
        not opt or req or any(_available(p, points) for p in opt))


def _batches(protocol, table, batch_size):
    rows = {}
    for coords in sorted(table):
        rows.setdefault(coords[:-1], []).append(coords)
    out = {}
    for fixed, members in rows.items():
        n_parts = math.ceil(len(members) / batch_size)
        for part in range(n_parts):
            chunk = members[part * batch_size:(part + 1) * batch_size]
            name = protocol.batch_name(fixed, part if n_parts > 1 else None)
            out[name] = Batch(protocol.name, name, [(c, table[c]) for c in chunk])
    return out
