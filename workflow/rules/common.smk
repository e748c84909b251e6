# Shared set-up: config validation, sweep expansion, file naming, solver version.
import hashlib
import json
import math
import os
import subprocess
from pathlib import Path

from snakemake.exceptions import WorkflowError
from snakemake.utils import validate

from hlcreep.pipeline import run_point

ROOT = Path(workflow.basedir)
SCHEMA = ROOT / "workflow" / "schemas" / "config.schema.yaml"

# Jobs import the hlcreep package of this checkout, run serial numba kernels
# (threads: 1 lets -j2 put two jobs side by side; Snakemake sets OMP_NUM_THREADS
# but not NUMBA_NUM_THREADS) and never open a display.
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p
)
os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ["MPLBACKEND"] = "Agg"


envvars:
    "PYTHONPATH",
    "NUMBA_NUM_THREADS",
    "MPLBACKEND",


def _config_error_path(cfg):
    """Path of the first schema violation, e.g. scenes.fig1a.sweeps[0].s_d[1]."""
    import jsonschema
    import yaml

    schema = yaml.safe_load(SCHEMA.read_text())
    validator = jsonschema.Draft202012Validator(schema)
    err = jsonschema.exceptions.best_match(validator.iter_errors(cfg))
    if err is None:
        return None, None
    path = ""
    for part in err.absolute_path:
        path += f"[{part}]" if isinstance(part, int) else (f".{part}" if path else part)
    return path or "<top level>", err.message


try:
    validate(config, str(SCHEMA))
except WorkflowError as exc:
    key, msg = _config_error_path(config)
    raise WorkflowError(f"Invalid config at key '{key}': {msg}") from exc


# ---------------------------------------------------------------- sweeps


def fmt_lin(x):
    """File-name form of alpha, s_d, dsigma (4 decimals; 0.30000000000000004 -> 0.3000)."""
    s = f"{x:.4f}"
    return "0.0000" if s == "-0.0000" else s


def fmt_log(x):
    """File-name form of a rate gdot (5 significant digits)."""
    return f"{x:.4e}"


LIN = r"-?\d+\.\d{4}"
LOG = r"\d\.\d{4}e[-+]\d{2}"


def expand_values(spec, key):
    """An explicit list, {start, stop, step} or {log10_start, log10_stop, log10_step}."""
    if isinstance(spec, list):
        return [float(v) for v in spec]
    if "step" in spec:
        a, b, h, log = spec["start"], spec["stop"], spec["step"], False
    else:
        a, b, h, log = spec["log10_start"], spec["log10_stop"], spec["log10_step"], True
    n = (b - a) / h
    if n < -1e-9 or abs(n - round(n)) > 1e-6:
        raise WorkflowError(
            f"Invalid config at key '{key}': range {spec} does not contain its stop value"
        )
    vals = [a + k * h for k in range(int(round(n)) + 1)]
    return [10.0**v for v in vals] if log else vals


SWEEP_AXES = {
    "creep": ("alpha", "s_d", "dsigma"),
    "first_activation": ("alpha", "s_d", "dsigma"),
    "startup": ("alpha", "s_d", "gdot"),
    "flow_curve": ("alpha",),
}
SOLVER_KEYS = ("t_end", "strain_end", "rtol")


def _merge_opts(old, new, where):
    out = dict(old)
    for k, v in new.items():
        if k not in out:
            out[k] = v
        elif k == "rtol":
            out[k] = min(out[k], v)
        elif k in ("t_end", "strain_end", "ppd"):
            out[k] = max(out[k], v)
        elif out[k] != v:
            raise WorkflowError(f"Conflicting '{k}' for one parameter point ({where})")
    return out


def expand_scenes(cfg):
    """Expand every scene's sweeps.

    Returns (scenes, points): scenes[name] = {"sweeps": [{protocol, alpha: [...], ...}],
    "plot": {...}} with rounded values, and points[protocol][key] = solver options, the
    union over all scenes (each point once, with the largest t_end / smallest rtol asked).
    """
    scenes, points = {}, {p: {} for p in SWEEP_AXES}
    for name, scene in cfg["scenes"].items():
        sweeps = []
        for i, sw in enumerate(scene["sweeps"]):
            prot = sw["protocol"]
            where = f"scenes.{name}.sweeps[{i}]"
            axes = {}
            for ax in SWEEP_AXES[prot]:
                fmt = fmt_log if ax == "gdot" else fmt_lin
                if prot == "flow_curve":
                    vals = expand_values(sw["alpha"], f"{where}.alpha")
                else:
                    vals = expand_values(sw[ax], f"{where}.{ax}")
                axes[ax] = sorted({fmt(v) for v in vals}, key=float)
            opts = {}
            if prot != "flow_curve":
                opts = dict(cfg["defaults"][prot])
                opts.update({k: sw[k] for k in SOLVER_KEYS if k in sw})
            keys = [()]
            for ax in SWEEP_AXES[prot]:
                keys = [k + (v,) for k in keys for v in axes[ax]]
            for k in keys:
                points[prot][k] = _merge_opts(points[prot].get(k, {}), opts, where)
            sweeps.append({"protocol": prot, **axes})
        scenes[name] = {"sweeps": sweeps, "plot": dict(scene.get("plot", {}))}
    return scenes, points


SCENES, POINTS = expand_scenes(config)

# The exact flow curves: one job per alpha (config.flow_curve plus every flow_curve sweep).
FLOW_GDOT = [1.0e-6 * 10 ** (k / 10) for k in range(71)]
if "flow_curve" in config:
    FLOW_GDOT = expand_values(config["flow_curve"]["gdot"], "flow_curve.gdot")
    for a in expand_values(config["flow_curve"]["alpha"], "flow_curve.alpha"):
        POINTS["flow_curve"].setdefault((fmt_lin(a),), {})

