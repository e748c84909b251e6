# Observables per run and fits per (alpha, s_d): one rule per entry of
# hlcreep.workflow.analyses.ANALYSES.


for _name in ANALYSES:

    rule:
        name:
            _name
        input:
            **PLAN.analysis_inputs(_name),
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
            version=VERSIONS["analysis"],
            options=CONFIG.get("analysis", {}),
        run:
            JOBS.analysis(params.name, input, output[0], log[0])
