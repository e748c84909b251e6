"""The pipeline config: its JSON schema (derived from the protocol and scene
tables), number coercion and validation with errors that name the key.

``python -m hlcreep.workflow.config`` prints the schema as YAML; the copy in
``workflow/schemas/config.schema.yaml`` is that output (a test keeps them equal).
"""

from __future__ import annotations

import copy
import re

#: YAML 1.1 (PyYAML) reads 1e-5 and 1.0e4 as strings, and Snakemake's --config reads
#: every nested value as a string: these are JSON numbers and booleans
_FLOAT = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")
_INT = re.compile(r"^[-+]?\d+$")
_BOOL = {"true": True, "false": False}


class ConfigError(ValueError):
    """A config value that cannot be used; ``key`` is its path (scenes.fig1a.sweeps[0].s_d)."""

    def __init__(self, key, message):
        self.key = key
        self.message = message
        super().__init__(f"Invalid config at key '{key}': {message}")


def coerce_scalars(obj):
    """A copy of ``obj`` with numbers and booleans written as strings (``"1e-5"``,
    ``"64"``, ``"false"``) as numbers and booleans; no string value of the schema
    looks like one."""
    if isinstance(obj, dict):
        return {k: coerce_scalars(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [coerce_scalars(v) for v in obj]
    if isinstance(obj, str):
        text = obj.strip()
        if _INT.match(text):
            return int(text)
        if _FLOAT.match(text):
            return float(text)
        if text.lower() in _BOOL:
            return _BOOL[text.lower()]
    return obj


def _sweep_schema(protocol):
    props = {"protocol": {"const": protocol.name}}
    for a in protocol.axes:
        props[a.name] = a.values_schema()
    for o in protocol.options:
        props[o.name] = o.json_schema()
    return {
        "type": "object",
        "additionalProperties": False,
        "required": ["protocol", *protocol.axis_names],
        "properties": props,
    }


def _defaults_schema(protocol):
    return {
        "type": "object",
        "additionalProperties": False,
        "properties": {o.name: o.json_schema() for o in protocol.options},
        "description": protocol.description,
    }


def schema():
    """The JSON schema (draft 2020-12) of a pipeline config."""
    from .protocols import PROTOCOLS
    from .scenes import PLOT_OPTIONS, SCENES

    defs = {f"sweep_{p}": _sweep_schema(PROTOCOLS[p]) for p in PROTOCOLS}
    scenes = {}
    for s in SCENES.values():
        sweep = {
            "type": "object",
            "required": ["protocol"],
            "properties": {"protocol": {"enum": list(s.protocols)}},
            "allOf": [
                {"if": {"required": ["protocol"], "properties": {"protocol": {"const": p}}},
                 "then": {"$ref": f"#/$defs/sweep_{p}"}}
                for p in s.protocols
            ],
        }
        scenes[s.name] = {
            "type": "object",
            "additionalProperties": False,
            "required": ["sweeps"],
            "properties": {
                "sweeps": {"type": "array", "minItems": 1, "items": sweep},
                "plot": {
                    "type": "object",
                    "additionalProperties": False,
                    "properties": {k: PLOT_OPTIONS[k] for k in s.plot_options},
                },
            },
        }
    variables = {p: {"type": "array", "minItems": 1, "uniqueItems": True,
                     "items": {"type": "string", "pattern": r"^[A-Za-z_][A-Za-z0-9_]*$"}}
                 for p in PROTOCOLS}
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "hlcreep pipeline configuration",
        "description": (
            "Scenes (figures) with the sweeps they need, the solver defaults per protocol, "
            "how runs are batched and stored, and analysis options. Generated from "
            "hlcreep.workflow.protocols and hlcreep.workflow.scenes "
            "(python -m hlcreep.workflow.config)."),
        "type": "object",
        "additionalProperties": False,
        "required": ["scenes"],
        "$defs": defs,
        "properties": {
            "defaults": {
                "type": "object",
                "additionalProperties": False,
                "properties": {p: _defaults_schema(PROTOCOLS[p]) for p in PROTOCOLS},
            },
            "runs": {
                "type": "object",
                "additionalProperties": False,
                "properties": {
                    "batch_size": {"type": "integer", "minimum": 1, "maximum": 100000,
                                   "description": "points per run job at most"},
                    "dtype": {"enum": ["float32", "float64"],
                              "description": "precision of the stored time series"},
                    "variables": {"type": "object", "additionalProperties": False,
                                  "properties": variables,
                                  "description": "variables the store keeps, per protocol"},
                    "workers": {"type": "integer", "minimum": 0, "maximum": 1024,
                                "description": "worker processes solving the points "
                                               "(default: Snakemake's cores; 0: in the job's "
                                               "thread)"},
                    "reuse": {"type": "boolean",
                              "description": "reuse the stored points of a batch whose key is "
                                             "unchanged (false: a forced batch is solved again)"},
                    "dask_scheduler": {"type": "string", "minLength": 1,
                                       "description": "dask.distributed scheduler address: "
                                                      "the run jobs solve their points there"},
                },
            },
            "limits": {
                "type": "object",
                "additionalProperties": False,
                "properties": {
                    "paper_scheme_core_hours": {"type": "number", "minimum": 0,
                                                "description": "largest estimated cost of "
                                                               "the paper-scheme points"},
                },
            },
            "analysis": {
                "type": "object",
                "additionalProperties": False,
                "properties": {
                    "min_points": {"type": "integer", "minimum": 4,
                                   "description": "3-parameter fits need >= 4 points"},
                },
            },
            "scenes": {
                "type": "object",
                "minProperties": 1,
                "additionalProperties": False,
                "properties": scenes,
            },
            "fits": {
                "type": "object",
                "description": "fits of the model to measured curves, one entry per data set: "
                               "results/fits/<name>.nc and .png (hlcreep.fitting.scene)",
                "additionalProperties": _FIT_SCENE,
                "propertyNames": {"pattern": r"^[A-Za-z][A-Za-z0-9_-]*$"},
            },
        },
    }


#: a fit scene (hlcreep.fitting.scene.KEYS): the data file, the kind of curves, the choices
_FIT_SCENE = {
    "type": "object",
    "additionalProperties": False,
    "required": ["data", "kind"],
    "properties": {
        "data": {"type": "string", "minLength": 1,
                 "description": "long-format CSV with units in the header (hlcreep.read_curves); "
                                "a relative path is taken from the repository (the Snakefile's "
                                "directory), like the default config file"},
        "kind": {"enum": ["creep", "startup", "flow_curve"]},
        "free": {"type": "array", "uniqueItems": True,
                 "items": {"enum": ["alpha", "s_d", "sigma_c", "G0", "tau"]}},
        "fixed": {"type": "object", "additionalProperties": {"type": "number"}},
        "x0": {"type": "object", "additionalProperties": {"type": "number"}},
        "observable": {"oneOf": [{"type": "string"},
                                 {"type": "array", "minItems": 1, "uniqueItems": True,
                                  "items": {"type": "string"}}],
                       "description": "creep: gdot, gamma or both (default gdot)"},
        "noise": {"oneOf": [{"type": "null"}, {"type": "number", "exclusiveMinimum": 0},
                            {"type": "array", "minItems": 2, "maxItems": 2,
                             "items": {"type": ["number", "null"]}},
                            {"type": "object", "additionalProperties": {
                                "oneOf": [{"type": "number", "exclusiveMinimum": 0},
                                          {"type": "array", "minItems": 2, "maxItems": 2,
                                           "items": {"type": ["number", "null"]}}]}}],
                  "description": "known noise level(s): s_rel (relative model), s_abs (absolute), "
                                 "[s_rel, s_abs] (mixed), or per observable; default: estimated "
                                 "from the residuals"},
        "noise_model": {"oneOf": [{"type": "null"}, {"enum": ["relative", "absolute", "mixed"]},
                                  {"type": "object", "additionalProperties": {
                                      "enum": ["relative", "absolute", "mixed"]}}],
                        "description": "noise model (default: relative for creep and flow curves, "
                                       "mixed for start-up)"},
        "tol": {"type": ["number", "null"], "minimum": 1.0e-8, "maximum": 0.1},
        "units": {"type": "object", "additionalProperties": {"type": "string"}},
        "columns": {"type": "object", "additionalProperties": {"type": "string"}},
        "elastic_step": {"type": "boolean"},
        "title": {"type": "string"},
    },
}


def _path(err):
    path = ""
    for part in err.absolute_path:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else str(part))
    return path or "<top level>"


def validate(cfg):
    """Raise :class:`ConfigError` naming the key of the most relevant schema violation."""
    import jsonschema

    validator = jsonschema.Draft202012Validator(schema())
    err = jsonschema.exceptions.best_match(validator.iter_errors(cfg))
    if err is not None:
        raise ConfigError(_path(err), err.message)


def load(cfg):
    """The config with numbers coerced, validated; a new dict."""
    cfg = coerce_scalars(copy.deepcopy(dict(cfg)))
    validate(cfg)
    return cfg


def schema_yaml():
    import yaml

    header = ("# Generated by `python -m hlcreep.workflow.config` from the protocol and scene\n"
              "# tables (hlcreep/workflow/protocols.py, scenes.py); do not edit by hand.\n")
    return header + yaml.safe_dump(schema(), sort_keys=False, allow_unicode=True, width=100)


if __name__ == "__main__":  # pragma: no cover
    print(schema_yaml(), end="")
