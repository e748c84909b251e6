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
  (all axes fixed but the last) is one batch, split by the set of scenes that
  use its points (a *scene group*: a row shared by fig1a and fig2a is one batch
  of the points both use and one of those only fig2a uses) and into parts of at
  most ``runs.batch_size`` points.  A batch is one job and one file in the
  store; every point is in exactly one batch.
* Every scene reads products of its own points only (:meth:`Plan.scene_inputs`):
  a cube of the batches of its scene groups and the analyses of those cubes,
  under ``results/scenes/<scene>/``, or the protocol's full cube and analysis
  where the scene uses every point of them.  Scenes whose products would be the
  same share one (named after the first of them in the config), so that a
  figure target plans the jobs of its own points and analyses, and the default
  target still runs each point once.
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


def layer_options(protocol, base, layer, where):
    """``base`` options overridden by those a config layer (the defaults of a protocol,
    a sweep) sets.  The numerics have two exclusive sides, ``tol`` (global error
    control) and the expert's ``rtol``/``mesh_scale``/``h_min``: a layer that sets
    one side drops the other side of ``base``, and a layer may not set both."""
    from .protocols import NUMERICS_EXPERT, NUMERICS_TOL

    names = set(protocol.option_names)
    tol_side = [k for k in NUMERICS_TOL if k in names and k in layer]
    expert_side = [k for k in NUMERICS_EXPERT if k in names and k in layer]
    if tol_side and expert_side:
        raise ConfigError(where, f"give tol or the expert settings {expert_side}, not both: "
                          "tol chooses the step tolerance and the mesh itself")
    out = dict(base)
    if tol_side:
        out.update({k: None for k in NUMERICS_EXPERT if k in names})
    if expert_side:
        out.update({k: None for k in NUMERICS_TOL if k in names})
    out.update({k: layer[k] for k in protocol.option_names if k in layer})
    return out


def merge_options(protocol, old, new, where):
    """Options of a point shared by two sweeps, by each option's merge rule; a point
    asked for with tol by one sweep and with rtol by another is a conflict."""
    from .protocols import NUMERICS_EXPERT, NUMERICS_TOL

    def side(o):
        return ("tol" if any(o.get(k) is not None for k in NUMERICS_TOL)
                else "expert" if any(o.get(k) is not None for k in NUMERICS_EXPERT) else None)

    if side(old) and side(new) and side(old) != side(new):
        raise ConfigError(where, "a point shared by two sweeps is asked for with tol by one and "
                          "with rtol/mesh_scale by the other; give both the same numerics")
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
    scenes: tuple = ()  # the scenes that use every point of the batch (its scene group)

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


def scene_group(scenes):
    """The label of a set of scenes in a batch name: ``g`` and six hex digits of a hash
    of the sorted names (stable while the set of scenes using the points is)."""
    blob = ",".join(sorted(scenes)).encode()
    return "g" + hashlib.sha256(blob).hexdigest()[:6]


