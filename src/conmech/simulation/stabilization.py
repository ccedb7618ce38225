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

The mathematics of each lives once, in :mod:`conmech.simulation.kernels`; the classes here
hold the settings, validate them, and run the same kernels (their Python form, bound to the
system's own methods) from :meth:`Stabilization.bias` and :meth:`Stabilization.correct`. A
stabilization offers the compiled plant path by returning its settings from
:meth:`Stabilization.compiled_settings`; a subclass that overrides :meth:`bias` or
:meth:`correct` is run through those methods instead (bound into the same RK4 kernel).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compile import overridden_hook
from ..dynamics.system import ConstrainedSystem
from ..errors import StabilizationError
from ..linalg import NO_CONVERGENCE, OK, raise_status
from .kernels import NO_PARAMS, plant_workspace, project_state, python_hooks, stab_bias

__all__ = ["Stabilization", "NoStabilization", "Baumgarte", "Projection", "make_stabilization", "STABILIZATIONS"]


class Stabilization:
    """Base class: the hooks the simulator calls.

    Subclasses set ``name`` and override :meth:`bias` (the constraint bias the dynamics
    enforce) and/or :meth:`correct` (a post-step correction of ``(q, v)``, shapes (nq,), (n,)).
    """

    name = "base"

    def check(self, step: float, integrator: str) -> None:
        """Raise :class:`StabilizationError` if unusable with this step and integrator."""

    def bias(self, system: ConstrainedSystem, q, v, A, b):
        """The constraint bias (k,) the dynamics should enforce (default: ``b``)."""
        return b

    def correct(self, system: ConstrainedSystem, q, v):
        """Post-step correction of ``(q, v)`` (default: none)."""
        return q, v

    def compiled_settings(self) -> tuple[int, float, float, float, int] | None:
        """``(mode, alpha, beta, tol, max_iter)`` of :mod:`conmech.simulation.kernels`, or None
        when this stabilization has no compiled form."""
        return None


@dataclass(frozen=True)
class NoStabilization(Stabilization):
    """Integrate ``A qdd + b = 0`` as it is."""

    name = "none"

    def compiled_settings(self):
        return (0, 0.0, 0.0, 0.0, 0)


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
        out = np.array(b, dtype=float)
        A = np.asarray(A, dtype=float)
        hooks = python_hooks(system)
        stab_bias.bind(hfun=hooks["hfun"], afun=hooks["afun"])(
            system.n_holonomic, np.asarray(q, dtype=float), np.asarray(v, dtype=float), NO_PARAMS, 1,
            float(self.alpha), float(self.beta), A, out, np.empty(max(system.n_holonomic, 1)),
            np.empty(max(A.shape[0], 1)))
        return out

    def compiled_settings(self):
        return (1, float(self.alpha), float(self.beta), 0.0, 0)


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
        q, v = np.array(q, dtype=float), np.array(v, dtype=float)
        hooks = python_hooks(system)
        st = project_state.bind(**hooks)(system.n_holonomic, q, v, NO_PARAMS, float(self.tol), int(self.max_iter),
                                         plant_workspace(system.n, system.k, system.n_holonomic))
        if st == NO_CONVERGENCE:
            r = np.max(np.abs(system.constraint_residual(q)))
            raise StabilizationError(
                f"position projection did not converge in {self.max_iter} Gauss–Newton iterations "
                f"(max |H(q)-c| = {r:.3e}); the step is too large or q is near a singularity of the constraint")
        if st != OK:
            raise_status(st, M=np.asarray(system.mass_matrix(q)), A=np.asarray(system.constraint_jacobian(q)))
        return q, v

    def compiled_settings(self):
        return (2, 0.0, 0.0, float(self.tol), int(self.max_iter))


#: Stabilizations by name.
STABILIZATIONS: dict[str, type[Stabilization]] = {"none": NoStabilization, "baumgarte": Baumgarte,
                                                  "projection": Projection}


def make_stabilization(spec) -> Stabilization:
    """A :class:`Stabilization` from an instance or a name of :data:`STABILIZATIONS`."""
    if isinstance(spec, Stabilization):
        return spec
    if spec is None:
        return NoStabilization()
    try:
        return STABILIZATIONS[spec]()
    except (KeyError, TypeError):
        raise ValueError(f"unknown stabilization {spec!r}; choose one of {sorted(STABILIZATIONS)}") from None


def compiled_form(stab: Stabilization) -> tuple[tuple | None, str]:
    """``(settings, reason)``: the compiled settings of ``stab``, or None and why not — a class
    without :meth:`Stabilization.compiled_settings`, or one overriding :meth:`bias` or
    :meth:`correct` below the class that defines them."""
    settings = stab.compiled_settings()
    if settings is None:
        return None, f"{type(stab).__name__} has no compiled_settings()"
    hook = overridden_hook(stab, "compiled_settings", ("bias", "correct"))
    if hook is not None:
        owner = next(c for c in type(stab).__mro__ if "compiled_settings" in c.__dict__)
        return None, (f"{type(stab).__name__} overrides {hook}() of {owner.__name__}, so the compiled "
                      f"{owner.__name__} kernel would not run it")
    return settings, ""
