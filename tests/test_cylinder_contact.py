"""A flat tool on a cylinder (a line contact, 2 rows): the residual and the contact coordinates
against a pose built in closed form, rows and biases by finite differences on and off the
manifold, the compiled tree against the per-call path, the contact coordinates as a chart (finite
differences, compiled against per call, wrapping), eq. 22 on the Panda, and MuJoCo's line contact
read back as the constraint's multipliers."""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import conmech as cm  # noqa: E402
from conmech._jit import tree  # noqa: E402
from conmech.backends.frame_chart import FrameTaskChart  # noqa: E402
from conmech.backends.pinocchio import (  # noqa: E402
    FlatToolOnCylinder,
    PinocchioSystem,
    cylinder_parameters,
    load_example_robot,
)
from conmech.control.analysis import linear_error_response  # noqa: E402

FRAME = "panda_hand_tcp"
SEED = np.array([0.0, -0.14, 0.0, -2.23, 0.0, 2.09, -0.785])
COORDS = ["contact.theta", "contact.axial", "contact.lateral", "contact.yaw", "q2"]


@pytest.fixture(scope="module")
def panda():
    model = load_example_robot("panda")
    con = FlatToolOnCylinder(FRAME, (0.5, 0.0, 0.25), (0.0, 1.0, 0.0), 0.08)
    return model, con, PinocchioSystem(model, [con]), PinocchioSystem(model, [con], compiled=False)


def _pose(cyl, theta, axial, lateral, yaw, lift=0.0, tilt=0.0):
    """The tool pose at contact coordinates, built from the cylinder's frame (independent of the
    kernel): the tool plane tangent at theta (``lift`` [m] above it, tilted by ``tilt`` [rad] across
    the generator)."""
    c, a, e1 = cyl[:3], cyl[3:6], cyl[6:9]
    rho = cyl[9]
    e2 = np.cross(a, e1)
    er = np.cos(theta) * e1 + np.sin(theta) * e2
    et = np.cross(a, er)
    n = -er
    x = np.cos(yaw) * a + np.sin(yaw) * et
    R = np.column_stack((x, np.cross(n, x), n))
    if tilt:
        R = pin.AngleAxis(tilt, np.cross(n, a)).matrix() @ R
    return R, c + (rho + lift) * er + axial * a + lateral * et


def test_residual_and_contact_coordinates_of_a_pose_built_in_closed_form():
    cyl = cylinder_parameters((0.3, -0.2, 0.1), (1.0, 2.0, 0.5), 0.07)
    con = FlatToolOnCylinder(FRAME, (0.3, -0.2, 0.1), (1.0, 2.0, 0.5), 0.07)
    rng = np.random.default_rng(11)
    for _ in range(20):
        th, ax, lat, yaw = rng.uniform(-3.0, 3.0), rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.1), rng.uniform(-3, 3)
        vals = con.values(*_pose(cyl, th, ax, lat, yaw))
        assert np.abs(vals[:2]).max() < 1e-14
        assert np.abs(vals[2:] - (th, ax, lat, yaw)).max() < 1e-12
        lift = rng.uniform(0.001, 0.01)  # off the contact: the gap is the lift, the tilt is sin(tilt)
        assert con.values(*_pose(cyl, th, ax, lat, yaw, lift=lift))[0] == pytest.approx(lift, abs=1e-14)
        tilt = rng.uniform(-0.2, 0.2)  # the normal turned towards the axis direction: a_z = sin(tilt)
        assert con.values(*_pose(cyl, th, ax, 0.0, yaw, tilt=tilt))[1] == pytest.approx(np.sin(tilt), abs=1e-14)
    with pytest.raises(cm.ShapeError, match="R must be"):
        con.values(np.eye(3), np.zeros(2))
    with pytest.raises(ValueError, match="along the axis"):
        cylinder_parameters((0, 0, 0), (0, 0, 1), 0.1, zero=(0, 0, 2))
    with pytest.raises(ValueError, match="radius"):
        FlatToolOnCylinder(FRAME, (0, 0, 0), (0, 1, 0), -0.1)


