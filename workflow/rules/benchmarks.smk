# Benchmarks (not part of `all`): snakemake -j1 results/benchmarks/work_precision.md
# They time the solvers, so run them alone (-j1) on a quiet machine.
import sys


rule bench_reference:
    output:
        "results/benchmarks/reference.nc",
    log:
        "results/logs/benchmarks/reference.log",
    threads: 1
    params:
        python=sys.executable,
    shell:
        "cd benchmarks && {params.python} reference.py > ../{log} 2>&1"


rule bench_work_precision:
    input:
        "results/benchmarks/reference.nc",
    output:
        multiext("results/benchmarks/work_precision", ".nc", ".md", ".png", ".pdf"),
    log:
        "results/logs/benchmarks/work_precision.log",
    threads: 2
    params:
        python=sys.executable,
    shell:
        "cd benchmarks && {params.python} work_precision.py > ../{log} 2>&1"


rule bench_estimates:
    input:
        "results/benchmarks/work_precision.nc",
    output:
        "results/benchmarks/estimates.md",
    log:
        "results/logs/benchmarks/estimates.log",
    params:
        python=sys.executable,
    shell:
        "cd benchmarks && {params.python} estimates.py > ../{log} 2>&1"


rule bench_stress:
    output:
        multiext("results/benchmarks/stress", ".nc", ".md"),
    log:
        "results/logs/benchmarks/stress.log",
    threads: 1
    params:
        python=sys.executable,
    shell:
        "cd benchmarks && {params.python} stress.py > ../{log} 2>&1"