SCENES_DIR = "results/scenes"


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
    fits: dict = field(default_factory=dict)
    #: scene -> {plot keyword -> path}: what each figure reads
    scene_paths: dict = field(default_factory=dict)
    #: path -> spec of a product of some scenes' points only (built by the scene rules)
    subsets: dict = field(default_factory=dict)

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
        if chosen is not None:
            required = variables
        else:
            required = list(p.store if p.store_required is None else p.store_required)
        spec = {"dtype": self.store.get("dtype", "float32"), "variables": variables,
                "required": required,
                "float64": [v for v in p.store_float64 if v in variables],
                "summaries": [v for v in p.summaries if v not in variables]}
        # only where a protocol has them: the point keys of the others stay as they were
        for key, names in (("scalars", p.scalars), ("indexed", p.indexed),
                           ("array_attrs", p.array_attrs)):
            if names:
                spec[key] = list(names)
        return spec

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
        """Keyword -> path of the products scene ``scene`` reads: those of its own points."""
        return dict(self.scene_paths[scene])

    def subset_paths(self, kind, name):
        """The paths of the scene products of cube ``name`` (kind "cube") or analysis
        ``name`` (kind "analysis"), sorted."""
        return sorted(p for p, spec in self.subsets.items()
                      if spec["kind"] == kind and spec["name"] == name)

    def subset_owners(self, kind, name):
        """The scenes that own a scene product of ``kind`` ("cube", "analysis") ``name``
        (the ``{scene}`` wildcard of its rule), sorted."""
        return sorted({self.subsets[p]["scene"] for p in self.subset_paths(kind, name)})

    def subset(self, path):
        """The spec of a scene product: kind, name, owner scene, and its batch files
        (a cube) or its inputs keyword -> path (an analysis)."""
        try:
            return self.subsets[str(path)]
        except KeyError:
            raise KeyError(f"no scene product {path!r} in this config") from None

    def subset_inputs(self, path):
        """What a scene product is built from: batch files (cube) or keyword -> path."""
        spec = self.subset(path)
        return list(spec["batch_files"]) if spec["kind"] == "cube" else dict(spec["inputs"])

    def products(self):
        """Everything ``snakemake`` builds by default: figures, cubes, analyses."""
        from .analyses import ANALYSES

        out = [f"results/figures/{s}.{ext}" for s in self.scenes for ext in ("pdf", "png")]
        out += [self.path(f"cube:{p}") for p in PROTOCOLS if self.points.get(p)]
        out += [self.path(f"analysis:{a}") for a in ANALYSES if self.available(f"analysis:{a}")]
        out += [f"results/fits/{name}.{ext}" for name in self.fits for ext in ("nc", "png")]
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

    defaults = {name: layer_options(p, p.defaults, cfg.get("defaults", {}).get(name, {}),
                                    f"defaults.{name}")
                for name, p in PROTOCOLS.items()}
    points = {name: {} for name in PROTOCOLS}
    origin = {name: {} for name in PROTOCOLS}  # first sweep that asked for a point
    users = {name: {} for name in PROTOCOLS}  # the scenes that ask for a point
    scenes = {}
    for sname, scene in cfg["scenes"].items():
        sweeps = []
        for i, sw in enumerate(scene["sweeps"]):
            p = PROTOCOLS[sw["protocol"]]
            where = f"scenes.{sname}.sweeps[{i}]"
            axes = {a.name: axis_values(a, sw[a.name], f"{where}.{a.name}") for a in p.axes}
            opts = layer_options(p, defaults[p.name], sw, where)
            if opts.get("scheme") == "paper" and opts.get("tol") is not None:
                raise ConfigError(where, "scheme 'paper' (explicit Euler at the paper's N, dt) "
                                  "takes no tol; set rtol in this sweep (or scheme fv)")
            keys = [()]
            for a in p.axes:
                keys = [k + (v,) for k in keys for v in axes[a.name]]
            table = points[p.name]
            for k in keys:
                users[p.name].setdefault(k, set()).add(sname)
                if k in table:
                    table[k] = merge_options(p, table[k], opts, f"{where} and {origin[p.name][k]}")
                else:
                    table[k] = dict(opts)
                    origin[p.name][k] = where
            sweeps.append({"protocol": p.name, **axes})
        scenes[sname] = {"sweeps": sweeps, "plot": dict(scene.get("plot", {}))}

    runs = cfg.get("runs", {})
    store = {"dtype": runs.get("dtype", "float32"), "variables": runs.get("variables", {})}
    batch_size = int(runs.get("batch_size", 64))
    batches = {}
    for name, table in points.items():
        batches[name] = _batches(PROTOCOLS[name], table, batch_size, users[name])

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
    out = Plan(scenes=scenes, points=points, batches=batches, store=store,
               options=dict(runs), warnings=warnings, fits=dict(cfg.get("fits", {})))
    out.scene_paths, out.subsets = _scene_products(out, list(scenes))
    for sname, paths in out.scene_paths.items():
        missing = [k for k in SCENES[sname].inputs
                   if k not in SCENES[sname].optional and k not in paths]
        if missing:
            raise ConfigError(f"scenes.{sname}", f"the scene needs {missing}, which none of its "
                              "own sweeps provides (add a sweep of the protocol "
                              "it is built from)")
    return out


