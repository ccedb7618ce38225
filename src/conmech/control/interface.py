"""What a controller receives and what it must provide (the loop's declared interface).

A controller is called at every control sample as ``tau = controller(t, q, v, measurement)``
with ``q`` (nq,), ``v`` (n,) and a :class:`Measurement`; it returns ``tau`` (n,). Optional
methods the simulator uses: ``reset()`` (before a run), ``signals()`` (a dict of arrays logged
after each sample; :meth:`conmech.SimulationResult.metrics` reads the ones a ``signal_roles`` attribute
declares, see :data:`SIGNAL_ROLES`) and ``describe()`` (JSON-ready settings).
"""

from __future__ import annotations

from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from ..errors import ShapeError

__all__ = ["Measurement", "Controller", "LoopControl", "SIGNAL_ROLES", "actuated_indices", "own_views", "sample_params",
           "check_chart_on_manifold",
           "require_scleronomic"]


class Measurement(NamedTuple):
    """What the controller sees at a control sample (immutable).

    Attributes
    ----------
    t : float
        Sample time.
    force : ndarray (n,)
        Measured generalized constraint force.
    lam_plant : ndarray (k,) or None
        The plant's true multipliers, given only by an ideal sensor created with
        ``ForceSensor(expose_plant_lambda=True)``; ``None`` otherwise.
    """

    t: float
    force: np.ndarray
    lam_plant: np.ndarray | None = None



@runtime_checkable
class Controller(Protocol):
    """The controller interface of :func:`conmech.simulate` (structural typing)."""

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray, measurement: Measurement) -> np.ndarray: ...


class LoopControl(Protocol):
    """A controller's sample inside the compiled closed loop (:mod:`conmech.simulation.closed_loop`),
    returned by ``controller.loop_control(N, expose_plant_lambda=...)`` (None where its sample is not
    compiled). It runs the same kernels as the controller's own ``__call__``, on the controller's
    state.

    Attributes
    ----------
    kernel : conmech.compile.Kernel
        ``status = kernel(i, r, t, dt, q, v, y, cargs, tau)``: ``tau`` (n,) written from the state,
        the measured force ``y`` (n,) and the rectangle width ``dt`` of the force integral at sample
        ``i`` (row ``r`` of the chunk's inputs), the signals written in row ``i``; 0, or a status
        after which the simulator calls the controller itself for that sample.
    signals : dict of str -> ndarray (N, ...)
        The arrays the kernel logs into, one row per sample, with the names and shapes of
        ``controller.signals()`` (the simulator logs its per-sample path into the same arrays).
    """

    kernel: Any
    signals: dict[str, np.ndarray]

    def prepare(self, i0: int, times: np.ndarray, q: np.ndarray, v: np.ndarray) -> tuple[tuple, float]:
        """``(cargs, dt0)`` for the samples at ``times`` from sample ``i0`` on, from the state at the
        first: what the kernel reads (time-only inputs such as the reference evaluated at every
        sample time) and the force integral's first rectangle width."""
        ...

    def finish(self, done: int, t_last: float) -> None:
        """Take back the controller's state after ``done`` samples of the chunk, the last at
        ``t_last``."""
        ...


#: The roles a controller may declare for its signals (``signal_roles = {role: signal name}``);
#: :meth:`conmech.SimulationResult.metrics` reads these and nothing else.
SIGNAL_ROLES: dict[str, str] = {
    "position_error": "position error in chart coordinates (m, rad or the chart's units): final, RMS, max",
    "velocity_error": "quasi-velocity error of a velocity controller: final, RMS, max",
    "force_reference": "desired multipliers lam_d [N]: the force error |lam - lam_d|",
    "internal_force_error": "the controller's own internal-force error, measured minus desired [N]: final, RMS, max",
}


def actuated_indices(actuated, n: int, name: str = "actuated") -> np.ndarray:
    """A set of coordinates as sorted indices, from a boolean mask (n,) or a list of indices
    (default: all); ``name`` is the argument the errors name."""
    if actuated is None:
        return np.arange(n)
    a = np.asarray(actuated)
    if a.dtype == bool:
        if a.shape != (n,):
            raise ShapeError(f"{name} as a boolean mask must have shape ({n},), got {a.shape}")
        return np.flatnonzero(a)
    if a.ndim != 1 or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} must be a boolean mask of shape ({n},) or a list of coordinate indices, got "
                         f"{actuated!r}")
    if a.size and (a.min() < 0 or a.max() >= n or np.unique(a).size != a.size):
        raise ValueError(f"{name} must list distinct coordinates in [0, {n}), got {a.tolist()}")
    return np.sort(a.astype(np.int64))


