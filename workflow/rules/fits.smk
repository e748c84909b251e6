# Fits of the model to measured curves (config `fits:`): results/fits/<name>.nc and .png
# (hlcreep.fitting.scene.fit_scene). A relative data path is taken from the repository,
# like the default config file.


for _fit in CONFIG.get("fits", {}):

    rule:
        name:
            f"fit_{_fit}"
        input:
            data=fit_data(_fit),
            warmup=ancient(WARMUP_MARKER),
        output:
            nc=f"results/fits/{_fit}.nc",
            png=f"results/fits/{_fit}.png",
        log:
            f"results/logs/fits/{_fit}.log",
        threads: 1
        resources:
            mem_mb=2000,
            runtime=30,
        params:
            name=_fit,
            scene=CONFIG["fits"][_fit],
            version=VERSIONS["fit"],
        run:
            JOBS.fit(params.name, input.data, output.nc, output.png, log[0])
