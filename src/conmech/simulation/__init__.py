"""Closed-loop simulation: integrators, constraint stabilization, sensors, results."""

from .engine import EnginePlant, simulate_engine
from .result import SimulationResult
from .sensors import ForceSensor, Measurement
from .simulator import INTEGRATORS, plant_dynamics, simulate
from .stabilization import Baumgarte, NoStabilization, Projection, Stabilization

__all__ = [
    "simulate",
    "simulate_engine",
    "EnginePlant",
    "plant_dynamics",
    "INTEGRATORS",
    "SimulationResult",
    "ForceSensor",
    "Measurement",
    "Stabilization",
    "NoStabilization",
    "Baumgarte",
    "Projection",
]
