"""Measurement model for the constraint force (eq. 20: lambda is measured).

The sensed quantity is the generalized constraint force ``f = A^T lam`` of the plant
(what a wrist force/torque sensor gives after mapping through the arm Jacobian), corrupted
by additive white noise, a constant bias, a first-order low-pass filter and a pure delay
of whole control periods, in that order. The controller turns it into multipliers with
its own model, ``lam = (A A^T)^{-1} A f``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from ..control.interface import Measurement

__all__ = ["ForceSensor", "Measurement"]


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
    def __init__(self, cfg: ForceSensor, n: int, period: float):
        self.cfg = cfg
        self.rng = np.random.default_rng(cfg.seed)
        self.noise = np.broadcast_to(np.asarray(cfg.noise_std, float), (n,))
        self.bias = np.broadcast_to(np.asarray(cfg.bias, float), (n,))
        self.alpha = None if cfg.cutoff_hz is None else 1.0 - np.exp(-2 * np.pi * cfg.cutoff_hz * period)
        self.state = None
        self.buffer: deque = deque(maxlen=cfg.delay_steps + 1)
        self.noisy = bool(np.any(self.noise))
        self.biased = bool(np.any(self.bias))

    def __call__(self, t: float, f: np.ndarray, lam: np.ndarray) -> Measurement:
        y = f + self.bias if self.biased else f
        if self.noisy:
            y = y + self.noise * self.rng.standard_normal(f.shape[0])
        if self.alpha is not None:
            self.state = y if self.state is None else self.state + self.alpha * (y - self.state)
            y = self.state
        if self.cfg.delay_steps:
            self.buffer.append(y)
            y = self.buffer[0]
        return Measurement(t, y, lam.copy() if self.cfg.expose_plant_lambda else None)