@pytest.mark.parametrize("where", ["on", "off"])
def test_rows_and_biases_match_finite_differences_and_the_compiled_tree(panda, where):
    model, con, compiled, per_call = panda
    rng = np.random.default_rng(5 if where == "on" else 6)
    if where == "on":
        chart = FrameTaskChart(per_call, COORDS, seed=SEED)
        q = chart.psi(np.array([0.2, 0.04, 0.01, 0.3, 0.1]))
        assert np.abs(per_call.constraint_residual(q)).max() < 1e-12
    else:
        q = SEED + 0.3 * rng.standard_normal(7)
    v, a = rng.standard_normal(7), rng.standard_normal(7)
    t = per_call.terms(q, v)
    h = 1e-6
    Hd = (per_call.constraint_residual(q + h * v) - per_call.constraint_residual(q - h * v)) / (2 * h)
    assert np.abs(Hd - t.A @ v).max() < 1e-8 * max(1.0, np.abs(Hd).max())

    def rate(s):  # d/dt (A v) along q(s) = q + s v + s^2 a / 2
        return per_call.terms(q + s * v + 0.5 * s * s * a, v + s * a).A @ (v + s * a)

    Hdd = (rate(h) - rate(-h)) / (2 * h)
    assert np.abs(Hdd - (t.A @ a + t.b)).max() < 1e-7 * max(1.0, np.abs(Hdd).max())
    assert np.abs(t.b).max() > 0.1  # the bias matters here
    packed = compiled.tree_parameters()
    assert packed is not None
    n = model.nv
    M, hh, A, b, H = np.empty((n, n)), np.empty(n), np.empty((2, n)), np.empty(2), np.empty(2)
    tree.tree_terms(q, v, packed, M, hh, A, b)
    tree.tree_residual(q, packed, H)
    assert np.abs(A - t.A).max() < 1e-12 and np.abs(b - t.b).max() < 1e-11
    assert np.abs(H - per_call.constraint_residual(q)).max() < 1e-14


