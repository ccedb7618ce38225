"""Constrained dynamics: forward dynamics, the projected equations, systems and charts."""

from .constrained import (
    ConstrainedDynamics,
    ForceCoordinates,
    ProjectedResiduals,
    constrained_dynamics,
    constraint_force_coordinates,
    lambda_from_newtons,
    newtons_from_lambda,
    projected_residuals,
    row_force_scale,
)

__all__ = [
    "ConstrainedDynamics",
    "ForceCoordinates",
    "ProjectedResiduals",
    "constrained_dynamics",
    "constraint_force_coordinates",
    "lambda_from_newtons",
    "newtons_from_lambda",
    "row_force_scale",
    "projected_residuals",
]
