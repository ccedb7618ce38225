"""The ``ConstrainedSystem`` interface (the paper's §I notation) and generic wrappers.

A system is an immutable model: its methods are functions of the state ``(q, v)`` and
hold no state of their own. Derived quantities (projections, multipliers, curvature)
are computed by the functions of :mod:`conmech.geometry` and :mod:`conmech.dynamics`
from these named parts, never stored beside them.
"""

from __future__ import annotations

import copy
import threading
from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Literal, NamedTuple

import numpy as np

from ..compile import kernel
from ..errors import ShapeError
from ..linalg import as_matrix, as_vector, matvec_into, q_times, qt_times, square_from

__all__ = ["DataViews", "PlantModel", "SystemTerms", "DynamicsTerms", "ConstrainedSystem", "LinearlyTransformedSystem",
           "require_vector_configuration",
           "system_dynamics", "metric_pullback", "rows_pullback", "transformed_terms",
           "transformed_residual"]


class SystemTerms(NamedTuple):
    """All model terms at one state (immutable).

    Attributes
    ----------
    M : ndarray (n, n)
        Mass matrix.
    C : ndarray (n,)
        Coriolis/centrifugal vector ``C(q, v)``.
    N : ndarray (n,)
        Gravity/potential force ``dV/dq``.
    A : ndarray (k, n)
        Constraint matrix.
    b : ndarray (k,)
        Constraint bias ``Adot v``.
    """

    M: np.ndarray
    C: np.ndarray
    N: np.ndarray
    A: np.ndarray
    b: np.ndarray


class DynamicsTerms(NamedTuple):
    """What forward dynamics needs: ``M`` (n, n), ``h = C + N`` (n,), ``A`` (k, n), ``b`` (k,)."""

    M: np.ndarray
    h: np.ndarray
    A: np.ndarray
    b: np.ndarray


@dataclass(frozen=True)
class PlantModel:
    """A compiled model a system offers the simulator (``system.plant_model()``): the kernels of
    :mod:`conmech.compile` that :mod:`conmech.simulation.kernels` integrates.

    Attributes
    ----------
    terms : Kernel
        ``terms(q, v, p, M, C, N, A, b)``: fills ``M`` (n, n), ``C``, ``N`` (n,), ``A`` (k, n), ``b`` (k,).
    residual : Kernel
        ``hfun(q, p, H)``: fills the holonomic residual ``H(q) - c`` (n_holonomic,).
    params : ndarray
        The parameter array ``p`` they read.
    rate, retract, normalize : Kernel, optional
        For a configuration space that is not a vector space (``nq != n``, e.g. a rigid body on
        SE(3)): ``rate(q, v, p, qdot)`` fills ``qdot`` (nq,), ``retract(q, dv, p, out)`` fills
        ``q (+) dv`` (nq,), ``normalize(q, p)`` projects ``q`` back onto the manifold in place.
        None: ``qdot = v``, ``q + dv``, nothing.
    velocity_bias : Kernel, optional
        ``afun(q, p, a)``: fills the velocity term ``a`` (k,) of rheonomic constraints
        ``A(q, t) v + a(q, t) = 0``; None: ``a = 0``.
    time_slot : int
        The index of the time ``t`` in ``params`` for a rheonomic model (the simulator writes each
        stage's time there, in its own copy); -1: the model does not depend on time.
    warm_terms, warm_residual : Kernel, optional
        Forms of ``terms`` and ``residual`` that keep warm starts (an iterative solve's last
        solution) in ``params``; the simulator runs them on its own copy of ``params``, so a run
        starts each solve where the last ended and still repeats exactly. None: ``terms`` and
        ``residual`` (which never write ``params``; controllers use those).
    """

    terms: Any
    residual: Any
    params: np.ndarray
    rate: Any = None
    retract: Any = None
    normalize: Any = None
    velocity_bias: Any = None
    time_slot: int = -1
    warm_terms: Any = None
    warm_residual: Any = None


