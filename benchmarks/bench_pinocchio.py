"""conmech's constrained forward dynamics on Pinocchio models vs pinocchio.constraintDynamics,
in one process (issue 6 targets: <= 1.5x for UR5 with a 3-D end-effector constraint).

Columns: ``conmech`` = ``PinocchioSystem.forward_dynamics`` (one compiled call: conmech's
tree algorithms + the eq. 4 kernel; "nan" where a constraint type has no compiled form),
``via pin`` = Pinocchio's terms (``pinocchio_dynamics_terms``, a fresh state each call) + the
public ``constrained_dynamics``, ``(terms)`` = the Pinocchio terms alone; ratios are to
``constraintDynamics``.

Run: ``python benchmarks/bench_pinocchio.py`` (needs the 'pinocchio' extra).
"""

from __future__ import annotations

import os
import platform
import sys

import numpy as np
import pinocchio as pin

sys.path.insert(0, os.path.dirname(__file__))
import conmech as cm
from _timing import median_time
from conmech.backends.pinocchio import FrameWelded, PinocchioSystem, PointFixed, load_example_robot

FRAMES = {"ur5": "tool0", "panda": "panda_hand_tcp"}


def main():
    print(f"# machine: {platform.machine()} cpus={os.cpu_count()} python {platform.python_version()} "
          f"pinocchio {pin.__version__}")
    print(f"{'case':24s} {'conmech':>10s} {'ratio':>6s} {'via pin':>10s} {'(terms)':>9s} {'ratio':>6s} "
          f"{'pinocchio':>10s}")
    cases = [(robot, kind) for robot in ("ur5", "panda") for kind in ("3d", "6d")] + [("go1", "4x3d")]
    for robot, kind in cases:
        model = load_example_robot(robot, floating=robot == "go1")
        if robot == "go1":  # a quadruped on a free flyer (nq 19, nv 18), its four feet held
            frames = ["FL_foot", "FR_foot", "RL_foot", "RR_foot"]
            cons = [PointFixed(f, np.zeros(3)) for f in frames]
        else:
            frames = [FRAMES[robot]]
            cons = [PointFixed(frames[0], np.zeros(3)) if kind == "3d" else FrameWelded(frames[0], pin.SE3.Identity())]
        sys_ = PinocchioSystem(model, cons)
        data = model.createData()
        ct = pin.ContactType.CONTACT_6D if kind == "6d" else pin.ContactType.CONTACT_3D
        fs = [model.frames[model.getFrameId(f)] for f in frames]
        cms = [pin.RigidConstraintModel(ct, model, f.parentJoint, f.placement, pin.ReferenceFrame.LOCAL) for f in fs]
        cds = [c.createData() for c in cms]
        pin.initConstraintDynamics(model, data, cms, cds)
        settings = pin.ProximalSettings(1e-12, 0.0, 1)
        rng = np.random.default_rng(0)
        lo, hi = np.maximum(model.lowerPositionLimit, -1.0), np.minimum(model.upperPositionLimit, 1.0)  # (a free
        q = pin.randomConfiguration(model, lo, hi)  # flyer's position is unbounded)
        v, tau = rng.normal(size=model.nv), rng.normal(size=model.nv)

        qs = [q, pin.randomConfiguration(model, lo, hi)]  # alternate: no reuse of a cached computeAllTerms
        flip = [0]

        def via_pin():
            flip[0] ^= 1
            t = sys_.pinocchio_dynamics_terms(qs[flip[0]], v)
            return cm.constrained_dynamics(t.M, t.h, t.A, t.b, tau).qdd

        def terms():
            flip[0] ^= 1
            return sys_.pinocchio_dynamics_terms(qs[flip[0]], v)

        compiled = sys_.tree_parameters() is not None
        t_fd = median_time(lambda: sys_.forward_dynamics(q, v, tau)) if compiled else float("nan")
        t_via = median_time(via_pin)
        t_terms = median_time(terms)
        t_pin = median_time(lambda: pin.constraintDynamics(model, data, q, v, tau, cms, cds, settings))
        ref = cm.system_dynamics(sys_, q, v, tau)
        a = sys_.forward_dynamics(q, v, tau).qdd
        flip[0] = 1
        assert np.allclose(a, ref.qdd, rtol=1e-10, atol=1e-10) and np.allclose(via_pin(), ref.qdd)
        print(f"{robot + ' ' + kind:24s} {t_fd * 1e6:8.2f}us {t_fd / t_pin:6.2f} {t_via * 1e6:8.2f}us "
              f"{t_terms * 1e6:7.2f}us {t_via / t_pin:6.2f} {t_pin * 1e6:8.2f}us")


if __name__ == "__main__":
    main()
