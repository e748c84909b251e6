"""The pipeline's jobs, as the rules call them.

Every job runs inside the Snakemake process (``run:`` blocks in threads): no
interpreter start, import or numba-cache load per job, and no child process
that could outlive a killed Snakemake and write after it is gone.  Each job
holds the lock of its output (:mod:`hlcreep.workflow.locks`) from before it
reads its inputs until its output is published, and writes atomically.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import time
from functools import lru_cache
from pathlib import Path

from .protocols import PROTOCOLS


@lru_cache(maxsize=None)
def git_commit(root):
    try:
        out = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def provenance(root, config, versions, stage):
    """Global attributes that say where a product comes from (not rerun triggers)."""
    blob = json.dumps(config, sort_keys=True, default=str).encode()
    out = {"git_commit": git_commit(str(root)),
           "config_hash": hashlib.sha256(blob).hexdigest()[:16]}
    out.update({f"version_{k.replace(':', '_')}": v for k, v in versions.items()
                if k == stage or k.startswith(stage + ":")})
    return out


class Jobs:
    """The jobs of one workflow: its root, validated config, plan and code versions."""

    def __init__(self, root, config, plan, versions, cores=1):
        self.root, self.config, self.plan, self.versions = Path(root), config, plan, versions
        runs = config.get("runs", {})
        self.scheduler = runs.get("dask_scheduler")
        # as many solver processes as Snakemake has cores, unless the config says
        self.workers = int(runs.get("workers", cores or 0))
        self.reuse = bool(runs.get("reuse", True))

    def provenance(self, stage):
        return provenance(self.root, self.config, self.versions, stage)

    def warmup(self, output, log):
        """Rule ``warmup``: ``hlcreep warmup`` in its own interpreter (what it compiles goes
        to the disk cache, for every process after it), its lines copied to the log; the
        marker is written here, atomically, once it has succeeded.  The child writes
        nothing of the workflow's: if Snakemake is killed, the child's next line meets
        a closed pipe and it ends."""
        import sys

        from .warmup import PathTime, write_marker

        cmd = [sys.executable, "-m", "hlcreep", "warmup"]
        key, results = None, []
        with open(log, "w", buffering=1) as fh:
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                    text=True, cwd=self.root)
            for line in proc.stdout:
                fh.write(line)
                if line.startswith("warmup key "):
                    key = line.split()[2].rstrip(",")
                parsed = PathTime.parse(line)
                if parsed is not None:
                    results.append(parsed)
            rc = proc.wait()
        if rc != 0 or key is None:
            raise RuntimeError(f"hlcreep warmup failed (exit status {rc}), see {log}")
        write_marker(output, key, results)

    def run(self, protocol, batch, output, log):
        """Rule ``run_<protocol>``: one batch of points -> its store file."""
        from .batches import run_batch

        run_batch(self.plan, protocol, batch, output, log,
                  version=self.versions[f"run:{protocol}"], scheduler=self.scheduler,
                  workers=self.workers, reuse=self.reuse)

    def cube(self, protocol, inputs, output, log, scene=None):
        """Rule ``cube_<protocol>``: the checked batch files -> the protocol's cube; rule
        ``scene_cube_<protocol>``: those of the scene ``scene``'s points -> its cube."""
        from hlcreep.cubes import combine_batches, cube_chunks
        from hlcreep.results import write_netcdf

        from .batches import checked_batches
        from .locks import output_lock

        t0 = time.perf_counter()
        p = PROTOCOLS[protocol]
        with open(log, "w", buffering=1) as fh, output_lock(output):
            paths = list(inputs)
            files = checked_batches(self.plan, protocol, paths, self.versions[f"run:{protocol}"],
                                    log=fh)
            prov = {**self.provenance("cube"), "protocol": protocol}
            if scene is not None:
                prov["scene"] = scene  # the points of this scene (and of scenes that share them)
            cube = combine_batches(files, p.axis_names, p.sample_dim, provenance=prov,
                                   title=f"hlcreep {protocol} cube"
                                         + (f" of scene {scene}" if scene else ""))
            write_netcdf(cube, output, overwrite=True, chunks=cube_chunks(cube),
                         history=f"{protocol} cube of {cube.attrs['n_runs']} runs from "
                                 f"{len(paths)} batch files")
            fh.write(f"{len(paths)} batch files -> {output} dims {dict(cube.sizes)} "
                     f"full_grid={cube.attrs['full_grid']} in {time.perf_counter() - t0:.2f} s\n")

    def analysis(self, name, inputs, output, log):
        """Analysis rule ``name``: its input products (keyword -> path) -> one netCDF file."""
        from hlcreep.results import load_results, write_netcdf

        from .analyses import ANALYSES
        from .locks import output_lock

        t0 = time.perf_counter()
        inputs = {k: v for k, v in inputs.items() if k != "warmup"}  # a marker, not data
        with open(log, "w", buffering=1) as fh, output_lock(output):
            data = {k: load_results(v) for k, v in inputs.items()}
            kwargs = dict(data)
            if name == "fits":
                kwargs["min_points"] = int(self.config.get("analysis", {}).get("min_points", 4))
            out = ANALYSES[name].run(**kwargs)
            src = next(iter(data.values())).attrs if data else {}
            for k in ("hlcreep_version", "scheme", "tol", "rtol", "h_min"):
                if k in src:
                    out.attrs[k if k == "hlcreep_version" else f"source_{k}"] = src[k]
            out.attrs.update(self.provenance(f"analysis:{name}"))
            out.attrs["analysis"] = name
            write_netcdf(out, output, overwrite=True, title=f"hlcreep {name}",
                         history=f"{name} from {', '.join(sorted(inputs))}")
            fh.write(f"{name}: wrote {output} dims {dict(out.sizes)} "
                     f"vars {sorted(out.data_vars)} in {time.perf_counter() - t0:.2f} s\n")

    def fit(self, name, data, nc, png, log):
        """Rule ``fit_<name>``: a fit scene of the config (``fits.<name>``) -> its netCDF
        file and plot (:func:`hlcreep.fitting.scene.fit_scene`), with provenance."""
        from hlcreep.fitting.scene import fit_scene
        from hlcreep.results import (
            check_target,
            load_results,
            publish,
            remove_stale_temps,
            write_netcdf,
        )

        from .figures import PLOT_LOCK, _temp
        from .locks import output_lock

        t0 = time.perf_counter()
        data = Path(data)
        scene = dict(self.config["fits"][name], data=str(data))
        rel = str(data.relative_to(self.root)) if data.is_relative_to(self.root) else str(data)
        with output_lock(nc):
            for target in (nc, png):
                remove_stale_temps(target)
            tmp_nc, tmp_png = _temp(nc), _temp(png)
            try:
                # pyplot keeps global state: the fit's plot is drawn under the figures' lock
                with PLOT_LOCK:
                    fit_scene(name, scene, nc=str(tmp_nc), png=str(tmp_png), log=log)
                ds = _cf_layout(load_results(tmp_nc))
                ds.attrs.update(self.provenance("fit"))
                ds.attrs["data_file"] = rel
                write_netcdf(ds, nc, overwrite=True, title=f"hlcreep fit {name}",
                             history=f"fit scene {name}: {scene['kind']} fit of {rel}")
                publish(tmp_png, check_target(png, overwrite=True), overwrite=True)
            finally:
                for tmp in (tmp_nc, tmp_png):
                    Path(tmp).unlink(missing_ok=True)
        with open(log, "a") as fh:
            fh.write(f"fit {name}: {rel} -> {nc}, {png} in {time.perf_counter() - t0:.2f} s\n")

    def figure(self, scene, inputs, pdf, png, log):
        """Rule ``figure_<scene>``: its products -> pdf + png."""
        from .figures import render_scene
        from .locks import output_lock

        Path(pdf).parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w", buffering=1) as fh, output_lock(pdf):
            render_scene(scene, self.plan.scenes[scene], dict(inputs.items()), pdf, png, log=fh)


def _cf_layout(ds):
    """A fit result in CF form: parameter names as labels (CF 6.1: an auxiliary string
    coordinate ``<dim>_name`` over an index dimension, not a string coordinate
    variable), and the imposed stress (in Pa, which CF takes for a vertical
    coordinate) after the other dimensions of every variable."""
    for dim in [d for d in ds.dims if d in ds.coords and ds[d].dtype.kind in "OUS"]:
        names = ds[dim]
        ds = ds.drop_vars(dim).assign_coords({f"{dim}_name": ((dim,), names.values.astype(str), {
            "long_name": "name of the fitted parameter"})})
    for name in list(ds.data_vars):
        dims = ds[name].dims
        vertical = [d for d in dims if d == "sigma_ext"]
        if vertical and dims[-1] != "sigma_ext":
            ds[name] = ds[name].transpose(*[d for d in dims if d not in vertical], *vertical)
    return ds
