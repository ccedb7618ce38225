"""Reference trajectories: position/velocity/acceleration as functions of time.

Every reference is a callable ``ref(t) -> ReferenceSample`` with ``pos``, ``vel`` and
``acc`` arrays of the reference's dimension.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.interpolate import CubicSpline

from ..compile import kernel
from ..errors import ShapeError

__all__ = [
    "ReferenceSample",
    "Reference",
    "ConstantReference",
    "FunctionReference",
    "MinimumJerkReference",
    "SplineReference",
    "HarmonicReference",
    "HarmonicSignal",
    "harmonic_into",
    "as_reference",
    "joint_reference",
]


class ReferenceSample(NamedTuple):
    """Reference value and its first two time derivatives at one time (each (d,))."""

    pos: np.ndarray
    vel: np.ndarray
    acc: np.ndarray


class Reference:
    """Base class; subclasses implement ``__call__(t) -> ReferenceSample``."""

    dim: int

    def __call__(self, t: float) -> ReferenceSample:  # pragma: no cover - abstract
        raise NotImplementedError

    def samples(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference at several times: ``(pos, vel, acc)``, each (L, m), equal to the calls at
        each time (what the compiled closed loop reads for a chunk of samples).

        Parameters
        ----------
        times : array_like (L,)
        """
        times = np.asarray(times, float)
        out = tuple(np.empty((times.shape[0], self.dim)) for _ in range(3))
        for r, t in enumerate(times):
            smp = self(float(t))
            out[0][r], out[1][r], out[2][r] = smp.pos, smp.vel, smp.acc
        return out


class ConstantReference(Reference):
    """A constant set-point (zero velocity and acceleration).

    Parameters
    ----------
    value : array_like (m,) or float
        The set-point.
    """

    def __init__(self, value):
        self.value = np.atleast_1d(np.asarray(value, float))
        self.dim = self.value.shape[0]
        self._zero = np.zeros(self.dim)

    def __call__(self, t):
        return ReferenceSample(self.value, self._zero, self._zero)

    def samples(self, times):
        L = np.shape(times)[0]
        return np.tile(self.value, (L, 1)), np.zeros((L, self.dim)), np.zeros((L, self.dim))


class FunctionReference(Reference):
    """A reference from callables ``pos(t)``, ``vel(t)``, ``acc(t)``.

    The derivatives must be supplied analytically (``check_derivatives`` compares them
    with central differences at a few times and raises if they disagree).

    Parameters
    ----------
    pos, vel, acc : callable
        ``t -> (m,)`` position, velocity and acceleration.
    check_derivatives : bool
        Compare ``vel`` and ``acc`` with central differences of ``pos`` and ``vel``.
    check_times : sequence of float
        The times [s] of that check.
    """

    def __init__(self, pos: Callable, vel: Callable, acc: Callable, *, check_derivatives: bool = True,
                 check_times=(0.0, 0.37, 1.3)):
        self.pos, self.vel, self.acc = pos, vel, acc
        self.dim = np.atleast_1d(pos(0.0)).shape[0]
        if check_derivatives:
            h = 1e-5
            for t in check_times:
                for f, df, name in ((pos, vel, "vel"), (vel, acc, "acc")):
                    fd = (np.atleast_1d(f(t + h)) - np.atleast_1d(f(t - h))) / (2 * h)
                    d = np.atleast_1d(df(t))
                    if not np.allclose(fd, d, rtol=1e-5, atol=1e-6 * (1 + np.max(np.abs(d)))):
                        raise ValueError(f"reference {name}(t) disagrees with the finite difference of its "
                                         f"integral at t={t}: {d} vs {fd}")

    def __call__(self, t):
        return ReferenceSample(self._vec(self.pos(t)), self._vec(self.vel(t)), self._vec(self.acc(t)))

    def _vec(self, x):
        if type(x) is np.ndarray and x.dtype == np.float64 and x.shape == (self.dim,):
            return x  # already the right array (the common case: skip the conversion)
        return np.asarray(x, float).reshape(self.dim)


