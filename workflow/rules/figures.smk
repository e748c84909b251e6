# One rule per scene: results/figures/<scene>.pdf and .png, captioned in the report.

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
        threads: 1
        resources:
            mem_mb=2000,
            runtime=10,
        params:
            scene=_scene,
            spec=SCENES[_scene],
        script:
            "../scripts/plot_scene.py"
