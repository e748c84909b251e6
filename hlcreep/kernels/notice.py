"""One line on stderr when a process starts compiling a kernel of this package.

Compiled code is cached (``cache=True``): a process that finds it in the cache loads
it in well under a second, one that does not (a new machine, a new worker, an edited
kernel, an empty ``NUMBA_CACHE_DIR``) compiles it first, which takes seconds to tens
of seconds of silence.  So the first compilation of each part says what it is, about
how long it takes and where it is cached.  Set ``HLCREEP_QUIET=1`` to silence it.
"""

import os
import sys
import threading
from contextlib import contextmanager

from numba.core import config, event

_local = threading.local()
_lock = threading.Lock()
_said = set()

#: what a module's kernels are and about how long they take to compile on 2 cores, for
#: the line (the time loop says its kind itself, :func:`part`)
_PARTS = {
    "hlcreep.kernels.paper": ("the paper's explicit scheme", 5),
}
_OTHERS = ("hlcreep's numerical kernels (mesh, stationary solution, observables)", 20)


def _where():
    if config.CACHE_DIR:
        return config.CACHE_DIR
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "__pycache__")


@contextmanager
def part(what, seconds):
    """Within this block, a compilation is announced as ``what`` (about ``seconds``)."""
    prev = getattr(_local, "part", None)
    _local.part = (what, seconds)
    try:
        yield
    finally:
        _local.part = prev


def announce(what, seconds):
    """Write the line for ``what`` unless this process has written it already."""
    if os.environ.get("HLCREEP_QUIET"):
        return
    with _lock:
        if what in _said:
            return
        _said.add(what)
    about = f"about {seconds:g} s, " if seconds else ""
    print(f"hlcreep: compiling {what} (first use of this code here: {about}once; cached in "
          f"{_where()} for later processes)", file=sys.stderr, flush=True)


class _Listener(event.Listener):
    def on_start(self, ev):
        disp = ev.data.get("dispatcher") if isinstance(ev.data, dict) else None
        module = getattr(getattr(disp, "py_func", None), "__module__", "") or ""
        if not module.startswith("hlcreep."):
            return
        current = getattr(_local, "part", None)
        if current is not None:
            announce(*current)
        else:
            announce(*_PARTS.get(module, _OTHERS))

    def on_end(self, ev):
        pass


event.register("numba:compile", _Listener())
