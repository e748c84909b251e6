# One job per parameter point; each writes one netCDF file atomically.
# The jobs run in-process (run:), see hlcreep.pipeline: no interpreter start,
# import or numba-cache load per job.


rule run_creep:
    output:
        RUN_PATTERNS["creep"],
    log:
        "results/logs/runs/creep/alpha{alpha}/s_d{s_d}_dsigma{dsigma}.log",
    benchmark:
        "results/benchmarks/runs/creep/alpha{alpha}/s_d{s_d}_dsigma{dsigma}.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=10,
    params:
        opts=run_opts("creep"),
        solver_version=SOLVER_VERSION,
    run:
        run_point(
            "creep", wildcards, params.opts, output[0], log[0], params.solver_version
        )


rule run_first_activation:
    output:
        RUN_PATTERNS["first_activation"],
    log:
        "results/logs/runs/first_activation/alpha{alpha}/s_d{s_d}_dsigma{dsigma}.log",
    benchmark:
        "results/benchmarks/runs/first_activation/alpha{alpha}/s_d{s_d}_dsigma{dsigma}.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=10,
    params:
        opts=run_opts("first_activation"),
        solver_version=SOLVER_VERSION,
    run:
        run_point(
            "first_activation",
            wildcards,
            params.opts,
            output[0],
            log[0],
            params.solver_version,
        )


rule run_startup:
    output:
        RUN_PATTERNS["startup"],
    log:
        "results/logs/runs/startup/alpha{alpha}/s_d{s_d}_gdot{gdot}.log",
    benchmark:
        "results/benchmarks/runs/startup/alpha{alpha}/s_d{s_d}_gdot{gdot}.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=10,
    params:
        opts=run_opts("startup"),
        solver_version=SOLVER_VERSION,
    run:
        run_point(
            "startup", wildcards, params.opts, output[0], log[0], params.solver_version
        )


rule run_flow_curve:
    output:
        RUN_PATTERNS["flow_curve"],
    log:
        "results/logs/runs/flow_curve/alpha{alpha}.log",
    benchmark:
        "results/benchmarks/runs/flow_curve/alpha{alpha}.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=10,
    params:
        gdot=FLOW_GDOT,
        solver_version=SOLVER_VERSION,
    run:
        run_point(
            "flow_curve",
            wildcards,
            {},
            output[0],
            log[0],
            params.solver_version,
            flow_gdot=params.gdot,
        )