def test_contact_coordinates_as_a_chart(panda):
    model, con, compiled, per_call = panda
    chart = FrameTaskChart(per_call, COORDS, seed=SEED)
    assert chart.period == (2 * np.pi, None, None, 2 * np.pi, None)
    phi = np.array([0.25, 0.05, 0.01, 0.2, 0.1])
    q = chart.psi(phi)
    assert np.abs(chart.inverse(q) - phi).max() < 1e-12
    J = chart.jacobian(phi)
    assert np.abs(per_call.constraint_jacobian(q) @ J).max() < 1e-13
    h = 1e-5
    Jfd = np.column_stack([(chart.psi(phi + h * e) - chart.psi(phi - h * e)) / (2 * h) for e in np.eye(5)])
    assert np.abs(J - Jfd).max() < 1e-6 * np.abs(J).max()
    pd = np.array([0.3, -0.1, 0.05, 0.2, -0.1])
    jd = chart.jdot_phidot(phi, pd)
    jd_fd = (chart.jacobian(phi + h * pd) - chart.jacobian(phi - h * pd)) @ pd / (2 * h)
    assert np.abs(jd - jd_fd).max() < 1e-6 * np.abs(jd).max()
    # the controller's one compiled kernel (model terms and chart in one tree pass) agrees
    kernel, cp = FrameTaskChart(compiled, COORDS, seed=SEED).model_and_chart_kernel(compiled)
    n = model.nv
    out = [np.empty((n, n)), np.empty(n), np.empty(n), np.empty((2, n)), np.empty(2), np.empty(5), np.empty(5),
           np.empty((n, 5)), np.empty(n)]
    v = J @ pd
    assert kernel(q, v, compiled.tree_parameters(), cp, *out) == 0
    st = chart.evaluate(q, v)
    assert np.abs(out[5] - st.phi).max() < 1e-13 and np.abs(out[6] - st.phidot).max() < 1e-13
    assert np.abs(out[7] - st.J).max() < 1e-11 and np.abs(out[8] - st.jdot_phidot).max() < 1e-11
    # cond_max, 0 (a chart), then per coordinate: kind, index, frame block, cylinder
    assert cp.shape == (2 + 5 * (16 + tree.CYLINDER),)
    # psi wraps the angles: with theta measured from below, the top is theta = +-pi
    down = FlatToolOnCylinder(FRAME, (0.5, 0.0, 0.25), (0.0, 1.0, 0.0), 0.08, zero=(0.0, 0.0, -1.0))
    wrapped = FrameTaskChart(PinocchioSystem(model, [down], compiled=False), COORDS, seed=SEED)
    for th in (np.pi - 0.02, np.pi + 0.02, -np.pi + 0.05):
        got = wrapped.inverse(wrapped.psi(np.array([th, 0.02, 0.0, 0.1, 0.0])))
        assert abs((got[0] - th + np.pi) % (2 * np.pi) - np.pi) < 1e-12 and abs(got[0]) <= np.pi
    # a frame that happens to be called "contact" keeps its position coordinates
    named = model.copy()
    tcp = named.frames[named.getFrameId(FRAME)]
    named.addFrame(pin.Frame("contact", tcp.parentJoint, tcp.parentFrame, tcp.placement, pin.FrameType.OP_FRAME))
    arm = PinocchioSystem(named, [FlatToolOnCylinder(FRAME, (0.5, 0.0, 0.25), (0.0, 1.0, 0.0), 0.08)],
                          compiled=False)
    mixed = FrameTaskChart(arm, ["contact.x", "contact.axial", "contact.lateral", "contact.yaw", "q2"], seed=SEED)
    qm = mixed.psi(np.array([0.5, 0.0, 0.0, 0.0, 0.0]))
    assert abs(mixed.inverse(qm)[0] - 0.5) < 1e-12
    with pytest.raises(ValueError, match="theta, axial, lateral, yaw"):
        FrameTaskChart(per_call, ["contact.height", "contact.axial", "contact.lateral", "contact.yaw", "q2"])
    with pytest.raises(ValueError, match="offers no contact coordinates"):
        FrameTaskChart(per_call, ["contact3.theta", "contact.axial", "contact.lateral", "contact.yaw", "q2"])


def test_eq22_on_the_panda_on_the_cylinder():
    """On the exact model the chart error follows eq. 22 up to the zero-order hold (the deviation
    halves with the control period), the contact holds to round-off and the tool presses 5 N."""
    from conmech.scenario import builtin
    from conmech.scenario.build import simulate_scenario

    dev = {}
    for T in (1e-3, 5e-4):
        sc = builtin("panda-cylinder").with_overrides(["duration=1.0", f"control.period={T}"])
        res = simulate_scenario(sc)
        e, ed = res.signals["e"], res.signals["edot"]
        e_an, _ = linear_error_response(100.0, 20.0, e[0], ed[0], res.t)
        dev[T] = np.abs(e - e_an).max() / np.abs(e[0]).max()
        assert res.constraint_violation.max() < 1e-12
        assert res.lam[-1, 0] == pytest.approx(5.0, abs=0.01) and abs(res.lam[-1, 1]) < 1e-3
    assert dev[1e-3] < 1e-2  # measured 3.9e-3 (1.95e-3 at 0.5 ms)
    assert 0.4 < dev[5e-4] / dev[1e-3] < 0.6


