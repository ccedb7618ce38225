"""A floating base on the compiled tree: example-robot-data's go1 on a free flyer (nq 19, nv 18)
with its four feet held (12 rows), simulated on the compiled plant and on Pinocchio's terms per
stage, beside one ``pinocchio.constraintDynamics`` call (four 3-D contacts) in the same process.

Runs (each twice, alternating; 1 ms control period, RK4 with projection):

- ``passive``: 1 s under a Python PD controller on the legs (the same in both runs), the plant
  compiled (the tree's tangent map and SE(3) exponential) or per call;
- ``trunk``: 2 s of ``GraspController`` moving the trunk on the held feet (a ``FrameTaskChart``
  on five frame coordinates and a hip joint, the base passive), the sample compiled or per call.

Run: ``python benchmarks/bench_floating.py`` (needs the 'pinocchio' extra).
"""

from __future__ import annotations

import os
import platform
import sys
import time

import numpy as np
import pinocchio as pin

sys.path.insert(0, os.path.dirname(__file__))
import conmech as cm
from _timing import median_time
from conmech.backends.frame_chart import FrameTaskChart
from conmech.backends.pinocchio import PinocchioSystem, PointFixed
from conmech.control.grasp import GraspController
from conmech.control.reference import HarmonicReference

FEET = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
TRUNK = ("trunk.x", "trunk.y", "trunk.z", "FL_hip.z", "FR_hip.z", "FL_hip_joint")


def _standing():
    model = PinocchioSystem("go1", floating=True).model
    q0 = pin.neutral(model)
    q0[2], q0[7:] = 0.28, np.tile([0.0, 0.8, -1.6], 4)
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    cons = [PointFixed(f, d.oMf[model.getFrameId(f)].translation.copy()) for f in FEET]
    return model, q0, cons


def _constraint_dynamics_time(model, q0) -> float:
    data = model.createData()
    fs = [model.frames[model.getFrameId(f)] for f in FEET]
    cms = [pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, f.parentJoint, f.placement,
                                    pin.ReferenceFrame.LOCAL) for f in fs]
    cds = [c.createData() for c in cms]
    pin.initConstraintDynamics(model, data, cms, cds)
    settings = pin.ProximalSettings(1e-12, 0.0, 1)
    v, tau = np.full(model.nv, 0.1), np.full(model.nv, 0.2)
    return median_time(lambda: pin.constraintDynamics(model, data, q0, v, tau, cms, cds, settings))


def main():
    print(f"# machine: {platform.machine()} cpus={os.cpu_count()} python {platform.python_version()} "
          f"pinocchio {pin.__version__}")
    model, q0, cons = _standing()
    print(f"constraintDynamics (go1, 4 x 3-D): {_constraint_dynamics_time(model, q0) * 1e6:.2f} us")
    qj = q0[7:].copy()

    def pd(t, q, v, m):
        return np.r_[np.zeros(6), 40.0 * (qj + 0.2 * np.sin(2 * t) - q[7:]) - 2.0 * v[6:]]

    runs = {}
    for rep in range(2):
        for compiled in (True, False):
            system = PinocchioSystem(model, cons, compiled=compiled)
            t0 = time.perf_counter()
            runs[compiled] = cm.simulate(system, pd, q0, np.zeros(18), 1.0, control_period=1e-3)
            print(f"passive, plant {'compiled' if compiled else 'per call':8s}: {time.perf_counter() - t0:6.3f} s "
                  f"for 1 s (pair {rep + 1})")
    print(f"  q compiled - per call: {np.abs(runs[True].q - runs[False].q).max():.1e}")

    system = PinocchioSystem(model, cons)
    chart = FrameTaskChart(system, TRUNK, seed=q0)
    phi0 = chart.inverse(q0)
    ref = HarmonicReference(phi0, amplitude=[0.0, 0.02, 0.03, 0.02, 0.02, 0.05], omega=[0.0, 2.0, 3.0, 3.0, 3.0, 2.0])
    start = chart.psi(ref(0.0).pos + np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0]))
    squeeze = np.array([20.0, 0, 0, 20, 0, 0, -20, 0, 0, -20, 0, 0])
    for rep in range(2):
        for compiled in (True, False):
            ctrl = GraspController(system, chart, 100.0, 20.0, ref, internal_force=squeeze, KI=5.0, compiled=compiled)
            t0 = time.perf_counter()
            res = cm.simulate(system, ctrl, start, np.zeros(18), 2.0, control_period=1e-3)
            timing = res.info["timing"]
            print(f"trunk, sample {'compiled' if compiled else 'per call':8s}: {time.perf_counter() - t0:6.3f} s for "
                  f"2 s (controller {timing['controller_s']:.3f} s, plant {timing['plant_s']:.3f} s; "
                  f"fallbacks {ctrl.fallbacks}; pair {rep + 1})")


if __name__ == "__main__":
    main()
