# Benchmarks (not part of `all`): snakemake -j1 results/benchmarks/work_precision.md
# They time the solvers, so run them alone (-j1) on a quiet machine.
import sys

PYTHON = sys.executable


rule bench_reference:
    output:
        "results/benchmarks/reference.nc",
    log:
        "results/logs/benchmarks/reference.log",
    threads: 1
    shell:
        "cd benchmarks && {PYTHON} reference.py > ../{log} 2>&1"


rule bench_work_precision:
    input:
        "results/benchmarks/reference.nc",
    output:
        multiext("results/benchmarks/work_precision", ".nc", ".md", ".png", ".pdf"),
    log:
        "results/logs/benchmarks/work_precision.log",
    threads: 2
    shell:
        "cd benchmarks && {PYTHON} work_precision.py > ../{log} 2>&1"


rule bench_estimates:
    input:
        "results/benchmarks/work_precision.nc",
    output:
        "results/benchmarks/estimates.md",
    log:
        "results/logs/benchmarks/estimates.log",
    shell:
        "cd benchmarks && {PYTHON} estimates.py > ../{log} 2>&1"


rule bench_stress:
    output:
        multiext("results/benchmarks/stress", ".nc", ".md"),
    log:
        "results/logs/benchmarks/stress.log",
    threads: 1
    shell:
        "cd benchmarks && {PYTHON} stress.py > ../{log} 2>&1"