def own_views(model, chart=None) -> tuple[Any, Any]:
    """A controller's own views of its model and chart, on fresh data objects
    (``model.with_data(model.create_data())``; the chart's data shares the model view's
    kinematics where it reads them). Controllers call it in ``reset()``: a run never shares a
    cache, warm start or IK seed with a plant, another controller or an earlier run.

    Parameters
    ----------
    model : ConstrainedSystem
    chart : Chart, optional

    Returns
    -------
    (ConstrainedSystem, Chart or None)
    """
    m = model.with_data(model.create_data())
    if chart is None:
        return m, None
    return m, chart.with_data(chart.create_data(m))


def sample_params(fast) -> tuple[np.ndarray | None, np.ndarray | None]:
    """A controller's own copies of its compiled sample's model and chart parameters (``fast[1]``,
    ``fast[2]``, from :func:`conmech.control.laws.sample_kernel`), made in ``reset()``: the warm-form
    kernels keep their solves' solutions there (the model's contact rows, a contact chart's
    coordinates), so each run starts from the seeds and no two controllers share a warm start.
    ``(None, None)`` without a compiled sample."""
    if fast is None:
        return None, None
    return np.array(fast[1], dtype=float), np.array(fast[2], dtype=float)


def require_scleronomic(model, chart, name: str) -> None:
    """Raise ``ValueError`` for a controller that does not handle moving constraints (Remark 2)
    given a rheonomic model or chart: it would evaluate them at a fixed time, silently."""
    if getattr(model, "is_rheonomic", False) or getattr(chart, "is_rheonomic", False):
        raise ValueError(f"{name} does not handle rheonomic (moving) constraints; use "
                         f"HybridPositionForceController, whose feed-forward has the time terms")


def check_chart_on_manifold(model, chart, reference, *, times=(0.0, 0.25, 0.5, 1.0, 2.0), tol: float = 1e-8) -> int:
    """Check, where the reference will take the controller, that the chart parametrizes the
    constraint manifold: ``H(psi(phi)) = 0`` and ``A(psi(phi)) J(phi) = 0`` (the columns of
    ``J`` span ``ker A``, the free-velocity subspace of eq. 17).

    A chart whose ``psi`` leaves the manifold would otherwise run: the controller commands
    motions the constraints do not allow, and the force error shows it only as a bias. For
    moving constraints the check is at each time, ``H(psi(phi, t), t) = 0``.

    Parameters
    ----------
    model : ConstrainedSystem
    chart : Chart
    reference : Reference
        Sampled at ``times`` [s] (``reference(t).pos``, shape (m,)); points outside the chart's
        domain are skipped (the controller reports those when it gets there).
    tol : float
        Bounds ``max |H| <= tol max(1, max |q|)`` and ``max |A J| <= tol max(1, max|A| max|J|)``.

    Returns
    -------
    int
        The number of points checked.

    Raises
    ------
    ChartError
        Naming the time, ``phi`` and the residual.
    """
    from ..errors import ChartDomainError, ChartError

    model0, chart0 = own_views(model, chart)  # no warm start or seed is left behind
    nh, checked = model0.n_holonomic, 0
    for t in times:
        model, chart = model0.at_time(t), chart0.at_time(t)  # a moving manifold: at the reference's time
        phi = np.asarray(reference(t).pos, dtype=float)
        try:
            q = np.asarray(chart.psi(phi), dtype=float)
            J = np.asarray(chart.jacobian(phi), dtype=float)
        except ChartDomainError:
            continue
        where = f"at phi = {np.array2string(phi, precision=4)} (the reference at t = {t:g} s)"
        if nh:
            H = np.abs(np.asarray(model.constraint_residual(q), dtype=float))
            if H.max() > tol * max(1.0, float(np.abs(q).max())):
                raise ChartError(f"the chart leaves the constraint manifold {where}: max |H(psi(phi))| = "
                                 f"{H.max():.3e} (row {int(H.argmax())}); psi must satisfy the holonomic "
                                 f"constraints H(q) = 0")
        A = np.asarray(model.constraint_jacobian(q), dtype=float)
        if A.size and J.size:
            AJ = np.abs(A @ J)
            scale = max(1.0, float(np.abs(A).max()) * float(np.abs(J).max()))
            if AJ.max() > tol * scale:
                i, j = np.unravel_index(int(AJ.argmax()), AJ.shape)
                raise ChartError(f"the chart's Jacobian leaves the free-velocity subspace {where}: "
                                 f"max |A(psi(phi)) J(phi)| = {AJ.max():.3e} (row {i}, column {j}); "
                                 f"J = dpsi/dphi must satisfy A J = 0")
        checked += 1
    return checked
