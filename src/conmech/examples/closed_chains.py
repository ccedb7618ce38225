"""Example 5 — the redundantly actuated planar parallel manipulator, and a five-bar linkage.

``parallel-planar`` (ours unless marked): three two-link chains from the vertices
A = (0, 0), B = (1, 0), C = (0.5, 0.866) m of an equilateral triangle, equal links
l = 0.6 m (paper: equal lengths), link mass 1 kg with the centre of mass at mid-link and
I = m l^2 / 12, actuated theta1, theta3, theta5 (paper), passive theta2, theta4, theta6;
all elbows on the +1 branch; no gravity (a horizontal mechanism). The end point tracks the
circle of radius 0.08 m about the triangle's centroid with period 4 s, starting 0.03 m /
-0.02 m off the reference; K_p = 36, K_v = 12 (critically damped). Torques: the minimal
2-norm solution (eqs. 36–38); compared with the unique solution on two actuators
(theta1, theta3) that a non-redundant machine would need.

``five-bar``: two two-link chains from (0, 0) and (0.5, 0), links 0.5 m, actuated base
joints — a closed chain without redundancy (the min-norm law reduces to the unique
solution), tracking an ellipse of 0.06 x 0.04 m about (0.25, 0.55).
"""

from __future__ import annotations

import numpy as np

from ..control.analysis import linear_error_response
from ..control.redundant import MinimalNormTorqueController, minimal_norm_torque
from ..control.reference import FunctionReference
from ..geometry.projections import projections
from ..models.closed_chain import ClosedChainMechanism, PlanarChain, endpoint_chart
from ..simulation import simulate
from .base import ExampleOutput, declare, register
from .plotting import figure, save, semilog_violation, wrap_periodic
from .scenes import closed_chain_scene

L_LINK = 0.6
BASES = {"A": (0.0, 0.0), "B": (1.0, 0.0), "C": (0.5, 0.866)}
CENTER = np.array([0.5, 0.2887])
KP, KV = 36.0, 12.0


def parallel_planar(link: float = L_LINK, mass: float = 1.0) -> ClosedChainMechanism:
    chains = [PlanarChain(b, (link, link), (mass, mass), (True, False), name=n) for n, b in BASES.items()]
    return ClosedChainMechanism(chains, name="3-RRR planar parallel manipulator")


def circle_reference(center, radius, period, phase=0.0, ry=None) -> FunctionReference:
    cx, cy = center
    rx, ry = radius, radius if ry is None else ry
    w = 2 * np.pi / period
    return FunctionReference(
        lambda t: np.array([cx + rx * np.cos(w * t + phase), cy + ry * np.sin(w * t + phase)]),
        lambda t: w * np.array([-rx * np.sin(w * t + phase), ry * np.cos(w * t + phase)]),
        lambda t: -w * w * np.array([rx * np.cos(w * t + phase), ry * np.sin(w * t + phase)]))


def torque_comparison(mech, res, columns):
    """Along a logged run: the min-norm torque norm vs the unique solution on ``columns``."""
    out = np.empty((res.t.shape[0], 2))
    Ms = np.array([mech.mass_matrix(q) for q in res.q])
    As = np.array([mech.constraint_jacobian(q) for q in res.q])
    Pws = projections(Ms, As).Pw  # one batched call
    for i, (Pw, tt) in enumerate(zip(Pws, res.signals["tau_tilde"])):
        two = minimal_norm_torque(Pw[:, columns], tt, mech.n - mech.k)
        full = res.signals["tau_a"][i]
        out[i] = np.linalg.norm(full), np.linalg.norm(two.tau_a)
    return out


def _closed_chain_run(mech, chart, ref, phi0, duration, progress, label):
    ctrl = MinimalNormTorqueController(mech, chart, KP, KV, ref)
    q0 = chart.psi(phi0)
    res = simulate(mech, ctrl, q0, np.zeros(mech.n), duration, progress=progress, description=label)
    e_an, _ = linear_error_response(KP, KV, res.signals["e"][0], res.signals["edot"][0], res.t)
    metrics = res.metrics()
    metrics["eq_error_dynamics_max_deviation"] = float(np.max(np.abs(res.signals["e"] - e_an)))
    metrics["passive_torque_max_abs"] = float(np.max(np.abs(res.tau[:, ~mech.actuated])))
    metrics["actuation_sigma_ratio_min"] = float(np.min(res.signals["sigma_ratio"]))
    metrics["min_norm_residual_max"] = float(np.max(res.signals["residual"]))
    return res, metrics


