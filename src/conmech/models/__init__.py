"""Reusable models of the paper's examples."""

from .pendulum import spherical_chart, spherical_pendulum

__all__ = ["spherical_pendulum", "spherical_chart"]
