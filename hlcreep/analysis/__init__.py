"""Analysis layer: observables read off hlcreep result Datasets (never calls the solver)."""

from ._cube import decode_flag
from .creep_features import features

__all__ = ["features", "decode_flag"]
