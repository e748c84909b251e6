"""Figures of the paper, one module per figure family.

Every ``plot_<scene>(...)`` takes xarray Datasets (cubes and analysis products of the
pipeline) plus the scene's expanded sweep description and returns a matplotlib
Figure; :func:`save_figure` writes the pdf (reproducible: no CreationDate) and png.

* :mod:`.creep_curves`  fig1a, fig1b, fig2b, figS1b  (gdot(t) time series)
* :mod:`.fluidisation`  fig2a, fig2c, fig2d, figX_static_yield  (tau_f and sigma_y^S)
* :mod:`.flow`          figS1a  (flow curves)
* :mod:`.startup`       figS2a, figS2b, figS2c, figS2d  (start-up and overshoot)
* :mod:`.power_law`     figX_power_law  (local exponent above the direct sigma_y^S)
* :mod:`.histories`     figX_aging, figX_recovery, figX_relaxation, figX_laos
  (loading programs beyond the paper)
"""

from ._common import save_figure

SCENE_FUNCTIONS = {
    "fig1a": "creep_curves",
    "fig1b": "creep_curves",
    "fig2b": "creep_curves",
    "figS1b": "creep_curves",
    "fig2a": "fluidisation",
    "fig2c": "fluidisation",
    "fig2d": "fluidisation",
    "figX_static_yield": "fluidisation",
    "figS1a": "flow",
    "figS2a": "startup",
    "figS2b": "startup",
    "figS2c": "startup",
    "figS2d": "startup",
    "figX_power_law": "power_law",
    "figX_aging": "histories",
    "figX_recovery": "histories",
    "figX_relaxation": "histories",
    "figX_laos": "histories",
}


def plot_scene(name, /, **kwargs):
    """Dispatch to ``hlcreep.plotting.<module>.plot_<name>(**kwargs)``."""
    from importlib import import_module

    mod = import_module(f"{__name__}.{SCENE_FUNCTIONS[name]}")
    return getattr(mod, f"plot_{name}")(**kwargs)


__all__ = ["SCENE_FUNCTIONS", "plot_scene", "save_figure"]
