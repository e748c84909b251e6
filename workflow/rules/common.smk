# Set-up: the config validated and expanded into a plan (hlcreep.workflow), code versions.
import os
import sys
from pathlib import Path

from snakemake.exceptions import WorkflowError

ROOT = Path(workflow.basedir)
sys.path.insert(0, str(ROOT))  # the hlcreep package of this checkout

from hlcreep.workflow import config as wf_config  # noqa: E402
from hlcreep.workflow import sweeps as wf_sweeps  # noqa: E402
from hlcreep.workflow import versions as wf_versions  # noqa: E402
from hlcreep.workflow import warmup as wf_warmup  # noqa: E402
from hlcreep.workflow.analyses import ANALYSES  # noqa: E402
from hlcreep.workflow.jobs import Jobs  # noqa: E402
from hlcreep.workflow.protocols import PROTOCOLS  # noqa: E402
from hlcreep.workflow.scenes import SCENES  # noqa: E402

# Jobs run serial numba kernels (threads: 1 lets -j2 put two jobs side by side;
# Snakemake sets OMP_NUM_THREADS but not NUMBA_NUM_THREADS) and never open a display.
os.environ["PYTHONPATH"] = os.pathsep.join(
    p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p
)
os.environ["NUMBA_NUM_THREADS"] = "1"
os.environ["MPLBACKEND"] = "Agg"


envvars:
    "PYTHONPATH",
    "NUMBA_NUM_THREADS",
    "MPLBACKEND",


try:
    CONFIG = wf_config.load(config)
    PLAN = wf_sweeps.plan(CONFIG)
except wf_config.ConfigError as exc:
    raise WorkflowError(str(exc)) from None
for _warning in PLAN.warnings:
    print(f"hlcreep: warning: {_warning}", file=sys.stderr)

# what each stage's output depends on in the package (Snakemake does not see imports)
VERSIONS = wf_versions.versions()
try:
    _CORES = workflow.cores
except WorkflowError:  # no --cores (a dry run, --lint)
    _CORES = 1
JOBS = Jobs(ROOT, CONFIG, PLAN, VERSIONS, cores=_CORES)

#: the warm-up's marker (rule warmup) and what the numba cache depends on
WARMUP_MARKER = wf_warmup.MARKER
WARMUP_KEY = wf_warmup.warmup_key()


#: run jobs started before the others (the longest points)
RUN_PRIORITY = {"static_yield": 10}


def fit_data(name):
    """The data file of fit scene ``name``: a relative path is taken from the repository."""
    path = Path(CONFIG["fits"][name]["data"])
    return str(path if path.is_absolute() else ROOT / path)


def subset_inputs(path_pattern):
    """Input function: what the scene product at ``path_pattern`` (with ``{scene}``) is
    built from (batch files of a cube, keyword -> path of an analysis)."""

    def _inputs(wildcards):
        return PLAN.subset_inputs(path_pattern.format(scene=wildcards.scene))

    return _inputs


def batch_digest(protocol):
    """Input function: the digest of what a batch computes (its points and options)."""

    def _digest(wildcards):
        return PLAN.batch(protocol, wildcards.batch).digest(PLAN.store_spec(protocol))

    return _digest