class DataViews:
    """The model/data mechanics of an object that keeps caches in data objects (its ``create_data()``):
    ``_view(data, fits)`` is a shallow copy that evaluates with ``data``; ``_data_in_use()`` is that
    data, or this thread's default one (created on first use)."""

    _bound = None

    def _view(self, data, fits: bool):
        if data is None:
            return self
        if not fits:
            raise TypeError(f"data must come from this {type(self).__name__}'s create_data()")
        view = copy.copy(self)
        view._bound = data
        return view

    def _data_in_use(self):
        if self._bound is not None:
            return self._bound
        local = self.__dict__.setdefault("_thread_data", threading.local())  # shared by the views' copies
        d = getattr(local, "data", None)
        if d is None:
            d = local.data = self.create_data()
        return d


def require_vector_configuration(system, who: str) -> None:
    """Raise ``ValueError`` naming ``who`` when ``system``'s configuration is not a vector space
    (``nq != n``: continuous joints, a free flyer) — for code that forms ``q - q_d`` or samples
    ``q`` in ``R^n``."""
    if system.nq != system.n:
        raise ValueError(f"{who} needs q in R^n; this system's configuration is not a vector space "
                         f"(nq = {system.nq}, n = {system.n})")


class ConstrainedSystem(ABC):
    """A mechanical system ``M qdd + C + N = tau + A^T lam`` with ``A(q) v = 0`` (eq. 3).

    Subclasses implement the model terms; the first :attr:`n_holonomic` rows of ``A`` are
    holonomic (``A_h = dH/dq``), the rest nonholonomic.

    Attributes
    ----------
    n : int
        Number of coordinates ``q``.
    k : int
        Number of constraint rows.
    n_holonomic : int
        Number of leading rows of ``A`` that come from ``H(q) = c``.
    """

    n: int
    k: int
    n_holonomic: int
    coordinate_names: tuple[str, ...]

    # -- interface -----------------------------------------------------------------
    @abstractmethod
    def mass_matrix(self, q) -> np.ndarray:
        """Mass matrix ``M(q)``, shape (n, n)."""

    @abstractmethod
    def coriolis(self, q, v) -> np.ndarray:
        """Coriolis/centrifugal vector ``C(q, v)`` (already multiplied by v), shape (n,)."""

    @abstractmethod
    def gravity(self, q) -> np.ndarray:
        """Gravity/potential force ``N(q) = dV/dq``, shape (n,)."""

    @abstractmethod
    def constraint_jacobian(self, q) -> np.ndarray:
        """Constraint matrix ``A(q)``, shape (k, n)."""

    @abstractmethod
    def constraint_bias(self, q, v) -> np.ndarray:
        """Constraint bias ``b = Adot v`` so that ``A qdd + b = 0``, shape (k,)."""

    def plant_model(self) -> PlantModel | None:
        """The compiled model the simulator's RK4 kernels can run (None: the simulator calls
        :meth:`dynamics_terms` per stage)."""
        return None

    # -- model / data (Pinocchio's ``model.createData()``) ---------------------------
    def create_data(self) -> Any:
        """A fresh data object for this system's caches and warm starts.

        The system (the model) is immutable; whatever an evaluation may cache — a
        kinematics pass, a closest-point warm start — lives in a data object. Every plant and
        controller creates its own, so two of them never share one; a data object serves one
        thread at a time. Without one, a system's methods use a per-thread default.

        Returns
        -------
        object or None
            None for a system that caches nothing (the default).
        """
        return None

    def with_data(self, data) -> ConstrainedSystem:
        """This system evaluating with ``data`` (from :meth:`create_data`).

        Parameters
        ----------
        data : object or None
            The data object; None returns the system itself.

        Returns
        -------
        ConstrainedSystem
            A view sharing the immutable model (the system itself when it caches nothing).
        """
        return self

    def constraint_residual(self, q) -> np.ndarray:
        """Holonomic residual ``H(q) - c``, shape (n_holonomic,).

        Raises
        ------
        TypeError
            If the system has no holonomic rows.
        """
        raise TypeError(f"{type(self).__name__} has no holonomic constraint rows")

    def potential_energy(self, q) -> float:
        """Potential energy ``V(q)`` (optional; used for energy monitoring)."""
        raise NotImplementedError(f"{type(self).__name__} does not define a potential energy")

    # -- configuration manifold (vector space by default) ----------------------------
    @property
    def nq(self) -> int:
        """Size of the configuration array q (``n`` unless q lives on a Lie group, e.g. 7 for
        a rigid body's position + unit quaternion)."""
        return self.n

    def configuration_rate(self, q, v) -> np.ndarray:
        """``qdot = G(q) v`` (default: ``v``)."""
        return v

    def normalize(self, q) -> np.ndarray:
        """Project a configuration array back onto the manifold (e.g. renormalize a
        quaternion); default: unchanged."""
        return q

    def retract(self, q, dv) -> np.ndarray:
        """``q (+) dv``: move by a velocity-space increment (default ``q + dv``)."""
        return q + dv

    def difference(self, q0, q1) -> np.ndarray:
        """``q1 (-) q0``: the velocity-space increment from ``q0`` to ``q1`` (default ``q1 - q0``;
        the inverse of :meth:`retract` to first order)."""
        return np.asarray(q1, dtype=float) - np.asarray(q0, dtype=float)

    # -- rheonomic constraints (Remark 2) ----------------------------------------------
    @property
    def is_rheonomic(self) -> bool:
        """True when the constraints depend on time: ``H(q, t) = 0``, ``A(q, t) v + a(q, t) = 0``
        (a moving surface). The system is then one fixed at a time, :attr:`time`; :meth:`at_time`
        gives it at another (the model stays immutable)."""
        return False

    @property
    def time(self) -> float:
        """The time ``t`` the constraints are evaluated at (0 for a scleronomic system)."""
        return 0.0

    def at_time(self, t: float) -> ConstrainedSystem:
        """This system with its constraints at time ``t`` (itself when they do not depend on time)."""
        return self

    def constraint_velocity_bias(self, q) -> np.ndarray:
        """``a(q, t)`` (k,) of ``A(q, t) v + a(q, t) = 0`` (``dH/dt`` for holonomic rows); zero for
        scleronomic constraints."""
        return np.zeros(self.k)

    # -- derived conveniences -------------------------------------------------------
    @property
    def m(self) -> int:
        """Dimension of the free-velocity space, ``n - k``."""
        return self.n - self.k

    @property
    def is_holonomic(self) -> bool:
        """True when every constraint row is holonomic."""
        return self.n_holonomic == self.k

    @property
    def constraint_kind(self) -> Literal["holonomic", "nonholonomic", "mixed", "none"]:
        """"holonomic", "nonholonomic", "mixed" or "none" (no constraints)."""
        if self.k == 0:
            return "none"
        if self.n_holonomic == self.k:
            return "holonomic"
        if self.n_holonomic == 0:
            return "nonholonomic"
        return "mixed"

    def classify_constraints(self, points=None, *, samples: int = 5, seed: int = 0, tol: float | None = None):
        """Frobenius test of ``ker A(q)`` (holonomic iff involutive), see
        :func:`conmech.geometry.frobenius.frobenius_test`.

        Parameters
        ----------
        points : array_like (p, n), optional
            Test configurations; by default ``samples`` standard-normal random points.

        Returns
        -------
        FrobeniusResult
        """
        from ..geometry.frobenius import frobenius_test

        require_vector_configuration(self, "classify_constraints (it samples q in R^n)")
        if points is None:
            points = np.random.default_rng(seed).normal(size=(samples, self.n))
        return frobenius_test(self.constraint_jacobian, points, self._constraint_jacobian_derivative(), tol=tol)

    def _constraint_jacobian_derivative(self):
        """Exact ``q -> dA/dq`` (k, n, n) where the model has one; None for finite differences."""
        return None

    def terms(self, q, v) -> SystemTerms:
        """All terms at ``(q, v)``; subclasses may fuse the evaluation."""
        return SystemTerms(
            self.mass_matrix(q), self.coriolis(q, v), self.gravity(q),
            self.constraint_jacobian(q), self.constraint_bias(q, v),
        )

    def dynamics_terms(self, q, v) -> DynamicsTerms:
        """``(M, C + N, A, b)`` at ``(q, v)`` — the simulator's per-stage call; backends may
        override it to skip work (e.g. the separate gravity evaluation)."""
        t = self.terms(q, v)
        return DynamicsTerms(t.M, t.C + t.N, t.A, t.b)

    def kinetic_energy(self, q, v) -> float:
        """``K = 1/2 v^T M(q) v``."""
        v = np.asarray(v, float)
        return 0.5 * float(v @ self.mass_matrix(q) @ v)

    def energy(self, q, v) -> float:
        """Total energy ``K + V``."""
        return self.kinetic_energy(q, v) + self.potential_energy(q)

    def check_state(self, q, v=None) -> tuple[np.ndarray, np.ndarray | None]:
        """Validate a single state's shapes and finiteness; return float arrays."""
        q = as_vector(q, "q", self.nq)
        if q.ndim != 1:
            raise ShapeError(f"q must have shape ({self.nq},), got {q.shape}")
        if v is not None:
            v = as_vector(v, "v", self.n)
            if v.ndim != 1:
                raise ShapeError(f"v must have shape ({self.n},), got {v.shape}")
        return q, v


