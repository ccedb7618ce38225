"""Control laws: the unified hybrid controllers, references and comparison baselines."""

from .baselines import ComputedTorqueController, RaibertCraigController
from .hybrid import ControlStep, HybridPositionForceController, as_gain, wrap_error
from .reference import (
    ConstantReference,
    FunctionReference,
    MinimumJerkReference,
    Reference,
    ReferenceSample,
    SplineReference,
)

__all__ = [
    "HybridPositionForceController",
    "ControlStep",
    "ComputedTorqueController",
    "RaibertCraigController",
    "Reference",
    "ReferenceSample",
    "ConstantReference",
    "FunctionReference",
    "MinimumJerkReference",
    "SplineReference",
    "as_gain",
    "wrap_error",
]
