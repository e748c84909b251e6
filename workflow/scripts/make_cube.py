"""Thin adapter: run files -> results/cubes/<protocol>.nc (hlcreep.cubes)."""

import hashlib
import json
import time

smk = snakemake  # noqa: F821

T0 = time.perf_counter()
with open(smk.log[0], "w") as log:
    from hlcreep.cubes import combine_runs, write_cube

    prov = dict(smk.params.provenance)
    # provenance only (not a rerun trigger): the hash of the whole config
    prov["config_hash"] = hashlib.sha256(
        json.dumps(smk.config, sort_keys=True, default=str).encode()
    ).hexdigest()[:16]
    prov["protocol"] = smk.wildcards.protocol
    cube = combine_runs(
        list(smk.input),
        smk.params.param_dims,
        sample_dim=smk.params.sample_dim,
        provenance=prov,
        title=f"hlcreep {smk.wildcards.protocol} cube",
    )
    write_cube(cube, smk.output[0])
    log.write(
        f"{len(smk.input)} runs -> {smk.output[0]} dims {dict(cube.sizes)} "
        f"full_grid={cube.attrs['full_grid']} in {time.perf_counter() - T0:.2f} s\n"
    )
