"""Scenario files: the schema and its errors (key and line), overrides, the shipped files, the
generic runner, and the newton <-> lambda helper."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import conmech as cm
from conmech import scenario as S
from conmech.control.reference import HarmonicReference
from conmech.examples import names, run_example
from conmech.scenario.build import build, simulate_scenario

ROOT = Path(__file__).parents[1]

GOOD = """\
name = "mine"
duration = 0.2

[system]
model = "ellipse-robot"
parameters = { m1 = 1.0, m2 = 1.0, x0 = 2.0, y0 = 1.0 }

[task]
chart = "x"
start = [0.5]

[reference]
kind = "constant"
value = [0.4]

[force]
lambda = [1.0]

[controller]
kind = "hybrid"
kp = 3.0
kv = 3.4
ki = 1.0
"""


def _error(text: str, **kw) -> S.ScenarioError:
    with pytest.raises(S.ScenarioError) as info:
        S.loads(text, source="mine.toml", **kw)
    return info.value


def test_errors_name_the_key_its_line_and_what_is_allowed():
    e = _error(GOOD.replace("kp = 3.0", "kp = -3.0"))
    assert e.key == "controller.kp" and e.line == 21
    assert "mine.toml, line 21: controller.kp = -3.0: must be >= 0" in str(e)
    e = _error(GOOD.replace("kp = 3.0", "kq = 3.0"))
    assert e.line == 21 and "controller.kq is not a scenario key" in str(e) and "kp, kv" in str(e)
    e = _error(GOOD.replace("duration = 0.2", 'duration = "ten"'))
    assert e.line == 2 and "must be a number" in str(e)
    e = _error(GOOD.replace('kind = "constant"', 'kind = "circle"'))
    assert e.line == 13 and "'harmonic'" in str(e)
    e = _error(GOOD.replace('model = "ellipse-robot"', 'model = "ellipse-robot"\nrobot = "ur5"'))
    assert e.key == "system.robot" and "give one of" in str(e)
    e = _error(GOOD.replace("[task]", "[task\n"))
    assert "not valid TOML" in str(e) and e.line is not None
    e = _error(GOOD + "\n[[constraints]]\nkind = \"flat-tool-on-sphere\"\nradius = 0.0\n")
    assert e.key == "constraints[0].radius" and e.line == 27 and "must be > 0 [m]" in str(e)


def test_a_file_naming_an_example_may_use_only_that_examples_keys():
    text = S.builtin_text("ellipse") + "\n[sensor]\nnoise = 0.1\n"
    e = _error(text)
    assert "sensor.noise is not used by example 'ellipse'" in str(e) and "conmech show ellipse" in str(e)
    e = _error(S.builtin_text("ellipse").replace("kv = ", "kvv = "))
    assert "its keys here: ki, kind, kp, kv" in str(e)
    # an example-specific section keeps its shipped type
    sc = S.builtin("ellipse-compare")
    with pytest.raises(S.ScenarioError, match="must be a list of rows"):
        sc.with_overrides(["compare.transforms.scale=3"])


def test_overrides_are_typed_validated_and_recorded():
    assert S.parse_override("controller.kp=20") == ("controller.kp", 20)
    assert S.parse_override("reference.offset=[0.1, 0.2]") == ("reference.offset", [0.1, 0.2])
    assert S.parse_override("plant.kind=mujoco") == ("plant.kind", "mujoco")  # a bare word is a string
    assert S.parse_override("output.plot=false") == ("output.plot", False)
    with pytest.raises(S.ScenarioError, match="KEY=VALUE"):
        S.parse_override("controller.kp")
    with pytest.raises(S.ScenarioError, match="not a dotted key"):
        S.parse_override("controller..kp=1")
    sc = S.loads(GOOD).with_overrides(["controller.kp=20", "control.period=0.002"])
    assert sc["controller.kp"] == 20 and sc["control.period"] == 0.002
    assert sc.overrides == ("controller.kp=20", "control.period=0.002")
    with pytest.raises(S.ScenarioError, match=r"--set controller.kv=-1: controller.kv = -1: must be >= 0"):
        sc.with_overrides(["controller.kv=-1"])
    with pytest.raises(S.ScenarioError, match="has no entry 0"):
        sc.with_overrides(["constraints[0].radius=0.2"])
    text = GOOD + "\n[[constraints]]\nkind = \"flat-tool-on-sphere\"\nradius = 0.1\n"
    assert S.loads(text).with_overrides(["constraints[0].radius=0.2"])["constraints[0].radius"] == 0.2
    # the scenario is immutable; to_toml() writes what ran and loads back to the same data
    with pytest.raises(TypeError):
        sc._data["duration"] = 1.0
    assert tomllib.loads(sc.to_toml()) == sc.to_dict()


@pytest.mark.parametrize("name", S.builtin_names())
def test_every_shipped_file_validates_and_round_trips(name):
    sc = S.builtin(name)
    assert sc.example == name and sc["duration"] > 0 and sc["description"]
    assert tomllib.loads(S.dump_toml(sc.to_dict())) == sc.to_dict()


def test_every_example_is_a_shipped_scenario_file():
    assert set(S.builtin_names()) == set(names())


def test_the_schema_page_is_the_schema():
    page = (ROOT / "docs" / "scenarios.md").read_text()
    assert S.schema_markdown() in page, "regenerate with: python -m conmech.scenario.schema > (the schema part)"


def test_the_generic_runner_reproduces_the_example_from_the_same_file():
    """The ellipse example's own file without ``example = ...`` runs on the generic runner: the same
    trajectory bit for bit (one builder for both)."""
    text = S.builtin_text("ellipse").replace('example = "ellipse"\n', "")
    mine = S.loads(text, overrides=["duration=0.3"])
    assert mine.example is None
    generic = run_example(mine).results["main"]
    example = run_example("ellipse", duration=0.3).results["main"]
    assert np.array_equal(generic.q, example.q) and np.array_equal(generic.lam, example.lam)


def test_generic_runner_errors_name_the_key(tmp_path):
    def err(text):
        sc = S.loads(text, source="mine.toml", base_dir=tmp_path)
        with pytest.raises(S.ScenarioError) as info:
            build(sc)
        return info.value

    e = err(GOOD.replace('model = "ellipse-robot"', 'model = "nosuchmodule_xyz:make"'))
    assert e.key == "system.model" and e.line == 5 and "cannot import" in str(e)
    e = err(GOOD.replace('chart = "x"', 'chart = "polar"'))
    assert e.key == "task.chart" and "'x', 'angle'" in str(e)
    e = err(GOOD.replace("value = [0.4]", "value = [0.4, 0.1]"))
    assert e.key == "reference.value" and e.line == 14 and "1 are needed" in str(e)
    e = err(GOOD.replace("m2 = 1.0,", "m3 = 1.0,"))
    assert e.key == "system.parameters" and "'m3'" in str(e) and "m1, m2" in str(e)
    e = err(GOOD.replace("[force]\nlambda = [1.0]\n", ""))
    assert e.key == "force.lambda" and "needed by controller.kind = 'hybrid'" in str(e)
    (tmp_path / "mine.py").write_text("def make():\n    return 1\n")
    e = err(GOOD.replace('model = "ellipse-robot"', 'model = "mine.py:build"'))
    assert "has no function 'build'" in str(e)


def test_targets_of_a_scenario_of_your_own(tmp_path):
    text = GOOD + '\n[targets]\nconstraint_violation_max = "<= 1e-10"\nposition_error_final = "<= 1e-9"\n'
    out = run_example(S.loads(text), out=tmp_path / "r")
    t = out.metrics["targets"]
    assert t["constraint_violation_max"]["pass"] and not t["position_error_final"]["pass"]
    assert out.metrics["targets_passed"] == "1 of 2"
    with pytest.raises(S.ScenarioError, match="is not a metric of this run"):
        run_example(S.loads(text.replace("position_error_final", "position_eror_final")))
    with pytest.raises(S.ScenarioError, match="write"):
        run_example(S.loads(text.replace('"<= 1e-9"', '"below 1e-9"')))


@pytest.mark.slow
def test_cli_show_run_with_set_and_a_bad_override(tmp_path):
    cmd = [sys.executable, "-m", "conmech"]
    show = subprocess.run(cmd + ["show", "ellipse"], capture_output=True, text=True)
    assert show.returncode == 0 and show.stdout == S.builtin_text("ellipse")
    out = tmp_path / "bad"
    bad = subprocess.run(cmd + ["run", "ellipse", "--set", "controller.kp=-1", "--out", str(out)],
                         capture_output=True, text=True)
    assert bad.returncode == 1 and not out.exists()  # refused before anything ran or was written
    assert bad.stderr.strip() == ("conmech: error: ScenarioError: --set controller.kp=-1: controller.kp = -1: "
                                  "must be >= 0 [1/s^2]")
    f = tmp_path / "mine.toml"
    f.write_text(GOOD)
    ok = subprocess.run(cmd + ["run", str(f), "--set", "controller.kp=20", "--out", str(tmp_path / "ok"),
                               "--no-plot"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    written = S.load(tmp_path / "ok" / "scenario.toml")
    assert written["controller.kp"] == 20 and written.to_dict() == S.load(f, ["controller.kp=20"]).to_dict()
    meta = json.loads((tmp_path / "ok" / "metrics.json").read_text())
    assert meta["scenario"]["overrides"] == ["controller.kp=20"] and meta["example"] is None
    # conmech report redraws the generic figures from the folder
    rep = subprocess.run(cmd + ["report", str(tmp_path / "ok")], capture_output=True, text=True)
    assert rep.returncode == 0 and "scenario_response.png" in rep.stdout


def test_harmonic_reference_has_exact_derivatives():
    ref = HarmonicReference([0.1, -0.2], amplitude=[0.3, 0.0], omega=1.7, phase=[0.4, 0.0], rate=[0.0, 0.5])
    h = 1e-6
    for t in (0.0, 0.3, 2.1):
        s = ref(t)
        assert np.allclose(s.vel, (ref(t + h).pos - ref(t - h).pos) / (2 * h), atol=1e-8)
        assert np.allclose(s.acc, (ref(t + h).vel - ref(t - h).vel) / (2 * h), atol=1e-8)
    assert np.allclose(ref(2.0).pos, [0.1 + 0.3 * np.sin(3.4 + 0.4), -0.2 + 1.0])
    with pytest.raises(cm.ShapeError):
        HarmonicReference([0.0, 0.0], amplitude=[1.0, 2.0, 3.0])
    # per-component frequencies (a figure-eight) and the closed-form integral
    eight = HarmonicReference([0.5, 0.1], amplitude=[0.05, 0.025], omega=[1.0, 2.0], rate=[0.01, 0.0])
    for t in (0.0, 0.7):
        s = eight(t)
        assert np.allclose(s.vel, (eight(t + h).pos - eight(t - h).pos) / (2 * h), atol=1e-8)
        assert np.allclose(s.acc, (eight(t + h).vel - eight(t - h).vel) / (2 * h), atol=1e-8)
    ts = np.linspace(0.0, 3.0, 3001)
    trap = np.concatenate([[0.0], np.cumsum((ts[1:] - ts[:-1]) * 0.5 * np.array(
        [eight(a).pos[1] + eight(b).pos[1] for a, b in zip(ts[:-1], ts[1:])]))])
    assert np.abs(eight.integral(ts)[:, 1] - trap).max() < 1e-7


def test_newtons_and_lambda():
    # a point mass on z = (x^2 + y^2)/2: A = (-x, -y, 1), the force of lambda is lambda |A| newtons
    q = np.array([0.3, 0.4, 0.125])
    A = np.array([[-q[0], -q[1], 1.0]])
    assert cm.row_force_scale(A)[0] == pytest.approx(np.sqrt(1.25), rel=1e-15)
    assert cm.newtons_from_lambda(A, [2.0])[0] == pytest.approx(2 * np.sqrt(1.25), rel=1e-15)
    assert cm.lambda_from_newtons(A, cm.newtons_from_lambda(A, [2.0]))[0] == pytest.approx(2.0, rel=1e-15)
    # the same row in scaled coordinates q' = T q (A' = A T^-1, J_p = T^-1): the same newtons
    T = np.diag([2.0, 0.5, 3.0])
    Tinv = np.diag(1 / np.diag(T))
    assert cm.row_force_scale(A @ Tinv, Tinv)[0] == pytest.approx(np.sqrt(1.25), rel=1e-14)
    # a row that is not a force at the point, and a zero row
    with pytest.raises(ValueError, match="not a force at the point"):
        cm.row_force_scale(np.array([[0.0, 0.0, 0.0, 1.0]]), np.hstack([np.eye(3), np.zeros((3, 1))]))
    with pytest.raises(ValueError, match="is zero"):
        cm.row_force_scale(np.zeros((1, 3)))


def test_force_in_newtons_in_a_scenario_is_converted_at_the_start():
    with pytest.raises(S.ScenarioError, match="set force.cartesian = true"):
        build(S.loads(GOOD.replace("lambda = [1.0]", "newtons = [2.0]")))
    sc = S.loads(GOOD.replace("lambda = [1.0]", "newtons = [2.0]\ncartesian = true"))
    b = build(sc)
    t = b.model.terms(b.q0, b.v0)
    assert b.lam_d[0] == pytest.approx(2.0 / np.linalg.norm(t.A[0]), rel=1e-14)
    assert b.force_conversion["converted_at"] == "q0"
    res = simulate_scenario(sc, b)
    assert np.all(np.isfinite(res.lam))


def test_review_cases_arrays_of_tables_example_override_and_ignored_keys():
    sc = S.builtin("parallel-planar")
    with pytest.raises(S.ScenarioError, match=r"is an array of tables: give the entry, e.g. system.chains\[0\].links"):
        sc.with_overrides(["system.chains.links=[1, 1]"])
    with pytest.raises(S.ScenarioError, match="cannot be overridden"):
        S.builtin("ellipse", ["example=ellipse-loop"])
    with pytest.raises(S.ScenarioError, match="must be a list of integers"):
        sc.with_overrides(["comparison.joints=1"])
    with pytest.raises(S.ScenarioError, match=r"--set system.chains\[1\]=3"):
        sc.with_overrides(["system.chains[1]=3"])
    cases = {  # a key the file's choices would ignore, contradicting keys, bad free-form parameters
        GOOD.replace("value = [0.4]", "value = [0.4]\namplitude = [0.1]"): "reference.amplitude is not used by "
                                                                              "reference.kind = 'constant'",
        GOOD + "\n[plant]\ntimestep = 0.001\n": "plant.timestep is a MuJoCo setting",
        GOOD.replace("start = [0.5]", "start = [0.5]\noffset = [0.1]"): "task.offset conflicts with task.start",
        GOOD.replace("m1 = 1.0", "m1 = inf"): "system.parameters.m1 = inf: must be finite",
        GOOD.replace("m1 = 1.0", "m1 = { a = 1 }"): "not a table",
        GOOD.replace('kind = "constant"\nvalue = [0.4]',
                     'kind = "spline"\ntimes = [0, 1]\npoints = [[0.4], [0.3, 0.2]]'): "all of one length",
        GOOD.replace("[controller]", "[simulation]\nstabilization = \"baumgarte\"\nprojection_tol = 1e-9\n\n"
                                     "[controller]"): "projection_tol is used only with stabilization",
    }
    for text, message in cases.items():
        with pytest.raises(S.ScenarioError, match=message.replace("[", r"\[").replace("(", r"\(")):
            S.loads(text)
    S.loads("constraints = []\n" + GOOD)  # an empty array of tables is fine


def test_key_lines_of_toml_edge_cases():
    text = ('name = "a \\" [ b"\ndescription = """multi\n[controller]\nline"""\nduration = 1.0\n[\'task\']\n'
            'chart = "x"\n[[constraints]]\nkind = "k"\n[constraints.surface_parameters]\nrho = 1.0\n[[constraints]]\n'
            'arr = [\n  1, 2,\n  3]\nafter = 2\n')
    tomllib.loads(text)  # valid TOML
    lines = S.schema.key_lines(text)
    assert lines["duration"] == 5 and lines["task.chart"] == 7 and "controller" not in lines
    assert lines["constraints[0].surface_parameters.rho"] == 11 and lines["constraints[1].after"] == 16


def test_text_written_back_is_valid_toml_and_runs_from_any_folder(tmp_path, monkeypatch):
    sc = S.loads(GOOD.replace('name = "mine"', 'name = "mine"\ndescription = """two\nlines"""\n"odd key" = 1'),
                 allowed={**S.shipped_keys(tomllib.loads(GOOD)), "description": "str", "odd key": "int"})
    again = tomllib.loads(S.dump_toml(sc.to_dict()))
    assert again == sc.to_dict() and again["description"] == "two\nlines"
    # the tutorial's scenario.toml names its model file by an absolute path
    run = tmp_path / "run"
    run_example(str(ROOT / "docs" / "tutorials" / "paraboloid.toml"), out=run, duration=0.05, plot=False)
    monkeypatch.chdir(tmp_path)
    assert "paraboloid.py:model" in (run / "scenario.toml").read_text()
    out = run_example(str(run / "scenario.toml"), duration=0.05)
    assert out.results["main"].t[-1] == pytest.approx(0.05)


def test_position_task_velocity_offset_starts_moving_with_the_reference():
    """task.velocity_offset on a position task: v0 = J (phidot_d(0) + offset); without it the run
    starts at rest in the chart."""
    from conmech.scenario.build import build

    sc = S.builtin("ellipse")
    rest = build(sc)
    moving = build(sc.with_overrides(["task.velocity_offset=[0.01]"], allowed={**S.shipped_keys(sc.to_dict()),
                                                                              "task.velocity_offset": "vector"}))
    assert np.abs(rest.v0).max() == 0.0
    phi0 = moving.chart.inverse(moving.q0)
    want = moving.chart.jacobian(phi0) @ (moving.reference(0.0).vel + 0.01)
    assert np.abs(moving.v0 - want).max() < 1e-14 and np.abs(moving.v0).max() > 0.01


def test_a_floating_robot_in_a_scenario_file():
    """``system.floating = true`` puts go1 on a free flyer (q of 19 entries); with its four feet held
    (``point-fixed``), the library's ``frame`` chart on its trunk and the ``grasp`` controller (the
    base passive by the system's ``actuated``), 0.3 s from 1 cm off: the feet held to round-off and
    the trunk's error decaying (eq. 22 at 10 rad/s: below a fifth of its start). On a model that is
    not a robot the key is refused by name."""
    pin = pytest.importorskip("pinocchio")
    from conmech.backends.pinocchio import PinocchioSystem

    robot = PinocchioSystem("go1", floating=True)
    assert robot.actuated.tolist() == [False] * 6 + [True] * 12
    model = robot.model
    q0 = pin.neutral(model)
    q0[2], q0[7:] = 0.28, np.tile([0.0, 0.8, -1.6], 4)
    d = model.createData()
    pin.framesForwardKinematics(model, d, q0)
    feet = "".join(f'[[constraints]]\nkind = "point-fixed"\nframe = "{f}"\n'
                   f'target = {d.oMf[model.getFrameId(f)].translation.tolist()}\n\n'
                   for f in ("FL_foot", "FR_foot", "RL_foot", "RR_foot"))
    text = (f'name = "go1-trunk"\nduration = 0.3\n\n[system]\nrobot = "go1"\nfloating = true\n\n{feet}'
            f'[task]\nchart = "frame"\ncoordinates = ["trunk.x", "trunk.y", "trunk.z", "FL_hip.z", "FR_hip.z", '
            f'"FL_hip_joint"]\nseed = {q0.tolist()}\noffset = [0.0, 0.0, 0.01, 0.0, 0.0, 0.0]\n\n'
            '[reference]\nkind = "harmonic"\noffset = [0.0, 0.0, 0.28, 0.28, 0.28, 0.0]\n'
            'amplitude = [0.0, 0.02, 0.03, 0.02, 0.02, 0.05]\nomega = [0.0, 2.0, 3.0, 3.0, 3.0, 2.0]\n\n'
            '[force]\nlambda = [20.0, 0, 0, 20, 0, 0, -20, 0, 0, -20, 0, 0]\n\n'
            '[controller]\nkind = "grasp"\nkp = 100.0\nkv = 20.0\nki = 5.0\n\n[control]\nperiod = 0.001\n')
    res = run_example(S.loads(text)).results["main"]
    e = np.abs(res.signals["e"]).max(axis=1)
    assert res.q.shape == (301, 19) and np.abs(res.constraint_violation).max() < 1e-10
    assert e[0] > 9e-3 and e[-1] < 0.2 * e[0]
    with pytest.raises(S.ScenarioError) as info:
        build(S.loads(GOOD.replace('model = "ellipse-robot"', 'model = "ellipse-robot"\nfloating = true')))
    assert info.value.key == "system.floating" and "applies to a robot" in str(info.value)
