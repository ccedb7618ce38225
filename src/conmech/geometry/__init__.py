"""Geometry of the constraint: subspaces, projections, connection and curvature."""

from .curvature import levi_civita_split, second_fundamental_form
from .projections import Projections, projections

__all__ = ["Projections", "projections", "second_fundamental_form", "levi_civita_split"]
