# One rule per scene of the config: results/figures/<scene>.pdf and .png, captioned
# in the report from the scene table (hlcreep.workflow.scenes).


for _scene in PLAN.scenes:

    rule:
        name:
            f"figure_{_scene}"
        input:
            **PLAN.scene_inputs(_scene),
        output:
            pdf=report(
                f"results/figures/{_scene}.pdf",
                caption="../report/scene.rst",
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
            spec=PLAN.scenes[_scene],
            caption=SCENES[_scene].caption,
            version=VERSIONS["figure"],
        run:
            JOBS.figure(params.scene, input, output.pdf, output.png, log[0])
