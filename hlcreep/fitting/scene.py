"""One fit scene from a config dict: read the data, fit, write ``<name>.nc`` and ``<name>.png``.

A scene (YAML, under ``fits:`` in a pipeline config)::

    sample_creep:
      data: config/sample_creep.csv     # long-format CSV (hlcreep.read_curves)
      kind: creep                       # creep | startup | flow_curve
      free: [alpha, s_d, sigma_c, G0, tau]   # optional (default: all of the kind)
      fixed: {}                         # optional: {name: value}, user units
      x0: {}                            # optional starting values
      observable: gdot                  # optional: gdot, gamma or [gdot, gamma] (creep)
      noise: null                       # optional: known noise level(s); mixed: [s_rel, s_abs]
      noise_model: null                 # optional: relative | absolute | mixed (or per observable)
      tol: null                         # optional: solver accuracy (None: automatic)
      units: {}                         # optional: units of columns lacking them
      columns: {}                       # optional: hlcreep name -> column of the file

Relative paths in ``data`` are taken relative to ``basedir`` (the working
directory by default).
"""

from __future__ import annotations

import os

KEYS = ("data", "kind", "free", "fixed", "x0", "observable", "noise", "noise_model", "tol", "units",
        "columns", "elastic_step", "title")
KINDS = {"creep": "fit_creep", "startup": "fit_startup", "flow_curve": "fit_flow_curve",
         "flow-curve": "fit_flow_curve"}


def _check(name, scene):
    if not isinstance(scene, dict):
        raise ValueError(f"fit scene {name!r} must be a mapping, got {type(scene).__name__}")
    unknown = sorted(set(scene) - set(KEYS))
    if unknown:
        raise ValueError(f"fit scene {name!r}: unknown key(s) {', '.join(unknown)} "
                         f"(allowed: {', '.join(KEYS)})")
    for key in ("data", "kind"):
        if key not in scene:
            raise ValueError(f"fit scene {name!r}: missing key {key!r}")
    if scene["kind"] not in KINDS:
        raise ValueError(f"fit scene {name!r}: kind must be one of creep, startup, flow_curve, "
                         f"got {scene['kind']!r}")


def fit_scene(name, scene, *, nc=None, png=None, outdir=os.path.join("results", "fits"),
              basedir=None, log=None):
    """Run the fit scene ``name`` (a config dict, see the module docstring).

    Writes the result Dataset to ``nc`` (default ``<outdir>/<name>.nc``, atomic), its
    plot to ``png`` (default ``<outdir>/<name>.png``) and, if ``log`` is a path, the
    parameter summary and the fit's diagnostics; returns the Dataset."""
    from .. import fitting
    from ..curves import read_curves
    from ..plotting.fit import save_fit_plot
    from ..results import write_netcdf

    _check(name, scene)
    kind = "flow_curve" if scene["kind"] == "flow-curve" else scene["kind"]
    path = scene["data"]
    if basedir is not None and not os.path.isabs(path):
        path = os.path.join(basedir, path)
    data = read_curves(path, kind=kind, units=scene.get("units"), columns=scene.get("columns"))
    kw = {k: scene[k] for k in ("free", "fixed", "x0", "noise", "noise_model", "tol")
          if scene.get(k) is not None}
    if isinstance(kw.get("noise"), list):
        kw["noise"] = tuple(kw["noise"])  # YAML has no tuples: [s_rel, s_abs] of a mixed model
    if "observable" in scene:
        kw["observable"] = scene["observable"]
    if kind == "creep" and "elastic_step" in scene:
        kw["elastic_step"] = bool(scene["elastic_step"])
    ds = getattr(fitting, KINDS[kind])(data, **kw)
    ds.attrs["scene"] = name
    nc = nc or os.path.join(outdir, f"{name}.nc")
    png = png or os.path.join(outdir, f"{name}.png")
    write_netcdf(ds, nc)
    os.makedirs(os.path.dirname(os.path.abspath(png)), exist_ok=True)
    # written beside the target and renamed, like the netCDF file: never half a png
    root, ext = os.path.splitext(png)
    tmp = os.path.join(os.path.dirname(os.path.abspath(png)), f".{os.path.basename(root)}.part{ext}")
    try:
        save_fit_plot(ds, tmp, title=scene.get("title"))
        os.replace(tmp, png)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    if log is not None:
        from .result import summary

        a = ds.attrs
        os.makedirs(os.path.dirname(os.path.abspath(log)), exist_ok=True)
        with open(log, "w") as fh:
            fh.write(f"fit scene {name}: {kind} fit of {path}\n{summary(ds)}\n"
                     f"success={a['success']} message={a['message']}\n"
                     f"model runs {a['n_evaluations']}, wall time {a['wall_time']:.2f} s, "
                     f"solver tolerance {a['solver_tolerance']:g}\nwrote {nc} and {png}\n")
    return ds
