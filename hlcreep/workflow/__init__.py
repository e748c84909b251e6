"""The pipeline's logic as an importable, tested package (the Snakefile only wires it).

* :mod:`.protocols` the protocol table: sweep axes, options, solve functions, store
* :mod:`.scenes`    the scene table: sweeps' protocols, inputs, plot function, caption
* :mod:`.analyses`  the analysis table: features and fits computed from the cubes
* :mod:`.config`    the config schema (derived from the tables) and its validation
* :mod:`.sweeps`    expansion, naming, option merging, batching, each scene's products -> a Plan
* :mod:`.versions`  code versions of the stages (syntax-tree hashes): what reruns
* :mod:`.batches`   the run store: batch files, reuse of stored points, validation
* :mod:`.executors` where points are solved: here, or on a dask.distributed cluster
* :mod:`.warmup`    the numba kernels compiled once, before the jobs that solve
* :mod:`.locks`     one writer per output across processes
* :mod:`.figures`   rendering one scene
* :mod:`.jobs`      the jobs as the rules call them

Importing this package, :mod:`.config`, :mod:`.sweeps` or :mod:`.versions` is
cheap (no numpy, xarray or numba): planning a workflow does not pay for them.
"""
