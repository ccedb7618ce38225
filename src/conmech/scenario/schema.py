"""Scenario files: the schema, TOML loading with line numbers, validation and ``--set`` overrides.

A scenario is a TOML file describing one run — the system, its constraints, the task chart,
the references, the controller, the plant, the sensor, the model mismatch and the duration.
:data:`SCHEMA` declares every key (type, unit, domain, meaning); :func:`load` / :func:`loads`
parse a file, :meth:`Scenario.with_overrides` applies dotted ``key=value`` overrides, and every
error is a :class:`ScenarioError` naming the key, its line and what is allowed.

A scenario with ``example = "NAME"`` is run by that built-in example (its figures, metrics and
targets); it may use only the keys of the example's shipped file (``conmech show NAME``), so a key
the example would ignore is an error rather than a silent no-op.
"""

from __future__ import annotations

import json
import math
import re
import tomllib
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import ConmechError

__all__ = ["Key", "SCHEMA", "Scenario", "ScenarioError", "load", "loads", "from_settings", "parse_override",
           "schema_markdown"]


class ScenarioError(ConmechError, ValueError):
    """A scenario file or override is invalid (the message names the key, its line and the remedy).

    Attributes
    ----------
    key : str
        The dotted key, e.g. ``"controller.kp"`` or ``"constraints[0].radius"``.
    line : int or None
        Its line in the file (None for an override or a missing key).
    """

    def __init__(self, message: str, *, key: str = "", line: int | None = None):
        super().__init__(message)
        self.key = key
        self.line = line


@dataclass(frozen=True)
class Key:
    """One key of the schema.

    Attributes
    ----------
    path : str
        Dotted path; ``[]`` marks an array of tables (``constraints[].kind``).
    type : str
        ``str``, ``float``, ``int``, ``bool``, ``vector`` (list of numbers), ``matrix`` (list of
        lists), ``gain`` (number, vector = diagonal, or matrix), ``table`` (free-form keys, e.g. a
        model's parameters), ``strings`` (list of strings).
    doc : str
        What it means.
    unit : str
        Its unit ("" when it has none or depends on the model).
    check : str
        ``""``, ``">0"``, ``">=0"`` (every number in it).
    choices : tuple of str
        The allowed strings, when it is one of a set.
    """

    path: str
    type: str
    doc: str
    unit: str = ""
    check: str = ""
    choices: tuple[str, ...] = ()


def _k(path, type_, doc, unit="", check="", choices=()):
    return Key(path, type_, doc, unit, check, tuple(choices))


