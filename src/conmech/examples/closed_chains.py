"""Example 5 — the redundantly actuated planar parallel manipulator, and a five-bar linkage.

The settings live in the shipped scenario files ``parallel-planar.toml`` and ``five-bar.toml``
(``conmech show parallel-planar``; metrics.json repeats them), with the paper's values and ours
marked.

``parallel-planar`` (ours unless marked): three two-link chains from the vertices
A = (0, 0), B = (1, 0), C = (0.5, 0.866) m of an equilateral triangle, equal links
l = 0.6 m (paper: equal lengths), link mass 1 kg with the centre of mass at mid-link and
I = m l^2 / 12, actuated theta1, theta3, theta5 (paper), passive theta2, theta4, theta6;
all elbows on the +1 branch; no gravity (a horizontal mechanism). The end point tracks the
circle of radius 0.08 m about the triangle's centroid with period 4 s, starting 0.03 m /
-0.02 m off the reference; K_p = 36, K_v = 12 (critically damped). Torques: the minimal
2-norm solution (eqs. 36–38); compared with the unique solution on two actuators
(``comparison.joints``: theta1, theta3) that a non-redundant machine would need.

``five-bar``: two two-link chains from (0, 0) and (0.5, 0), links 0.5 m, actuated base
joints — a closed chain without redundancy (the min-norm law reduces to the unique
solution), tracking an ellipse of 0.06 x 0.04 m about (0.25, 0.55).
"""

from __future__ import annotations

import numpy as np

from ..control.redundant import minimal_norm_torque
from ..geometry.projections import projections
from ..models.closed_chain import ClosedChainMechanism, endpoint_chart  # noqa: F401 - endpoint_chart re-exported
from ..scenario import Scenario, builtin, from_settings
from ..scenario.build import MODELS, Built, build, simulate_scenario
from .base import ExampleOutput, declare, eq22_deviation, register
from .plotting import figure, save, semilog_violation, wrap_periodic
from .scenes import closed_chain_scene


def mechanism(sc: Scenario) -> ClosedChainMechanism:
    """The closed-chain mechanism of a scenario (without its chart, reference or controller).

    Parameters
    ----------
    sc : Scenario
        A ``closed-chain`` scenario: its ``[[system.chains]]`` and ``system.parameters``.

    Returns
    -------
    ClosedChainMechanism
    """
    make, _ = MODELS["closed-chain"]
    return make(sc, sc.table("system.parameters"))


def parallel_planar() -> ClosedChainMechanism:
    """The 3-RRR planar parallel manipulator of the shipped ``parallel-planar`` scenario."""
    return mechanism(builtin("parallel-planar"))


def five_bar() -> ClosedChainMechanism:
    """The five-bar linkage of the shipped ``five-bar`` scenario."""
    return mechanism(builtin("five-bar"))


def parallel_scenario() -> Built:
    """The ``parallel-planar`` run built from its shipped scenario (mechanism, endpoint chart,
    circle reference, min-norm controller, initial state ``task.offset`` off the reference)."""
    return build(builtin("parallel-planar"))


def five_bar_scenario() -> Built:
    """The ``five-bar`` run built from its shipped scenario."""
    return build(builtin("five-bar"))


def comparison_columns(sc: Scenario, mech: ClosedChainMechanism) -> list[int]:
    """The actuators of the non-redundant torque comparison.

    Parameters
    ----------
    sc : Scenario
        A scenario with ``comparison.joints``: joint numbers as in the paper (theta1 = 1, ...).
    mech : ClosedChainMechanism
        Its mechanism.

    Returns
    -------
    list of int
        0-based joint indices (the columns of ``P_w`` that :func:`torque_comparison` keeps).

    Raises
    ------
    ScenarioError
        If a joint is not an actuated joint of ``mech``.
    """
    joints = [int(j) for j in sc["comparison.joints"]]
    for j in joints:
        if not 1 <= j <= mech.n or not mech.actuated[j - 1]:
            raise sc.fail("comparison.joints", f"= {joints}: {j} is not an actuated joint (the actuated ones are "
                                               f"{[int(i) + 1 for i in np.flatnonzero(mech.actuated)]})")
    return [j - 1 for j in joints]


