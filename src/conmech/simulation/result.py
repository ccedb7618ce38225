"""Simulation results: a frozen dataclass of arrays, with CSV/NPZ export and metrics."""

from __future__ import annotations

import csv
import json
import re
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["SimulationResult", "jsonable"]

_ARRAYS = ("t", "q", "v", "tau", "lam", "force_measured", "constraint_violation", "velocity_violation")


def jsonable(x: Any) -> Any:
    """``x`` with numpy arrays and scalars as lists and Python numbers (for JSON).

    Parameters
    ----------
    x : object
        Nested dicts, lists and tuples of numbers, arrays and other values (left as they are).
    """
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return jsonable(x.tolist())
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    return x


@dataclass(frozen=True)
class SimulationResult:
    """Logged signals at every control sample ``t_k`` (after the control update).

    Attributes
    ----------
    t : ndarray (N,)
        Sample times.
    q, v : ndarray (N, n)
        Plant state.
    tau : ndarray (N, n)
        Applied torque, held over ``[t_k, t_k + T)``.
    lam : ndarray (N, k)
        Plant multipliers at ``(t_k, q_k, v_k, tau_k)``.
    force_measured : ndarray (N, n)
        The sensor output the controller used at ``t_k``.
    constraint_violation : ndarray (N,)
        ``max |H(q_k) - c|`` (zeros for a system without holonomic rows).
    velocity_violation : ndarray (N,)
        ``max |A(q_k) v_k|``.
    energy : ndarray (N,) or None
        Total energy when the plant defines a potential.
    signals : dict of str -> ndarray (N, ...)
        Controller signals (e.g. ``phi``, ``phi_d``, ``e``, ``lam_d``).
    info : dict
        Run settings and timings (control period, integrator, stabilization, wall time,
        steps, controller description).
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    force_measured: np.ndarray
    constraint_violation: np.ndarray
    velocity_violation: np.ndarray
    energy: np.ndarray | None
    signals: dict[str, np.ndarray] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        N = self.t.shape[0]
        for name in ("q", "v", "tau", "lam", "force_measured", "constraint_violation", "velocity_violation"):
            arr = getattr(self, name)
            if arr.shape[0] != N:
                raise ValueError(f"{name} has {arr.shape[0]} samples, t has {N}")
        for name, arr in self.signals.items():
            if arr.shape[0] != N:
                raise ValueError(f"signal {name!r} has {arr.shape[0]} samples, t has {N}")

    # -- export ------------------------------------------------------------------
    def columns(self) -> dict[str, np.ndarray]:
        """Every logged signal as named 1-D columns (the CSV layout).

        Names: ``t``; ``q0..``, ``v0..``, ``tau0..``, ``lam0..``, ``f_meas0..``;
        ``h_viol``, ``v_viol``; ``energy`` if present; each controller signal ``s`` as
        ``s0, s1, ...`` (or ``s`` for a scalar signal).
        """
        cols: dict[str, np.ndarray] = {"t": self.t}

        def add(name, arr):
            arr = np.asarray(arr)
            if arr.ndim == 1:
                cols[name] = arr
            else:
                flat = arr.reshape(arr.shape[0], -1)
                for i in range(flat.shape[1]):
                    cols[f"{name}{i}"] = flat[:, i]

        add("q", self.q)
        add("v", self.v)
        add("tau", self.tau)
        add("lam", self.lam)
        add("f_meas", self.force_measured)
        cols["h_viol"] = self.constraint_violation
        cols["v_viol"] = self.velocity_violation
        if self.energy is not None:
            cols["energy"] = self.energy
        for name, arr in self.signals.items():
            add(name, arr)
        return cols

    def to_csv(self, path) -> Path:
        """Write :meth:`columns` to ``path`` (header row, full double precision)."""
        path = Path(path)
        cols = self.columns()
        data = np.column_stack(list(cols.values()))
        with path.open("w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(list(cols))
            for row in data:
                w.writerow([repr(float(x)) for x in row])
        return path

    def to_npz(self, path) -> Path:
        """Write all arrays (the signals prefixed ``signal_``) and ``info`` (as JSON, what is
        JSON-representable) to a compressed NPZ that :meth:`load` reads back exactly."""
        path = Path(path)
        arrays = {k: getattr(self, k) for k in _ARRAYS}
        if self.energy is not None:
            arrays["energy"] = self.energy
        arrays.update({f"signal_{k}": v for k, v in self.signals.items()})
        arrays["info_json"] = np.array(json.dumps(jsonable(self.info), default=repr))
        np.savez_compressed(path, **arrays)
        return path

    def signal_shapes(self) -> dict[str, list[int]]:
        """Each signal's shape per sample (``[]`` for a scalar): what :meth:`load` needs to read a
        CSV back exactly (``conmech run`` stores it in ``metrics.json``)."""
        return {k: list(np.shape(v)[1:]) for k, v in self.signals.items()}

    @classmethod
    def load(cls, path, signal_shapes: dict[str, list[int]] | None = None) -> SimulationResult:
        """Read a result written by :meth:`to_npz` (exact: every array, signal and ``info``) or
        :meth:`to_csv` (the columns: ``q0, q1, ...`` back into ``q`` (N, n); ``info`` empty).

        Parameters
        ----------
        path : str or Path
            A ``.npz`` or ``.csv`` file.
        signal_shapes : dict, optional
            For a CSV, each signal's per-sample shape (:meth:`signal_shapes`): the signals come
            back with their names and shapes exactly. Without it the columns are grouped by name
            (``s0, s1, ...`` into ``s`` (N, m), a column without a trailing number as (N,)), which
            misreads a signal whose own name ends in a digit and flattens (N, a, b) signals.

        Raises
        ------
        ValueError
            If the file is neither, or lacks a column every result has.
        """
        path = Path(path)
        if path.suffix == ".npz":
            with np.load(path, allow_pickle=False) as z:
                data = {k: z[k] for k in z.files}
            info = json.loads(str(data.pop("info_json"))) if "info_json" in data else {}
            signals = {k[len("signal_"):]: data.pop(k) for k in list(data) if k.startswith("signal_")}
            missing = [k for k in _ARRAYS if k not in data]
            if missing:
                raise ValueError(f"{path}: not a conmech result (no {', '.join(missing)})")
            return cls(**{k: data[k] for k in _ARRAYS}, energy=data.get("energy"), signals=signals, info=info)
        if path.suffix != ".csv":
            raise ValueError(f"{path}: a result is a .csv or a .npz file (to_csv / to_npz), got {path.suffix!r}")
        with path.open(newline="") as fh:
            header = next(csv.reader(fh))
        table = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        cols = dict(zip(header, table.T))
        for need in ("t", "h_viol", "v_viol"):
            if need not in cols:
                raise ValueError(f"{path}: not a conmech timeseries (no column {need!r})")
        N = table.shape[0]
        known: dict[str, np.ndarray] = {}
        for name, shape in (signal_shapes or {}).items():
            size = int(np.prod(shape, dtype=np.int64)) if shape else 0
            names = [name] if not shape else [f"{name}{i}" for i in range(size)]
            if not all(c in cols for c in names):
                raise ValueError(f"{path}: signal {name!r} of shape {shape} has no columns {names[:3]}...")
            data = np.column_stack([cols.pop(c) for c in names]) if shape else cols.pop(name)
            known[name] = data.reshape((N, *shape)) if shape else data
        groups: dict[str, dict[int, np.ndarray]] = {}
        scalars: dict[str, np.ndarray] = {}
        for name, col in cols.items():
            if name in ("t", "h_viol", "v_viol", "energy"):
                continue
            m = re.fullmatch(r"(.*?)(\d+)", name)
            if m:
                groups.setdefault(m.group(1), {})[int(m.group(2))] = col
            else:
                scalars[name] = col

        def stack(prefix):
            g = groups.pop(prefix, {})
            return np.column_stack([g[i] for i in sorted(g)]) if g else np.zeros((N, 0))

        q, v, tau, lam, f = (stack(p) for p in ("q", "v", "tau", "lam", "f_meas"))
        signals = {name: stack(name) for name in list(groups)}
        signals.update(scalars)
        signals.update(known)
        return cls(t=cols["t"], q=q, v=v, tau=tau, lam=lam, force_measured=f, constraint_violation=cols["h_viol"],
                   velocity_violation=cols["v_viol"], energy=cols.get("energy"), signals=signals, info={})

    def decimate(self, every: int) -> SimulationResult:
        """Every ``every``-th sample (and the last), e.g. to write a long run's CSV smaller."""
        if int(every) != every or every < 1:
            raise ValueError(f"every must be a positive integer, got {every!r}")
        N = self.t.shape[0]
        idx = np.arange(0, N, int(every))
        if N and idx[-1] != N - 1:
            idx = np.append(idx, N - 1)
        arrays = {f.name: getattr(self, f.name)[idx] for f in fields(self)
                  if f.name not in ("signals", "info", "energy")}
        return replace(self, **arrays, energy=None if self.energy is None else self.energy[idx],
                       signals={k: v[idx] for k, v in self.signals.items()},
                       info=dict(self.info, decimated_every=int(every)))

    # -- summary -----------------------------------------------------------------
    def metrics(self) -> dict[str, Any]:
        """Summary figures (JSON-serializable).

        Always: simulated time, steps, wall time, control period, integrator, max/final
        constraint and velocity violation. For a passive run (no controller) with energy: its
        relative drift ``max|E - E0| / max(|E0|, max K)``. With the
        controller's declared signal roles (``info["signal_roles"]``, see
        :data:`conmech.control.interface.SIGNAL_ROLES`): final, RMS over the last half and max
        of the position or velocity error norm, of ``|lam - lam_d|`` and of the internal-force error.
        """
        roles = self.info.get("signal_roles", {})
        N = self.t.shape[0]
        half = slice(N // 2, None)
        out: dict[str, Any] = {
            "simulated_time": float(self.t[-1] - self.t[0]),
            "samples": int(N),
            "constraint_violation_max": float(np.max(self.constraint_violation)),
            "constraint_violation_final": float(self.constraint_violation[-1]),
            "velocity_violation_max": float(np.max(self.velocity_violation)),
            "velocity_violation_final": float(self.velocity_violation[-1]),
        }
        for key in ("control_period", "integrator", "stabilization", "wall_time", "steps", "substeps"):
            if key in self.info:
                out[key] = self.info[key]
        if "wall_time" in self.info and self.info["wall_time"] > 0:
            out["real_time_factor"] = out["simulated_time"] / self.info["wall_time"]
        # a moving constraint does work: the energy of a passive run is not conserved then
        if self.energy is not None and self.info.get("passive", False) and not self.info.get("rheonomic", False):
            E0 = self.energy[0]
            K = np.asarray(self.info.get("kinetic_energy_max", 0.0))
            scale = max(abs(E0), float(K), np.finfo(float).tiny)
            out["energy_initial"] = float(E0)
            out["energy_drift_relative"] = float(np.max(np.abs(self.energy - E0)) / scale)
        if roles.get("position_error") in self.signals:
            en = np.linalg.norm(self.signals[roles["position_error"]].reshape(N, -1), axis=1)
            out["position_error_final"] = float(en[-1])
            out["position_error_rms_last_half"] = float(np.sqrt(np.mean(en[half] ** 2)))
            out["position_error_max"] = float(np.max(en))
        if roles.get("velocity_error") in self.signals:
            eu = np.linalg.norm(self.signals[roles["velocity_error"]].reshape(N, -1), axis=1)
            out["velocity_error_final"] = float(eu[-1])
            out["velocity_error_rms_last_half"] = float(np.sqrt(np.mean(eu[half] ** 2)))
            out["velocity_error_max"] = float(np.max(eu))
        if roles.get("force_reference") in self.signals and self.lam.shape[1]:
            fe = np.linalg.norm(self.lam - self.signals[roles["force_reference"]].reshape(N, -1), axis=1)
            out["force_error_final"] = float(fe[-1])
            out["force_error_rms_last_half"] = float(np.sqrt(np.mean(fe[half] ** 2)))
            out["force_error_max"] = float(np.max(fe))
        if roles.get("internal_force_error") in self.signals:
            fi = np.linalg.norm(self.signals[roles["internal_force_error"]].reshape(N, -1), axis=1)
            out["internal_force_error_final"] = float(fi[-1])
            out["internal_force_error_rms_last_half"] = float(np.sqrt(np.mean(fi[half] ** 2)))
            out["internal_force_error_max"] = float(np.max(fi))
        if "controller" in self.info:
            out["controller"] = self.info["controller"]
        return out
