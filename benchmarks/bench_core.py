"""conmech.constrained_dynamics and conmech.projections beside an explicit-inverse numpy
reference and ``pinocchio.constraintDynamics`` (the yardstick), all in one process.

Rows, per (n, k): the public validated call on one state; the eq. 4 kernel called directly
(``constrained_accel`` with a workspace: what the simulator runs per stage); the public call
with a dependent row and ``on_dependent="min_norm"`` (k + 1 rows); ``projections``; the batched
calls per state (B = 10,000). Columns: conmech, the numpy reference (explicit inverses), and
the ratio conmech / ``constraintDynamics`` (UR5, 3-D point constraint) timed in the same run.

Run: ``python benchmarks/bench_core.py [--quick]`` (the Pinocchio column needs the 'pinocchio'
extra; without it the ratio column is empty).
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import warnings

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
import conmech as cm  # noqa: E402
from _timing import median_time  # noqa: E402
from conmech.dynamics.constrained import constrained_accel  # noqa: E402
from conmech.linalg import default_rcond, workspace  # noqa: E402

SIZES = [(2, 1), (6, 1), (6, 3), (7, 6), (38, 6)]


def problem(rng, n, k, batch=()):
    X = rng.normal(size=batch + (n, n))
    M = X @ np.swapaxes(X, -1, -2) + n * np.eye(n)
    A = rng.normal(size=batch + (k, n))
    return M, rng.normal(size=batch + (n,)), A, rng.normal(size=batch + (k,)), rng.normal(size=batch + (n,))


def ref_dynamics(M, h, A, b, tau):
    Minv = np.linalg.inv(M)
    AT = np.swapaxes(A, -1, -2)
    Lam = np.linalg.inv(A @ Minv @ AT)
    lam = np.einsum("...ij,...j->...i", Lam, -b + np.einsum("...ij,...j->...i", A @ Minv, h - tau))
    qdd = np.einsum("...ij,...j->...i", Minv, tau - h + np.einsum("...ij,...j->...i", AT, lam))
    return qdd, lam


def ref_projections(M, A):
    Minv = np.linalg.inv(M)
    AT = np.swapaxes(A, -1, -2)
    Lam = np.linalg.inv(A @ Minv @ AT)
    n = M.shape[-1]
    return np.eye(n) - AT @ Lam @ A @ Minv, np.eye(n) - Minv @ AT @ Lam @ A


def pinocchio_yardstick(min_time):
    """Seconds per ``pinocchio.constraintDynamics`` call (UR5, 3-D point constraint), or None."""
    try:
        import pinocchio as pin

        from conmech.backends.pinocchio import load_example_robot
    except ImportError:
        return None
    model = load_example_robot("ur5")
    data = model.createData()
    f = model.frames[model.getFrameId("tool0")]
    cms = [pin.RigidConstraintModel(pin.ContactType.CONTACT_3D, model, f.parentJoint, f.placement,
                                    pin.ReferenceFrame.LOCAL)]
    cds = [c.createData() for c in cms]
    pin.initConstraintDynamics(model, data, cms, cds)
    settings = pin.ProximalSettings(1e-12, 0.0, 1)
    rng = np.random.default_rng(0)
    q = pin.randomConfiguration(model)
    v, tau = rng.normal(size=6), rng.normal(size=6)
    return median_time(lambda: pin.constraintDynamics(model, data, q, v, tau, cms, cds, settings), min_time=min_time)


def main(argv=None):
    p = argparse.ArgumentParser()
    p.add_argument("--quick", action="store_true", help="fewer repetitions, B = 1000")
    args = p.parse_args(argv)
    B = 1000 if args.quick else 10_000
    mt = 0.05 if args.quick else 0.3
    rng = np.random.default_rng(0)
    print(f"# machine: {platform.machine()} {platform.processor() or ''} cpus={os.cpu_count()} "
          f"python {platform.python_version()} numpy {np.__version__} backend {cm.backend()}")
    t_pin = pinocchio_yardstick(mt)
    if t_pin:
        print(f"# pinocchio.constraintDynamics (UR5, 3-D), same run: {t_pin * 1e6:.2f} us")
    print(f"{'case':38s} {'conmech':>12s} {'numpy ref':>12s} {'/ref':>6s} {'/pin':>6s}")
    rows = []
    for n, k in SIZES:
        M, h, A, b, tau = problem(rng, n, k)
        r = cm.constrained_dynamics(M, h, A, b, tau)
        q2, _ = ref_dynamics(M, h, A, b, tau)
        assert np.allclose(r.qdd, q2, rtol=1e-8, atol=1e-8)
        ws, qdd, lam, rc = workspace(n, k), np.empty(n), np.empty(k), default_rcond(n, k)
        kern = constrained_accel.compiled if cm.backend() == "numba" else constrained_accel
        A_dep, b_dep = np.vstack([A, A[:1]]), np.append(b, b[0])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", cm.RankDeficiencyWarning)
            cm.constrained_dynamics(M, h, A_dep, b_dep, tau, on_dependent="min_norm")

            def min_norm():
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", cm.RankDeficiencyWarning)
                    return cm.constrained_dynamics(M, h, A_dep, b_dep, tau, on_dependent="min_norm")

            cases = [
                (f"dynamics          ({n:2d},{k}) single", lambda: cm.constrained_dynamics(M, h, A, b, tau),
                 lambda: ref_dynamics(M, h, A, b, tau), 1),
                (f"dynamics kernel   ({n:2d},{k}) single",
                 lambda: kern(M, h, A, b, tau, rc, False, ws, qdd, lam), lambda: ref_dynamics(M, h, A, b, tau), 1),
                (f"dynamics min_norm ({n:2d},{k + 1}) single", min_norm, lambda: ref_dynamics(M, h, A, b, tau), 1),
                (f"projections       ({n:2d},{k}) single", lambda: cm.projections(M, A),
                 lambda: ref_projections(M, A), 1),
            ]
            Mb, hb, Ab, bb, taub = problem(rng, n, k, (B,))
            cases += [
                (f"dynamics          ({n:2d},{k}) B={B}", lambda: cm.constrained_dynamics(Mb, hb, Ab, bb, taub),
                 lambda: ref_dynamics(Mb, hb, Ab, bb, taub), B),
                (f"batched dyn + P_w ({n:2d},{k}) B={B}",
                 lambda: cm.batched_constrained_dynamics(Mb, hb, Ab, bb, taub),
                 lambda: (ref_dynamics(Mb, hb, Ab, bb, taub), ref_projections(Mb, Ab)), B),
                (f"projections       ({n:2d},{k}) B={B}", lambda: cm.projections(Mb, Ab),
                 lambda: ref_projections(Mb, Ab), B),
            ]
            for name, f, g, per in cases:
                tc = median_time(f, min_time=mt) / per
                tr = median_time(g, min_time=mt) / per
                rows.append((name, tc, tr))
                ratio_pin = f"{tc / t_pin:6.2f}" if t_pin and per == 1 else "      "
                print(f"{name:38s} {tc * 1e6:10.3f}us {tr * 1e6:10.3f}us {tc / tr:6.2f} {ratio_pin}", flush=True)
    return rows


if __name__ == "__main__":
    main()
