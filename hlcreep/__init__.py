"""hlcreep: error-controlled Hébraud–Lequeux (HL) creep and start-up simulations.

Implements Liu, Martens & Barrat, "Mean-field scenario for the athermal creep
dynamics of yield stress fluids", PRL 120, 028004 (2018).

The public names are loaded lazily (PEP 562) so that ``import hlcreep`` is cheap
and a pipeline job imports only what it uses.
"""

from importlib import import_module

from ._version import __version__

_LAZY = {
    # model and grids
    "HLModel": "hlcreep.model",
    "Grid": "hlcreep.grid",
    # exact stationary solution
    "yield_stress": "hlcreep.stationary",
    "flow_curve": "hlcreep.stationary",
    "stationary_state": "hlcreep.stationary",
    "stationary_density": "hlcreep.stationary",
    "gdot_of_sigma": "hlcreep.stationary",
    # loading programs: any history from any initial state
    "run": "hlcreep.runner",
    "using_threads": "hlcreep.solver",
    "Gaussian": "hlcreep.initial",
    "Stationary": "hlcreep.initial",
    "Density": "hlcreep.initial",
    "Stress": "hlcreep.program",
    "Rate": "hlcreep.program",
    "Rest": "hlcreep.program",
    "OscillatoryStrain": "hlcreep.program",
    "OscillatoryStress": "hlcreep.program",
    # protocols (presets of loading programs)
    "creep": "hlcreep.protocols",
    "startup": "hlcreep.protocols",
    "first_activation": "hlcreep.protocols",
    "relaxation": "hlcreep.protocols",
    "recovery": "hlcreep.protocols",
    "aged_creep": "hlcreep.protocols",
    "oscillatory": "hlcreep.protocols",
    # analysis
    "features": "hlcreep.analysis",
    "fit_beta": "hlcreep.analysis",
    "fit_static_yield": "hlcreep.analysis",
    "overshoot": "hlcreep.analysis",
    "fit_overshoot": "hlcreep.analysis",
    "first_activation_features": "hlcreep.analysis",
    "lambda_mapping": "hlcreep.analysis",
    "cycle_moduli": "hlcreep.analysis.oscillation",
    "power_law_stresses": "hlcreep.analysis",
    "fit_power_law": "hlcreep.analysis",
    "merge_direct": "hlcreep.analysis",
    # the static yield stress, measured directly
    "static_yield_stress": "hlcreep.static_yield",
    "static_yield_point": "hlcreep.static_yield",
    "stage_dataset": "hlcreep.analysis.histories",
    "equivalent_s_d": "hlcreep.analysis.histories",
    # measured curves and fits to them
    "read_curves": "hlcreep.curves",
    "fit": "hlcreep.fitting",
    "fit_creep": "hlcreep.fitting",
    "fit_startup": "hlcreep.fitting",
    "fit_flow_curve": "hlcreep.fitting",
    # results I/O
    "write_netcdf": "hlcreep.results",
    "open_results": "hlcreep.results",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    try:
        module = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'hlcreep' has no attribute {name!r}") from None
    value = getattr(import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
