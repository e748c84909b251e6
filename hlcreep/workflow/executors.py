"""Where the points of a batch are solved: here, or on a dask.distributed cluster.

Locally the points are solved one after the other in the calling thread (a
Snakemake job thread; the compiled time loop releases the GIL, so ``-j2`` keeps
two cores busy).  With a scheduler address (config ``runs.dask_scheduler``)
every point becomes one task on that cluster and the job thread only waits and
writes the batch file: Snakemake keeps the bookkeeping (which batches are
missing or stale, the store, cubes, figures), the cluster does the solving, and
``-j N`` sets how many batches are in flight.  The workers need the same
hlcreep installed; only the points' records (the stored arrays) come back.
"""

from __future__ import annotations

import threading

from .batches import solve_record

_CLIENTS = {}
_CLIENTS_LOCK = threading.Lock()


def client(address):
    """One dask.distributed Client per scheduler address and process (thread-safe)."""
    with _CLIENTS_LOCK:
        c = _CLIENTS.get(address)
        if c is None or c.status in ("closed", "closing"):
            from distributed import Client

            c = Client(address, set_as_default=False, timeout="30s")
            _CLIENTS[address] = c
        return c


def solve_points(protocol, todo, store, *, scheduler=None):
    """Records of the points ``todo`` = [(coords, options, key)], in order."""
    if not todo:
        return []
    if scheduler is None:
        return [solve_record(protocol, c, o, store, k) for c, o, k in todo]
    c = client(scheduler)
    futures = c.map(solve_record, [protocol] * len(todo), [t[0] for t in todo],
                    [t[1] for t in todo], [store] * len(todo), [t[2] for t in todo],
                    pure=False)
    try:
        return c.gather(futures)
    finally:
        for f in futures:
            f.release()