#: Every key a scenario file may hold (a built-in example's file uses a subset, plus the keys of its
#: own sections, typed by their shipped values).
SCHEMA: tuple[Key, ...] = (
    _k("example", "str", "A built-in example that runs this file with its own figures, metrics and targets "
       "(`conmech list`); omit it for a scenario of your own (the generic runner)."),
    _k("name", "str", "A label for the run (metrics.json, figure titles)."),
    _k("description", "str", "One line on what the scenario shows."),
    _k("duration", "float", "Simulated time; a whole number of control periods.", "s", ">0"),
    _k("seed", "int", "Seed of the run's random draws: `task.offset_spread`, and the sensor noise unless "
       "`sensor.seed` is given (a sweep's `seeds` set it).", "", ">=0"),
    # system
    _k("system.model", "str", "A built-in model (`ellipse-robot`, `spherical-pendulum`, `rigid-body`, "
       "`closed-chain`, `delta-robot`, `dual-arm-box`, `three-finger-grasp`) or `module:function` / "
       "`path/to/file.py:function` returning a "
       "ConstrainedSystem, or `(system, chart)`, or a dict with `system` and `chart` (a path is relative to the "
       "scenario file)."),
    _k("system.robot", "str", "An example-robot-data robot loaded into Pinocchio (`ur5`, `panda`, ...)."),
    _k("system.urdf", "str", "A URDF file loaded into Pinocchio (relative to the scenario file)."),
    _k("system.floating", "bool", "`system.robot` or `system.urdf` on a free-flyer root joint (a legged robot, a "
       "humanoid: q starts with the base's position and quaternion (x, y, z, w), v with its local twist); "
       "default false (a fixed base)."),
    _k("system.parameters", "table", "Keyword arguments of the model function: `ellipse-robot` (m1, m2, x0, y0, "
       "g, omega: the ellipse turning at omega rad/s, a rheonomic constraint), `spherical-pendulum` (m, r, g), "
       "`rigid-body` (mass, inertia, gravity), `closed-chain` (gravity), `delta-robot` (the fields of "
       "`conmech.backends.delta.DeltaGeometry`: base_radius, platform_radius, upper, fore [m], upper_mass, "
       "fore_mass, platform_mass, cross_mass [kg], theta0 [rad]), `dual-arm-box` (the fields of "
       "`conmech.backends.dual_arm.DualArmGeometry`: half_span, height [m], box_size [m, 3 values], box_mass "
       "[kg]), `three-finger-grasp` (the fields of `conmech.backends.three_finger.HandGeometry`: "
       "ball_radius, height, tip_radius [m], ball_mass [kg], contact_polar [rad], mu [-]), or your "
       "function's."),
    _k("system.chains[].base", "vector", "Closed chain: the base joint's position in the plane.", "m"),
    _k("system.chains[].links", "vector", "Closed chain: link lengths.", "m", ">0"),
    _k("system.chains[].masses", "vector", "Closed chain: link masses.", "kg", ">0"),
    _k("system.chains[].actuated", "vector", "Closed chain: 1 for an actuated joint, 0 for a passive one."),
    _k("system.chains[].name", "str", "Closed chain: the chain's label."),
    _k("system.q0", "vector", "Initial configuration (instead of `task.start`/`task.offset`)."),
    _k("system.v0", "vector", "Initial velocity (default zero)."),
    # constraints
    _k("constraints[].kind", "str", "The constraint.", choices=(
        "flat-tool-on-sphere", "flat-tool-on-cylinder", "point-on-sphere", "point-fixed", "frame-welded",
        "planar-contact", "tool-axis-along-normal", "point-on-surface", "flat-finger-on-sphere",
        "finger-rolling-on-sphere", "surface-contact", "surface-rolling", "frame-motion")),
    _k("constraints[].frame", "str", "The robot frame it acts on (Pinocchio systems)."),
    _k("constraints[].center", "vector", "Centre of the sphere (world frame).", "m"),
    _k("constraints[].radius", "float", "Radius of the sphere (or the cylinder).", "m", ">0"),
    _k("constraints[].velocity", "vector", "`flat-tool-on-sphere`: the sphere's centre moves at this constant "
       "velocity (world frame; a rheonomic constraint, Remark 2), `center` being where it is at t = 0.", "m/s"),
    _k("constraints[].sway_amplitude", "vector", "`flat-tool-on-sphere` of a robot: the sphere's centre also sways, "
       "`center(t) = center + velocity t + sway_amplitude (sin(sway_omega t + sway_phase) - sin(sway_phase))` per "
       "world axis (Remark 2; conmech's plant only: MuJoCo's driven sphere moves at a constant velocity).", "m"),
    _k("constraints[].sway_omega", "vector", "`flat-tool-on-sphere`: the sway's angular frequency per world axis.",
       "rad/s"),
    _k("constraints[].sway_phase", "vector", "`flat-tool-on-sphere`: the sway's phase per world axis.", "rad"),
    _k("constraints[].spin", "float", "`flat-tool-on-sphere` of a robot: the sphere turns at this rate about the world "
       "z axis through its centre. The frictionless constraint does not change; the contact chart's coordinates are "
       "the turning sphere's (a constant eta rides with the surface: Remark 2), and a MuJoCo plant turns its sphere "
       "at this rate (unless `plant.sphere_spin` says otherwise).", "rad/s"),
    _k("constraints[].target", "vector", "`point-fixed`: the point (3); `frame-welded`, `frame-motion`: xyz and a "
       "rotation as roll-pitch-yaw (6; for `frame-motion` the placement the frame keeps up to its free motions, "
       "needed when it is holonomic).", "m, rad"),
    _k("constraints[].basis", "matrix", "`frame-motion`: the restricted directions of the frame's twist (v, omega), "
       "1 to 6 independent rows of 6: S V = 0 (e.g. the identity without its last row: a hinge about the frame's "
       "z axis). Holonomic when the free motions close under the Lie bracket, else nonholonomic (list those "
       "last)."),
    _k("constraints[].axes", "str", "`frame-motion`: the twist in the frame's own axes (`local`, default: the "
       "basis turns with the frame) or in world axes at its origin (`world`).", choices=("local", "world")),
    _k("constraints[].holonomic", "bool", "`frame-motion`: false holds an integrable basis at velocity level "
       "only (no residual, no target); default: from the bracket test."),
    _k("constraints[].normal", "vector", "`planar-contact`: the plane's normal (world frame)."),
    _k("constraints[].offset", "float", "`planar-contact`: the plane's offset along its normal.", "m"),
    _k("constraints[].surface", "str", "`point-on-surface`, `surface-contact`, `surface-rolling`: the (object) "
       "surface: plane, sphere, cylinder, spheroid or torus.", choices=("plane", "sphere", "cylinder", "spheroid",
                                                                        "torus")),
    _k("constraints[].surface_parameters", "table", "The surface's parameters "
       "(`rho`; `r`; `a`, `c`; `R`, `r`).", "m"),
    _k("constraints[].finger_surface", "str", "`surface-contact`, `surface-rolling`: the fingertip surface in the "
       "body's (a rigid body) or the frame's (a robot) own axes, outward normal towards the object (default "
       "`plane`: a flat fingertip).",
       choices=("plane", "sphere", "cylinder", "spheroid", "torus")),
    _k("constraints[].finger_surface_parameters", "table", "The fingertip surface's parameters (as "
       "`surface_parameters`).", "m"),
    _k("constraints[].position", "vector", "`point-on-surface`, `surface-contact`, `surface-rolling`: the surface "
       "frame's origin (world); `flat-tool-on-cylinder`: a point of the cylinder's axis (world).", "m"),
    _k("constraints[].rotation", "vector", "`point-on-surface`, `surface-contact`, `surface-rolling`: the (object) "
       "surface frame's orientation in the world as roll, pitch, yaw (R = R_z R_y R_x; default none).", "rad"),
    _k("constraints[].seed", "vector", "`surface-contact`, `surface-rolling` on a robot: the contact coordinates "
       "(u_o, v_o, u_f, v_f[, psi]) near the start, where the contact solve begins (default `task.start` when "
       "`task.chart` is `contact`).", "rad or m"),
    _k("constraints[].axis", "vector", "`flat-tool-on-cylinder`: the cylinder's axis direction (world; the tool's "
       "flat face touches it along a generator, 2 rows: the axis at `radius` in front of the face and parallel "
       "to it)."),
    _k("constraints[].zero", "vector", "`flat-tool-on-cylinder`: the direction the contact angle `theta` is "
       "measured from (default world +z, +x for a vertical cylinder)."),
    # task
    _k("task.chart", "str", "The chart phi -> q of the constraint manifold: a built-in model's chart name "
       "(`x`, `angle`, `spherical`, `contact`, `endpoint`, `platform` (the Delta's platform position), `object` (a "
       "grasped object's pose; with rolling contacts the object's own coordinates, no chart: the initial state is the "
       "model's grasp posture); `frame` for any robot), or `module:function` returning a "
       "Chart "
       "(called with the system)."),
    _k("task.coordinates", "strings", "`frame` chart of a robot: the n - k task coordinates, each `FRAME.x`, "
       "`FRAME.y`, `FRAME.z` (a frame origin's world position [m]), `q3` / a joint name (a joint coordinate) or "
       "`contact.theta`, `contact.axial`, `contact.lateral`, `contact.yaw` (where a `flat-tool-on-cylinder` "
       "touches [rad], the tool along the axis and across the contact line [m], its x axis from the axis [rad]); "
       "psi is a Newton solve, with cond([J_s; A]) as the singularity monitor."),
    _k("task.start", "vector", "Initial chart coordinates phi(0)."),
    _k("task.offset", "vector", "Initial chart coordinates as an offset from the reference phi_d(0)."),
    _k("task.offset_spread", "vector", "A random perturbation of the initial chart coordinates: uniform in "
       "+-spread per component (or one for all), drawn from `seed`; added to `task.offset` or `task.start`.", "",
       ">=0"),
    _k("task.branches", "vector", "`endpoint` chart: the elbow branch (+1 or -1) of each chain."),
    _k("task.seed", "vector", "`contact` or `frame` chart on a robot: the configuration near the wanted IK branch "
       "(nq entries: a floating base's position and quaternion first).",
       "rad"),
    _k("task.gap_tolerance", "float", "`contact` chart: accept configurations this far off the surface "
       "(soft-contact plants).", "m", ">=0"),
    _k("task.velocity_offset", "vector", "Velocity task: the initial u is u_d(0) plus this. Position task: the "
       "initial phidot is phidot_d(0) plus this (default: at rest in the chart)."),
    _k("task.basis", "str", "Velocity basis of a nonholonomic task (eq. 21): `rolling` (a rolling contact; on a "
       "robot the rolling frame's world angular velocity `FRAME.wx`, `FRAME.wy` unless `task.coordinates` are given) "
       "or `frame-velocity` (a robot: `task.coordinates` as the quasi-velocities, which may include `FRAME.wx|wy|wz`, "
       "a frame's world angular velocity [rad/s]).", choices=("rolling", "frame-velocity")),
    # reference
    _k("reference.kind", "str", "The desired trajectory phi_d(t) (or u_d(t) for a velocity task).",
       choices=("constant", "harmonic", "minimum-jerk", "spline", "function")),
    _k("reference.value", "vector", "`constant`: the set-point."),
    _k("reference.offset", "vector", "`harmonic`: phi_d = offset + rate t + amplitude sin(omega t + phase)."),
    _k("reference.amplitude", "vector", "`harmonic`: amplitude per component."),
    _k("reference.rate", "vector", "`harmonic`: ramp rate per component.", "1/s"),
    _k("reference.omega", "vector", "`harmonic`: angular frequency, one for all components or one each (a "
       "figure-eight: [w, 2 w]).", "rad/s", ">=0"),
    _k("reference.phase", "vector", "`harmonic`: phase per component.", "rad"),
    _k("reference.times", "vector", "`minimum-jerk`, `spline`: knot times.", "s"),
    _k("reference.points", "matrix", "`minimum-jerk`, `spline`: waypoints, one row per knot."),
    _k("reference.function", "str", "`function`: `module:function` returning a Reference."),
    # force
    _k("force.kind", "str", "The desired constraint force lambda_d(t).", choices=("constant", "harmonic")),
    _k("force.lambda", "vector", "lambda_d (or its offset for `harmonic`) in the multipliers' units."),
    _k("force.newtons", "vector", "lambda_d given in newtons along each row: the multipliers of Pinocchio frame "
       "constraints, rigid-body contacts and closed-chain loops are forces already; for other models set "
       "`force.cartesian` (then lambda_d = f / |a_i(q0)|, converted at the initial configuration).", "N"),
    _k("force.cartesian", "bool", "With `force.newtons` on a model that does not say how its rows are written: "
       "true when q are the contact point's Cartesian coordinates (a row's force is lambda_i |a_i|)."),
    _k("force.squeeze", "float", "`grasp` on a model with point contacts (`three-finger-grasp`): lambda_d is a "
       "squeeze of this many newtons along each contact's normal (turning with the object), of which the "
       "internal part is regulated.", "N", ">=0"),
    _k("force.amplitude", "vector", "`harmonic`: amplitude per row (units of `lambda` or `newtons`)."),
    _k("force.omega", "float", "`harmonic`: angular frequency.", "rad/s", ">=0"),
    _k("force.phase", "vector", "`harmonic`: phase per row.", "rad"),
    # controller
    _k("controller.kind", "str", "The control law: `hybrid` (eq. 20), `velocity-force` (eq. 21), `min-norm` "
       "(eqs. 36-38), `inverse-dynamics` (the minimal-norm torques of eqs. 36-38 at the desired state, open loop), "
       "`grasp` (object pose tracking with the internal part of `force.lambda` regulated, integral gain `ki`), "
       "`raibert-craig`, `computed-torque`, `operational-space` (Khatib's, in the pose of the first "
       "constraint's frame on a robot, else in the joint coordinates), `none` (zero torque).",
       choices=("hybrid", "velocity-force", "min-norm", "inverse-dynamics", "grasp", "raibert-craig",
                "computed-torque", "operational-space", "none")),
    _k("controller.kp", "gain", "Position gain K_p (or the velocity gain of `velocity-force`); a number, a "
       "diagonal, or a symmetric positive-definite matrix.", "1/s^2", ">=0"),
    _k("controller.kv", "gain", "Velocity gain K_v.", "1/s", ">=0"),
    _k("controller.mu", "float", "`grasp`: keep the commanded point-contact forces inside Coulomb cones of this "
       "friction coefficient (the model's `contact_normals`), squeezing more when needed.", "", ">=0"),
    _k("controller.min_margin", "float", "`grasp` with `controller.mu`: the cone margin mu f_n - |f_t| every "
       "contact keeps.", "N", ">=0"),
    _k("controller.ki", "gain", "Force-integral gain K_I (0 turns the integral off).", "1/s", ">=0"),
    _k("controller.kf", "gain", "`operational-space` (also as an example's baseline beside `hybrid`): the "
       "proportional force gain K_F (dimensionless; default 0).", "", ">=0"),
    _k("controller.metric", "str", "`hybrid`, `velocity-force`: the metric W of the projection P_w (Remark 3): "
       "`model` (the model's inertia M(q): eqs. 20/21), `identity` (Euclidean in the joint coordinates), "
       "`frozen` (M at the first sample), `gravity` (the gravity-blind metric: a gravity-model error does not "
       "reach the force loop), `plant` (the plant's true inertia: an oracle for studies).",
       choices=("model", "identity", "frozen", "gravity", "plant")),
    # control, simulation
    _k("control.period", "float", "Control period (zero-order hold).", "s", ">0"),
    _k("simulation.integrator", "str", "`rk4` (fixed step) or a SciPy method (`RK45`, `DOP853`, `Radau`, ...).",
       choices=("rk4", "RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")),
    _k("simulation.substeps", "int", "RK4 steps per control period.", "", ">0"),
    _k("simulation.stabilization", "str", "Constraint stabilization.", choices=("projection", "baumgarte",
                                                                                  "none")),
    _k("simulation.projection_tol", "float", "Projection stabilization: residual tolerance.", "", ">0"),
    _k("simulation.project_initial", "bool", "Project an initial state that is off the constraints (and "
       "report the change) instead of refusing it."),
    # plant
    _k("plant.kind", "str", "What is integrated: conmech's own model, or MuJoCo (a robot with a flat tool on a "
       "sphere or a cylinder, or an MJCF model such as `delta-robot` or `dual-arm-box` with its `<connect>`/`<weld>` "
       "loop closures).",
       choices=("conmech", "mujoco")),
    _k("plant.timestep", "float", "MuJoCo: the engine's time step.", "s", ">0"),
    _k("plant.solref", "vector", "MuJoCo: contact `solref` (time constant [s], damping ratio).", "", ">0"),
    _k("plant.joint_damping", "float", "MuJoCo: joint damping unknown to the controller.", "N m s/rad", ">=0"),
    _k("plant.tool_frame", "str", "MuJoCo: the frame holding the flat tool box."),
    _k("plant.tool_half_size", "float", "MuJoCo: half the side of the flat tool's square face.", "m", ">0"),
    _k("plant.half_length", "float", "MuJoCo: half the length of the cylinder of a `flat-tool-on-cylinder` "
       "(conmech's cylinder is infinite; default 0.3).", "m", ">0"),
    _k("plant.sphere_spin", "float", "MuJoCo: the sphere spins about the world z axis through its centre at this "
       "rate (no load on a frictionless contact: the surface does not change); default the constraint's `spin`.",
       "rad/s"),
    _k("plant.mass_scale", "float", "Robots: the plant's link masses and inertias times this (conmech's plant or "
       "MuJoCo's), the controller keeping the URDF's: a heavier or lighter real robot.", "", ">0"),
    # mismatch
    _k("mismatch.plant_parameters", "table", "The plant is built with these model parameters instead "
       "(the controller keeps `system.parameters`); for an MJCF model's MuJoCo plant, its file is written "
       "from them."),
    _k("mismatch.model_mass_scale", "float", "Robots: the controller's model masses and inertias times this "
       "(the plant keeps the URDF's).", "", ">0"),
    # sensor
    _k("sensor.noise", "float", "Force-sensor noise, standard deviation per joint-space component.", "N or N m",
       ">=0"),
    _k("sensor.bias", "float", "Constant force-sensor bias per component.", "N or N m"),
    _k("sensor.cutoff_hz", "float", "First-order low-pass filter cut-off (omit for none).", "Hz", ">0"),
    _k("sensor.delay_steps", "int", "Pure delay in control periods.", "", ">=0"),
    _k("sensor.seed", "int", "Seed of the noise generator (runs are bitwise reproducible).", "", ">=0"),
    # output
    _k("output.format", "str", "Timeseries files.", choices=("csv", "npz")),
    _k("output.every", "int", "Write every N-th sample.", "", ">0"),
    _k("output.plot", "bool", "Write the figures."),
    _k("output.viewer", "bool", "Also write replay.html (the `viewer` extra)."),
    _k("output.units", "table", "Units for the figures and metrics of a scenario of your own: `constraint`, "
       "`position`, `force`, `velocity`, `torque` (strings)."),
    _k("targets", "table", "Pass/fail targets of a scenario of your own: `metric = \"<= 1e-3\"`."),
    # sweep (read by `conmech sweep` only; `conmech run` runs the file once, without it)
    _k("sweep.grid", "strings", "`conmech sweep`: one axis per entry, written as `--grid` takes it: "
       "`\"controller.kp=5,20,80\"`, `\"mismatch.model_mass_scale=0.8:1.2:5\"` (start:stop:count), "
       "`\"plant.solref=[[0.01, 1.0], [0.02, 1.0]]\"`; every combination runs, for each case and seed."),
    _k("sweep.cases[].name", "str", "`conmech sweep`: a named set of overrides (one factor at a time, say); the "
       "grid runs for each case."),
    _k("sweep.cases[].set", "strings", "`conmech sweep`: the case's `key=value` overrides."),
    _k("sweep.seeds", "int", "`conmech sweep`: runs per point, with `seed` (and `sensor.seed` where the file "
       "sets it) = seed_start, seed_start + 1, ...", "", ">0"),
    _k("sweep.seed_start", "int", "`conmech sweep`: the first seed.", "", ">=0"),
    _k("sweep.metrics", "strings", "`conmech sweep`: the headline metrics of the summary and figures (default: "
       "the example's targets, else its position and force errors)."),
)

