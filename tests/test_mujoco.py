"""MuJoCo as the plant (issue 7): the URDF import checked against Pinocchio, the contact
reading against MuJoCo's own generalized constraint force, and a short closed-loop run of
the unchanged ur5-sphere controller on the soft contact."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

import conmech as cm  # noqa: E402
from conmech.backends.mujoco import (  # noqa: E402
    FlatTool,
    MujocoPlant,
    SphereObject,
    load_example_robot_spec,
    mass_matrix,
)
from conmech.backends.pinocchio import load_example_robot  # noqa: E402
from conmech.control.analysis import linear_error_response  # noqa: E402
from conmech.errors import ChartDomainError  # noqa: E402
from conmech.examples.ur5_sphere import ur5_scenario  # noqa: E402
from conmech.scenario import builtin  # noqa: E402
from conmech.simulation import EnginePlant  # noqa: E402

FRAMES = {"ur5": "tool0", "panda": "panda_hand_tcp"}

#: The shipped ur5-sphere-mujoco scenario: the sphere [m], the gains and lambda_d [N] below come from it.
SC = builtin("ur5-sphere-mujoco")
CENTER, RHO = SC.array("constraints[0].center"), SC["constraints[0].radius"]
KP, KV, LAM_D = SC["controller.kp"], SC["controller.kv"], SC["force.newtons"][0]
GAP = SC["task.gap_tolerance"]  # m: the chart's tolerance for the soft contact


@pytest.mark.parametrize("robot", ["ur5", "panda"])
def test_imported_urdf_matches_pinocchio(robot):
    """Mass matrix, gravity torque and tool-frame pose agree with Pinocchio at random q."""
    m = load_example_robot_spec(robot).compile()
    d = mujoco.MjData(m)
    pm = load_example_robot(robot)
    pd = pm.createData()
    fid, bid = pm.getFrameId(FRAMES[robot]), m.body(FRAMES[robot]).id
    assert m.nv == pm.nv
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = rng.uniform(-2.5, 2.5, pm.nq)
        Mm = mass_matrix(m, d, q)
        Mp = pin.crba(pm, pd, q)
        assert np.abs(Mm - Mp).max() <= 1e-9 * np.abs(Mp).max()
        g = pin.computeGeneralizedGravity(pm, pd, q)
        assert np.abs(d.qfrc_bias - g).max() <= 1e-9 * max(1.0, np.abs(g).max())
        pin.framesForwardKinematics(pm, pd, q)
        assert np.abs(d.xpos[bid] - pd.oMf[fid].translation).max() < 1e-12
        assert np.abs(d.xmat[bid].reshape(3, 3) - pd.oMf[fid].rotation).max() < 1e-12


@pytest.fixture(scope="module")
def scenario():
    return ur5_scenario(gap_tolerance=GAP)


def _pressed_plant(scenario, steps=200):
    arm, chart, ctrl, q0, v0 = scenario
    plant = MujocoPlant("ur5", FlatTool("tool0"), SphereObject(CENTER, RHO))
    plant.reset(q0, v0)
    tm = arm.terms(q0, v0)
    tau = tm.N + tm.C - tm.A[0] * LAM_D  # gravity compensation and a push of LAM_D along the normal
    for _ in range(steps):
        plant.advance(tau, 2)
    return plant, arm


def test_contact_reading_matches_mujoco_constraint_force(scenario):
    """The generalized contact force sum J_c^T F_c equals qfrc_constraint (the contact is the only
    constraint), the normal force is the pushing multiplier of FlatToolOnSphere (A^T lam, rigid-contact
    model), and the gap is a small penetration."""
    plant, arm = _pressed_plant(scenario)
    c = plant.contact()
    assert c.n_contacts == 1 and c.lam.shape == (1,)
    assert abs(c.lam[0] - LAM_D) < 0.02 * LAM_D
    np.testing.assert_allclose(c.force, plant.data.qfrc_constraint, atol=1e-9)
    q, v = plant.state()
    A = arm.terms(q, v).A
    np.testing.assert_allclose(c.force, A[0] * c.lam[0], atol=1e-3 * np.abs(c.force).max())
    assert -1e-4 < c.residual[0] < 0.0  # penetration of a few micrometres
    assert abs(c.residual_rate[0]) < 1e-3
    # the wrench's force is along the sphere normal at the contact, pushing the tool away
    n_out = -plant.data.xmat[plant.model.body("tool0").id].reshape(3, 3)[:, 2]
    np.testing.assert_allclose(c.wrench[:3], c.lam[0] * n_out, atol=1e-3 * LAM_D)


def test_gap_and_its_rate_match_the_pinocchio_constraint(scenario):
    """The plant's gap H and dH/dt (MuJoCo kinematics) equal FlatToolOnSphere's residual and A v
    (Pinocchio kinematics) at states off the sphere with random velocities."""
    arm, _, _, q0, _ = scenario
    plant = MujocoPlant("ur5", FlatTool("tool0"), SphereObject(CENTER, RHO))
    rng = np.random.default_rng(4)
    for _ in range(5):
        q, v = q0 + rng.normal(size=6) * 1e-3, rng.normal(size=6)
        plant.reset(q, v)
        c = plant.contact()
        np.testing.assert_allclose(c.residual, arm.constraint_residual(q), atol=1e-12)
        np.testing.assert_allclose(c.residual_rate, arm.constraint_jacobian(q) @ v, atol=1e-12)


def test_plant_validates_its_settings():
    with pytest.raises(ValueError, match="timeconst"):
        MujocoPlant("ur5", sphere=SphereObject(CENTER, RHO, solref=(0.0005, 1.0)), timestep=5e-4)
    with pytest.raises(ValueError, match="solimp"):
        SphereObject(CENTER, RHO, solimp=(0.9, 1.5, 0.001, 0.5, 2.0))
    with pytest.raises(KeyError, match="not a body"):
        MujocoPlant("ur5", tool=FlatTool("no_such_link"))
    plant = MujocoPlant("ur5", joint_damping=0.3)
    assert isinstance(plant, EnginePlant)
    again = mujoco.MjModel.from_xml_string(plant.mjcf())  # the exported MJCF is the same plant
    assert again.nv == 6 and again.ngeom == plant.model.ngeom and np.allclose(again.dof_damping, 0.3)
    assert again.geom("object").condim == 1 and np.allclose(again.geom("object").solref, plant.sphere.solref)
    assert plant.steps_per_period(2e-3) == 4
    with pytest.raises(ValueError, match="whole multiple"):
        plant.steps_per_period(7e-4)
    with pytest.raises(cm.ShapeError):
        plant.reset(np.zeros(5), np.zeros(6))
    with pytest.raises(cm.NonFiniteError, match="v"):
        plant.reset(np.zeros(6), np.array([0.0, np.nan, 0, 0, 0, 0]))


def test_chart_gap_tolerance_is_the_normal_projection(scenario):
    """Off the sphere the eta-chart equals eta of the pose moved along the tool normal onto the
    sphere; beyond gap_tolerance it raises."""
    _, chart, _, q0, _ = scenario
    contact = chart.contact
    q7, _, _, _ = chart.tool_kinematics(q0, np.zeros(6))
    eta0 = contact.inverse(q7)
    R = cm.geometry.se3.quat_to_rot(q7[3:])
    for gap in (-1e-4, 2e-3):
        moved = q7.copy()
        moved[:3] -= gap * R[:, 2]  # along -z of the tool: away from the sphere for gap > 0
        np.testing.assert_allclose(contact.inverse(moved), eta0, atol=1e-12)
    far = q7.copy()
    far[:3] -= 1e-2 * R[:, 2]
    with pytest.raises(ChartDomainError, match="gap_tolerance"):
        contact.inverse(far)


def test_same_controller_on_both_plants_and_contact_is_kept():
    """The ur5-sphere controller object runs unchanged on conmech's plant and on MuJoCo; on MuJoCo
    (1 s) the contact is kept at every sample and the normal-force error stays bounded."""
    arm, chart, ctrl, q0, v0 = ur5_scenario(gap_tolerance=GAP)
    plant = MujocoPlant("ur5", FlatTool("tool0"), SphereObject(CENTER, RHO))
    res = cm.simulate(plant, ctrl, q0, v0, 1.0)
    assert res.info["integrator"] == "engine" and res.info["engine_steps_per_period"] == 2
    assert np.all(res.signals["plant_contacts"] >= 1) and np.all(res.lam[:, 0] > 0)
    fe = np.abs(res.lam[:, 0] - LAM_D)
    assert fe[res.t >= 0.5].max() < 0.05 * LAM_D
    assert np.sqrt(np.mean(fe[res.t >= 0.5] ** 2)) < 0.02 * LAM_D
    assert res.constraint_violation.max() < 1e-4  # |gap|: micrometres of penetration
    e, ed = res.signals["e"], res.signals["edot"]
    e_an, _ = linear_error_response(KP, KV, e[0], ed[0], res.t)  # eq. 22 of the rigid-contact model
    assert np.abs(e - e_an).max() < 0.02 * np.abs(e[0]).max()
    own = cm.simulate(arm, ctrl, q0, v0, 0.2)  # the same object on conmech's rigid-contact plant
    assert own.constraint_violation.max() < 1e-10
    np.testing.assert_allclose(own.lam[-1, 0], LAM_D, atol=1e-3)


def test_mujoco_example_metrics_and_slower_periods():
    from conmech.examples.ur5_sphere_mujoco import run_case
    from conmech.scenario import builtin

    res, m, _, _ = run_case(builtin("ur5-sphere-mujoco", ["control.period=0.004", "duration=0.4"]))
    assert res.info["engine_steps_per_period"] == 8 and res.t.shape[0] == 101
    assert m["contact_loss_events"] == 0 and m["penetration_max"] < 1e-4
    assert m["normal_force_error_rms_after_transient"] < 0.1 * LAM_D


@pytest.mark.slow
def test_the_robustness_sweep_on_mujoco_reports_rows_and_failures(tmp_path):
    """The shipped sweep's machinery on two short cases: the nominal one and one where the model's
    50 % extra weight lifts the tool off the sphere (a failure is a row with its time, not a crash);
    the baseline "none" runs one controller per row, the grid's."""
    pytest.importorskip("distributed")
    from conmech.sweep import sweep

    res = sweep("ur5-sphere-mujoco-sweep", cases=[("nominal", []), ("mass +50%", ["mismatch.model_mass_scale=1.5"])],
                seeds=1, duration=1.0, scheduler="serial", out=tmp_path, plot=False)
    rows = res.rows
    assert [(r["case"], r["controller.kind"]) for r in rows] == [("nominal", "hybrid"), ("nominal", "raibert-craig"),
                                                                 ("mass +50%", "hybrid"),
                                                                 ("mass +50%", "raibert-craig")]
    assert rows[0]["status"] == "ok" and rows[0]["contact_loss_events"] == 0
    assert "raibert_craig.normal_force_error_rms_after_transient" not in rows[0]  # no baseline run
    assert rows[2]["status"] == "failed" and "ChartDomainError" in rows[2]["error"] and "at t = " in rows[2]["error"]
    assert res.headline()[0] == "normal_force_error_rms_after_transient"
    # each row is the full example run with the same overrides
    from conmech.examples import run_example

    direct = run_example("ur5-sphere-mujoco", duration=1.0, overrides=["baseline=none", "controller.kind=raibert-craig",
                                                                      "task.offset_spread=[0.01, 0.01, 0.001, 0.001, "
                                                                      "0.02]", "seed=0", "sensor.seed=0"]).metrics
    assert rows[1]["normal_force_error_rms_after_transient"] == direct["normal_force_error_rms_after_transient"]
    table = (tmp_path / "summary.md").read_text()
    assert table.count("\n| ") == 4 and f"{len(res.failed)} of 4 runs failed." in table


