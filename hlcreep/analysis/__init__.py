"""hlcreep.analysis: observables read off result Datasets (it never calls the solver).

Every function works on one run (dim ``t``) or on a cube with extra parameter
dims (alpha, s_d, dsigma | gdot, t), vectorised with ``xarray.apply_ufunc``;
every output variable carries CF ``units``/``long_name`` and a ``description``
giving its definition (each module's docstring; the static yield stress and the
arrest rule: ``docs/static_yield.md``).
Integer status variables carry CF ``flag_values``/``flag_meanings``;
:func:`decode_flag` turns them into strings.
"""

from ._cube import decode_flag
from .creep_features import features
from .first_activation import first_activation_features
from .fits import fit_beta, fit_overshoot, fit_static_yield
from .lambda_model import lambda_mapping
from .power_law import compare_fits, fit_power_law, merge_direct, power_law_stresses
from .startup_features import overshoot

__all__ = [
    "features",
    "fit_beta",
    "fit_static_yield",
    "overshoot",
    "fit_overshoot",
    "first_activation_features",
    "lambda_mapping",
    "power_law_stresses",
    "fit_power_law",
    "compare_fits",
    "merge_direct",
    "decode_flag",
]
