"""Constrained dynamics: forward dynamics, the projected equations, systems and charts."""

from .constrained import (
    ConstrainedDynamics,
    ForceCoordinates,
    ProjectedResiduals,
    constrained_dynamics,
    constraint_force_coordinates,
    projected_residuals,
)

__all__ = [
    "ConstrainedDynamics",
    "ForceCoordinates",
    "ProjectedResiduals",
    "constrained_dynamics",
    "constraint_force_coordinates",
    "projected_residuals",
]
