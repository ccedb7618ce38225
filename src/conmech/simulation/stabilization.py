"""Constraint stabilization for the index-1 formulation ``A qdd + b = 0``.

Integrating ``A qdd + b = 0`` lets ``H(q)`` and ``A v`` drift. Three remedies:

- :class:`NoStabilization` — integrate as is (drift is visible; for comparison);
- :class:`Baumgarte` — ``A qdd + b + 2 alpha A v + beta^2 (H(q) - c) = 0``; the gains are
  checked against the integrator step: the constraint error obeys
  ``e'' + 2 alpha e' + beta^2 e = 0`` whose eigenvalues ``s`` must satisfy ``|R(h s)| < 1``
  for the integrator's stability function R (RK4: ``1 + z + z^2/2 + z^3/6 + z^4/24``);
- :class:`Projection` — after every step, positions back onto ``H(q) = c`` by Gauss–Newton
  in the metric M (the kinetic-energy-minimal correction
  ``dq = -M^{-1} A_h^T (A_h M^{-1} A_h^T)^{-1} (H - c)``), and velocities by the
  M-orthogonal projection ``v <- P_T v``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack

from ..dynamics.system import ConstrainedSystem
from ..errors import StabilizationError
from ..linalg import screen_threshold

__all__ = ["Stabilization", "NoStabilization", "Baumgarte", "Projection", "make_stabilization"]


class Stabilization:
    """Base class: hooks the simulator calls."""

    name = "base"

    def check(self, step: float, integrator: str) -> None:
        """Raise :class:`StabilizationError` if unusable with this step and integrator."""

    def bias(self, system: ConstrainedSystem, q, v, A, b):
        """The constraint bias the dynamics should enforce (default: ``b``)."""
        return b

    def correct(self, system: ConstrainedSystem, q, v):
        """Post-step correction of ``(q, v)`` (default: none)."""
        return q, v


@dataclass(frozen=True)
class NoStabilization(Stabilization):
    name = "none"


def _rk4_R(z):
    return 1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24


@dataclass(frozen=True)
class Baumgarte(Stabilization):
    """Baumgarte stabilization with damping ``alpha`` [1/s] and stiffness ``beta`` [1/s].

    Parameters
    ----------
    alpha, beta : float
        Gains of ``e'' + 2 alpha e' + beta^2 e = 0``; both must be >= 0.
    """

    alpha: float = 10.0
    beta: float = 10.0
    name = "baumgarte"

    def __post_init__(self):
        if self.alpha < 0 or self.beta < 0 or not np.isfinite(self.alpha + self.beta):
            raise StabilizationError(
                f"Baumgarte gains must be finite and >= 0, got alpha={self.alpha}, beta={self.beta}")

    def check(self, step: float, integrator: str) -> None:
        s = np.roots([1.0, 2 * self.alpha, self.beta**2])
        if integrator == "rk4":
            R = np.abs(_rk4_R(step * s))
            if np.any(R >= 1.0) and np.any(s != 0):
                raise StabilizationError(
                    f"Baumgarte gains alpha={self.alpha}, beta={self.beta} are unstable with RK4 at step "
                    f"h={step:g} s: |R(h s)| = {np.array2string(R, precision=4)} for the constraint-error "
                    f"eigenvalues s = {np.array2string(s, precision=4)}; lower the gains (keep "
                    f"h*max|s| below about 2.5) or the step"
                )

    def bias(self, system, q, v, A, b):
        Av = A @ v
        out = b + 2 * self.alpha * Av
        nh = system.n_holonomic
        if nh:
            out = out.copy()
            out[:nh] += self.beta**2 * system.constraint_residual(q)
        return out


@dataclass(frozen=True)
class Projection(Stabilization):
    """Post-step projection onto ``H(q) = c`` (Gauss–Newton in the metric M) and ``ker A``.

    Parameters
    ----------
    tol : float
        Stop when ``max |H(q) - c| <= tol``.
    max_iter : int
        Gauss–Newton iterations at most (a step that does not converge raises).
    """

    tol: float = 1e-14
    max_iter: int = 8
    name = "projection"

    def correct(self, system, q, v):
        from .simulator import fast_cholesky

        L = fast_cholesky(system.mass_matrix(q))
        nh = system.n_holonomic
        if nh:
            for it in range(self.max_iter + 1):
                r = system.constraint_residual(q)
                if np.max(np.abs(r)) <= self.tol:
                    break
                if it == self.max_iter:
                    raise StabilizationError(
                        f"position projection did not converge in {self.max_iter} Gauss–Newton iterations "
                        f"(max |H(q)-c| = {np.max(np.abs(r)):.3e}); the step is too large or q is near a "
                        f"singularity of the constraint"
                    )
                Ah = system.constraint_jacobian(q)[:nh]
                Z = lapack.dpotrs(L, Ah.T, lower=1)[0]
                q = system.retract(q, -(Z @ _solve_psd(Ah @ Z, r)))
            if it:
                L = fast_cholesky(system.mass_matrix(q))
        A = system.constraint_jacobian(q)
        Z = lapack.dpotrs(L, A.T, lower=1)[0]
        v = v - Z @ _solve_psd(A @ Z, A @ v)
        return q, v


def _solve_psd(G, r):
    """Solve ``G x = r`` for ``G = A M^-1 A^T``: Cholesky when certified full rank, else the
    minimum-norm least-squares solution (dependent rows; the correction ``M^-1 A^T x`` is
    the same for every solution)."""
    Lg, info = lapack.dpotrf(G, lower=1, clean=1)
    if info == 0:
        d = np.abs(np.diagonal(Lg))
        if d.min() > screen_threshold(G.shape[0], G.shape[0]) * d.max():
            return lapack.dpotrs(Lg, r, lower=1)[0]
    return np.linalg.lstsq(G, r, rcond=None)[0]


_REGISTRY = {"none": NoStabilization, "baumgarte": Baumgarte, "projection": Projection}


def make_stabilization(spec) -> Stabilization:
    """A :class:`Stabilization` from an instance or a name ("none", "baumgarte", "projection")."""
    if isinstance(spec, Stabilization):
        return spec
    if spec is None:
        return NoStabilization()
    try:
        return _REGISTRY[spec]()
    except KeyError:
        raise ValueError(f"unknown stabilization {spec!r}; choose one of {sorted(_REGISTRY)}") from None