_BY_PATH = {k.path: k for k in SCHEMA}
_FREE = tuple(k.path for k in SCHEMA if k.type == "table")
_INDEX = re.compile(r"\[\d+\]")


def _pattern(path: str) -> str:
    return _INDEX.sub("[]", path)


def schema_markdown() -> str:
    """The schema as a Markdown table per section (the documentation's reference page)."""
    sections: dict[str, list[Key]] = {}
    for k in SCHEMA:
        head = k.path.split(".")[0].replace("[]", "") if "." in k.path else "(top level)"
        sections.setdefault(head, []).append(k)
    out = []
    for head, keys in sections.items():
        out += [f"### `{head}`" if head != "(top level)" else "### Top level", "",
                "| key | type | unit | allowed | meaning |", "|---|---|---|---|---|"]
        for k in keys:
            allowed = ", ".join(f"`{c}`" for c in k.choices) or k.check
            doc = k.doc.replace("|", "\\|")
            out.append(f"| `{k.path}` | {k.type} | {k.unit} | {allowed} | {doc} |")
        out.append("")
    return "\n".join(out)


# -- TOML with line numbers -------------------------------------------------------------------
_BARE = re.compile(r"[A-Za-z0-9_-]+")


def _parse_key(s: str, i: int) -> tuple[list[str] | None, int]:
    """The dotted key starting at ``s[i]`` (bare or quoted parts): (parts, index after it)."""
    parts: list[str] = []
    while True:
        while i < len(s) and s[i] in " \t":
            i += 1
        if i < len(s) and s[i] == '"':
            m = re.compile(r'"((?:[^"\\]|\\.)*)"').match(s, i)
            if not m:
                return None, i
            parts.append(m.group(1))
            i = m.end()
        elif i < len(s) and s[i] == "'":
            j = s.find("'", i + 1)
            if j < 0:
                return None, i
            parts.append(s[i + 1:j])
            i = j + 1
        else:
            m = _BARE.match(s, i)
            if not m:
                return None, i
            parts.append(m.group(0))
            i = m.end()
        while i < len(s) and s[i] in " \t":
            i += 1
        if i < len(s) and s[i] == ".":
            i += 1
            continue
        return parts, i


