"""Output locks: one writer at a time per output, across processes.

Snakemake's own lock does not keep two invocations in one directory apart:
measured with snakemake 9.27, a finishing invocation removes the whole
``.snakemake/locks`` directory (the locks of the invocations still running
with it), so a third invocation on the first one's target starts and writes
the same output while the first is still writing it.  Every pipeline job
therefore holds an exclusive ``flock`` on its output from before it reads its
inputs until its output is published: concurrent jobs on one output run one
after the other, and the later one reads the earlier one's inputs and result.

The lock file ``.<name>.lock`` lives beside the output and is never removed
(removing it would let a waiting writer and a new one lock different files).
The kernel releases a flock when its holder dies, so a killed job leaves no
stale lock.
"""

from __future__ import annotations

import fcntl
import os
import time
from contextlib import contextmanager
from pathlib import Path


def lock_path(output):
    output = Path(output)
    return output.with_name(f".{output.name}.lock")


@contextmanager
def output_lock(output, *, timeout=None, poll=0.05):
    """Hold an exclusive lock on ``output`` (blocking; ``timeout`` seconds at most)."""
    path = lock_path(output)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        if timeout is None:
            fcntl.flock(fd, fcntl.LOCK_EX)
        else:
            deadline = time.monotonic() + timeout
            while True:
                try:
                    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except BlockingIOError:
                    if time.monotonic() > deadline:
                        raise TimeoutError(f"{output} is locked by another writer") from None
                    time.sleep(poll)
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield path
    finally:
        os.close(fd)  # releases the lock


def is_locked(output):
    """Whether another open file description holds the lock of ``output``."""
    path = lock_path(output)
    if not path.exists():
        return False
    fd = os.open(path, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False
