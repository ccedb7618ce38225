"""Example 1 of the paper: the spherical pendulum (Section II.C).

``q = (x, y, z)``, ``M = m I``, potential ``V = m g z``, holonomic constraint
``H(q) = (q^T q - r^2) / 2 = 0`` so that ``A = (x, y, z)`` exactly as in the paper.
Spherical chart ``q = (r cos mu cos nu, r cos mu sin nu, r sin mu)`` on
``|mu| < pi/2`` (``cos mu != 0``), ``-pi < nu < pi`` for the inverse map.
"""

from __future__ import annotations

import sympy as sp

from ..dynamics.chart import SymbolicChart
from ..dynamics.symbolic import SymbolicSystem

__all__ = ["spherical_pendulum", "spherical_chart"]

x, y, z = sp.symbols("x y z", real=True)
xd, yd, zd = sp.symbols("x_dot y_dot z_dot", real=True)
mu, nu = sp.symbols("mu nu", real=True)
m_, g_, r_ = sp.symbols("m g r", positive=True)


def spherical_pendulum(m: float = 1.0, r: float = 1.0, g: float = 9.81) -> SymbolicSystem:
    """The spherical pendulum as a :class:`SymbolicSystem` (parameters ``m, r, g``)."""
    return SymbolicSystem(
        [x, y, z], [xd, yd, zd],
        kinetic=m_ / 2 * (xd**2 + yd**2 + zd**2),
        potential=m_ * g_ * z,
        holonomic=[(x**2 + y**2 + z**2 - r_**2) / 2],
        params={m_: m, g_: g, r_: r},
        name="spherical pendulum",
    )


def spherical_chart(r: float = 1.0) -> SymbolicChart:
    """Spherical coordinates ``(mu, nu)`` of the sphere of radius ``r`` (paper, Example 1)."""
    return SymbolicChart(
        [mu, nu],
        [r_ * sp.cos(mu) * sp.cos(nu), r_ * sp.cos(mu) * sp.sin(nu), r_ * sp.sin(mu)],
        domain=[mu > -sp.pi / 2, mu < sp.pi / 2],
        q=[x, y, z],
        inverse=[sp.asin(z / r_), sp.atan2(y, x)],
        inverse_domain=[x**2 + y**2 > 0],
        params={r_: r},
        name="spherical chart (mu, nu)",
    )