def _scan(s: str, i: int) -> tuple[int, str | None]:
    """Bracket depth change of ``s[i:]`` outside strings and comments, and the delimiter of a
    multi-line string left open at the end of the line (or None)."""
    depth = 0
    while i < len(s):
        c = s[i]
        if c == "#":
            break
        if s.startswith('"""', i) or s.startswith("'''", i):
            delim = s[i:i + 3]
            j = s.find(delim, i + 3)
            if j < 0:
                return depth, delim
            i = j + 3
            continue
        if c == '"':
            m = re.compile(r'"(?:[^"\\]|\\.)*"').match(s, i)
            i = m.end() if m else len(s)
            continue
        if c == "'":
            j = s.find("'", i + 1)
            i = j + 1 if j >= 0 else len(s)
            continue
        if c in "[{":
            depth += 1
        elif c in "]}":
            depth -= 1
        i += 1
    return depth, None


def key_lines(text: str) -> dict[str, int]:
    """Line (1-based) of each key path of a TOML document: tables, arrays of tables (``a[0].b``,
    and ``[a.sub]`` after ``[[a]]`` belongs to the last ``a[i]``), dotted and quoted keys; keys inside
    an inline table or a multi-line value get the line where it starts."""
    lines: dict[str, int] = {}
    prefix: list[str] = []
    arrays: dict[str, int] = {}  # array-of-tables path (names only) -> its last index
    depth, open_string = 0, None
    for no, raw in enumerate(text.splitlines(), 1):
        if open_string is not None:  # inside a multi-line string
            j = raw.find(open_string)
            if j < 0:
                continue
            delta, open_string = _scan(raw, j + 3)
            depth = max(depth + delta, 0)
            continue
        if depth > 0:  # inside a multi-line array or table value
            delta, open_string = _scan(raw, 0)
            depth = max(depth + delta, 0)
            continue
        st = raw.lstrip()
        if st.startswith("["):
            is_array = st.startswith("[[")
            parts, _ = _parse_key(st, 2 if is_array else 1)
            if parts:
                resolved = []
                for k, part in enumerate(parts):
                    base = ".".join(parts[:k + 1])
                    if is_array and k == len(parts) - 1:
                        idx = arrays.get(base, -1) + 1
                        arrays[base] = idx
                        for sub in [a for a in arrays if a.startswith(base + ".")]:
                            del arrays[sub]  # a new entry starts its own sub-arrays
                        resolved.append(f"{part}[{idx}]")
                    elif base in arrays:
                        resolved.append(f"{part}[{arrays[base]}]")
                    else:
                        resolved.append(part)
                prefix = resolved
                lines.setdefault(".".join(prefix), no)
            continue
        parts, j = _parse_key(raw, 0)
        if parts and j < len(raw) and raw[j] == "=":
            lines.setdefault(".".join(prefix + parts), no)
            delta, open_string = _scan(raw, j + 1)
            depth = max(delta, 0)
    return lines


