"""Measurement model for the constraint force (eq. 20: lambda is measured).

The sensed quantity is the generalized constraint force ``f = A^T lam`` of the plant
(what a wrist force/torque sensor gives after mapping through the arm Jacobian), corrupted
by additive white noise, a constant bias, a first-order low-pass filter and a pure delay
of whole control periods, in that order. The controller turns it into multipliers with
its own model, ``lam = (A A^T)^{-1} A f``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..compile import kernel
from ..control.interface import Measurement
from ..errors import ShapeError

__all__ = ["ForceSensor", "Measurement", "sense_into"]


@kernel
def sense_into(f, noise, bias, alpha, state, ring, count, y):
    """One sample of the sensor model: ``y = delay(lowpass(f + bias + noise))``.

    Parameters
    ----------
    f, noise, bias : (n,)
        The plant's constraint force ``A^T lam``, this sample's noise draw (already scaled by the
        standard deviations) and the constant bias.
    alpha : float
        The low-pass filter's gain ``1 - exp(-2 pi f_c T)`` (the first-order filter discretized
        exactly at the period ``T``), or a negative number for no filter.
    state : (n,)
        The filter's state (read from the second sample on; ``count[0] == 0`` marks the first).
    ring : (d + 1, n)
        The last ``d + 1`` filtered values (a pure delay of ``d`` periods; the first value is
        repeated until ``d`` samples have passed).
    count : (1,) int64
        Samples sensed so far; incremented.
    y : (n,)
        The measurement (written).
    """
    n = f.shape[0]
    first = count[0] == 0
    for j in range(n):
        y[j] = f[j] + bias[j] + noise[j]
    if alpha >= 0.0:
        for j in range(n):
            state[j] = y[j] if first else state[j] + alpha * (y[j] - state[j])
            y[j] = state[j]
    d1 = ring.shape[0]
    c = count[0]
    for j in range(n):
        ring[c % d1, j] = y[j]
    c += 1
    count[0] = c
    oldest = (c - min(c, d1)) % d1
    for j in range(n):
        y[j] = ring[oldest, j]


@dataclass(frozen=True)
class ForceSensor:
    """Sensor settings.

    Parameters
    ----------
    noise_std : float or array_like (n,)
        Standard deviation of additive Gaussian noise per component [N or N·m].
    bias : float or array_like (n,)
        Constant additive bias.
    cutoff_hz : float, optional
        Cut-off of a first-order low-pass filter (discretized exactly at the control
        period); ``None`` for no filter.
    delay_steps : int
        Pure delay in control periods.
    seed : int
        Seed of the noise generator (runs are bitwise reproducible).
    expose_plant_lambda : bool
        Also hand the plant's internal multipliers to the controller (an "ideal" sensor
        for analysis; off by default).
    """

    noise_std: float | np.ndarray = 0.0
    bias: float | np.ndarray = 0.0
    cutoff_hz: float | None = None
    delay_steps: int = 0
    seed: int = 0
    expose_plant_lambda: bool = False

    def __post_init__(self):
        if np.any(np.asarray(self.noise_std) < 0):
            raise ValueError(f"noise_std must be >= 0, got {self.noise_std}")
        if self.cutoff_hz is not None and not self.cutoff_hz > 0:
            raise ValueError(f"cutoff_hz must be positive or None, got {self.cutoff_hz}")
        if int(self.delay_steps) != self.delay_steps or self.delay_steps < 0:
            raise ValueError(f"delay_steps must be a non-negative integer, got {self.delay_steps}")

    def describe(self) -> dict:
        """The settings as JSON-ready values (stored in a result's ``info['sensor']``)."""
        return {"noise_std": np.asarray(self.noise_std).tolist(), "bias": np.asarray(self.bias).tolist(),
                "cutoff_hz": self.cutoff_hz, "delay_steps": self.delay_steps, "seed": self.seed}

    def start(self, n: int, period: float) -> _SensorRun:
        """A fresh sensor state for one run."""
        return _SensorRun(self, n, period)


class _SensorRun:
    """One run's sensor state: the noise generator (its draws queued, so that the compiled loop
    can take them ahead, :meth:`noise_rows`), the filter's state and the delay line."""

    def __init__(self, cfg: ForceSensor, n: int, period: float):
        self.cfg = cfg
        self.n = n
        self.rng = np.random.default_rng(cfg.seed)
        self.noise = np.broadcast_to(np.asarray(cfg.noise_std, float), (n,))
        self.bias = np.ascontiguousarray(np.broadcast_to(np.asarray(cfg.bias, float), (n,)))
        self.alpha = -1.0 if cfg.cutoff_hz is None else float(1.0 - np.exp(-2 * np.pi * cfg.cutoff_hz * period))
        self.noisy = bool(np.any(self.noise))
        self.state = np.zeros(n)
        self.ring = np.zeros((cfg.delay_steps + 1, n))
        self.count = np.zeros(1, dtype=np.int64)
        self._queued = np.zeros((0, n))  # noise drawn ahead and not used yet
        self._zero = np.zeros(n)

    @property
    def expose_plant_lambda(self) -> bool:
        """Whether measurements carry the plant's own multipliers."""
        return bool(self.cfg.expose_plant_lambda)

    def noise_rows(self, rows: int) -> np.ndarray:
        """The noise of the next ``rows`` samples (rows, n), without using it up: the generator's
        stream in the order the per-sample path draws it (:meth:`used` marks rows as used)."""
        if not self.noisy:
            return np.zeros((rows, self.n))
        short = rows - self._queued.shape[0]
        if short > 0:
            more = self.noise * self.rng.standard_normal((short, self.n))
            self._queued = np.concatenate([self._queued, more]) if self._queued.size else more
        return self._queued[:rows]

    def used(self, rows: int) -> None:
        """Mark the first ``rows`` rows of :meth:`noise_rows` as used by sensed samples."""
        if self.noisy:
            self._queued = self._queued[rows:]

    def __call__(self, t: float, f: np.ndarray, lam: np.ndarray) -> Measurement:
        f = np.ascontiguousarray(f, dtype=float)
        if f.shape != (self.n,):
            raise ShapeError(f"the plant reported a constraint force of shape {f.shape} at t = {t:.6g} s; the "
                             f"sensor measures the generalized force A^T lam, shape ({self.n},)")
        noise = self.noise_rows(1)[0] if self.noisy else self._zero
        y = np.empty(self.n)
        sense_into(f, np.ascontiguousarray(noise), self.bias, self.alpha,
                   self.state, self.ring, self.count, y)
        self.used(1)
        return Measurement(t, y, lam.copy() if self.cfg.expose_plant_lambda else None)
