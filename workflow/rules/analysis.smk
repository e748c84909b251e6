# Observables per run, fits per (alpha, s_d), the direct static yield stress and the
# loading-program scenes: one rule per entry of hlcreep.workflow.analyses.ANALYSES.


for _name in ANALYSES:

    rule:
        name:
            _name
        input:
            **PLAN.analysis_inputs(_name),
            **({"warmup": ancient(WARMUP_MARKER)} if ANALYSES[_name].solves else {}),
        output:
            f"results/analysis/{_name}.nc",
        log:
            f"results/logs/analysis/{_name}.log",
        threads: 1
        resources:
            mem_mb=4000,
            runtime=30,
        params:
            name=_name,
            version=VERSIONS[f"analysis:{_name}"],
            options=CONFIG.get("analysis", {}),
        run:
            JOBS.analysis(params.name, input, output[0], log[0])
