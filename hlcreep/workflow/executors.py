"""Where the points of a batch are solved: in the job's thread, in a pool of worker
processes, or on a dask.distributed cluster.

* threads (``runs.workers: 0``): the points are solved one after the other in the
  Snakemake job thread; the compiled time loop releases the GIL, the Python
  set-up and Dataset assembly of each run do not.
* processes (``runs.workers: N``, the default config): one pool of N worker
  processes per Snakemake process, shared by all run jobs; each job submits its
  points and writes its batch file when they are back.  No GIL is shared, so two
  workers keep two cores busy.  A worker watches its parent and exits within
  half a second of it (a killed Snakemake leaves no solver behind), and never
  writes a file: only the records come back.
* dask (``runs.dask_scheduler``): every point is one task on that cluster; the
  job thread only waits and writes the batch file.  Snakemake keeps the
  bookkeeping (which batches are missing or stale, the store, cubes, figures),
  the cluster does the solving, and ``-j N`` sets how many batches are in
  flight.  The workers need the same hlcreep installed.  Before a job submits
  its points, every worker of the cluster not yet warmed from this process runs
  the warm-up (:func:`hlcreep.workflow.warmup.warm_workers`: one worker per host
  first, so that the workers of a host load its cache instead of each compiling
  the kernels); a worker that joins later is warmed by the next job.
"""

from __future__ import annotations

import os
import threading

from .batches import solve_record

_LOCK = threading.Lock()
_CLIENTS = {}
_POOLS = {}


def client(address):
    """One dask.distributed Client per scheduler address and process (thread-safe)."""
    with _LOCK:
        c = _CLIENTS.get(address)
        if c is None or c.status in ("closed", "closing"):
            from distributed import Client

            c = Client(address, set_as_default=False, timeout="30s")
            _CLIENTS[address] = c
        return c


def _watch_parent(parent):
    import time

    while True:
        if os.getppid() != parent:
            os._exit(1)
        time.sleep(0.5)


def _worker_init(parent):
    os.environ["NUMBA_NUM_THREADS"] = "1"
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()


def pool(workers):
    """One process pool per size and Snakemake process (spawned: the Snakemake process
    has threads, and a fork would copy their held locks)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with _LOCK:
        p = _POOLS.get(workers)
        if p is None:
            p = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                                    initializer=_worker_init, initargs=(os.getpid(),))
            _POOLS[workers] = p
        return p


def solve_points(protocol, todo, store, *, scheduler=None, workers=0):
    """Records of the points ``todo`` = [(coords, options, key)], in order."""
    if not todo:
        return []
    if scheduler is not None:
        from .warmup import warm_workers

        c = client(scheduler)
        warm_workers(c)
        futures = c.map(solve_record, [protocol] * len(todo), [t[0] for t in todo],
                        [t[1] for t in todo], [store] * len(todo), [t[2] for t in todo],
                        pure=False)
        try:
            return c.gather(futures)
        finally:
            for f in futures:
                f.release()
    if workers:
        futures = [pool(workers).submit(solve_record, protocol, c, o, store, k)
                   for c, o, k in todo]
        return [f.result() for f in futures]
    return [solve_record(protocol, c, o, store, k) for c, o, k in todo]