# ---------------------------------------------------------------- provenance

# Solver version: hash of the numerical core. Put into every run rule's params so
# that a change to the numerics reruns the runs (Snakemake does not see edits to
# imported package code), and only a change to the numerics.
CORE_SOURCES = sorted(
    p
    for pattern in (
        "hlcreep/kernels/*.py",
        "hlcreep/protocols.py",
        "hlcreep/grid.py",
        "hlcreep/initial.py",
        "hlcreep/solver.py",
        "hlcreep/model.py",
        "hlcreep/stationary.py",
    )
    for p in ROOT.glob(pattern)
)


def _solver_version():
    h = hashlib.sha256()
    for p in CORE_SOURCES:
        h.update(p.relative_to(ROOT).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


# HLCREEP_SOLVER_VERSION overrides the hash (to force or to test a rerun of all runs)
SOLVER_VERSION = os.environ.get("HLCREEP_SOLVER_VERSION") or _solver_version()


def _git_commit():
    try:
        out = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
        )
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


GIT_COMMIT = _git_commit()
CONFIG_HASH = hashlib.sha256(
    json.dumps(config, sort_keys=True, default=str).encode()
).hexdigest()[:16]

# ---------------------------------------------------------------- file names

RUN_PATTERNS = {
    "creep": "results/runs/creep/alpha{alpha}/s_d{s_d}_dsigma{dsigma}.nc",
    "first_activation": "results/runs/first_activation/alpha{alpha}/s_d{s_d}_dsigma{dsigma}.nc",
    "startup": "results/runs/startup/alpha{alpha}/s_d{s_d}_gdot{gdot}.nc",
    "flow_curve": "results/runs/flow_curve/alpha{alpha}.nc",
}


def run_files(protocol):
    axes = SWEEP_AXES[protocol]
    return [
        RUN_PATTERNS[protocol].format(**dict(zip(axes, key)))
        for key in sorted(POINTS[protocol], key=lambda k: tuple(map(float, k)))
    ]


def run_opts(protocol):
    """Input function for params: the merged solver options of one point."""

    def _opts(wildcards):
        key = tuple(getattr(wildcards, ax) for ax in SWEEP_AXES[protocol])
        # a point asked for on the command line but in no scene runs with the defaults
        return POINTS[protocol].get(key, config["defaults"].get(protocol, {}))

    return _opts


def provenance():
    return {
        "git_commit": GIT_COMMIT,
        "solver_version": SOLVER_VERSION,
    }


# ---------------------------------------------------------------- targets

CUBE_DIMS = {
    "creep": (["alpha", "s_d", "dsigma"], "t"),
    "first_activation": (["alpha", "s_d", "dsigma"], "t"),
    "startup": (["alpha", "s_d", "gdot"], "gamma"),  # runs share the strain grid
    "flow_curve": (["alpha"], "gdot"),
}


def fits_inputs(wildcards):
    out = {}
    if POINTS["creep"]:
        out["creep_features"] = "results/analysis/creep_features.nc"
        out["creep"] = "results/cubes/creep.nc"
    if POINTS["startup"]:
        out["startup_features"] = "results/analysis/startup_features.nc"
    return out


# what each scene reads (keyword names of hlcreep.plotting.plot_<scene>)
SCENE_INPUTS = {
    "fig1a": {"creep": "results/cubes/creep.nc"},
    "fig1b": {"creep": "results/cubes/creep.nc"},
    "fig2a": {
        "creep_features": "results/analysis/creep_features.nc",
        "fits": "results/analysis/fits.nc",
    },
    "fig2b": {
        "first_activation": "results/cubes/first_activation.nc",
        "creep_features": "results/analysis/creep_features.nc",
    },
    "fig2c": {
        "creep_features": "results/analysis/creep_features.nc",
        "fits": "results/analysis/fits.nc",
    },
    "fig2d": {"fits": "results/analysis/fits.nc"},
    "figS1a": {
        "flow_curve": "results/cubes/flow_curve.nc",
        "creep_features": "results/analysis/creep_features.nc",
    },
    "figS1b": {
        "creep": "results/cubes/creep.nc",
        "fits": "results/analysis/fits.nc",
    },
    "figS2a": {"startup": "results/cubes/startup.nc"},
    "figS2b": {"startup": "results/cubes/startup.nc"},
    "figS2c": {
        "startup_features": "results/analysis/startup_features.nc",
        "fits": "results/analysis/fits.nc",
    },
    "figS2d": {"fits": "results/analysis/fits.nc"},
    "figX_static_yield": {
        "fits": "results/analysis/fits.nc",
        "creep_features": "results/analysis/creep_features.nc",
    },
}


def scene_inputs(scene):
    """The scene's inputs, minus the optional ones its config makes empty."""
    inputs = dict(SCENE_INPUTS[scene])
    if scene == "fig2b" and not POINTS["creep"]:
        inputs.pop("creep_features")
    return inputs


FIGURES = [
    f"results/figures/{scene}.{ext}" for scene in SCENES for ext in ("pdf", "png")
]


def all_products():
    products = list(FIGURES)
    for protocol in ("creep", "startup", "first_activation", "flow_curve"):
        if POINTS[protocol]:
            products.append(f"results/cubes/{protocol}.nc")
    if POINTS["creep"]:
        products.append("results/analysis/creep_features.nc")
        products.append("results/analysis/fits.nc")
    if POINTS["startup"]:
        products.append("results/analysis/startup_features.nc")
    return products


wildcard_constraints:
    alpha=LIN,
    s_d=LIN,
    dsigma=LIN,
    gdot=LOG,