def _waypoints(times, points):
    t = np.asarray(times, float)
    p = np.asarray(points, float)
    if p.ndim == 1:
        p = p[:, None]
    if t.ndim != 1 or t.shape[0] != p.shape[0] or t.shape[0] < 2:
        raise ShapeError(f"need matching times (N,) and waypoints (N, d) with N >= 2; got {t.shape} and {p.shape}")
    if np.any(np.diff(t) <= 0):
        raise ValueError(f"times must be strictly increasing, got {t}")
    return t, p


class MinimumJerkReference(Reference):
    """Rest-to-rest minimum-jerk segments between waypoints (quintic, zero vel/acc at knots).

    ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` on each segment; constant before the first
    and after the last waypoint.

    Parameters
    ----------
    times : array_like (p,)
        Increasing knot times [s].
    waypoints : array_like (p, m)
        The positions at the knots.
    """

    def __init__(self, times, waypoints):
        self.t, self.p = _waypoints(times, waypoints)
        self.dim = self.p.shape[1]

    def __call__(self, t):
        i = int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 2))
        t0, t1 = self.t[i], self.t[i + 1]
        T = t1 - t0
        s = np.clip((t - t0) / T, 0.0, 1.0)
        inside = 0.0 < (t - t0) / T < 1.0
        d = self.p[i + 1] - self.p[i]
        pos = self.p[i] + d * (10 * s**3 - 15 * s**4 + 6 * s**5)
        vel = d * (30 * s**2 - 60 * s**3 + 30 * s**4) / T if inside else np.zeros(self.dim)
        acc = d * (60 * s - 180 * s**2 + 120 * s**3) / T**2 if inside else np.zeros(self.dim)
        return ReferenceSample(pos, vel, acc)


class SplineReference(Reference):
    """A C^2 cubic spline through waypoints (``scipy.interpolate.CubicSpline``).

    Parameters
    ----------
    times : array_like (p,)
        Increasing knot times [s].
    waypoints : array_like (p, m)
        The positions at the knots.
    bc_type : str
        "clamped" (zero end velocities, default), "natural", "not-a-knot" or "periodic".
    """

    def __init__(self, times, waypoints, bc_type: str = "clamped"):
        t, p = _waypoints(times, waypoints)
        self.dim = p.shape[1]
        self._s = CubicSpline(t, p, bc_type=bc_type, axis=0)
        self._d1 = self._s.derivative(1)
        self._d2 = self._s.derivative(2)

    def __call__(self, t):
        return ReferenceSample(self._s(t), self._d1(t), self._d2(t))


class HarmonicReference(Reference):
    """A ramp plus sinusoids, with exact derivatives:
    ``r(t) = offset + rate t + amplitude sin(omega t + phase)`` (component-wise).

    It covers set-points, constant-rate motion (a revolution of a loop, a circle of latitude),
    circles and ellipses (two components a quarter period apart) and Lissajous figures such as a
    figure-eight (frequencies omega and 2 omega), which is what scenario files describe with
    ``kind = "harmonic"``.

    Parameters
    ----------
    offset : array_like (m,)
        Value at ``t = 0`` without the sinusoid.
    amplitude, rate, phase : float or array_like (m,)
        Sinusoid amplitude, ramp rate [per s] and phase [rad] per component (broadcast).
    omega : float or array_like (m,)
        Angular frequency [rad/s] of the sinusoids (per component, broadcast).
    """

    def __init__(self, offset, amplitude=0.0, omega=0.0, phase=0.0, rate=0.0):
        self.offset = np.atleast_1d(np.asarray(offset, float))
        self.dim = self.offset.shape[0]
        shape = (self.dim,)
        try:
            self.amplitude, self.phase, self.rate, self.omega = (
                np.broadcast_to(np.asarray(x, float), shape).copy() for x in (amplitude, phase, rate, omega))
        except ValueError:
            raise ShapeError(f"amplitude, phase, rate and omega must be scalars or have shape {shape} (the "
                             f"offset's); got {np.shape(amplitude)}, {np.shape(phase)}, {np.shape(rate)}, "
                             f"{np.shape(omega)}") from None
        for name, x in (("offset", self.offset), ("amplitude", self.amplitude), ("phase", self.phase),
                        ("rate", self.rate), ("omega", self.omega)):
            if not np.all(np.isfinite(x)):
                raise ValueError(f"HarmonicReference {name} must be finite, got {x}")

    def __call__(self, t):
        P, V, A = self.samples(np.array([float(t)]))
        return ReferenceSample(P[0], V[0], A[0])

    def samples(self, times):
        times = np.ascontiguousarray(times, dtype=float)
        L = times.shape[0]
        P, V, A = np.empty((L, self.dim)), np.empty((L, self.dim)), np.empty((L, self.dim))
        harmonic_into(self.offset, self.amplitude, self.omega, self.phase, self.rate, times, P, V, A)
        return P, V, A

    def integral(self, t) -> np.ndarray:
        """``int_0^t r(s) ds`` in closed form, at the times ``t`` (N,): shape (N, m)."""
        t = np.asarray(t, float)[:, None]
        w = self.omega
        safe = np.where(w == 0.0, 1.0, w)
        wave = np.where(w == 0.0, self.amplitude * np.sin(self.phase) * t,
                        self.amplitude * (np.cos(self.phase) - np.cos(w * t + self.phase)) / safe)
        return self.offset * t + self.rate * t**2 / 2 + wave


