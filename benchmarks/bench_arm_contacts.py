"""Arm constraints on conmech's compiled tree against the per-call path, beside
``pinocchio.constraintDynamics`` (UR5, one 3-D contact) timed in the same process.

Cases on the UR5: a spheroid fingertip sliding on a torus (``SurfaceOnSurface``, 1 row), the
same rolling (``+ RollingOnSurface``, 4 rows), the tool point on a sphere with the tool axis
along its normal (``PointOnSphere + ToolAxisAlongNormal``, 3 rows) and the Panda's hand welded
(``FrameWelded``, 6 rows; the Panda has 7 joints); a hinge about the UR5's tool axis
(``FrameMotion``, 5 rows); the three-finger hand's rolling fingertips on its ball
(``RollingSpheres``, 15 joints, 9 rows; needs the 'mujoco' extra for the hand's MJCF) and the UR5's
flat tool on a moving sphere (``MovingFlatToolOnSphere``, 1 row, rheonomic). Columns: one
``forward_dynamics`` call compiled and per call (``compiled=False``: Pinocchio's terms and the
constraints' kernels called from Python), and a passive simulation's wall time per 1 ms period
(RK4, projection), compiled and per call; ratios are to one ``constraintDynamics`` call.

Run: ``python benchmarks/bench_arm_contacts.py`` (needs the 'pinocchio' extra; the first run
compiles for a few minutes).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np
import pinocchio as pin

sys.path.insert(0, os.path.dirname(__file__))
import conmech as cm
from _timing import median_time
from bench_core import pinocchio_yardstick
from conmech.backends.pinocchio import (
    FrameMotion,
    FrameWelded,
    MovingFlatToolOnSphere,
    PinocchioSystem,
    PointOnSphere,
    RollingOnSurface,
    SurfaceOnSurface,
    ToolAxisAlongNormal,
    load_example_robot,
)
from conmech.contact.montana import ContactPair
from conmech.contact.surfaces import spheroid, torus


def cases():
    """(name, model, q, constraints, v0 or None) on a configuration where the constraints hold (v0:
    the passive runs' initial velocity; None: along the constraints' null space)."""
    ur5 = load_example_robot("ur5")
    q = np.array([0.1, -1.2, 1.4, -0.8, 1.2, 0.3])
    data = ur5.createData()
    pin.framesForwardKinematics(ur5, data, q)
    X = data.oMf[ur5.getFrameId("tool0")]
    obj, fin = torus(0.3, 0.1), spheroid(0.12, 0.08)
    seed = np.array([0.2, -0.4, 0.1, 0.2, 0.7])
    R, p = ContactPair(obj, fin).finger_pose(seed)
    Ro = X.rotation @ R.T
    po = X.translation - Ro @ p
    slide = SurfaceOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)
    roll = RollingOnSurface("tool0", obj, fin, seed, rotation=Ro, position=po)
    c = X.translation - 0.2 * X.rotation[:, 2]
    panda = load_example_robot("panda")
    qp = np.array([0.1, -0.5, 0.2, -2.0, 0.1, 1.6, 0.8])
    dp = panda.createData()
    pin.framesForwardKinematics(panda, dp, qp)
    hand = "panda_hand_tcp"
    from conmech.backends.three_finger import ThreeFingerGrasp

    grasp = ThreeFingerGrasp()
    qm = np.array([0.3, -1.2, 1.4, -1.7, -1.57, 0.2])
    pin.framesForwardKinematics(ur5, data, qm)
    Xm = data.oMf[ur5.getFrameId("tool0")]
    centre, u = Xm.translation + 0.2 * Xm.rotation[:, 2], np.array([0.1, 0.0, 0.0])  # in front of the face
    moving = MovingFlatToolOnSphere("tool0", centre, 0.2, u)
    Am = PinocchioSystem(ur5, [moving]).constraint_jacobian(qm)
    vm = -np.linalg.pinv(Am) @ (Xm.rotation.T @ u)[2:3]  # on the moving sphere: A v + a = 0
    return [("ur5 spheroid on torus", ur5, q, [slide], None),
            ("ur5 ... rolling", ur5, q, [slide, roll], None),
            ("ur5 sphere point + axis", ur5, q, [PointOnSphere("tool0", c, 0.2), ToolAxisAlongNormal("tool0", c)],
             None),
            ("panda hand welded", panda, qp, [FrameWelded(hand, dp.oMf[panda.getFrameId(hand)])], None),
            ("ur5 hinge (FrameMotion)", ur5, qm, [FrameMotion("tool0", np.eye(6)[:5], target=Xm)], None),
            ("hand rolling spheres", grasp.model, grasp.posture, list(grasp.constraints), None),
            ("ur5 moving sphere", ur5, qm, [moving], vm)]


def period_time(system, q, v0, duration: float = 0.5) -> float:
    """Best of three passive runs: wall time per 1 ms control period [s]."""
    cm.simulate(system, None, q, v0, 0.01, control_period=1e-3)  # compile / warm up
    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        cm.simulate(system, None, q, v0, duration, control_period=1e-3)
        best = min(best, time.perf_counter() - t0)
    return best / round(duration / 1e-3)


def main():
    t_cd = pinocchio_yardstick(0.2)
    print(f"# constraintDynamics (UR5, 3-D contact): {t_cd * 1e6:.2f} us")
    print(f"{'case':26s} {'k':>2s} {'fd compiled':>12s} {'/cD':>5s} {'fd per call':>12s} {'/cD':>6s} "
          f"{'period compiled':>16s} {'/cD':>6s} {'period per call':>16s} {'/cD':>6s}")
    rng = np.random.default_rng(1)
    for name, model, q, cons, v0 in cases():
        fast, slow = PinocchioSystem(model, cons), PinocchioSystem(model, cons, compiled=False)
        assert fast.tree_parameters() is not None
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)
        ref = slow.forward_dynamics(q, v, tau).qdd
        assert np.allclose(fast.forward_dynamics(q, v, tau).qdd, ref, rtol=1e-9, atol=1e-9)
        t_f = median_time(lambda: fast.forward_dynamics(q, v, tau))
        t_s = median_time(lambda: slow.forward_dynamics(q, v, tau))
        if v0 is None:
            v0 = 0.5 * np.linalg.svd(slow.constraint_jacobian(q))[2][-1]
        p_f, p_s = period_time(fast, q, v0), period_time(slow, q, v0, 0.1)
        print(f"{name:26s} {fast.k:2d} {t_f * 1e6:10.2f}us {t_f / t_cd:5.2f} {t_s * 1e6:10.2f}us {t_s / t_cd:6.1f} "
              f"{p_f * 1e6:14.1f}us {p_f / t_cd:6.1f} {p_s * 1e6:14.1f}us {p_s / t_cd:6.1f}")
    print(f"# constraintDynamics again: {pinocchio_yardstick(0.2) * 1e6:.2f} us")


if __name__ == "__main__":
    main()