def test_mujoco_line_contact_reads_as_the_constraints_multipliers():
    """MuJoCo's box on its cylinder: two contacts at the ends of the contact segment, and the wrench
    they give read back as (normal force, moment) of the constraint — here at rest under a known
    push (5 N along the normal through a point 2 cm along the axis from the tool origin: moment
    0.1 N m)."""
    mujoco = pytest.importorskip("mujoco")
    from conmech.backends.mujoco import CylinderObject

    obj = CylinderObject((0.0, 0.0, 0.0), (0.0, 1.0, 0.0), 0.08, 0.3)
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body()
    body.name = "tool"
    body.add_freejoint()
    g = body.add_geom()
    g.name = "tool"
    g.type, g.size, g.pos, g.mass = mujoco.mjtGeom.mjGEOM_BOX, [0.03, 0.03, 0.005], [0.0, 0.0, -0.005], 0.5
    g.condim, g.contype, g.conaffinity = 1, 1, 2
    obj.add_to(spec)
    spec.option.gravity = [0.0, 0.0, 0.0]
    m = spec.compile()
    d = mujoco.MjData(m)
    d.qpos[:7] = (0.0, 0.0, 0.0799, 0.0, 1.0, 0.0, 0.0)  # tool z down, its face on the top (0.1 mm in)
    push = np.array([0.0, 0.0, -5.0])
    for _ in range(6000):  # the push through (0, 0.02, z): it settles, tilted slightly
        d.qfrc_applied[:] = 0.0
        mujoco.mj_applyFT(m, d, push, np.zeros(3), d.xpos[1] + np.array([0.0, 0.02, 0.0]), 1, d.qfrc_applied)
        mujoco.mj_step(m, d)
        d.qvel[:] *= 0.99
    mujoco.mj_forward(m, d)  # the contact forces under the push
    assert d.ncon == 2
    tool = m.geom("tool").id
    R, p = d.xmat[1].reshape(3, 3), d.xpos[1]
    f6, W = np.zeros(6), np.zeros(6)
    for i in range(d.ncon):
        c = d.contact[i]
        mujoco.mj_contactForce(m, d, i, f6)
        F = c.frame.reshape(3, 3).T @ f6[:3] * (1 if c.geom2 == tool else -1)  # on the tool
        W[:3] += F
        W[3:] += np.cross(c.pos - p, F)
    lam, H, _ = obj.reading(R, p, np.zeros(6), np.concatenate((R.T @ W[:3], R.T @ W[3:])), 0.0, None, None)
    assert lam[0] == pytest.approx(5.0, rel=1e-3)
    assert lam[1] == pytest.approx(0.1, rel=2e-2)  # measured 0.0989: the soft contact tilts the tool 2.6 mrad
    assert -3e-4 < H[0] < 0.0 and abs(H[1]) < 1e-2  # a soft contact: 0.12 mm of penetration measured


def test_the_mujoco_plant_on_a_cylinder_reads_the_constraint(panda):
    """The MuJoCo plant's reading on a cylinder: at a configuration on conmech's manifold the gap
    and tilt are conmech's (MuJoCo and Pinocchio place the tool frame alike), two rows, and under
    the arm's weight held by the contact the normal force is positive."""
    pytest.importorskip("mujoco")
    from conmech.backends.mujoco import CylinderObject, FlatTool, MujocoPlant

    model, con, _, per_call = panda
    plant = MujocoPlant("panda", FlatTool(FRAME, 0.03), CylinderObject((0.5, 0.0, 0.25), (0.0, 1.0, 0.0), 0.08))
    assert plant.k == 2
    chart = FrameTaskChart(per_call, COORDS, seed=SEED)
    q = chart.psi(np.array([0.1, 0.03, 0.0, 0.2, 0.0]))
    plant.reset(q, np.zeros(7))
    c = plant.contact()
    assert c.lam.shape == (2,) and c.residual.shape == (2,) and c.residual_rate.shape == (2,)
    assert np.abs(c.residual).max() < 1e-9
    assert plant.describe()["cylinder"]["radius"] == 0.08
    plant.advance(np.zeros(7), 20)  # unactuated: the arm falls onto the cylinder
    c = plant.contact()
    assert c.n_contacts >= 1 and c.lam[0] > 0.0 and c.residual[0] < 0.0
