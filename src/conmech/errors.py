"""Exception and warning classes of conmech.

Every error raised at the public boundary subclasses a builtin (``ValueError`` or
``RuntimeError``), so ``except ValueError`` keeps working for callers who do not know
conmech's classes; the message names the argument, the offending value and a remedy.
"""

from __future__ import annotations

__all__ = [
    "ConmechError",
    "ShapeError",
    "NonFiniteError",
    "NotSPDError",
    "RankDeficientError",
    "ChartDomainError",
    "StabilizationError",
    "SimulationError",
    "SimulationTimeout",
    "RankDeficiencyWarning",
    "ActuatorSingularityError",
    "ActuatorSingularityWarning",
    "TimingWarning",
    "FrictionConeError",
    "FrictionConeWarning",
    "InitialStateError",
    "ConstraintError",
]


class ConmechError(Exception):
    """Base class of all conmech errors."""


class ShapeError(ConmechError, ValueError):
    """An array argument has the wrong shape (the message says expected vs got)."""


class NonFiniteError(ConmechError, ValueError):
    """An array argument holds NaN or inf.

    Parameters
    ----------
    message : str
        The one-line description (argument, value, remedy); the keywords set the attributes.

    Attributes
    ----------
    name : str
        The argument's name.
    index : tuple of int
        Index of the first non-finite entry.
    """

    def __init__(self, message: str, *, name: str = "", index: tuple[int, ...] = ()):
        super().__init__(message)
        self.name = name
        self.index = index


class NotSPDError(ConmechError, ValueError):
    """A matrix that must be symmetric positive definite is not.

    Parameters
    ----------
    message : str
        The one-line description (argument, value, remedy); the keywords set the attributes.

    Attributes
    ----------
    name : str
        The argument's name, e.g. ``"M"``.
    min_eigenvalue : float
        The smallest eigenvalue of its symmetric part.
    asymmetry : float
        ``max |M - M^T|`` relative to ``max |M|``.
    """

    def __init__(self, message: str, *, name: str, min_eigenvalue: float, asymmetry: float):
        super().__init__(message)
        self.name = name
        self.min_eigenvalue = min_eigenvalue
        self.asymmetry = asymmetry


class RankDeficientError(ConmechError, ValueError):
    """The constraint rows are linearly dependent.

    Parameters
    ----------
    message : str
        The one-line description (argument, value, remedy); the keywords set the attributes.

    Attributes
    ----------
    rank : int
        Numerical rank of ``A``.
    k : int
        Number of rows of ``A``.
    dependent_rows : tuple of int
        Rows that the column-pivoted QR of ``L^{-1} A^T`` found to depend on the others.
    """

    def __init__(self, message: str, *, rank: int, k: int, dependent_rows: tuple[int, ...]):
        super().__init__(message)
        self.rank = rank
        self.k = k
        self.dependent_rows = dependent_rows


class ChartDomainError(ConmechError, ValueError):
    """A chart was evaluated outside its declared domain."""


class ChartError(ConmechError, ValueError):
    """A chart does not parametrize the constraint manifold: ``H(psi(phi)) != 0`` or
    ``A(psi(phi)) J(phi) != 0`` at a sampled point (the message gives it and the residual)."""


class InitialStateError(ConmechError, ValueError):
    """The initial state of a simulation is off the constraints (``H(q0) != c`` or
    ``A(q0) v0 != 0``); the message gives the residuals and the remedy."""


class ConstraintError(ConmechError, ValueError):
    """A given state or acceleration violates the constraints (e.g. an acceleration passed to
    :func:`conmech.inverse_dynamics` with ``A a + b != 0``); the message gives the residual."""


class StabilizationError(ConmechError, ValueError):
    """Constraint-stabilization settings that cannot work (e.g. Baumgarte gains that the
    integrator step makes unstable)."""


class SimulationError(ConmechError, RuntimeError):
    """A simulation produced a non-finite state or could not continue.

    Parameters
    ----------
    message : str
        The one-line description (argument, value, remedy); the keywords set the attributes.

    Attributes
    ----------
    time : float
        Simulated time at which it happened.
    coordinate : str
        The offending signal and index, e.g. ``"v[1]"``.
    """

    def __init__(self, message: str, *, time: float, coordinate: str):
        super().__init__(message)
        self.time = time
        self.coordinate = coordinate


class SimulationTimeout(ConmechError, RuntimeError):
    """A simulation ran past the wall-clock limit it was given
    (:func:`conmech.simulation.wall_time_limit`; ``conmech sweep --timeout``).

    Parameters
    ----------
    message : str
        The one-line description (the limit, the simulated time, the remedy); the keywords set
        the attributes.

    Attributes
    ----------
    time : float
        Simulated time at which the limit was passed [s].
    limit : float
        The limit [s of wall-clock time].
    """

    def __init__(self, message: str, *, time: float, limit: float):
        super().__init__(message)
        self.time = time
        self.limit = limit


class RankDeficiencyWarning(UserWarning):
    """Dependent constraint rows were handled by the minimum-norm multipliers."""


class ActuatorSingularityError(ConmechError, ValueError):
    """The actuated columns of ``P_w`` no longer span ``T*Q`` (image P_a != T*Q): the
    desired generalized force cannot be produced by the actuators."""


class ActuatorSingularityWarning(UserWarning):
    """The actuation is close to singular (small ``sigma_m(P_a) / sigma_1(P_a)``)."""


class FrictionConeError(ConmechError, ValueError):
    """A commanded contact force leaves its Coulomb friction cone and no squeeze within the allowed
    range brings it back: the desired internal force is infeasible for the grasp."""


class FrictionConeWarning(UserWarning):
    """A commanded contact force is outside (or within the margin of) its friction cone."""


class TimingWarning(UserWarning):
    """A simulated duration is not a whole number of control periods (the warning says how it was
    rounded)."""
