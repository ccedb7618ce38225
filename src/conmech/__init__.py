"""conmech — modeling, simulation and control of constrained mechanical systems.

The geometric framework of Liu & Li (2002): free-velocity and constraint-force subspaces,
the projections ``P_w`` and ``P_T``, the projected Euler–Lagrange equations and their
Riemannian reading, and hybrid position/force control.
"""

from .compile import backend, set_backend
from .control import (
    ComputedTorqueController,
    ConstantReference,
    FunctionReference,
    HybridPositionForceController,
    HybridVelocityForceController,
    MinimalNormTorqueController,
    MinimumJerkReference,
    RaibertCraigController,
    Reference,
    SplineReference,
    minimal_norm_torque,
)
from .control.interface import Controller, Measurement
from .dynamics.chart import Chart, LinearlyTransformedChart, SymbolicChart
from .dynamics.connection import (
    ReducedDynamics,
    chart_second_fundamental_form,
    christoffel_symbols,
    induced_covariant_derivative,
    induced_metric,
    reduced_dynamics,
)
from .dynamics.constrained import (
    BatchedDynamics,
    ConstrainedDynamics,
    ForceCoordinates,
    ProjectedResiduals,
    batched_constrained_dynamics,
    constrained_dynamics,
    constraint_force_coordinates,
    projected_residuals,
)
from .dynamics.symbolic import SymbolicSystem
from .dynamics.system import ConstrainedSystem, LinearlyTransformedSystem, SystemTerms, system_dynamics
from .errors import (
    ActuatorSingularityError,
    ActuatorSingularityWarning,
    ChartDomainError,
    ConmechError,
    InitialStateError,
    NonFiniteError,
    NotSPDError,
    RankDeficiencyWarning,
    RankDeficientError,
    ShapeError,
    SimulationError,
    StabilizationError,
    TimingWarning,
)
from .geometry.curvature import ConnectionSplit, levi_civita_split, second_fundamental_form
from .geometry.projections import Projections, projections
from .models import (
    ClosedChainMechanism,
    PlanarChain,
    ellipse_robot,
    rolling_disk,
    spherical_pendulum,
)
from .simulation import (
    INTEGRATORS,
    STABILIZATIONS,
    Baumgarte,
    ForceSensor,
    NoStabilization,
    Projection,
    SimulationResult,
    Stabilization,
    simulate,
)

__version__ = "0.1.0"

__all__ = [
    "__version__",
    "backend",
    "set_backend",
    "projections",
    "Projections",
    "constrained_dynamics",
    "batched_constrained_dynamics",
    "ConstrainedDynamics",
    "constraint_force_coordinates",
    "ForceCoordinates",
    "projected_residuals",
    "ProjectedResiduals",
    "second_fundamental_form",
    "levi_civita_split",
    "ConnectionSplit",
    "ConstrainedSystem",
    "SystemTerms",
    "LinearlyTransformedSystem",
    "system_dynamics",
    "SymbolicSystem",
    "Chart",
    "SymbolicChart",
    "LinearlyTransformedChart",
    "induced_metric",
    "christoffel_symbols",
    "induced_covariant_derivative",
    "chart_second_fundamental_form",
    "reduced_dynamics",
    "ReducedDynamics",
    "simulate",
    "SimulationResult",
    "ForceSensor",
    "Measurement",
    "ConmechError",
    "ShapeError",
    "NonFiniteError",
    "NotSPDError",
    "RankDeficientError",
    "RankDeficiencyWarning",
    "ChartDomainError",
    "StabilizationError",
    "SimulationError",
    "ActuatorSingularityError",
    "ActuatorSingularityWarning",
    "TimingWarning",
    "InitialStateError",
    "BatchedDynamics",
    "Controller",
    "HybridPositionForceController",
    "HybridVelocityForceController",
    "MinimalNormTorqueController",
    "minimal_norm_torque",
    "ComputedTorqueController",
    "RaibertCraigController",
    "Reference",
    "ConstantReference",
    "FunctionReference",
    "MinimumJerkReference",
    "SplineReference",
    "spherical_pendulum",
    "ellipse_robot",
    "rolling_disk",
    "PlanarChain",
    "ClosedChainMechanism",
    "Stabilization",
    "NoStabilization",
    "Baumgarte",
    "Projection",
    "STABILIZATIONS",
    "INTEGRATORS",
]
