"""Tutorial: your own SymPy model under the hybrid position/force controller.

A 1 kg point mass is held on the paraboloid z = (x^2 + y^2) / 2 [m]. It traces a circle of radius
0.3 m about the vertex (period 4 s) while pressing on the surface with lambda_d = 15 N per unit of
|grad H| (about 15.7 N on the circle, where |grad H| = sqrt(1 + r^2) = 1.044). Run it with
``python docs/tutorials/paraboloid.py``; docs/tutorials/paraboloid.md walks through it. The same
run as a scenario file is docs/tutorials/paraboloid.toml (``conmech run docs/tutorials/paraboloid.toml``),
which takes the model from :func:`model` below.
"""

import numpy as np
import sympy as sp

import conmech as cm
from conmech.control.reference import FunctionReference
from conmech.dynamics.chart import SymbolicChart


def model(m: float = 1.0, g: float = 9.81):
    """The point mass on the paraboloid and a chart of the surface: ``(system, chart)``."""
    # 1. The model: energies and the holonomic constraint H(q) = 0, as SymPy expressions
    x, y, z = sp.symbols("x y z", real=True)
    xd, yd, zd = sp.symbols("xd yd zd", real=True)
    system = cm.SymbolicSystem([x, y, z], [xd, yd, zd], kinetic=m / 2 * (xd**2 + yd**2 + zd**2),
                               potential=m * g * z, holonomic=[z - (x**2 + y**2) / 2],
                               name="point mass on a paraboloid")
    # 2. A chart of the constraint manifold: phi = (u, v) -> q = (u, v, (u^2 + v^2) / 2), and its inverse
    u, v = sp.symbols("u v", real=True)
    chart = SymbolicChart([u, v], [u, v, (u**2 + v**2) / 2], q=[x, y, z], inverse=[x, y],
                          name="(x, y) of the paraboloid")
    return system, chart


def main():
    """Steps 3-5: the task, the controller and the simulation; returns the SimulationResult."""
    system, chart = model()
    # 3. The task: a circle in the chart coordinates, with its first and second derivatives
    R, w = 0.3, 2 * np.pi / 4.0
    ref = FunctionReference(lambda t: R * np.array([np.cos(w * t), np.sin(w * t)]),
                            lambda t: R * w * np.array([-np.sin(w * t), np.cos(w * t)]),
                            lambda t: -R * w**2 * np.array([np.cos(w * t), np.sin(w * t)]))
    # 4. The controller (eq. 20): position gains on the chart, a force integral on lambda
    ctrl = cm.HybridPositionForceController(system, chart, Kp=25.0, Kv=10.0, KI=2.0, reference=ref, lam_d=[15.0])
    # 5. Start on the surface, 5 cm off the circle, at rest; simulate 8 s at 1 ms
    phi0 = ref(0.0).pos + np.array([0.05, 0.0])
    return cm.simulate(system, ctrl, chart.psi(phi0), np.zeros(3), 8.0)


if __name__ == "__main__":
    res = main()
    m_ = res.metrics()
    normal = res.lam[:, 0] * np.sqrt(1 + res.q[:, 0] ** 2 + res.q[:, 1] ** 2)  # lambda |grad H| [N]
    print(f"position error after 8 s: {m_['position_error_final']:.2e} m")
    print(f"force error after 8 s:    {m_['force_error_final']:.2e} (lambda units)")
    print(f"normal force at the end:  {normal[-1]:.2f} N")
    print(f"max |H(q)|:               {m_['constraint_violation_max']:.1e} m")