def test_plant_mass_scale_scales_the_plant_and_not_the_controller():
    """``plant.mass_scale``: the real robot heavier than the URDF the controller's model is built
    from — MuJoCo's joint-space inertia (and conmech's plant's) times the scale, the model's not."""
    from conmech.backends.mujoco import mass_matrix as dense_mass_matrix
    from conmech.scenario import builtin
    from conmech.scenario.build import build

    def mass_matrix(plant, q):
        return dense_mass_matrix(plant.model, plant.data, q)

    nominal = build(builtin("ur5-sphere-mujoco"))
    heavy = build(builtin("ur5-sphere-mujoco", ["plant.mass_scale=1.2"]))
    M1, M2 = mass_matrix(nominal.plant, nominal.q0), mass_matrix(heavy.plant, nominal.q0)
    np.testing.assert_allclose(M2, 1.2 * M1, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(heavy.model.dynamics_terms(nominal.q0, nominal.v0).M,
                                  nominal.model.dynamics_terms(nominal.q0, nominal.v0).M)
    own = build(builtin("ur5-sphere", ["plant.mass_scale=1.2"]))
    base = build(builtin("ur5-sphere"))
    np.testing.assert_allclose(own.plant.dynamics_terms(base.q0, base.v0).M,
                               1.2 * base.plant.dynamics_terms(base.q0, base.v0).M, rtol=1e-12)
    with pytest.raises(ValueError, match="mass_scale must be a positive number"):
        type(nominal.plant)("ur5", mass_scale=0.0)


@pytest.mark.slow
def test_metric_sweep_on_mujoco_position_blind_to_the_metric_and_the_oracle_equals_m():
    """`ur5-metric-sweep`'s claims on a 1 s stretch (stiff gains, the model 10 % light): the
    surface position error is the same for every metric (eq. 22 does not see W), and the plant's
    inertia as W gives the model's P_w (a uniform mass error only scales M) — the same run."""
    from conmech.examples.ur5_sphere_mujoco import run_case
    from conmech.sweep import plan

    assert len(plan("ur5-metric-sweep").runs) == 2 * 5 * 5  # gains x mass errors x metrics
    over = ["controller.kp=400.0", "controller.kv=40.0", "controller.ki=10.0", "mismatch.model_mass_scale=0.9",
            "duration=1.0", "baseline='none'"]
    sc = builtin("ur5-sphere-mujoco", over)
    m = {w: run_case(sc.with_overrides([f"controller.metric={w!r}"]))[1] for w in ("model", "identity", "plant")}
    pos = {w: v["surface_position_error_rms_after_transient"] for w, v in m.items()}
    force = {w: v["normal_force_error_rms_after_transient"] for w, v in m.items()}
    assert abs(pos["identity"] - pos["model"]) <= 1e-3 * pos["model"], pos
    assert abs(force["plant"] - force["model"]) <= 1e-6 * force["model"], force
    assert abs(force["identity"] - force["model"]) > 0.1 * force["model"], force  # W does change the force


FREE_SCENE = """<mujoco><option timestep="0.0005" integrator="RK4" gravity="0 0 -9.81"/><worldbody>
<body name="base"><body name="arm" pos="0 0 0.5"><joint name="j" type="hinge" axis="0 1 0"/>
<inertial pos="0.1 0 0" mass="1" diaginertia="0.01 0.02 0.03"/></body></body>
<body name="obj"><freejoint name="obj_free"/><inertial pos="0.05 -0.02 0.03" mass="2" diaginertia="0.1 0.2 0.3"/>
</body></worldbody></mujoco>"""


def test_a_free_joint_on_mujoco_in_pinocchios_conventions():
    """MjcfPlant with a free joint (a hinge arm and a free body with an offset centre of mass):
    MuJoCo's accelerations under torques that include a force and a torque on the free body (in its
    axes) equal Pinocchio's ABA of the same file (read through pinocchio_mjcf) at fast spins (the
    ``w x v_lin`` term of the conversion is 0.1-1 of |qdd| here); 0.1 s under a held body-frame
    force stays on conmech's own plant (RK4 on both); the scene builders refuse a placed free body
    and list the free bodies; GraspController without a chart refuses passive coordinates that
    are not one free flyer."""
    from conmech.backends.mjcf import pinocchio_mjcf
    from conmech.backends.mujoco import MjcfPlant, qpos_from_pinocchio
    from conmech.backends.pinocchio import PinocchioSystem, model_from_mjcf

    plant = MjcfPlant(FREE_SCENE)
    model = model_from_mjcf(pinocchio_mjcf(FREE_SCENE))
    system = PinocchioSystem(model)
    assert (plant.nq, plant.n) == (model.nq, model.nv) == (8, 7) and system.free_bodies == ((1, 1),)
    assert plant.coordinate_names == ("j",) + tuple(f"obj_free[{i}]" for i in range(6))
    rng = np.random.default_rng(4)
    data = model.createData()
    for _ in range(4):
        q = pin.randomConfiguration(model, -np.ones(8), np.ones(8))
        v, tau = 3.0 * rng.normal(size=7), rng.normal(size=7)
        ref = pin.aba(model, data, q, v, tau)
        spin = np.linalg.norm(np.cross(v[4:7], v[1:4]))
        assert spin > 0.1 * np.abs(ref).max()
        assert np.abs(plant.acceleration(q, v, tau) - ref).max() < 1e-10 * np.abs(ref).max()
        qpos = qpos_from_pinocchio(plant.model, q)
        assert np.abs(qpos[[4, 5, 6, 7]] - q[[7, 4, 5, 6]]).max() < 1e-15
    q0 = pin.randomConfiguration(model, -np.ones(8), np.ones(8))
    v0 = np.array([0.5, 0.2, -0.1, 0.3, 1.0, -2.0, 1.5])
    for held, tol in ((np.array([0.5, 0.0, 0.0, 0.0, 0.1, 0.0, -0.2]), 1e-10),  # a torque on the body
                      (np.array([0.0, 3.0, -1.0, 2.0, 0.1, 0.0, -0.2]), 1e-5)):  # and a force, in its axes
        # (MuJoCo holds a free joint's force in world axes over each of its steps: the force is turned
        # at every 0.5 ms step, 3.1e-6 m measured; conmech's plant turns it with the body continuously)
        runs = [cm.simulate(p, lambda t, q, v, meas, f=held: f, q0, v0, 0.1, control_period=1e-3)
                for p in (plant, system)]
        assert np.abs(runs[0].q - runs[1].q).max() < tol and np.abs(runs[0].v - runs[1].v).max() < 20 * tol
    with pytest.raises(cm.ShapeError, match="every free joint's 7 entries"):
        qpos_from_pinocchio(plant.model, q0[:5])
    with pytest.raises(cm.NonFiniteError, match="not a rotation"):
        qpos_from_pinocchio(plant.model, np.zeros(8))
    with pytest.raises(ValueError, match="free body 'obj' has \\['pos'\\]"):
        pinocchio_mjcf(FREE_SCENE.replace('<body name="obj">', '<body name="obj" pos="0 0 1">'))
    from conmech.control.grasp import GraspController
    from conmech.control.reference import ConstantReference

    with pytest.raises(ValueError, match="free flyer at the world's origin"):
        GraspController(system, None, 1.0, 2.0, ConstantReference(np.zeros(3)), internal_force=np.zeros(0),
                        actuated=[0, 4, 5, 6])