def system_dynamics(system: ConstrainedSystem, q, v, tau, **kwargs):
    """Constrained forward dynamics of ``system`` at ``(q, v)`` under ``tau`` (eq. 4).

    Returns
    -------
    ConstrainedDynamics
    """
    from .constrained import constrained_dynamics

    q, v = system.check_state(q, v)
    t = system.terms(q, v)
    return constrained_dynamics(t.M, t.C + t.N, t.A, t.b, tau, **kwargs)


# -- q' = T q: the pullbacks, written once (the Python methods and the compiled model call them; a
#    force pulls back by linalg.qt_times(T^-1, ...)) --
@kernel(inline="always")
def metric_pullback(Ti, M, out):
    """``out = Ti^T M Ti`` (n, n): a metric (the mass matrix) in the coordinates ``q' = T q``
    (column j: ``Ti^T (M Ti[:, j])``, O(n^3))."""
    n = Ti.shape[0]
    t = np.empty(n)
    for j in range(n):
        matvec_into(M, Ti[:, j], t)
        qt_times(Ti, n, t, out[:, j])


@kernel(inline="always")
def rows_pullback(A, Ti, out):
    """``out = A Ti`` (k, n): constraint rows in the coordinates ``q' = T q``."""
    k, n = A.shape
    for r in range(k):
        qt_times(Ti, n, A[r], out[r])  # row r of A Ti = Ti^T (row r of A)


