# The products of one scene's points (Plan.scene_inputs, hlcreep.workflow.sweeps): the
# cube of the batches its points are in and the analyses of that cube, under
# results/scenes/<scene>/, so that a figure target runs its own points only. A scene
# whose products equal another's (or the full cube's) reads those instead.


for _protocol in PROTOCOLS:
    _owners = PLAN.subset_owners("cube", _protocol)
    if not _owners:
        continue

    rule:
        name:
            f"scene_cube_{_protocol}"
        input:
            subset_inputs(f"results/scenes/{{scene}}/cubes/{_protocol}.nc"),
        output:
            f"results/scenes/{{scene}}/cubes/{_protocol}.nc",
        log:
            f"results/logs/scenes/{{scene}}/cubes/{_protocol}.log",
        wildcard_constraints:
            scene="|".join(_owners),
        threads: 1
        resources:
            mem_mb=4000,
            runtime=30,
        params:
            protocol=_protocol,
            version=VERSIONS["cube"],
            run_version=VERSIONS[f"run:{_protocol}"],
        run:
            JOBS.cube(params.protocol, input, output[0], log[0], scene=wildcards.scene)


for _name in ANALYSES:
    _owners = PLAN.subset_owners("analysis", _name)
    if not _owners:
        continue

    rule:
        name:
            f"scene_{_name}"
        input:
            unpack(subset_inputs(f"results/scenes/{{scene}}/analysis/{_name}.nc")),
            **({"warmup": ancient(WARMUP_MARKER)} if ANALYSES[_name].solves else {}),
        output:
            f"results/scenes/{{scene}}/analysis/{_name}.nc",
        log:
            f"results/logs/scenes/{{scene}}/analysis/{_name}.log",
        wildcard_constraints:
            scene="|".join(_owners),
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
