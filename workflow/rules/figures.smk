# One rule per scene: results/figures/<scene>.pdf and .png, captioned in the report.

# what each scene reads (keyword names of hlcreep.plotting.plot_<scene>)
SCENE_INPUTS = {
    "fig1a": {"creep": "results/cubes/creep.nc"},
    "fig1b": {"creep": "results/cubes/creep.nc"},
    "fig2a": {
        "creep_features": "results/analysis/creep_features.nc",
        "fits": "results/analysis/fits.nc",
    },
    "fig2b": {
        "first_activation": "results/cubes/first_activation.nc",
        "creep_features": "results/analysis/creep_features.nc",
    },
    "fig2c": {
        "creep_features": "results/analysis/creep_features.nc",
        "fits": "results/analysis/fits.nc",
    },
    "fig2d": {"fits": "results/analysis/fits.nc"},
    "figS1a": {
        "flow_curve": "results/cubes/flow_curve.nc",
        "creep_features": "results/analysis/creep_features.nc",
    },
    "figS1b": {
        "creep": "results/cubes/creep.nc",
        "fits": "results/analysis/fits.nc",
    },
    "figS2a": {"startup": "results/cubes/startup.nc"},
    "figS2b": {"startup": "results/cubes/startup.nc"},
    "figS2c": {
        "startup_features": "results/analysis/startup_features.nc",
        "fits": "results/analysis/fits.nc",
    },
    "figS2d": {"fits": "results/analysis/fits.nc"},
    "figX_static_yield": {
        "fits": "results/analysis/fits.nc",
        "creep_features": "results/analysis/creep_features.nc",
    },
}


def scene_inputs(scene):
    """The scene's inputs, minus the optional ones its config makes empty."""
    inputs = dict(SCENE_INPUTS[scene])
    if scene == "fig2b" and not POINTS["creep"]:
        inputs.pop("creep_features")
    return inputs


FIGURES = [
    f"results/figures/{scene}.{ext}"
    for scene in SCENES
    for ext in ("pdf", "png")
]

for _scene in SCENES:

    rule:
        name:
            f"figure_{_scene}"
        input:
            **scene_inputs(_scene),
        output:
            pdf=report(
                f"results/figures/{_scene}.pdf",
                caption=f"../report/{_scene}.rst",
                category="Figures",
                labels={"scene": _scene},
            ),
            png=f"results/figures/{_scene}.png",
        log:
            f"results/logs/figures/{_scene}.log",
        params:
            scene=_scene,
            spec=SCENES[_scene],
        threads: 1
        resources:
            mem_mb=2000,
            runtime=10,
        script:
            "../scripts/plot_scene.py"
