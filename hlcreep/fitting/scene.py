"""One fit scene from a config dict (for the pipeline)."""


def fit_scene(config, outdir="results/fits"):
    raise NotImplementedError
