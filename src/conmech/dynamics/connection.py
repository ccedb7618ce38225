"""Induced metric, Christoffel symbols, induced connection and curvature in a chart.

For a holonomic system with chart ``q = psi(phi)`` (``J = dpsi/dphi``, n x m), substituting
``qdot = J phidot``, ``qdd = J phidd + Jdot phidot`` into eq. 3 and using ``A J = 0``:

    Mbar phidd + J^T (C1 + N) = J^T tau,   Mbar = J^T M J,   C1 = M Jdot phidot + C(q, J phidot)

``C1`` is quadratic in ``phidot``, and ``Gammabar(phidot, phidot) = Mbar^{-1} J^T C1`` is the
Christoffel form of the induced (Levi-Civita) connection of ``Mbar``; the symbols
``Gammabar^k_ij`` follow by polarization — exactly, with no finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..geometry.curvature import second_fundamental_form
from ..linalg import as_vector, cho_solve, cholesky_spd
from .chart import Chart
from .system import ConstrainedSystem

__all__ = [
    "induced_metric",
    "christoffel_symbols",
    "induced_covariant_derivative",
    "chart_second_fundamental_form",
    "ReducedDynamics",
    "reduced_dynamics",
]


def _c1(system: ConstrainedSystem, chart: Chart, phi, phidot):
    q = chart.psi(phi)
    J = chart.jacobian(phi)
    v = J @ phidot
    M = system.mass_matrix(q)
    return q, J, M, M @ chart.jdot_phidot(phi, phidot) + system.coriolis(q, v)


def induced_metric(system: ConstrainedSystem, chart: Chart, phi) -> np.ndarray:
    """Induced metric ``Mbar(phi) = J^T M(psi(phi)) J``, shape (m, m).

    Parameters
    ----------
    system : ConstrainedSystem
        The constrained system (its ``mass_matrix`` and ``coriolis`` at ``q = psi(phi)``).
    chart : Chart
        Local coordinates ``q = psi(phi)`` of Q with ``J = dpsi/dphi``.
    phi : array_like (m,)
        Chart coordinates.
    """
    J = chart.jacobian(phi)
    return J.T @ system.mass_matrix(chart.psi(phi)) @ J


def _gamma_form(system, chart, phi, phidot, Lbar=None):
    _, J_, M, C1 = _c1(system, chart, phi, phidot)
    if Lbar is None:
        Lbar = cholesky_spd(J_.T @ M @ J_, "Mbar")
    return cho_solve(Lbar, J_.T @ C1)


def christoffel_symbols(system: ConstrainedSystem, chart: Chart, phi) -> np.ndarray:
    """Christoffel symbols ``Gammabar[k, i, j]`` of the induced metric, shape (m, m, m).

    Parameters
    ----------
    system : ConstrainedSystem
        The constrained system (its ``mass_matrix`` and ``coriolis`` at ``q = psi(phi)``).
    chart : Chart
        Local coordinates ``q = psi(phi)`` of Q with ``J = dpsi/dphi``.
    phi : array_like (m,)
        Chart coordinates.

    Notes
    -----
    ``Gammabar(a, b)^k = Gammabar^k_ij a^i b^j`` is recovered from the quadratic form
    ``Gammabar(phidot, phidot) = Mbar^{-1} J^T C1(phi, phidot)`` by polarization.
    """
    phi = as_vector(phi, "phi", chart.m)
    m = chart.m
    Lbar = cholesky_spd(induced_metric(system, chart, phi), "Mbar")
    E = np.eye(m)
    diag = [_gamma_form(system, chart, phi, E[i], Lbar) for i in range(m)]
    G = np.empty((m, m, m))
    for i in range(m):
        G[:, i, i] = diag[i]
        for j in range(i + 1, m):
            g = 0.5 * (_gamma_form(system, chart, phi, E[i] + E[j], Lbar) - diag[i] - diag[j])
            G[:, i, j] = g
            G[:, j, i] = g
    return G


def induced_covariant_derivative(system: ConstrainedSystem, chart: Chart, phi, phidot, phidd) -> np.ndarray:
    """``nablabar_v v`` in chart coordinates: ``phidd^k + Gammabar^k_ij phidot^i phidot^j`` (eq. 14).

    Parameters
    ----------
    system : ConstrainedSystem
        The constrained system (its ``mass_matrix`` and ``coriolis`` at ``q = psi(phi)``).
    chart : Chart
        Local coordinates ``q = psi(phi)`` of Q with ``J = dpsi/dphi``.
    phi, phidot, phidd : array_like (m,)
        Chart coordinates and their first and second time derivatives.

    Returns
    -------
    ndarray (m,)
        Components on the coordinate basis ``d/dphi``; the ambient vector is ``J`` times it.
    """
    phidot = as_vector(phidot, "phidot", chart.m)
    phidd = as_vector(phidd, "phidd", chart.m)
    return phidd + _gamma_form(system, chart, phi, phidot)


def chart_second_fundamental_form(system: ConstrainedSystem, chart: Chart, phi, phidot) -> np.ndarray:
    """``S(v, v)`` for ``v = J phidot`` at ``q = psi(phi)``, shape (n,) (eq. 13).

    Parameters
    ----------
    system : ConstrainedSystem
        The constrained system (its ``mass_matrix`` and ``coriolis`` at ``q = psi(phi)``).
    chart : Chart
        Local coordinates ``q = psi(phi)`` of Q with ``J = dpsi/dphi``.
    phi, phidot : array_like (m,)
        Chart coordinates and velocities.
    """
    q = chart.psi(phi)
    v = chart.jacobian(phi) @ as_vector(phidot, "phidot", chart.m)
    t = system.terms(q, v)
    return second_fundamental_form(t.M, t.C, t.A, t.b, v)


@dataclass(frozen=True)
class ReducedDynamics:
    """Result of :func:`reduced_dynamics`.

    Attributes
    ----------
    phidd : ndarray (m,)
        Chart accelerations.
    Mbar : ndarray (m, m)
        Induced metric ``J^T M J``.
    rhs : ndarray (m,)
        ``J^T (tau - C1 - N)``.
    """

    phidd: np.ndarray
    Mbar: np.ndarray
    rhs: np.ndarray


def reduced_dynamics(system: ConstrainedSystem, chart: Chart, phi, phidot, tau) -> ReducedDynamics:
    """Solve the reduced dynamics ``Mbar phidd + J^T (C1 + N) = J^T tau`` (Section III.A, eq. 14).

    Parameters
    ----------
    system : ConstrainedSystem
        The constrained system (its ``mass_matrix`` and ``coriolis`` at ``q = psi(phi)``).
    chart : Chart
        Local coordinates ``q = psi(phi)`` of Q with ``J = dpsi/dphi``.
    phi, phidot : array_like (m,)
        Chart coordinates and velocities.
    tau : array_like (n,)
        Applied generalized force.
    """
    phidot = as_vector(phidot, "phidot", chart.m)
    tau = as_vector(tau, "tau", chart.n)
    q, J, M, C1 = _c1(system, chart, phi, phidot)
    Mbar = J.T @ M @ J
    rhs = J.T @ (tau - C1 - system.gravity(q))
    return ReducedDynamics(cho_solve(cholesky_spd(Mbar, "Mbar"), rhs), Mbar, rhs)
