# One cube per protocol from its batch files (checked first: a bad file is removed
# and its batch solved again).


for _protocol in PROTOCOLS:

    rule:
        name:
            f"cube_{_protocol}"
        input:
            PLAN.batch_files(_protocol),
        output:
            f"results/cubes/{_protocol}.nc",
        log:
            f"results/logs/cubes/{_protocol}.log",
        threads: 1
        resources:
            mem_mb=4000,
            runtime=30,
        params:
            protocol=_protocol,
            version=VERSIONS["cube"],
            run_version=VERSIONS[f"run:{_protocol}"],
        run:
            JOBS.cube(params.protocol, input, output[0], log[0])
