"""
Fitting measured creep curves
=============================

``config/sample_creep.csv`` holds three synthetic creep curves in physical
units (the model at alpha = 0.3, s_d = 33.6 Pa, sigma_c = 120 Pa,
G0 = 1500 Pa, tau = 0.8 s, with 3 % noise). :func:`hlcreep.read_curves` reads
them and :func:`hlcreep.fit_creep` fits the model, with standard errors and a
verdict on which parameters the data determine.
"""

from pathlib import Path

import matplotlib.pyplot as plt

import hlcreep


def sample_file():
    # run from the repository root or from examples/ (the docs build)
    for base in (Path.cwd(), Path.cwd().parent):
        path = base / "config" / "sample_creep.csv"
        if path.exists():
            return path
    raise FileNotFoundError("config/sample_creep.csv: run from the repository root")


data = hlcreep.read_curves(sample_file(), kind="creep")
fit = hlcreep.fit_creep(data)
for name in ("alpha", "s_d", "sigma_c", "G0", "tau"):
    print(f"{name:8s} = {float(fit[name]):.5g} +- {float(fit[name + '_err']):.2g}")

from hlcreep.plotting.fit import plot_fit  # noqa: E402

plot_fit(fit)
plt.show()
