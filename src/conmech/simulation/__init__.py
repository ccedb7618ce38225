"""Closed-loop simulation: one sampled-data loop, plants, integrators, constraint stabilization,
sensors, results."""

from .plants import (
    INTEGRATORS,
    RK4,
    EngineAdapter,
    EnginePlant,
    Integrator,
    Plant,
    PlantModel,
    PlantSample,
    ScipyIntegrator,
    SystemPlant,
    make_integrator,
)
from .result import SimulationResult
from .sensors import ForceSensor, Measurement
from .simulator import as_plant, projecting_initial_states, simulate, wall_time_limit
from .stabilization import STABILIZATIONS, Baumgarte, NoStabilization, Projection, Stabilization, make_stabilization

__all__ = [
    "simulate",
    "as_plant",
    "projecting_initial_states",
    "wall_time_limit",
    "Plant",
    "PlantSample",
    "PlantModel",
    "SystemPlant",
    "EnginePlant",
    "EngineAdapter",
    "Integrator",
    "RK4",
    "ScipyIntegrator",
    "INTEGRATORS",
    "make_integrator",
    "SimulationResult",
    "ForceSensor",
    "Measurement",
    "Stabilization",
    "NoStabilization",
    "Baumgarte",
    "Projection",
    "STABILIZATIONS",
    "make_stabilization",
]
