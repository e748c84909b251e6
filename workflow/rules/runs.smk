# The run stage: one job per batch (a row of a sweep), one rule per protocol of
# hlcreep.workflow.protocols. A job solves the batch's points whose key is not in
# its previous file (update(): the file is kept for that) and writes it atomically.
# The jobs run in-process (run:), see hlcreep.workflow.jobs.

for _protocol in PROTOCOLS:

    rule:
        name:
            f"run_{_protocol}"
        input:
            warmup=ancient(WARMUP_MARKER),
        output:
            update(f"results/runs/{_protocol}/{{batch}}.nc"),
        log:
            f"results/logs/runs/{_protocol}/{{batch}}.log",
        wildcard_constraints:
            batch=PROTOCOLS[_protocol].batch_regex(),
        # the static-yield points take seconds each: started first, the short batches
        # fill the cores around them and nothing waits for one at the end
        priority: RUN_PRIORITY.get(_protocol, 0)
        threads: 1
        resources:
            mem_mb=1000,
            runtime=60,
        params:
            protocol=_protocol,
            batch=batch_digest(_protocol),
            version=VERSIONS[f"run:{_protocol}"],
        run:
            JOBS.run(params.protocol, wildcards.batch, output[0], log[0])
