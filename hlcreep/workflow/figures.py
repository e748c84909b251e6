"""Render one scene: its inputs -> its plot function -> pdf + png.

The figure jobs run in threads of the Snakemake process like every other job,
and pyplot keeps global state: one lock serialises the drawing (a figure takes
about a second; loading the inputs happens outside the lock).
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

PLOT_LOCK = threading.Lock()


def _temp(path):
    """A temporary name for a figure that keeps its extension (matplotlib picks the
    format from it)."""
    from hlcreep.results import temp_name

    path = Path(path)
    return temp_name(path).with_suffix(f".tmp{path.suffix}")


def render_scene(scene, spec, inputs, pdf, png, log=None):
    """Draw ``scene`` (a name of :data:`hlcreep.workflow.scenes.SCENES`) from ``inputs``
    (keyword -> netCDF path) with the expanded sweep description ``spec``."""
    from hlcreep.results import check_target, load_results, publish, remove_stale_temps

    from .scenes import SCENES

    t0 = time.perf_counter()
    data = {name: load_results(path) for name, path in inputs.items()}
    func = SCENES[scene].plot_function()
    for target in (pdf, png):
        remove_stale_temps(target)
    tmp_pdf, tmp_png = (_temp(pdf), _temp(png))
    try:
        with PLOT_LOCK:
            from hlcreep.plotting import save_figure

            fig = func(scene=spec, **data)
            save_figure(fig, tmp_pdf, tmp_png)
        publish(tmp_pdf, check_target(pdf, overwrite=True), overwrite=True)
        publish(tmp_png, check_target(png, overwrite=True), overwrite=True)
    finally:
        for tmp in (tmp_pdf, tmp_png):
            Path(tmp).unlink(missing_ok=True)
    if log is not None:
        log.write(f"{scene}: {sorted(data)} -> {pdf} in {time.perf_counter() - t0:.2f} s\n")