# -- validation -------------------------------------------------------------------------------
def _leaves(d: Mapping, prefix: str = "") -> Iterator[tuple[str, Any]]:
    """Every leaf ``(path, value)``; the items of a free-form table (``system.parameters``) are
    leaves under its path, nested tables in it flattened."""
    for key, val in d.items():
        path = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(val, Mapping):
            yield from _leaves(val, path)
        elif isinstance(val, list) and val and all(isinstance(x, Mapping) for x in val):
            for i, x in enumerate(val):
                yield from _leaves(x, f"{path}[{i}]")
        else:
            yield path, val


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def _kind_of(x) -> str:
    """The schema type a value has (for keys typed by an example's shipped value)."""
    if isinstance(x, bool):
        return "bool"
    if isinstance(x, int):
        return "int"
    if isinstance(x, float):
        return "float"
    if isinstance(x, str):
        return "str"
    if isinstance(x, Mapping):
        return "table"
    if isinstance(x, list) and all(isinstance(v, str) for v in x) and x:
        return "strings"
    if isinstance(x, list) and x and all(isinstance(v, list) for v in x):
        return "matrix"
    if isinstance(x, list) and x and all(isinstance(v, int) and not isinstance(v, bool) for v in x):
        return "ints"
    return "vector"


def _type_ok(kind: str, x) -> bool:
    if kind == "str":
        return isinstance(x, str)
    if kind == "bool":
        return isinstance(x, bool)
    if kind == "int":
        return isinstance(x, int) and not isinstance(x, bool)
    if kind == "float":
        return _is_number(x)
    if kind == "vector":
        return isinstance(x, list) and all(_is_number(v) for v in x) or _is_number(x)
    if kind == "ints":
        return isinstance(x, list) and all(isinstance(v, int) and not isinstance(v, bool) for v in x)
    if kind == "matrix":  # rows of equal length
        return (isinstance(x, list) and bool(x) and all(isinstance(r, list) and all(_is_number(v) for v in r)
                                                      for r in x) and len({len(r) for r in x}) == 1)
    if kind == "gain":
        return _type_ok("vector", x) or _type_ok("matrix", x)
    if kind == "strings":
        return isinstance(x, list) and all(isinstance(v, str) for v in x)
    if kind == "table":
        return isinstance(x, Mapping)
    return False


_TYPE_WORDS = {"str": "a string", "bool": "true or false", "int": "an integer", "float": "a number",
               "vector": "a number or a list of numbers", "matrix": "a list of rows of numbers, all of one length",
               "ints": "a list of integers",
               "gain": "a number, a list (diagonal) or a list of rows (matrix)", "strings": "a list of strings",
               "table": "a table"}


def _numbers(x) -> list[float]:
    if _is_number(x):
        return [float(x)]
    if isinstance(x, list):
        return [v for r in x for v in _numbers(r)]
    return []


@dataclass(frozen=True)
class _Where:
    source: str
    lines: Mapping[str, int]
    overridden: Mapping[str, str]

    def _override(self, path: str) -> str | None:
        """The override that set ``path`` (or a key below or above it)."""
        for key, text in self.overridden.items():
            if key == path or any(a.startswith(b + c) for a, b in ((key, path), (path, key)) for c in ".["):
                return text
        return None

    def line(self, path: str) -> int | None:
        p = path
        while p:
            if p in self.lines:
                return self.lines[p]
            p = p.rsplit(".", 1)[0] if "." in p else ""
        return None

    def at(self, path: str) -> str:
        hit = self._override(path)
        if hit is not None:
            return f"--set {hit}"
        line = self.line(path)
        return f"{self.source}, line {line}" if line else self.source


def _fail(where: _Where, path: str, msg: str) -> ScenarioError:
    line = None if where._override(path) is not None else where.line(path)
    return ScenarioError(f"{where.at(path)}: {path} {msg}", key=path, line=line)


def _any_example_may_hold(pat: str, allowed: Mapping[str, str]) -> bool:
    """Keys an example's file may hold beyond its shipped file's: ``seed``, the ``[sweep]`` section,
    ``task.offset_spread`` where the example starts from ``task.offset`` or ``task.start``, and
    ``plant.mass_scale`` where it runs a robot, ``controller.metric`` and ``controller.kf`` where it has a
    controller."""
    starts = {"task.offset", "task.start"} & set(allowed)
    robot = {"system.robot", "system.urdf"} & set(allowed)
    return (pat == "seed" or pat.startswith("sweep.") or (pat == "task.offset_spread" and bool(starts))
            or (pat == "plant.mass_scale" and bool(robot))
            or (pat in ("controller.metric", "controller.kf") and "controller.kind" in allowed))


