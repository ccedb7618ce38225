"""Control laws: the unified hybrid controllers, references and comparison baselines."""

from .baselines import ComputedTorqueController, RaibertCraigController
from .grasp import FrictionCones, GraspController, grasp_matrices
from .hybrid import ControlStep, ForceIntegrator, HybridPositionForceController, as_gain, wrap_error
from .operational_space import LinearTask, OperationalSpaceController
from .redundant import (
    InverseDynamics,
    InverseDynamicsFeedforward,
    MinimalNormTorqueController,
    inverse_dynamics,
    minimal_norm_torque,
)
from .reference import (
    ConstantReference,
    FunctionReference,
    HarmonicReference,
    MinimumJerkReference,
    Reference,
    ReferenceSample,
    SplineReference,
)
from .velocity_force import HybridVelocityForceController

__all__ = [
    "HybridPositionForceController",
    "HybridVelocityForceController",
    "MinimalNormTorqueController",
    "minimal_norm_torque",
    "inverse_dynamics",
    "InverseDynamics",
    "InverseDynamicsFeedforward",
    "ForceIntegrator",
    "ControlStep",
    "ComputedTorqueController",
    "RaibertCraigController",
    "OperationalSpaceController",
    "GraspController",
    "FrictionCones",
    "grasp_matrices",
    "LinearTask",
    "Reference",
    "ReferenceSample",
    "ConstantReference",
    "FunctionReference",
    "HarmonicReference",
    "MinimumJerkReference",
    "SplineReference",
    "as_gain",
    "wrap_error",
]
