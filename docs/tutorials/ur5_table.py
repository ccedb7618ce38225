"""Tutorial: a URDF arm with its tool flat on a table, under the hybrid position/force controller.

The UR5 (its URDF from example-robot-data; any URDF loads the same way) holds its flat tool
(frame tool0) on the table z = 0.25 m -- a 3-row planar contact -- traces a circle of 5 cm radius
in 4 s, keeps the last wrist joint at 0, and presses with 10 N and no tilting moment. Run it with
``python docs/tutorials/ur5_table.py``; docs/tutorials/ur5_table.md walks through it, and
ur5_table.toml is the same run as a scenario file. Needs the 'pinocchio' extra.
"""

import numpy as np
import pinocchio as pin

import conmech as cm
from conmech.backends.frame_chart import FrameTaskChart
from conmech.backends.pinocchio import PinocchioSystem, PlanarContact, example_robot_data_dir
from conmech.control.reference import HarmonicReference


def main(duration: float = 4.0, control_period: float = 1e-3):
    """Build the arm, the chart, the task and the controller; simulate; return the SimulationResult."""
    # 1. The robot from its URDF, and the constraint: tool0's plane z = 0 on the table n . x = 0.25 m
    urdf = example_robot_data_dir() / "ur_description" / "urdf" / "ur5_robot.urdf"
    model = pin.buildModelFromUrdf(str(urdf))
    arm = PinocchioSystem(model, [PlanarContact("tool0", normal=[0.0, 0.0, 1.0], offset=0.25)])
    # 2. A chart of the 3-dimensional constraint manifold from task coordinates: the tool's x, y and
    #    the last wrist joint (q5). psi is a Newton solve from the seed; cond([J_s; A]) is monitored.
    seed = np.array([0.0, -1.2, 1.5, -1.9, -1.57, 0.0])
    chart = FrameTaskChart(arm, ["tool0.x", "tool0.y", "q5"], seed=seed)
    # 3. The task: a circle about (0.55, 0.11) m of radius 0.05 m, period 4 s; q5 held at 0
    w = 2 * np.pi / 4.0
    ref = HarmonicReference(offset=[0.55, 0.11, 0.0], amplitude=[0.05, 0.05, 0.0], omega=w,
                            phase=[np.pi / 2, 0.0, 0.0])
    # 4. The controller (eq. 20): the rows are a distance and two direction cosines, so lambda is
    #    (N, N m, N m): press with 10 N, no moment about the tool's x and y axes
    ctrl = cm.HybridPositionForceController(arm, chart, Kp=100.0, Kv=20.0, KI=5.0, reference=ref,
                                            lam_d=[10.0, 0.0, 0.0])
    # 5. Start 1 cm off the circle, at rest; simulate at a 1 ms control period
    q0 = chart.psi(ref(0.0).pos + np.array([0.01, 0.0, 0.0]))
    return cm.simulate(arm, ctrl, q0, np.zeros(6), duration, control_period=control_period)


if __name__ == "__main__":
    res = main()
    m = res.metrics()
    print(f"position error after 4 s: {m['position_error_final']:.2e} (m, m, rad)")
    print(f"force error after 4 s:    {m['force_error_final']:.2e} (N, N m, N m)")
    print(f"pressing force at the end: {res.lam[-1, 0]:.3f} N")
    print(f"max |H(q)|:               {m['constraint_violation_max']:.1e}")
    print(f"real-time factor:         {m['real_time_factor']:.2f}")