def _validate(data: Mapping, where: _Where, allowed: Mapping[str, str] | None, example: str | None) -> None:
    """Check every leaf: a schema key (type, domain, choices), a key inside a free-form table, or
    (for an example's file) a key of the example's shipped file with the shipped value's type."""
    for path, val in _leaves(data):
        pat = _pattern(path)
        free = next((f for f in _FREE if pat.startswith(f + ".")), None)
        key = _BY_PATH.get(pat)
        if allowed is not None and pat not in allowed and (free is None or free not in allowed) \
                and not _any_example_may_hold(pat, allowed):
            section = pat.rsplit(".", 1)[0] if "." in pat else ""
            known = sorted(p.rsplit(".", 1)[-1] for p in allowed if (p.rsplit(".", 1)[0] if "." in p else "")
                           == section)
            if known:
                hint = f"its keys here: {', '.join(known)}"
            else:
                sections = sorted({p.split(".")[0].split("[")[0] for p in allowed if "." in p})
                hint = f"it has no [{section}] keys; its sections: {', '.join(sections)}"
            raise _fail(where, path, f"is not used by example {example!r}; {hint} (`conmech show {example}` prints "
                                     f"them)")
        if free is not None:
            if "." in pat[len(free) + 1:]:
                raise _fail(where, path, f"= {val!r}: a parameter must be a number, a list, a string or a boolean, "
                                         f"not a table")
            if not (_type_ok("vector", val) or _type_ok("matrix", val) or isinstance(val, (str, bool))):
                raise _fail(where, path, f"= {val!r}: a parameter must be a number, a list, a string or a boolean")
            if any(not math.isfinite(v) for v in _numbers(val)):
                raise _fail(where, path, f"= {val!r}: must be finite")
            continue
        if val == [] and any(k.startswith(pat + "[].") for k in (allowed or _BY_PATH)):
            continue  # an empty array of tables (e.g. constraints = [])
        if key is None and allowed is None:
            section = pat.rsplit(".", 1)[0] if "." in pat else ""
            known = sorted(k.path.rsplit(".", 1)[-1] for k in SCHEMA
                           if (k.path.rsplit(".", 1)[0] if "." in k.path else "") == section)
            hint = f"; keys of [{section}]: {', '.join(known)}" if known and section else (
                f"; top-level keys: {', '.join(known)}" if known else "; see the schema (docs/scenarios.md)")
            raise _fail(where, path, f"is not a scenario key{hint}")
        kind = key.type if key is not None else allowed[pat]
        if not _type_ok(kind, val):
            raise _fail(where, path, f"= {val!r}: must be {_TYPE_WORDS[kind]}")
        nums = _numbers(val)
        if any(not math.isfinite(v) for v in nums):
            raise _fail(where, path, f"= {val!r}: must be finite")
        if key is not None:
            if key.check == ">0" and any(v <= 0 for v in nums):
                raise _fail(where, path, f"= {val!r}: must be > 0" + (f" [{key.unit}]" if key.unit else ""))
            if key.check == ">=0" and any(v < 0 for v in nums):
                raise _fail(where, path, f"= {val!r}: must be >= 0" + (f" [{key.unit}]" if key.unit else ""))
            if key.choices and val not in key.choices:
                raise _fail(where, path, f"= {val!r}: must be one of {', '.join(repr(c) for c in key.choices)}")
    _check_combinations(data, where)


#: Keys that only one choice of a section's ``kind`` uses: section -> {kind: keys it takes}.
_BY_KIND = {
    "reference": {"constant": {"value"}, "harmonic": {"offset", "amplitude", "rate", "omega", "phase"},
                  "minimum-jerk": {"times", "points"}, "spline": {"times", "points"}, "function": {"function"}},
    "force": {"constant": {"lambda", "newtons", "cartesian", "squeeze"},
              "harmonic": {"lambda", "newtons", "cartesian", "amplitude", "omega", "phase"}},
    "controller": {"none": set(), "hybrid": {"kp", "kv", "ki", "metric", "kf"}, "raibert-craig": {"kp", "kv", "ki"},
                   "computed-torque": {"kp", "kv"}, "min-norm": {"kp", "kv"},
                   "velocity-force": {"kp", "ki", "metric"}, "operational-space": {"kp", "kv", "ki", "kf"},
                   "grasp": {"kp", "kv", "ki", "mu", "min_margin"}},
}
_DEFAULT_KIND = {"force": "constant"}


def _check_combinations(data: Mapping, where: _Where) -> None:
    """Keys that contradict each other or that the chosen kind would ignore (an error, never a
    silent no-op)."""
    for section, kinds in _BY_KIND.items():
        table = data.get(section)
        if not isinstance(table, Mapping):
            continue
        kind = table.get("kind", _DEFAULT_KIND.get(section))
        if kind is None:
            if section != "controller" and table:
                raise _fail(where, f"{section}.kind", f"is missing: [{section}] needs kind = one of "
                                                      f"{', '.join(repr(k) for k in kinds)}")
            continue
        takes = kinds.get(kind)
        for key in table:
            if takes is not None and key != "kind" and key not in takes and f"{section}.{key}" in _BY_PATH:
                raise _fail(where, f"{section}.{key}", f"is not used by {section}.kind = {kind!r} (it takes "
                                                       f"{', '.join(sorted(takes)) or 'no other keys'})")
    sys_ = data.get("system", {})
    given = [k for k in ("model", "robot", "urdf") if k in sys_]
    if len(given) > 1:
        raise _fail(where, f"system.{given[1]}", f"conflicts with system.{given[0]}: give one of system.model, "
                                                 f"system.robot, system.urdf")
    task, force = data.get("task", {}), data.get("force", {})
    if "start" in task and "offset" in task:
        raise _fail(where, "task.offset", "conflicts with task.start: give the initial chart coordinates one way")
    if "lambda" in force and "newtons" in force:
        raise _fail(where, "force.newtons", "conflicts with force.lambda: give the force one way")
    if "cartesian" in force and "newtons" not in force:
        raise _fail(where, "force.cartesian", "is used only with force.newtons")
    sim, plant = data.get("simulation", {}), data.get("plant", {})
    if "projection_tol" in sim and sim.get("stabilization", "projection") != "projection":
        raise _fail(where, "simulation.projection_tol", f"is used only with stabilization = 'projection' (the "
                                                        f"file has {sim.get('stabilization')!r})")
    engine = plant.get("kind", "conmech") == "mujoco"
    for key in ("timestep", "solref", "joint_damping", "tool_frame", "tool_half_size", "half_length", "sphere_spin"):
        if key in plant and not engine:
            raise _fail(where, f"plant.{key}", "is a MuJoCo setting: it needs plant.kind = 'mujoco'")
    if engine and "plant_parameters" in data.get("mismatch", {}) and any(k in sys_ for k in ("robot", "urdf")):
        raise _fail(where, "mismatch.plant_parameters", "does not apply to a robot's MuJoCo plant (it is built from "
                                                        "the URDF); use mismatch.model_mass_scale")


