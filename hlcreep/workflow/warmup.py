"""Warm-up: compile every numba kernel path once, into the on-disk cache, before work.

The kernels are compiled with ``cache=True``: the first process that runs a path
compiles it (tens of seconds) and writes the machine code to numba's cache
(``__pycache__`` beside the kernel sources, or ``NUMBA_CACHE_DIR``); later
processes load it in about a second.  Two processes that start cold at once
both compile the same kernels, side by side.  :func:`warm_up` runs tiny runs of
each path the pipeline uses, one after the other, under a lock on the cache
directory: concurrent warm-ups on one cache (two workers of a node, two
Snakemake jobs) queue, and the later ones load what the first compiled.

* :data:`PATHS`: the kernel paths, each a tiny run of the public API with the
  numerics the pipeline gives it (``hlcreep warmup --paths`` selects some).
* :func:`warmup_key`: what the cache's contents depend on (package version,
  kernel sources, numba, llvmlite, numpy, Python, the cache directory); the
  pipeline's marker records it and is written again when it changes.
* :func:`warm_up` runs the paths and returns one :class:`PathTime` per path;
  :func:`write_marker` writes the marker atomically after they all succeeded.
* :func:`warm_workers`: the same on every worker of a dask.distributed cluster,
  one worker per host first (the others of a host then load its cache).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import platform
import sys
import tempfile
import threading
import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

#: the pipeline's marker of a finished warm-up (JSON: the key, the paths' times)
MARKER = "results/.warmup/kernels.done"

PACKAGE_DIR = Path(__file__).resolve().parents[1]
KERNELS_DIR = PACKAGE_DIR / "kernels"
LIBRARIES = ("numba", "llvmlite", "numpy")


# ----------------------------------------------------------------------------- paths
def _creep():
    from hlcreep import protocols

    # the pipeline's creep numerics (rtol 1e-5 with the companion estimate)
    protocols.creep(0.3, 0.28, dsigma=0.2, t_end=1.0, rtol=1e-5, per_decade=5)


def _creep_tol():
    from hlcreep import protocols

    # global error control at the default tol: refinement, nested meshes
    protocols.creep(0.3, 0.28, dsigma=0.2, t_end=1.0, tol=1e-3, per_decade=5)


def _creep_tol_tight():
    from hlcreep import protocols

    # below tol 3e-4 creep is extrapolated and steps by Rodas4, not Rosenbrock23
    protocols.creep(0.3, 0.28, dsigma=0.2, t_end=0.1, tol=1e-5, per_decade=5)


def _first_activation():
    from hlcreep import protocols

    protocols.first_activation(0.3, 0.28, dsigma=0.2, t_end=1.0, rtol=1e-5, per_decade=5)


def _startup():
    from hlcreep import protocols

    protocols.startup(0.2, 0.26, 1e-2, strain_end=0.2, tol=1e-3, n_out=20)


def _program():
    import hlcreep as h

    # a rate stage, a rest and a stress stage (the stage switches of relaxation,
    # recovery and aged creep); the history presets use a fixed h_min
    h.run(0.3, h.Gaussian(0.28), [h.Rate(0.1, strain=0.2), h.Rest(1.0), h.Stress(0.3, 1.0)],
          rtol=1e-5, h_min=1e-6, per_decade=5)
    h.aged_creep(0.3, 0.42, gdot_pre=0.1, t_w=1.0, t_creep=1.0, rtol=1e-5, h_min=1e-6)


def _oscillatory():
    import hlcreep as h

    h.oscillatory(0.3, h.Gaussian(0.28), gamma0=0.1, omega=1.0, cycles=1, rtol=1e-5)
    h.oscillatory(0.6, h.Stationary(0.0), gamma0=0.1, omega=1.0, cycles=1, rtol=1e-5)


def _static_yield():
    from hlcreep.static_yield import static_yield_point

    # a coarse bracket: the same runs as the pipeline's searches (main and companion
    # level, the runs above sigma_y^S), few of them
    static_yield_point(0.3, 0.3, tol=1e-2, n_power=3, x_lo=3e-2, x_hi=1e-1)


def _fit():
    import numpy as np

    from hlcreep import protocols

    # the fit's model runs (hlcreep.fitting.evaluate): given output times, no
    # companion estimate, no stop at steady flow
    t = np.geomspace(1e-2, 1.0, 8)
    protocols.creep(0.3, 0.28, sigma_ext=0.42, times=t, t_end=1.0, estimate_error=False,
                    stop_on_steady=False, stop_on_arrest=True, rtol=1e-4)
    protocols.startup(0.3, 0.28, 0.1, times=t, t_end=1.0, estimate_error=False, rtol=1e-4)


def _stationary():
    from hlcreep.stationary import flow_curve

    flow_curve(0.3, [1e-3, 1e-1])


def _paper():
    from hlcreep import protocols

    protocols.creep(0.3, 0.28, dsigma=0.2, t_end=1e-3, scheme="paper", N=256, dt=1e-4,
                    estimate_error=False)


@dataclass(frozen=True)
class KernelPath:
    """One kernel path: a tiny run that compiles it; ``default`` paths are the pipeline's."""

    name: str
    run: object
    description: str
    default: bool = True


