# Compile once per machine: every rule that runs the solver waits for this marker
# (hlcreep.workflow.warmup). `hlcreep warmup` (a child process of the job, see
# Jobs.warmup) runs tiny runs of every kernel path into numba's on-disk cache, alone;
# the worker processes started after it load the cache instead of compiling the same
# kernels side by side.
#
# The marker's name is fixed and the cache key (package version, kernel sources,
# compiler, cache directory) is a param: a new key reruns the warm-up alone, because
# the rules read the marker through ancient() (its time and its rerun never rerun
# them; a new file name would rerun every run job through the input trigger).


rule warmup:
    output:
        WARMUP_MARKER,
    log:
        "results/logs/warmup.log",
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    params:
        key=WARMUP_KEY,
    run:
        JOBS.warmup(output[0], log[0])