@kernel
def base_terms(q, v, p, M, C, N, A, b):
    """Placeholder: the base model's terms kernel (``specialize(base_terms=...)``)."""
    raise NotImplementedError("bind with specialize(base_terms=...)")


@kernel
def base_residual(q, p, H):
    """Placeholder: the base model's residual kernel (``specialize(base_residual=...)``)."""
    raise NotImplementedError("bind with specialize(base_residual=...)")


@kernel
def transformed_terms(q, v, p, M, C, N, A, b):
    """The terms of a :class:`LinearlyTransformedSystem` from its base's kernel;
    ``p = (n, T^-1 (n*n), base parameters)``."""
    n = v.shape[0]
    Ti = square_from(p, 1, n)
    qb, vb = np.empty(n), np.empty(n)
    q_times(Ti, n, q, qb)  # the base coordinates q = T^-1 q'
    q_times(Ti, n, v, vb)
    Mb, Cb, Nb, Ab = np.empty((n, n)), np.empty(n), np.empty(n), np.empty(A.shape)
    base_terms(qb, vb, p[1 + n * n:], Mb, Cb, Nb, Ab, b)
    metric_pullback(Ti, Mb, M)
    qt_times(Ti, n, Cb, C)  # forces pull back by T^-T
    qt_times(Ti, n, Nb, N)
    rows_pullback(Ab, Ti, A)
    return 0


@kernel
def transformed_residual(q, p, H):
    """The holonomic residual of a :class:`LinearlyTransformedSystem`, ``H(T^-1 q')``."""
    n = q.shape[0]
    Ti = square_from(p, 1, n)
    qb = np.empty(n)
    q_times(Ti, n, q, qb)
    base_residual(qb, p[1 + n * n:], H)


