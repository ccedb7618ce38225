"""``delta-robot`` — a Delta robot, a 3-D closed chain with passive joints, tracking a 3-D path
under the minimal-norm torque law of eqs. 36–38, on conmech's plant and on MuJoCo.

The model is one MJCF description (:func:`conmech.backends.delta.delta_mjcf`): Pinocchio reads
its tree and conmech its three ``<connect>`` equalities as loop closures
(:class:`~conmech.backends.pinocchio.LoopConnect`, 3 rows each), MuJoCo reads the whole file
(its constraints nearly hard: impedance 0.9999). n = 12 coordinates, k = 9 loop rows, m = 3
degrees of freedom, three actuators; the chart is the platform's world position
(:class:`~conmech.backends.frame_chart.FrameTaskChart`, built by the library). Four runs:

- ``main``: the closed loop on conmech's plant (eq. 4 with the loop closures, RK4, projection);
- ``mujoco``: the same controller object on MuJoCo (:class:`~conmech.backends.mujoco.MjcfPlant`);
- ``feedforward`` and ``feedforward_mujoco``: the open-loop torques of
  :func:`conmech.inverse_dynamics` along the path (1 s, started on it) on both plants — the
  computed torques alone must carry the platform along the path.

Reported: the platform's error (eq. 22 on the exact model), the loop closures held, MuJoCo's
constrained accelerations (passive joints included) against conmech's eq. 4 along the run,
the open-loop drift on both plants, the actuator torques and the distance from an actuator
singularity. Needs the 'mujoco' extra (Pinocchio and MuJoCo).
"""

from __future__ import annotations

import numpy as np

from ..scenario import Scenario, builtin, shipped_keys
from ..scenario.build import build, simulate_scenario
from .base import ExampleOutput, declare, eq22_deviation, qdd_agreement, register
from .plotting import figure, save, semilog_violation

#: The example's claims: the loops held to round-off on conmech's plant, the platform converged on
#: both plants, MuJoCo's accelerations equal eq. 4 to its constraint softness, the open-loop
#: torques carry the platform within a millimetre for 1 s on both plants, no passive torque.
TARGETS = {"constraint_violation_max": ("<=", 1e-10), "position_error_final": ("<=", 1e-4),
           "mujoco_platform_error_rms_last_half": ("<=", 1e-3), "mujoco_qdd_relative_difference_max": ("<=", 5e-3),
           "feedforward_path_error_max": ("<=", 1e-3), "feedforward_mujoco_path_error_max": ("<=", 1e-3),
           "passive_torque_max_abs": ("<=", 1e-12)}

#: The open-loop runs' length [s] (at most the scenario's duration).
FEEDFORWARD_DURATION = 1.0


def _platform_error(res) -> np.ndarray:
    return np.linalg.norm(res.signals["e"], axis=1)


def _metrics(sc: Scenario, model, runs: dict, mj_plant) -> dict:
    res, mj, ff, ffm = runs["main"], runs["mujoco"], runs["feedforward"], runs["feedforward_mujoco"]
    mjm = mj.metrics()  # the platform errors: each run's own position_error_* (the norm of e)
    act = model.actuated
    out = {"eq22_max_deviation": eq22_deviation(sc, res)[0],
           "mujoco_platform_error_rms_last_half": mjm["position_error_rms_last_half"],
           "mujoco_platform_error_final": mjm["position_error_final"],
           "plants_platform_difference_max": float(np.abs(mj.signals["phi"] - res.signals["phi"]).max()),
           "mujoco_loop_residual_max": float(np.abs(mj.signals["plant_residual"]).max()),
           "mujoco_qdd_relative_difference_max": qdd_agreement(model, mj_plant, res),
           "feedforward_path_error_max": ff.metrics()["position_error_max"],
           "feedforward_mujoco_path_error_max": ffm.metrics()["position_error_max"],
           "feedforward_plants_difference_max": float(np.abs(ffm.signals["phi"] - ff.signals["phi"]).max()),
           "passive_torque_max_abs": float(np.abs(res.tau[:, ~act]).max()),
           "actuator_torque_max_abs": np.abs(res.tau[:, act]).max(axis=0).tolist(),
           "actuation_sigma_ratio_min": float(np.min(res.signals["sigma_ratio"])),
           "ball_joint_force_max": [float(np.linalg.norm(res.lam[:, 3 * i:3 * i + 3], axis=1).max()) for i in range(3)]}
    return out


UNITS = {"eq22_max_deviation": "m", "mujoco_platform_error_rms_last_half": "m",
         "mujoco_platform_error_final": "m", "plants_platform_difference_max": "m", "mujoco_loop_residual_max": "m",
         "mujoco_qdd_relative_difference_max": "-", "feedforward_path_error_max": "m",
         "feedforward_mujoco_path_error_max": "m", "feedforward_plants_difference_max": "m",
         "passive_torque_max_abs": "N m", "actuator_torque_max_abs": "N m", "actuation_sigma_ratio_min": "-",
         "ball_joint_force_max": "N"}