def torque_comparison(mech: ClosedChainMechanism, res, columns) -> np.ndarray:
    """Along a logged run: the min-norm torque norm vs the unique solution on ``columns``.

    Parameters
    ----------
    mech : ClosedChainMechanism
    res : SimulationResult
        A run of the min-norm controller (signals ``tau_tilde``, ``tau_a``).
    columns : sequence of int
        0-based joint indices of the actuators the non-redundant solution may use.

    Returns
    -------
    ndarray (N, 2)
        ``|tau_a|`` of the min-norm solution and of the solution on ``columns`` [N m].
    """
    out = np.empty((res.t.shape[0], 2))
    Ms = np.array([mech.mass_matrix(q) for q in res.q])
    As = np.array([mech.constraint_jacobian(q) for q in res.q])
    Pws = projections(Ms, As).Pw  # one batched call
    for i, (Pw, tt) in enumerate(zip(Pws, res.signals["tau_tilde"])):
        two = minimal_norm_torque(Pw[:, columns], tt, mech.n - mech.k)
        full = res.signals["tau_a"][i]
        out[i] = np.linalg.norm(full), np.linalg.norm(two.tau_a)
    return out


def _closed_chain_run(sc: Scenario, progress: bool) -> tuple:
    """Build and run a closed-chain scenario; (mechanism, result, metrics)."""
    b = build(sc)
    mech = b.model
    res = simulate_scenario(sc, b, progress=progress)
    metrics = res.metrics()
    metrics["eq_error_dynamics_max_deviation"] = eq22_deviation(sc, res)[0]
    metrics["passive_torque_max_abs"] = float(np.max(np.abs(res.tau[:, ~mech.actuated])))
    metrics["actuation_sigma_ratio_min"] = float(np.min(res.signals["sigma_ratio"]))
    metrics["min_norm_residual_max"] = float(np.max(res.signals["residual"]))
    return mech, res, metrics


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
    sc = from_settings(metrics["settings"])
    mech, res = mechanism(sc), runs["main"]
    return _plots(mech, res, out, "parallel_planar", torque_comparison(mech, res, comparison_columns(sc, mech)))


def _plot_five_bar(runs, metrics, out):
    return _plots(mechanism(from_settings(metrics["settings"])), runs["main"], out, "five_bar")


#: The targets of both closed-chain runs: loop closure and the min-norm solution at round-off,
#: the end point converged, no torque on a passive joint.
CHAIN_TARGETS = {"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 1e-4),
                 "min_norm_residual_max": ("<=", 1e-10), "passive_torque_max_abs": ("<=", 1e-12)}


@register("parallel-planar", "Example 5: redundantly actuated 3-RRR planar parallel manipulator, min-norm torques",
          reference="Liu & Li 2002, Sec. IV, Example 5, Figs. 18-19", replot=_plot_parallel)
def run_parallel(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the redundantly actuated manipulator of ``sc`` and compare its min-norm torques with
    the unique solution on ``comparison.joints``.

    Parameters
    ----------
    sc : Scenario
        The ``parallel-planar`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    mech, res, metrics = _closed_chain_run(sc, progress)
    comp = torque_comparison(mech, res, comparison_columns(sc, mech))
    metrics["torque_norm_rms_min_norm"] = float(np.sqrt(np.mean(comp[:, 0] ** 2)))
    metrics["torque_norm_rms_two_actuators"] = float(np.sqrt(np.mean(comp[:, 1] ** 2)))
    metrics["torque_norm_min_norm_never_larger"] = bool(np.all(comp[:, 0] <= comp[:, 1] * (1 + 1e-12) + 1e-12))
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m", position="m", extra=CHAIN_UNITS, targets=CHAIN_TARGETS)
    return ExampleOutput({"main": res}, metrics, scene=lambda: closed_chain_scene(
        res, mech, "parallel-planar: redundantly actuated closed chain"))


@register("five-bar", "A five-bar linkage (two chains, no redundancy) under the same min-norm position control",
          reference="conmech extension of Example 5", replot=_plot_five_bar)
def run_five_bar(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the five-bar linkage of ``sc`` (no redundancy: the min-norm law is the unique solution).

    Parameters
    ----------
    sc : Scenario
        The ``five-bar`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    mech, res, metrics = _closed_chain_run(sc, progress)
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m", position="m", extra=CHAIN_UNITS, targets=CHAIN_TARGETS)
    return ExampleOutput({"main": res}, metrics, scene=lambda: closed_chain_scene(
        res, mech, "five-bar linkage"))