class LinearlyTransformedSystem(ConstrainedSystem):
    """The same system in coordinates ``q' = T q`` (T constant, invertible).

    ``M' = T^{-T} M T^{-1}``, ``C' = T^{-T} C``, ``N' = T^{-T} N``, ``A' = A T^{-1}``,
    ``b' = b``, ``tau' = T^{-T} tau``; the multipliers are unchanged. Used to show which
    controllers are coordinate invariant (Section III.A).

    Parameters
    ----------
    base : ConstrainedSystem
        The system in the original coordinates ``q``.
    T : array_like (n, n)
        Constant invertible matrix of ``q' = T q``.
    """

    def __init__(self, base: ConstrainedSystem, T):
        require_vector_configuration(base, "LinearlyTransformedSystem (q' = T q)")
        if base.is_rheonomic:
            raise ValueError("LinearlyTransformedSystem of a rheonomic system (moving constraints) is not supported")
        T = as_matrix(T, "T", base.n, base.n)
        if T.ndim != 2:
            raise ShapeError(f"T must have shape ({base.n}, {base.n}), got {T.shape}")
        s = np.linalg.svd(T, compute_uv=False)
        if s[-1] <= 1e-12 * s[0]:
            raise ValueError(f"T must be invertible; its singular values are {s}")
        self.base = base
        self.T = T
        self.Tinv = np.linalg.solve(T, np.eye(base.n))  # constant, formed once
        self.n, self.k, self.n_holonomic = base.n, base.k, base.n_holonomic
        self.coordinate_names = tuple(f"{c}'" for c in base.coordinate_names)

    def create_data(self):
        return self.base.create_data()

    def with_data(self, data):
        base = self.base.with_data(data)
        if base is self.base:
            return self
        view = copy.copy(self)
        view.base = base
        return view

    def to_base(self, qp):
        return self.Tinv @ np.asarray(qp, float)

    def from_base(self, q):
        return self.T @ np.asarray(q, float)

    def _metric(self, M):
        out = np.empty((self.n, self.n))
        metric_pullback(self.Tinv, np.ascontiguousarray(M, dtype=float), out)
        return out

    def _covector(self, x):
        out = np.empty(self.n)
        qt_times(self.Tinv, self.n, np.ascontiguousarray(x, dtype=float), out)
        return out

    def _rows(self, A):
        out = np.empty((self.k, self.n))
        rows_pullback(np.ascontiguousarray(A, dtype=float), self.Tinv, out)
        return out

    def mass_matrix(self, q):
        return self._metric(self.base.mass_matrix(self.to_base(q)))

    def coriolis(self, q, v):
        return self._covector(self.base.coriolis(self.to_base(q), self.to_base(v)))

    def gravity(self, q):
        return self._covector(self.base.gravity(self.to_base(q)))

    def constraint_jacobian(self, q):
        return self._rows(self.base.constraint_jacobian(self.to_base(q)))

    def constraint_bias(self, q, v):
        return self.base.constraint_bias(self.to_base(q), self.to_base(v))

    def constraint_residual(self, q):
        return self.base.constraint_residual(self.to_base(q))

    def potential_energy(self, q):
        return self.base.potential_energy(self.to_base(q))

    def terms(self, q, v):
        t = self.base.terms(self.to_base(q), self.to_base(v))
        return SystemTerms(self._metric(t.M), self._covector(t.C), self._covector(t.N), self._rows(t.A),
                           np.asarray(t.b, dtype=float))

    def plant_model(self) -> PlantModel | None:
        """The base's compiled model pulled back by ``q' = T q`` (:func:`transformed_terms`,
        :func:`transformed_residual`); None when the base has none or is not a vector space."""
        pm = self.base.plant_model()
        if pm is None or pm.rate is not None:
            return None
        if "_pm" not in self.__dict__:
            params = np.concatenate(([float(self.n)], self.Tinv.ravel(), pm.params))
            warm = {} if pm.warm_terms is None else {  # the base's warm starts live in its slice of the params
                "warm_terms": transformed_terms.specialize(base_terms=pm.warm_terms),
                "warm_residual": transformed_residual.specialize(base_residual=pm.warm_residual or pm.residual)}
            self.__dict__["_pm"] = PlantModel(transformed_terms.specialize(base_terms=pm.terms),
                                              transformed_residual.specialize(base_residual=pm.residual), params,
                                              **warm)
        return self.__dict__["_pm"]
