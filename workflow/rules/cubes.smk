# Combine the per-run files into one cube per protocol.

CUBE_DIMS = {
    "creep": (["alpha", "s_d", "dsigma"], "t"),
    "first_activation": (["alpha", "s_d", "dsigma"], "t"),
    "startup": (["alpha", "s_d", "gdot"], "gamma"),  # runs share the strain grid
    "flow_curve": (["alpha"], "gdot"),
}


rule cube:
    input:
        lambda wc: run_files(wc.protocol),
    output:
        "results/cubes/{protocol}.nc",
    log:
        "results/logs/cubes/{protocol}.log",
    params:
        param_dims=lambda wc: CUBE_DIMS[wc.protocol][0],
        sample_dim=lambda wc: CUBE_DIMS[wc.protocol][1],
        provenance=provenance(),
    wildcard_constraints:
        protocol="|".join(CUBE_DIMS),
    threads: 1
    resources:
        mem_mb=4000,
        runtime=30,
    script:
        "../scripts/make_cube.py"
