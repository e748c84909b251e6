"""
Querying a cube of runs
=======================

The pipeline stores one cube per protocol: a Dataset over the sweep parameters
and the time, e.g. ``(alpha, s_d, dsigma, t)`` for creep. This example builds a
small cube the same way (runs on a common set of output times, combined over
their parameters; runs that stopped early at steady flow are padded with NaN),
writes it with :func:`hlcreep.write_netcdf` and queries it as one queries
``results/cubes/creep.nc``.
"""

import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import xarray as xr

import hlcreep

times = np.geomspace(1e-2, 1e3, 151)
runs = []
for s_d in (0.22, 0.28):
    for dsigma in (0.2, 0.3):
        ds = hlcreep.creep(0.3, s_d, dsigma=dsigma, times=times)
        runs.append(ds[["gdot", "gamma"]].expand_dims(alpha=[0.3], s_d=[s_d], dsigma=[dsigma]))
cube = xr.combine_by_coords(runs, join="outer", combine_attrs="drop")
print(cube)

path = Path(tempfile.mkdtemp()) / "creep.nc"
hlcreep.write_netcdf(cube, path)
cube = xr.open_dataset(path)

# always pass tolerance= with method="nearest": without it, alpha = 0.33
# would silently select alpha = 0.3
run = cube.gdot.sel(alpha=0.3, s_d=0.28, dsigma=0.2, method="nearest", tolerance=1e-9)
try:
    cube.gdot.sel(alpha=0.33, method="nearest", tolerance=1e-9)
except KeyError as err:
    print("no run at alpha = 0.33:", err)

fig, ax = plt.subplots(figsize=(6, 4))
for s_d in cube.s_d.values:
    for dsigma in cube.dsigma.values:
        ax.loglog(cube.t, cube.gdot.sel(alpha=0.3, s_d=s_d, dsigma=dsigma),
                  label=f"s_d = {s_d}, dsigma = {dsigma}")
ax.set(xlabel="t / tau", ylabel="strain rate")
ax.legend()
plt.show()