def _freeze(x):
    if isinstance(x, Mapping):
        return MappingProxyType({k: _freeze(v) for k, v in x.items()})
    if isinstance(x, list):
        return tuple(_freeze(v) for v in x)
    return x


def _thaw(x):
    if isinstance(x, Mapping):
        return {k: _thaw(v) for k, v in x.items()}
    if isinstance(x, tuple):
        return [_thaw(v) for v in x]
    return x


_MISSING = object()


@dataclass(frozen=True)
class Scenario:
    """A validated scenario (immutable): nested tables of TOML values.

    Build one with :func:`load`, :func:`loads` or :func:`conmech.scenario.builtin`; read values with
    ``sc["controller.kp"]``, ``sc.get(key, default)``, ``sc.array(key)``.

    Attributes
    ----------
    source : str
        The file it came from (``builtin:NAME`` for a shipped one).
    text : str
        The file's text (with its comments).
    base_dir : Path
        Folder that relative paths in the file refer to.
    overrides : tuple of str
        The ``key=value`` overrides applied, in order.
    """

    _data: Mapping = field(repr=False)
    source: str = "<string>"
    text: str = field(default="", repr=False)
    base_dir: Path = field(default_factory=Path.cwd, repr=False)
    overrides: tuple[str, ...] = ()
    _lines: Mapping[str, int] = field(default_factory=dict, repr=False)

    def __reduce__(self):
        # picklable (a sweep ships scenarios to worker processes): the frozen tables as plain ones
        return (_restore, (_thaw(self._data), self.source, self.text, str(self.base_dir), self.overrides,
                           dict(self._lines)))

    # -- access -------------------------------------------------------------------------------
    @property
    def example(self) -> str | None:
        """The built-in example that runs this file, or None (the generic runner)."""
        return self._data.get("example")

    @property
    def name(self) -> str:
        return self._data.get("name") or self.example or Path(self.source).stem

    def _lookup(self, key: str):
        node: Any = self._data
        for part in re.findall(r"[^.\[\]]+|\[\d+\]", key):
            if part.startswith("["):
                i = int(part[1:-1])
                if not isinstance(node, tuple) or i >= len(node):
                    return _MISSING
                node = node[i]
            elif isinstance(node, Mapping) and part in node:
                node = node[part]
            else:
                return _MISSING
        return node

    def __contains__(self, key: str) -> bool:
        return self._lookup(key) is not _MISSING

    def __getitem__(self, key: str):
        val = self._lookup(key)
        if val is _MISSING:
            show = f", or `conmech show {self.example}`" if self.example else ""
            raise ScenarioError(f"{self.source}: {key} is required here and missing; add it (see "
                                f"docs/scenarios.md{show})", key=key)
        return val

    def get(self, key: str, default=None):
        """The value at ``key``, or ``default`` when absent."""
        val = self._lookup(key)
        return default if val is _MISSING else val

    def array(self, key: str, default=_MISSING) -> np.ndarray:
        """The value at ``key`` as a float array (``default`` when absent; required without one)."""
        val = self._lookup(key)
        if val is _MISSING:
            if default is _MISSING:
                return self[key]  # raises
            return None if default is None else np.asarray(default, float)
        return np.asarray(_thaw(val), float)

    def table(self, key: str) -> dict:
        """A (possibly absent: empty) table as a plain dict."""
        val = self._lookup(key)
        return {} if val is _MISSING else _thaw(val)

    def to_dict(self) -> dict:
        """A mutable deep copy of the data."""
        return _thaw(self._data)

    def line(self, key: str) -> int | None:
        """The line of ``key`` in the file (None for an override or a missing key)."""
        return _Where(self.source, self._lines, {}).line(key)

    def fail(self, key: str, msg: str) -> ScenarioError:
        """A :class:`ScenarioError` about ``key`` (for checks that need the model, e.g. dimensions)."""
        return _fail(self._where(), key, msg)

    def _where(self) -> _Where:
        over = {}
        for o in self.overrides:
            over[o.split("=", 1)[0].strip()] = o
        return _Where(self.source, self._lines, over)

    # -- changes ------------------------------------------------------------------------------
    def with_overrides(self, overrides, *, allowed: Mapping[str, str] | None = None) -> Scenario:
        """A new scenario with dotted ``key=value`` overrides (values parsed as TOML; a bare word is a
        string), validated like the file."""
        data = self.to_dict()
        applied = list(self.overrides)
        for text in overrides:
            path, value = parse_override(text)
            if path == "example":
                raise ScenarioError(f"--set {text}: the example a file runs cannot be overridden; run that example's "
                                    f"file (conmech show NAME)", key=path)
            _set(data, path, value, text)
            applied.append(text)
        sc = Scenario(_data=_freeze(data), source=self.source, text=self.text, base_dir=self.base_dir,
                      overrides=tuple(applied), _lines=self._lines)
        _validate(data, sc._where(), allowed if allowed is not None else _allowed_for(data), data.get("example"))
        return sc

    def portable_toml(self) -> str:
        """:meth:`to_toml` with the file paths it names (``system.urdf``, ``file.py:function`` in
        ``system.model``, ``task.chart``, ``reference.function``) made absolute, so that the text
        runs from any folder (what a run writes as ``scenario.toml``)."""
        data, changed = self.to_dict(), []
        for section, key in (("system", "urdf"), ("system", "model"), ("task", "chart"), ("reference", "function")):
            val = data.get(section, {}).get(key)
            if not isinstance(val, str):
                continue
            path, sep, func = val.rpartition(":") if key != "urdf" else (val, "", "")
            if key != "urdf" and not path.endswith(".py"):
                continue
            if not Path(path).is_absolute():
                data[section][key] = str((self.base_dir / path).resolve()) + sep + func
                changed.append(f"{section}.{key}")
        if not changed:
            return self.to_toml()
        head = [f"# {self.source}" + (f" with overrides: {', '.join(self.overrides)}" if self.overrides else "")
                + f"; paths made absolute: {', '.join(changed)}"]
        return "\n".join(head + [dump_toml(data)]) + "\n"

    def to_toml(self) -> str:
        """The data as TOML (the file's own text when nothing was overridden)."""
        if not self.overrides and self.text:
            return self.text
        head = [f"# {self.source} with overrides: {', '.join(self.overrides)}"] if self.overrides else []
        return "\n".join(head + [dump_toml(self.to_dict())]) + "\n"


def _restore(data, source, text, base_dir, overrides, lines) -> Scenario:
    return Scenario(_data=_freeze(data), source=source, text=text, base_dir=Path(base_dir), overrides=overrides,
                    _lines=lines)


