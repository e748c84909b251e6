# Combine the per-run files into one cube per protocol.


rule cube:
    input:
        lambda wc: run_files(wc.protocol),
    output:
        "results/cubes/{protocol}.nc",
    log:
        "results/logs/cubes/{protocol}.log",
    wildcard_constraints:
        protocol="|".join(CUBE_DIMS),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    params:
        param_dims=lambda wc: CUBE_DIMS[wc.protocol][0],
        sample_dim=lambda wc: CUBE_DIMS[wc.protocol][1],
        provenance=provenance(),
    script:
        "../scripts/make_cube.py"
