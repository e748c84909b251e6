"""Fits of the HL model to measured creep, start-up and flow curves.

* :func:`fit_creep`: gdot(t) and/or gamma(t) at imposed stresses -> alpha, s_d,
  sigma_c, G0, tau;
* :func:`fit_startup`: sigma(t) at imposed rates -> the same five;
* :func:`fit_flow_curve`: steady sigma(gdot) -> alpha, sigma_c and G0*tau only;
* :func:`fit`: several data sets of one sample together (shared parameters).

Modules, one concept each: :mod:`.parameters` (names, units, bounds),
:mod:`.evaluate` (the model runs: the one place the solver is called),
:mod:`.problems` (data vectors, predictions, Jacobians by the model's scaling),
:mod:`.start` (starting values read off the data), :mod:`.solve` (optimiser,
tolerance ladder, covariance, identifiability), :mod:`.result` (the Dataset),
:mod:`.scene` (one fit from a config dict, for the pipeline), :mod:`.synthetic`
(curves from the model at known parameters with seeded noise), :mod:`.noise`
(relative, absolute and mixed noise models), :mod:`.joint` (joint fits),
:mod:`.compare` (Herschel–Bulkley against HL, information criteria),
:mod:`.profile` (profile-likelihood intervals).
"""

from .api import fit, fit_creep, fit_flow_curve, fit_startup
from .result import summary
from .scene import fit_scene

__all__ = ["fit", "fit_creep", "fit_startup", "fit_flow_curve", "fit_scene", "summary"]
