"""Thin adapter: inputs of one scene -> hlcreep.plotting.plot_<scene> -> pdf + png."""

import time

smk = snakemake  # noqa: F821

T0 = time.perf_counter()
with open(smk.log[0], "w") as log:
    import xarray as xr

    from hlcreep.plotting import plot_scene, save_figure

    data = {}
    for name, path in smk.input.items():
        with xr.open_dataset(path, engine="netcdf4") as ds:
            data[name] = ds.load()
    try:
        fig = plot_scene(smk.params.scene, scene=smk.params.spec, **data)
    except Exception:
        import traceback

        log.write(traceback.format_exc())
        raise
    save_figure(fig, smk.output.pdf, smk.output.png)
    log.write(f"{smk.params.scene}: {sorted(data)} -> {smk.output.pdf} "
              f"in {time.perf_counter() - T0:.2f} s\n")
