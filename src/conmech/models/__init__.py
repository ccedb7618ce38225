"""Reusable models of the paper's examples."""

from .closed_chain import ClosedChainMechanism, PlanarChain, endpoint_chart
from .ellipse import ellipse_angle_chart, ellipse_robot, ellipse_x_chart, paper_force_projection
from .pendulum import spherical_chart, spherical_pendulum
from .rolling_disk import rolling_disk, rolling_disk_basis

__all__ = [
    "spherical_pendulum",
    "spherical_chart",
    "ellipse_robot",
    "ellipse_x_chart",
    "ellipse_angle_chart",
    "paper_force_projection",
    "PlanarChain",
    "ClosedChainMechanism",
    "endpoint_chart",
    "rolling_disk",
    "rolling_disk_basis",
]