def _plot(runs, metrics, out):
    res, mj = runs["main"], runs["mujoco"]
    t = res.t
    files = []
    fig, ax = figure(1, 3, figsize=(16, 4.4))
    ax[0, 0].remove()
    a3 = fig.add_subplot(1, 3, 1, projection="3d")
    for r, label, style in ((res, "conmech plant", "-"), (mj, "MuJoCo", "--")):
        p = r.signals["phi"]
        a3.plot(p[:, 0], p[:, 1], p[:, 2], style, lw=1.0, label=label)
    pd = res.signals["phi_d"]
    a3.plot(pd[:, 0], pd[:, 1], pd[:, 2], "k:", lw=0.8, label="desired")
    c = pd.mean(axis=0)
    half = 0.6 * float(np.ptp(pd, axis=0).max())
    a3.set_xlim(c[0] - half, c[0] + half)
    a3.set_ylim(c[1] - half, c[1] + half)
    a3.set_zlim(c[2] - half, c[2] + half)
    a3.set_box_aspect((1, 1, 1))
    a3.set_xlabel("x [m]")
    a3.set_ylabel("y [m]")
    a3.set_zlabel("z [m]")
    a3.set_title("platform path")
    a3.legend(fontsize=7)
    for r, label, style in ((res, "conmech", "-"), (mj, "MuJoCo", "--")):
        ax[0, 1].semilogy(r.t, np.maximum(_platform_error(r), 1e-12), style, label=label)
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("|phi - phi_d| [m]")
    ax[0, 1].set_title("platform error (min-norm law, closed loop)")
    ax[0, 1].legend(fontsize=7)
    for name, style in (("feedforward", "-"), ("feedforward_mujoco", "--")):
        if name in runs:
            r = runs[name]
            ax[0, 2].plot(r.t, 1e3 * _platform_error(r), style, label="conmech" if name == "feedforward" else "MuJoCo")
    ax[0, 2].set_xlabel("t [s]")
    ax[0, 2].set_ylabel("|phi - phi_d| [mm]")
    ax[0, 2].set_title("open loop: inverse-dynamics torques only")
    ax[0, 2].legend(fontsize=7)
    files.append(save(fig, out / "delta_robot_tracking.png"))
    fig, ax = figure(1, 3, figsize=(16, 3.8))
    for i in range(res.signals["tau_a"].shape[1]):
        ax[0, 0].plot(t, res.signals["tau_a"][:, i], label=f"theta{i + 1}")
    ax[0, 0].set_xlabel("t [s]")
    ax[0, 0].set_ylabel("tau_a [N m]")
    ax[0, 0].set_title("actuator torques (minimal norm)")
    ax[0, 0].legend(fontsize=7)
    for i in range(3):
        ax[0, 1].plot(t, np.linalg.norm(res.lam[:, 3 * i:3 * i + 3], axis=1), label=f"ball joint {i + 1}")
    ax[0, 1].set_xlabel("t [s]")
    ax[0, 1].set_ylabel("|lambda_i| [N]")
    ax[0, 1].set_title("loop-closure forces (conmech plant)")
    ax[0, 1].legend(fontsize=7)
    semilog_violation(ax[0, 2], t, res.constraint_violation, "conmech |H(q)|")
    semilog_violation(ax[0, 2], mj.t, np.abs(mj.signals["plant_residual"]).max(axis=1), "MuJoCo |p_1 - p_2|")
    ax[0, 2].set_ylabel("loop gap [m]")
    ax[0, 2].set_title("loop closures held")
    ax[0, 2].legend(fontsize=7)
    files.append(save(fig, out / "delta_robot_torques_loops.png"))
    return files


@register("delta-robot", "Delta robot (3-D closed chain, passive joints): platform path tracking, min-norm torques, "
                         "vs MuJoCo", reference="eqs. 36-38 on a 3-D closed chain with passive joints (our example)",
          replot=_plot)
def run(sc: Scenario, progress: bool = False) -> ExampleOutput:
    """Run the Delta robot of ``sc`` in closed loop on both plants, and its inverse-dynamics
    torques open loop on both.

    Parameters
    ----------
    sc : Scenario
        The ``delta-robot`` scenario (shipped file or a file naming the example).
    progress : bool
        Show a progress bar.

    Returns
    -------
    ExampleOutput
    """
    b = build(sc)
    runs = {"main": simulate_scenario(sc, b, progress=progress)}
    mj_sc = sc.with_overrides(["plant.kind=mujoco"])
    mj = build(mj_sc)
    runs["mujoco"] = simulate_scenario(mj_sc, mj, progress=progress, description=f"{sc.name} (MuJoCo)")
    ff_duration = min(FEEDFORWARD_DURATION, float(sc["duration"]))
    # started on the path and moving with it (task.velocity_offset, which the shipped file does not set)
    over = ["controller.kind=inverse-dynamics", "task.offset=[0.0, 0.0, 0.0]", "task.velocity_offset=[0.0, 0.0, 0.0]",
            f"duration={ff_duration!r}"]
    allowed = {**shipped_keys(builtin("delta-robot").to_dict()), "task.velocity_offset": "vector"}
    for label, extra in (("feedforward", []), ("feedforward_mujoco", ["plant.kind=mujoco"])):
        s = sc.with_overrides(over + extra, allowed=allowed)
        runs[label] = simulate_scenario(s, progress=progress, description=f"{sc.name} ({label})")
    metrics = runs["main"].metrics()
    metrics.update(_metrics(sc, b.model, runs, mj.plant))
    metrics["settings"] = sc.to_dict()
    declare(metrics, constraint="m", position="m", force="N", extra=UNITS, targets=TARGETS)
    return ExampleOutput(runs, metrics)