def from_settings(settings: Mapping, source: str = "metrics.json settings") -> Scenario:
    """The scenario a run recorded (``metrics["settings"]`` is ``Scenario.to_dict()``), validated
    again — e.g. to redraw a saved run's figures from its folder alone."""
    return loads(dump_toml(settings), source=source)


def parse_override(text: str) -> tuple[str, Any]:
    """``"controller.kp=20"`` -> ``("controller.kp", 20)``; the value is parsed as TOML (``[1, 2]``,
    ``true``, ``"s"``), and a value that is not TOML is taken as a string (``plant.kind=mujoco``)."""
    if "=" not in text:
        raise ScenarioError(f"--set {text!r}: write KEY=VALUE, e.g. --set controller.kp=20", key=text)
    path, raw = (s.strip() for s in text.split("=", 1))
    if not re.fullmatch(r"[A-Za-z_][\w\-]*(\[\d+\])?(\.[A-Za-z_][\w\-]*(\[\d+\])?)*", path):
        raise ScenarioError(f"--set {text!r}: {path!r} is not a dotted key (e.g. controller.kp, "
                            f"constraints[0].radius)", key=path)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return path, value


def _set(data: dict, path: str, value, text: str) -> None:
    parts = re.findall(r"[^.\[\]]+|\[\d+\]", path)
    node: Any = data
    for i, part in enumerate(parts):
        last = i == len(parts) - 1
        nxt = parts[i + 1] if not last else None
        if part.startswith("["):
            idx = int(part[1:-1])
            if not isinstance(node, list) or idx >= len(node):
                raise ScenarioError(f"--set {text}: {path} has no entry {idx} (the file has "
                                    f"{len(node) if isinstance(node, list) else 0})", key=path)
            if last:
                node[idx] = value
            else:
                node = node[idx]
            continue
        if isinstance(node, list):
            raise ScenarioError(f"--set {text}: {'.'.join(parts[:i])} is an array of tables: give the entry, e.g. "
                                f"{'.'.join(parts[:i])}[0].{part}", key=path)
        if last:
            node[part] = value
        else:
            if part not in node:
                node[part] = [] if (nxt or "").startswith("[") else {}
            node = node[part]
            if not isinstance(node, (dict, list)):
                raise ScenarioError(f"--set {text}: {'.'.join(parts[:i + 1])} is a value, not a table", key=path)


def dump_toml(data: Mapping) -> str:
    """Nested tables of TOML values as TOML text (tables, arrays of tables, inline lists)."""

    def val(x) -> str:
        if isinstance(x, bool):
            return "true" if x else "false"
        if isinstance(x, (int, float)):
            return repr(x)
        if isinstance(x, str):
            return json.dumps(x, ensure_ascii=False)  # JSON's string escapes are TOML basic-string escapes
        if isinstance(x, Mapping):
            return "{ " + ", ".join(f"{key(k)} = {val(v)}" for k, v in x.items()) + " }"
        return "[" + ", ".join(val(v) for v in x) + "]"

    def key(k: str) -> str:
        return k if _BARE.fullmatch(k) else json.dumps(k, ensure_ascii=False)

    out: list[str] = []

    def table(d: Mapping, prefix: str) -> None:
        simple = {k: v for k, v in d.items() if not _is_table(v) and not _is_table_array(v)}
        for k, v in simple.items():
            out.append(f"{key(k)} = {val(v)}")
        for k, v in d.items():
            name = f"{prefix}.{key(k)}" if prefix else key(k)
            if _is_table(v):
                out.extend(["", f"[{name}]"])
                table(v, name)
            elif _is_table_array(v):
                for item in v:
                    out.extend(["", f"[[{name}]]"])
                    table(item, name)

    table(data, "")
    return "\n".join(out).strip()


def _is_table(v) -> bool:
    return isinstance(v, Mapping)


def _is_table_array(v) -> bool:
    return isinstance(v, (list, tuple)) and bool(v) and all(isinstance(x, Mapping) for x in v)


# -- loading ----------------------------------------------------------------------------------
#: name -> {key pattern: type} of the shipped example files (filled by conmech.scenario.builtin).
EXAMPLE_KEYS: dict[str, dict[str, str]] = {}


def _allowed_for(data: Mapping) -> dict[str, str] | None:
    ex = data.get("example")
    if ex is None:
        return None
    if ex not in EXAMPLE_KEYS:
        from . import builtin_names  # noqa: F401 - fills EXAMPLE_KEYS

        builtin_names()
    if ex not in EXAMPLE_KEYS:
        raise ScenarioError(f"example = {ex!r} is not a built-in example; `conmech list` shows them", key="example")
    return EXAMPLE_KEYS[ex]


def shipped_keys(data: Mapping) -> dict[str, str]:
    """{key pattern: type} of a shipped example file (what files naming the example may hold)."""
    out = {}
    for path, v in _leaves(data):
        pat = _pattern(path)
        free = next((f for f in _FREE if pat.startswith(f + ".")), None)
        if free is not None:
            out[free] = "table"
        key = _BY_PATH.get(pat)
        out[pat] = key.type if key is not None else _kind_of(v)
    return out


def loads(text: str, *, source: str = "<string>", base_dir: str | Path | None = None,
          overrides=(), allowed: Mapping[str, str] | None = None) -> Scenario:
    """Parse and validate scenario TOML text (see :func:`load`)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = re.search(r"at line (\d+)", str(exc))
        line = int(m.group(1)) if m else getattr(exc, "lineno", None)
        raise ScenarioError(f"{source}{f', line {line}' if line else ''}: not valid TOML: {exc}", line=line) from None
    sc = Scenario(_data=_freeze(data), source=source, text=text,
                  base_dir=Path(base_dir) if base_dir is not None else Path.cwd(), _lines=key_lines(text))
    _validate(data, sc._where(), allowed if allowed is not None else _allowed_for(data), data.get("example"))
    return sc.with_overrides(overrides, allowed=allowed) if overrides else sc


def load(path: str | Path, overrides=()) -> Scenario:
    """Read and validate a scenario file.

    Parameters
    ----------
    path : path
        A ``.toml`` file.
    overrides : sequence of str
        ``key=value`` overrides applied after the file (:meth:`Scenario.with_overrides`).

    Raises
    ------
    ScenarioError
        A key that is unknown, of the wrong type, outside its domain, or not used by the example the
        file names; the message names the key and its line.
    FileNotFoundError
        If there is no such file.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no scenario file {str(p)!r}")
    return loads(p.read_text(), source=str(p), base_dir=p.resolve().parent, overrides=overrides)


if __name__ == "__main__":  # pragma: no cover - regenerates the schema part of docs/scenarios.md
    print(schema_markdown())