def _plots(mech, res, out, name, comparison=None):
    files = []
    t = res.t
    q, q_d = wrap_periodic(res.q, "all"), wrap_periodic(res.signals["q_d"], "all")
    fig, ax = figure(1, 2, figsize=(12, 3.8))
    for j in range(mech.n):
        ax[0, 0].plot(t, q[:, j], lw=1, label=f"q{j + 1}")
        ax[0, 0].plot(t, q_d[:, j], "k:", lw=0.8)
    ax[0, 0].set_title("joint space: q (solid), q_d = psi(phi_d) (dotted)")
    ax[0, 0].legend(fontsize=7, ncol=3)
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel("joint angle q (wrapped) [rad]")
    ax[0, 1].plot(res.signals["phi"][:, 0], res.signals["phi"][:, 1], label="end point")
    ax[0, 1].plot(res.signals["phi_d"][:, 0], res.signals["phi_d"][:, 1], "--", label="reference")
    ax[0, 1].set_aspect("equal")
    ax[0, 1].set_title("Cartesian space")
    ax[0, 1].set_xlabel("x [m]")
    ax[0, 1].set_ylabel("y [m]")
    ax[0, 1].legend()
    files.append(save(fig, out / f"{name}_tracking.png"))
    fig, ax = figure(1, 3, figsize=(15, 3.6))
    for i, nm in enumerate(("e_x", "e_y")):
        ax[0, 0].plot(t, res.signals["e"][:, i], label=nm)
    ax[0, 0].set_title("end-point error e = phi - phi_d")
    ax[0, 0].set_ylabel("e [m]")
    ax[0, 0].legend()
    act = np.flatnonzero(mech.actuated)
    for i, j in enumerate(act):
        ax[0, 1].plot(t, res.signals["tau_a"][:, i], label=f"tau{j + 1}")
    ax[0, 1].set_title("actuator torques (minimal norm)")
    ax[0, 1].set_ylabel("tau [N m]")
    ax[0, 1].legend()
    if comparison is not None:
        ax[0, 2].plot(t, comparison[:, 0], label="min-norm, all actuators")
        ax[0, 2].plot(t, comparison[:, 1], "--", label="two actuators only")
        ax[0, 2].set_title("torque 2-norm")
        ax[0, 2].set_ylabel("|tau_a| [N m]")
        ax[0, 2].legend()
    else:
        semilog_violation(ax[0, 2], t, res.constraint_violation, "closure |H(q)|")
        ax[0, 2].set_title("loop-closure violation")
        ax[0, 2].set_ylabel("|H| (end-point gap) [m]")
        ax[0, 2].legend()
    for a in ax[0]:
        a.set_xlabel("t [s]")
    files.append(save(fig, out / f"{name}_errors_torques.png"))
    return files


CHAIN_UNITS = {"min_norm_residual_max": "N m", "passive_torque_max_abs": "N m", "actuation_sigma_ratio_min": "-",
               "eq_error_dynamics_max_deviation": "m", "torque_norm_rms_min_norm": "N m",
               "torque_norm_rms_two_actuators": "N m"}


def _plot_parallel(runs, metrics, out):
    mech, res = parallel_planar(), runs["main"]
    return _plots(mech, res, out, "parallel_planar", torque_comparison(mech, res, [0, 2]))


def _plot_five_bar(runs, metrics, out):
    return _plots(five_bar(), runs["main"], out, "five_bar")


@register("parallel-planar", "Example 5: redundantly actuated 3-RRR planar parallel manipulator, min-norm torques",
          default_duration=8.0, reference="Liu & Li 2002, Sec. IV, Example 5, Figs. 18-19", replot=_plot_parallel)
def run_parallel(duration: float = 8.0, progress: bool = False) -> ExampleOutput:
    mech = parallel_planar()
    chart = endpoint_chart(mech, (1, 1, 1))
    ref = circle_reference(CENTER, 0.08, 4.0)
    res, metrics = _closed_chain_run(mech, chart, ref, ref(0.0).pos + np.array([0.03, -0.02]), duration, progress,
                                     "parallel-planar")
    comp = torque_comparison(mech, res, [0, 2])
    metrics["torque_norm_rms_min_norm"] = float(np.sqrt(np.mean(comp[:, 0] ** 2)))
    metrics["torque_norm_rms_two_actuators"] = float(np.sqrt(np.mean(comp[:, 1] ** 2)))
    metrics["torque_norm_min_norm_never_larger"] = bool(np.all(comp[:, 0] <= comp[:, 1] * (1 + 1e-12) + 1e-12))
    metrics["settings"] = {"paper": {"actuated": "theta1, theta3, theta5", "equal_links": True},
                           "ours": {"bases": BASES, "link": L_LINK, "mass": 1.0, "branches": [1, 1, 1],
                                    "reference": "circle r=0.08 m about (0.5, 0.2887), period 4 s",
                                    "initial_offset": [0.03, -0.02], "Kp": KP, "Kv": KV, "gravity": 0.0}}
    declare(metrics, constraint="m", position="m", extra=CHAIN_UNITS,
            targets={"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 1e-4),
                     "min_norm_residual_max": ("<=", 1e-10), "passive_torque_max_abs": ("<=", 1e-12)})
    return ExampleOutput({"main": res}, metrics, scene=lambda: closed_chain_scene(
        res, mech, "parallel-planar: redundantly actuated closed chain"))


def five_bar() -> ClosedChainMechanism:
    chains = [PlanarChain((0.0, 0.0), (0.5, 0.5), (1.0, 1.0), (True, False), name="L"),
              PlanarChain((0.5, 0.0), (0.5, 0.5), (1.0, 1.0), (True, False), name="R")]
    return ClosedChainMechanism(chains, name="five-bar linkage")


@register("five-bar", "A five-bar linkage (two chains, no redundancy) under the same min-norm position control",
          default_duration=6.0, reference="conmech extension of Example 5", replot=_plot_five_bar)
def run_five_bar(duration: float = 6.0, progress: bool = False) -> ExampleOutput:
    mech = five_bar()
    chart = endpoint_chart(mech, (-1, 1))
    ref = circle_reference((0.25, 0.55), 0.06, 3.0, ry=0.04)
    res, metrics = _closed_chain_run(mech, chart, ref, ref(0.0).pos + np.array([-0.02, 0.02]), duration, progress,
                                     "five-bar")
    metrics["settings"] = {"ours": {"bases": [[0, 0], [0.5, 0]], "links": 0.5, "branches": [-1, 1], "Kp": KP,
                                    "Kv": KV, "reference": "ellipse 0.06 x 0.04 m about (0.25, 0.55), period 3 s"}}
    declare(metrics, constraint="m", position="m", extra=CHAIN_UNITS,
            targets={"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 1e-4),
                     "min_norm_residual_max": ("<=", 1e-10), "passive_torque_max_abs": ("<=", 1e-12)})
    return ExampleOutput({"main": res}, metrics, scene=lambda: closed_chain_scene(
        res, mech, "five-bar linkage"))