def _analysis_ok(analysis, present):
    """Whether an analysis can be built from the input keywords ``present`` (the rule of
    :func:`_available`: every required input, and one of ``any_of`` if it has them)."""
    req = [k for k in analysis.inputs if k not in analysis.optional]
    any_of = list(analysis.any_of) if analysis.any_of else ([] if req else list(analysis.optional))
    return all(k in present for k in req) and (not any_of or any(k in present for k in any_of))


def _scene_products(plan, scene_names):
    """(scene -> {keyword -> path}, path -> spec) of the products each scene reads.

    A scene's cube of a protocol holds the batches of its scene groups; its analyses
    are computed from its cubes and analyses.  A product equal to the full one (every
    batch of the protocol; the same inputs as the full analysis) is the full one's
    path; products equal between scenes share the path of the first scene."""
    from .analyses import ANALYSES
    from .scenes import SCENES

    canonical = {}  # what a product is made of -> its path
    subsets = {}
    scene_paths = {}
    for scene in scene_names:
        mine = {}

        def resolve(product, scene=scene, mine=mine):
            if product in mine:
                return mine[product]
            kind, name = product.split(":", 1)
            path = None
            if kind == "cube":
                every = plan.batches.get(name, {})
                own = tuple(b for b, batch in every.items() if scene in batch.scenes)
                if own and len(own) == len(every):
                    path = plan.path(product)
                elif own:
                    path = canonical.setdefault(("cube", name, own),
                                                f"{SCENES_DIR}/{scene}/cubes/{name}.nc")
                    subsets.setdefault(path, {
                        "kind": "cube", "name": name, "scene": scene, "batches": list(own),
                        "batch_files": [every[b].path for b in own]})
            else:
                a = ANALYSES[name]
                inputs = {k: resolve(p) for k, p in a.inputs.items()}
                inputs = {k: v for k, v in inputs.items() if v is not None}
                if _analysis_ok(a, inputs):
                    if inputs == plan.analysis_inputs(name):
                        path = plan.path(product)
                    else:
                        what = ("analysis", name, tuple(sorted(inputs.items())))
                        path = canonical.setdefault(
                            what, f"{SCENES_DIR}/{scene}/analysis/{name}.nc")
                        subsets.setdefault(path, {"kind": "analysis", "name": name,
                                                  "scene": scene, "inputs": inputs})
            mine[product] = path
            return path

        paths = {k: resolve(p) for k, p in SCENES[scene].inputs.items()}
        scene_paths[scene] = {k: v for k, v in paths.items() if v is not None}
    return scene_paths, subsets


def _available(product, points):
    kind, name = product.split(":", 1)
    if kind == "cube":
        return bool(points.get(name))
    from .analyses import ANALYSES

    a = ANALYSES[name]
    req = [p for k, p in a.inputs.items() if k not in a.optional]
    any_of = [a.inputs[k] for k in a.any_of] if a.any_of else ([] if req else [
        p for k, p in a.inputs.items() if k in a.optional])
    return all(_available(p, points) for p in req) and (
        not any_of or any(_available(p, points) for p in any_of))


def _batches(protocol, table, batch_size, users=None):
    """The batches of one protocol: rows, split by scene group (a row used by one set of
    scenes keeps the row's name), then into parts of at most ``batch_size`` points."""
    users = users or {}
    rows = {}
    n_fixed = len(protocol.batch_axes)
    for coords in sorted(table):
        group = tuple(sorted(users.get(coords, ())))
        rows.setdefault(coords[:n_fixed], {}).setdefault(group, []).append(coords)
    out = {}
    for fixed, groups in rows.items():
        for scenes, members in sorted(groups.items()):
            label = scene_group(scenes) if len(groups) > 1 else None
            n_parts = math.ceil(len(members) / batch_size)
            for part in range(n_parts):
                chunk = members[part * batch_size:(part + 1) * batch_size]
                name = protocol.batch_name(fixed, part if n_parts > 1 else None, group=label)
                out[name] = Batch(protocol.name, name, [(c, table[c]) for c in chunk], scenes)
    return out
