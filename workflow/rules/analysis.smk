# Observables per run and fits per (alpha, s_d).


rule creep_features:
    input:
        "results/cubes/creep.nc",
    output:
        "results/analysis/creep_features.nc",
    log:
        "results/logs/analysis/creep_features.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        provenance=provenance(),
    script:
        "../scripts/analyse.py"


rule startup_features:
    input:
        "results/cubes/startup.nc",
    output:
        "results/analysis/startup_features.nc",
    log:
        "results/logs/analysis/startup_features.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        provenance=provenance(),
    script:
        "../scripts/analyse.py"


rule fits:
    input:
        unpack(fits_inputs),
    output:
        "results/analysis/fits.nc",
    log:
        "results/logs/analysis/fits.log",
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        provenance=provenance(),
        min_points=config.get("analysis", {}).get("min_points", 4),
    script:
        "../scripts/analyse.py"
