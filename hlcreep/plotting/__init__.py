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


def __getattr__(name):
    # the registry is derived from the scene table (hlcreep.workflow.scenes)
    if name == "SCENE_FUNCTIONS":
        from ..workflow.scenes import SCENES

        return {s.name: s.plot.split(":")[0].rsplit(".", 1)[1] for s in SCENES.values()}
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def plot_scene(name, /, **kwargs):
    """Draw scene ``name`` of the scene table (:data:`hlcreep.workflow.scenes.SCENES`)."""
    from ..workflow.scenes import SCENES

    return SCENES[name].plot_function()(**kwargs)


__all__ = ["SCENE_FUNCTIONS", "plot_scene", "save_figure"]