@kernel
def harmonic_into(offset, amplitude, omega, phase, rate, times, P, V, A):
    """``r(t) = offset + rate t + amplitude sin(omega t + phase)`` and its first two derivatives,
    component-wise, at the times (L,) into ``P, V, A`` (L, m)."""
    for r in range(times.shape[0]):
        t = times[r]
        for j in range(offset.shape[0]):
            w = omega[j]
            arg = w * t + phase[j]
            s = math.sin(arg)
            c = math.cos(arg)
            P[r, j] = offset[j] + rate[j] * t + amplitude[j] * s
            V[r, j] = rate[j] + amplitude[j] * w * c
            A[r, j] = -amplitude[j] * w * w * s


class HarmonicSignal:
    """A signal ``x(t) = offset + amplitude sin(omega t + phase)`` (component-wise) as a callable
    ``t -> (m,)``, e.g. a force reference ``lam_d(t)``; :meth:`samples` gives it at several times.

    Parameters
    ----------
    offset : array_like (m,)
    amplitude, phase : float or array_like (m,)
    omega : float
        Angular frequency [rad/s].
    """

    def __init__(self, offset, amplitude=0.0, omega=0.0, phase=0.0):
        self._ref = HarmonicReference(offset, amplitude, omega, phase)
        self.dim = self._ref.dim

    def __call__(self, t):
        return self._ref(t).pos

    def samples(self, times) -> np.ndarray:
        """The signal at the times (L,): (L, m)."""
        return self._ref.samples(times)[0]


def joint_reference(chart, sample: ReferenceSample) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The joint-space image of a chart-space reference sample: ``q_d = psi(phi_d)``,
    ``v_d = J phidot_d`` and ``a_d = J phidd_d + Jdot phidot_d`` (what the joint-space and
    operational-space baselines track).

    Parameters
    ----------
    chart : Chart
    sample : ReferenceSample
        ``phi_d``, ``phidot_d``, ``phidd_d`` (m,).

    Returns
    -------
    (q_d (n,), v_d (n,), a_d (n,))
    """
    qd = chart.psi(sample.pos)
    J = chart.jacobian(sample.pos)
    return qd, J @ sample.vel, J @ sample.acc + chart.jdot_phidot(sample.pos, sample.vel)


def as_reference(x, dim: int, name: str) -> Reference:
    """A :class:`Reference` from a Reference, a callable returning a ReferenceSample, or a constant."""
    if isinstance(x, Reference):
        ref = x
    elif callable(x):
        class _Wrapped(Reference):
            def __call__(self, t, _f=x):
                return _f(t)

        ref = _Wrapped()
        ref.dim = dim
    else:
        ref = ConstantReference(x)
    if ref.dim != dim:
        raise ShapeError(f"{name} has dimension {ref.dim}; expected {dim}")
    return ref
