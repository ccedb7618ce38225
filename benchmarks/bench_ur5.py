"""The ur5-sphere task against Pinocchio in one process (issue 6 targets):

- one full hybrid control step (model terms, chart, projections, the law): target <= 3x one
  ``pinocchio.constraintDynamics`` call (UR5, 3-D constraint);
- ``ur5-sphere`` 10 s at a 1 ms control period: target >= 10x faster than real time
  (the simulation loop; the CLI command's total, with start-up, the symbolic chart and the
  eq.-30 post-processing, is reported beside it);
- and, for issue 7, the same controller on the MuJoCo plant.

Both the control step and ``constraintDynamics`` are timed over the same states of a logged
run (batches of 500 calls, median). The controller step is timed on the compiled path
(conmech's tree kernels for the terms and the chart, the eq. 20 kernel) and on the Pinocchio path
(``PinocchioSystem(compiled=False)``, the chart on Pinocchio's kinematics).

Run: ``python benchmarks/bench_ur5.py`` (needs the 'pinocchio' extra; 'mujoco' for the last row).
"""

from __future__ import annotations

import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time

import pinocchio as pin

sys.path.insert(0, os.path.dirname(__file__))
from conmech.backends.arm_chart import ArmContactChart
from conmech.backends.pinocchio import FlatToolOnSphere, PinocchioSystem
from conmech.control.hybrid import HybridPositionForceController
from conmech.control.interface import Measurement
from conmech.examples import ur5_sphere as ex
from conmech.simulation import Projection, simulate


def over_states(call, res, before_batch=None) -> float:
    """Median per-call time of ``call(t, q, v, tau, f)`` over the logged samples of ``res``, in
    batches of 500 (``before_batch()`` runs, untimed, before each batch)."""
    rows = list(zip((float(x) for x in res.t), (q.copy() for q in res.q), (v.copy() for v in res.v),
                    (u.copy() for u in res.tau), (f.copy() for f in res.force_measured)))
    times = []
    for start in range(0, len(rows) - 500, 500):
        if before_batch is not None:
            before_batch()
        t0 = time.perf_counter()
        for t, q, v, tau, f in rows[start:start + 500]:
            call(t, q, v, tau, f)
        times.append((time.perf_counter() - t0) / 500)
    return statistics.median(times)


def step_time(ctrl, res) -> float:
    """A controller step over the logged states (Measurement built per call, as in the loop)."""
    return over_states(lambda t, q, v, tau, f: ctrl(t, q, v, Measurement(t, f)), res, ctrl.reset)


def pin_time(model, data, cms, cds, settings, res) -> float:
    """``constraintDynamics`` over the same logged states and torques."""
    return over_states(lambda t, q, v, tau, f: pin.constraintDynamics(model, data, q, v, tau, cms, cds, settings),
                       res)


def main():
    print(f"# machine: {platform.machine()} cpus={os.cpu_count()} python {platform.python_version()} "
          f"pinocchio {pin.__version__}")
    arm, chart, ctrl, q0, v0 = ex.ur5_scenario()
    model = arm.model
    f = model.frames[model.getFrameId("tool0")]
    data = model.createData()
    cms = [pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, f.parentJoint, f.placement,
                                    pin.ReferenceFrame.LOCAL)]
    cds = [c.createData() for c in cms]
    pin.initConstraintDynamics(model, data, cms, cds)
    settings = pin.ProximalSettings(1e-12, 0.0, 1)
    stab = Projection(tol=1e-12)
    simulate(arm, ctrl, q0, v0, 0.1, stabilization=stab)  # warm-up (loads the cached kernels)
    res = simulate(arm, ctrl, q0, v0, 2.0, stabilization=stab)
    t_pin = pin_time(model, data, cms, cds, settings, res)
    t_fast = step_time(ctrl, res)
    slow_arm = PinocchioSystem(model, [FlatToolOnSphere("tool0", ex.CENTER, ex.RHO)], compiled=False)
    slow_chart = ArmContactChart(model, "tool0", chart.contact, system=slow_arm, compiled=False)
    slow = HybridPositionForceController(slow_arm, slow_chart, ex.KP, ex.KV, ex.KI, ex.ur5_reference(),
                                         lam_d=[ex.LAM_D])
    t_slow = step_time(slow, res)
    print(f"pinocchio.constraintDynamics (UR5, 3-D)          {t_pin * 1e6:8.2f} us")
    print(f"ur5-sphere control step, compiled                {t_fast * 1e6:8.2f} us  = {t_fast / t_pin:5.2f}x "
          f"constraintDynamics (target <= 3x)")
    print(f"ur5-sphere control step, Pinocchio path          {t_slow * 1e6:8.2f} us  = {t_slow / t_pin:5.2f}x")
    walls = []
    for _ in range(3):
        r = simulate(arm, ctrl, q0, v0, 10.0, stabilization=stab)
        walls.append(r.info["wall_time"])
    w = statistics.median(walls)
    print(f"ur5-sphere simulate 10 s at 1 ms: {w:.3f} s median of 3 -> {10.0 / w:5.1f}x real time "
          f"(best {10.0 / min(walls):.1f}x; target >= 10x)")
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run([sys.executable, "-m", "conmech", "run", "ur5-sphere", "--no-plot", "--out", tmp, "--force"],
                       check=True, capture_output=True)
    print(f"`conmech run ur5-sphere --no-plot` whole command: {time.perf_counter() - t0:.2f} s")
    try:
        from conmech.examples.ur5_sphere_mujoco import run_case
    except ImportError:
        return
    from conmech.scenario import builtin

    for ctrl_name in (None, "raibert-craig"):
        run_case(builtin("ur5-sphere-mujoco", ["duration=0.1"]), ctrl_name)
        r, _, _, _ = run_case(builtin("ur5-sphere-mujoco"), ctrl_name)
        print(f"ur5-sphere-mujoco ({ctrl_name or 'geometric'}) 10 s at 1 ms: {r.info['wall_time']:.2f} s -> "
              f"{10.0 / r.info['wall_time']:5.1f}x real time")

if __name__ == "__main__":
    main()