PATHS = {
    p.name: p
    for p in (
        KernelPath("stationary", _stationary, "exact stationary states and flow curves"),
        KernelPath("creep", _creep, "creep at rtol 1e-5 with its companion estimate"),
        KernelPath("creep-tol", _creep_tol, "creep under global error control, tol 1e-3"),
        KernelPath("creep-tol-1e-5", _creep_tol_tight, "extrapolated creep by Rodas4, tol 1e-5"),
        KernelPath("first-activation", _first_activation, "creep with the first-activation split"),
        KernelPath("startup", _startup, "start-up at tol 1e-3"),
        KernelPath("program", _program, "a rate stage, a rest, a stress stage; aged creep"),
        KernelPath("oscillatory", _oscillatory, "oscillatory strain from a Gaussian and from rest"),
        KernelPath("static-yield", _static_yield, "the static-yield bisection and the runs above it"),
        KernelPath("fit", _fit, "the fits' model runs (creep and start-up at given times)"),
        KernelPath("paper", _paper, "the paper's explicit scheme", default=False),
    )
}

DEFAULT_PATHS = tuple(name for name, p in PATHS.items() if p.default)


def select_paths(names=None):
    """The paths named (all default paths for None), in the table's order; an unknown
    name is a ValueError naming the known ones."""
    if names is None:
        return list(DEFAULT_PATHS)
    names = list(names)
    unknown = [n for n in names if n not in PATHS]
    if unknown:
        raise ValueError(f"unknown warm-up path(s) {unknown}; known: {', '.join(PATHS)}")
    return [n for n in PATHS if n in names]


# ----------------------------------------------------------------------------- key, lock
def cache_dir():
    """Where numba caches the kernels: ``NUMBA_CACHE_DIR`` or ``__pycache__`` beside them."""
    env = os.environ.get("NUMBA_CACHE_DIR")
    return Path(env) if env else KERNELS_DIR / "__pycache__"


def warmup_key():
    """``<hlcreep version>-<digest>``: the digest covers the kernel sources (bytes: numba
    invalidates its cache on any edit of a source file), this module's paths, the
    libraries that compile them, the Python and machine, and the cache directory."""
    from hlcreep._version import __version__

    h = hashlib.sha256()
    for path in sorted(KERNELS_DIR.rglob("*.py")):
        h.update(str(path.relative_to(PACKAGE_DIR)).encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(Path(__file__).read_bytes())
    for lib in LIBRARIES:
        try:
            h.update(f"{lib}={metadata.version(lib)}\0".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{lib}=none\0".encode())
    h.update(f"{sys.version}\0{platform.machine()}\0{os.environ.get('NUMBA_CACHE_DIR', '')}"
             .encode())
    return f"{__version__}-{h.hexdigest()[:16]}"


@contextmanager
def cache_lock():
    """An exclusive flock on the numba cache directory (a temporary directory when it
    cannot be written): warm-ups sharing one cache run one after the other."""
    d = cache_dir()
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd = os.open(d / ".hlcreep-warmup.lock", os.O_RDWR | os.O_CREAT, 0o644)
    except OSError:
        fd = os.open(Path(tempfile.gettempdir()) / ".hlcreep-warmup.lock",
                     os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


# ----------------------------------------------------------------------------- warm-up
@dataclass(frozen=True)
class PathTime:
    """One warmed path: its wall time and how many functions numba compiled for it."""

    name: str
    seconds: float
    compiled: int

    @classmethod
    def parse(cls, line):
        """The PathTime of a :meth:`line`, or None for any other line."""
        parts = line.split()
        if (len(parts) == 7 and parts[0] == "warmup" and parts[1] in PATHS
                and parts[3] == "s" and parts[5:] == ["functions", "compiled"]):
            return cls(parts[1], float(parts[2]), int(parts[4]))
        return None

    def line(self):
        """``warmup <path> <seconds> s  <n> functions compiled``: n = 0 when the cache (or
        an earlier path of this process) already held everything the path runs."""
        return f"warmup {self.name:<17} {self.seconds:7.2f} s  {self.compiled:4d} functions compiled"


_WARM = set()  # paths warmed in this process
_WARM_LOCK = threading.Lock()


def warm_up(names=None, *, echo=None, lock=True):
    """Run the warm-up paths ``names`` (default :data:`DEFAULT_PATHS`) one after the
    other; ``echo(line)`` is called after each.  Paths already warmed in this process
    are not run again.  Raises what a path raises."""
    from numba.core import event

    todo = select_paths(names)
    out = []
    with _WARM_LOCK, (cache_lock() if lock else _nullcontext()):
        for name in todo:
            if name in _WARM:
                continue
            t0 = time.perf_counter()
            with event.install_recorder("numba:compile") as rec, warnings.catch_warnings():
                warnings.simplefilter("ignore")  # tiny runs: a missed tol means nothing here
                PATHS[name].run()
            n = sum(1 for _, ev in rec.buffer if ev.is_start)
            res = PathTime(name, time.perf_counter() - t0, n)
            _WARM.add(name)
            out.append(res)
            if echo is not None:
                echo(res.line())
    return out


@contextmanager
def _nullcontext():
    yield


def write_marker(path, key, results):
    """The marker of a finished warm-up, written atomically (a killed warm-up leaves none)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {"key": key, "cache_dir": str(cache_dir()),
            "paths": {r.name: {"seconds": round(r.seconds, 3), "compiled": r.compiled}
                      for r in results}}
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            json.dump(blob, fh, indent=1, sort_keys=True)
            fh.write("\n")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# ----------------------------------------------------------------------------- dask
def _worker_warm_up(names):
    """Task body on a dask worker: warm this worker process, return its lines."""
    return [r.line() for r in warm_up(names)]


_WARM_WORKERS = {}  # scheduler address -> worker addresses warmed
_DASK_LOCK = threading.Lock()


def warm_workers(client, names=None):
    """Warm every worker of ``client``'s cluster not yet warmed from this process.

    The warm-up runs as one task pinned to each worker (in its thread pool, not on
    its event loop, which must keep answering the scheduler), first on one worker
    per host, then on the rest: the workers of a host share its numba cache, so
    only the first compiles.  Returns {worker address: lines}."""
    names = select_paths(names)
    info = client.scheduler_info(n_workers=-1)["workers"] if _takes_n_workers(client) \
        else client.scheduler_info()["workers"]
    key = client.scheduler.address
    with _DASK_LOCK:
        done = _WARM_WORKERS.setdefault(key, set())
        todo = [a for a in sorted(info) if a not in done]
        if not todo:
            return {}
        by_host = {}
        for addr in todo:
            by_host.setdefault(info[addr].get("host", addr), []).append(addr)
        first = [addrs[0] for addrs in by_host.values()]
        rest = [a for addrs in by_host.values() for a in addrs[1:]]
        out = {}
        for wave in (first, rest):
            futures = {a: client.submit(_worker_warm_up, names, workers=[a],
                                        allow_other_workers=False, pure=False) for a in wave}
            for a, f in futures.items():
                out[a] = f.result()
                f.release()
            done.update(wave)
        return out


def _takes_n_workers(client):
    import inspect

    try:
        return "n_workers" in inspect.signature(client.scheduler_info).parameters
    except (TypeError, ValueError):
        return False
