"""From a scenario to a run: the model, chart, reference, force reference, controller, plant, sensor.

:func:`build` reads a validated :class:`~conmech.scenario.schema.Scenario` and returns a
:class:`Built` (everything :func:`~conmech.simulation.simulate` needs); :func:`simulate_scenario`
runs it. The built-in examples build through the same function and add their own metrics and
figures; a scenario of your own runs on :func:`run_generic`.
"""

from __future__ import annotations

import importlib
import importlib.util
import inspect
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..control.reference import (
    ConstantReference,
    HarmonicReference,
    HarmonicSignal,
    MinimumJerkReference,
    Reference,
    SplineReference,
)
from ..dynamics.constrained import row_force_scale
from ..dynamics.system import ConstrainedSystem
from ..simulation import ForceSensor, Projection, simulate
from ..simulation.result import SimulationResult
from .schema import Scenario, ScenarioError

__all__ = ["Built", "build", "simulate_scenario", "make_controller", "make_reference", "sphere_constraint",
           "plant_inertia_of",
           "load_callable", "MODELS"]


@dataclass(frozen=True)
class Built:
    """Everything one scenario run needs.

    Attributes
    ----------
    model : ConstrainedSystem
        The controller's model.
    plant : ConstrainedSystem or engine plant
        What is integrated (the model, a model with other parameters, or MuJoCo).
    chart, basis : Chart or None
        The task chart (position tasks) and velocity basis (velocity tasks).
    reference : Reference or None
    lam_d : callable or ndarray or None
        The force reference ``t -> lam_d`` (or a constant; ``(t, q) -> lam_d`` for
        ``force.squeeze``).
    controller : object or None
    q0, v0 : ndarray
    sensor : ForceSensor or None
    simulate_kwargs : dict
        The keyword arguments of :func:`~conmech.simulation.simulate` (period, integrator, ...).
    duration : float
        Simulated time [s].
    force_conversion : dict
        How ``force.newtons`` became ``lam_d`` (``lambda_per_newton``, ``converted_at``); empty
        when the force was given as ``force.lambda``.
    """

    model: Any
    plant: Any
    chart: Any
    basis: Any
    reference: Reference | None
    lam_d: Any
    controller: Any
    q0: np.ndarray
    v0: np.ndarray
    sensor: ForceSensor | None
    simulate_kwargs: dict
    duration: float
    force_conversion: dict = field(default_factory=dict)


# -- user code --------------------------------------------------------------------------------
def load_callable(spec: str, base_dir: Path, key: str, sc: Scenario) -> Callable:
    """``"pkg.module:function"`` or ``"path/to/file.py:function"`` (relative to ``base_dir``) -> the
    function."""
    if ":" not in spec:
        raise sc.fail(key, f"= {spec!r}: write module:function or path/to/file.py:function")
    mod_name, func = spec.rsplit(":", 1)
    try:
        if mod_name.endswith(".py"):
            path = (Path(base_dir) / mod_name).resolve()
            if not path.is_file():
                raise sc.fail(key, f"= {spec!r}: no file {str(path)!r}")
            name = f"conmech_scenario_{path.stem}_{abs(hash(str(path)))}"
            module = sys.modules.get(name)
            if module is None:
                spec_ = importlib.util.spec_from_file_location(name, path)
                module = importlib.util.module_from_spec(spec_)
                sys.modules[name] = module
                spec_.loader.exec_module(module)
        else:
            module = importlib.import_module(mod_name)
    except ImportError as exc:
        raise sc.fail(key, f"= {spec!r}: cannot import {mod_name!r} ({exc})") from None
    fn = getattr(module, func, None)
    if not callable(fn):
        raise sc.fail(key, f"= {spec!r}: {mod_name!r} has no function {func!r}")
    return fn


def _call(fn: Callable, params: Mapping, key: str, sc: Scenario, **extra):
    """``fn(**extra, **params)`` with the parameters it accepts (a parameter it does not take is an
    error unless it takes ``**kwargs``)."""
    sig = inspect.signature(fn)
    takes_all = any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())
    unknown = [k for k in params if k not in sig.parameters and not takes_all]
    if unknown:
        raise sc.fail(key, f"has {unknown[0]!r}, which {getattr(fn, '__name__', fn)} does not take; it takes "
                           f"{', '.join(p for p in sig.parameters if p not in extra) or 'no parameters'}")
    return fn(**extra, **params)


# -- built-in models --------------------------------------------------------------------------
def _ellipse(sc: Scenario, params: dict):
    from ..models.ellipse import ellipse_robot

    return _call(ellipse_robot, params, "system.parameters", sc)


def _ellipse_charts(sc, system, params):
    from ..models.ellipse import ellipse_angle_chart, ellipse_x_chart

    geo = {k: params[k] for k in ("x0", "y0") if k in params}
    if params.get("omega"):  # a turning ellipse: only the angle chart follows it
        return {"angle": lambda: ellipse_angle_chart(**geo, omega=params["omega"])}
    return {"x": lambda: ellipse_x_chart(**geo), "angle": lambda: ellipse_angle_chart(**geo)}


def _pendulum(sc: Scenario, params: dict):
    from ..models.pendulum import spherical_pendulum

    return _call(spherical_pendulum, params, "system.parameters", sc)


def _pendulum_charts(sc, system, params):
    from ..models.pendulum import spherical_chart

    return {"spherical": lambda: spherical_chart(params.get("r", 1.0))}


def _sway(sc: Scenario, at: str) -> dict:
    """The sway of a moving sphere's centre (``amplitude``, ``omega``, ``phase``, (3,) each) of the
    constraint at ``at`` (``constraints[i]``)."""
    return {name: sc.array(f"{at}.sway_{name}", (0.0, 0.0, 0.0)) for name in ("amplitude", "omega", "phase")}


def sphere_constraint(sc: Scenario, kinds: tuple[str, ...] = ("flat-tool-on-sphere", "flat-finger-on-sphere",
                                                               "point-on-sphere")):
    """``(index, center, radius)`` of the scenario's first sphere constraint of one of ``kinds``
    (``center`` (3,) [m], ``radius`` [m]), or None."""
    for i, c in enumerate(sc.get("constraints", ())):
        if c.get("kind") in kinds:
            return i, np.asarray(c.get("center", (0.0, 0.0, 0.0)), float), float(sc[f"constraints[{i}].radius"])
    return None


_SURFACES = ("plane", "sphere", "cylinder", "spheroid", "torus")


#: The surfaces built by scenario files, by name and parameters: surfaces are immutable, and one
#: object per geometry lets the constraints of one pair (its sliding and rolling rows) share their
#: compiled kernels — in the compiled tree, one slot's (a model binds two pairs and two surfaces).
_SURFACE_OBJECTS: dict = {}


def _surface(sc: Scenario, at: str, key: str, default: str | None = None):
    """The conmech surface named by ``at.key`` with its ``at.key_parameters`` (one object per name and
    parameters)."""
    from ..contact import surfaces

    name = sc[f"{at}.{key}"] if default is None else sc.get(f"{at}.{key}", default)
    if name not in _SURFACES:
        raise sc.fail(f"{at}.{key}", f"= {name!r} is not one of {', '.join(_SURFACES)}")
    table = sc.table(f"{at}.{key}_parameters")
    try:
        cache_key = (name, tuple(sorted((k, float(v)) for k, v in table.items())))
    except (TypeError, ValueError):  # (a bad value: the call below names it)
        cache_key = None
    if cache_key in _SURFACE_OBJECTS:
        return _SURFACE_OBJECTS[cache_key]
    made = _call(getattr(surfaces, name), table, f"{at}.{key}_parameters", sc)
    if cache_key is not None:
        if len(_SURFACE_OBJECTS) >= 32:  # a sweep over surface parameters: keep the newest
            _SURFACE_OBJECTS.pop(next(iter(_SURFACE_OBJECTS)))
        _SURFACE_OBJECTS[cache_key] = made
    return made


def surface_pair(sc: Scenario):
    """``(object surface, fingertip surface, position, seed, rotation)`` of the scenario's first
    ``surface-contact`` constraint (seed: ``task.start``), or None."""
    for i, c in enumerate(sc.get("constraints", ())):
        if c.get("kind") == "surface-contact":
            at = f"constraints[{i}]"
            start = sc.get("task.start")
            return (_surface(sc, at, "surface"), _surface(sc, at, "finger_surface", "plane"),
                    sc.array(f"{at}.position", (0.0, 0.0, 0.0)), None if start is None else np.asarray(start, float),
                    _rotation(sc, at))
    return None


def _rigid_body(sc: Scenario, params: dict):
    from ..contact.constraints import FingerRollingOnSphere, FlatFingerOnSphere, SurfaceContact, SurfaceRolling
    from ..dynamics.rigid_body import RigidBody

    kinds = {"flat-finger-on-sphere": FlatFingerOnSphere, "finger-rolling-on-sphere": FingerRollingOnSphere,
             "surface-contact": SurfaceContact, "surface-rolling": SurfaceRolling}
    cons = []
    start = sc.get("task.start")
    for i, c in enumerate(sc.get("constraints", ())):
        at = f"constraints[{i}]"
        if c["kind"] not in kinds:
            raise sc.fail(f"{at}.kind", f"= {c['kind']!r}: a rigid body takes {', '.join(repr(k) for k in kinds)}")
        if c["kind"].startswith("surface-"):
            cons.append(kinds[c["kind"]](_surface(sc, at, "surface"), _surface(sc, at, "finger_surface", "plane"),
                                         rotation=_rotation(sc, at),
                                         position=sc.array(f"{at}.position", (0.0, 0.0, 0.0)), seed=start))
            continue
        cons.append(kinds[c["kind"]](np.asarray(c.get("center", (0.0, 0.0, 0.0)), float),
                                     float(sc[f"{at}.radius"])))
    p = dict(params)
    for need in ("mass", "inertia"):
        if need not in p:
            raise sc.fail("system.parameters", f"needs {need!r} for a rigid body")
    body = RigidBody(float(p.pop("mass")), np.asarray(p.pop("inertia"), float), gravity=float(p.pop("gravity", 9.81)),
                     constraints=cons)
    if p:
        extra = next(iter(p))
        raise sc.fail(f"system.parameters.{extra}", "is not a parameter of a rigid body; it takes mass, inertia, "
                                                    "gravity")
    return body


def _rigid_body_charts(sc, system, params):
    from ..contact.bases import FingerRollingBasis, SurfaceRollingBasis
    from ..contact.charts import FingerOnSphereChart, SurfaceContactChart

    pair = surface_pair(sc)
    if pair is not None:
        obj, fin, position, seed, rotation = pair
        seed = np.zeros(5) if seed is None else seed
        gap = sc.get("task.gap_tolerance")
        return {"contact": lambda: SurfaceContactChart(obj, fin, rotation=rotation, position=position, seed=seed,
                                                       **({} if gap is None else {"gap_tolerance": gap})),
                "rolling": lambda: SurfaceRollingBasis(obj, fin, rotation=rotation, position=position, seed=seed)}
    s = sphere_constraint(sc, ("flat-finger-on-sphere",))
    if s is None:
        return {}
    _, center, radius = s
    gap = sc.get("task.gap_tolerance")
    return {"contact": lambda: FingerOnSphereChart(radius, center, gap_tolerance=gap),
            "rolling": lambda: FingerRollingBasis(radius, center)}


def _closed_chain(sc: Scenario, params: dict):
    from ..models.closed_chain import ClosedChainMechanism, PlanarChain

    chains = []
    for i, c in enumerate(sc["system.chains"]):
        try:
            chains.append(PlanarChain(tuple(c["base"]), tuple(c["links"]), tuple(c["masses"]),
                                      tuple(bool(a) for a in c["actuated"]), name=c.get("name", f"chain {i}")))
        except KeyError as exc:
            raise sc.fail(f"system.chains[{i}]", f"needs {exc.args[0]!r}") from None
        except ValueError as exc:
            raise sc.fail(f"system.chains[{i}]", f": {exc}") from None
    return _call(ClosedChainMechanism, params, "system.parameters", sc, chains=chains)


def _closed_chain_charts(sc, system, params):
    from ..models.closed_chain import endpoint_chart

    def endpoint():
        br = sc.get("task.branches")
        if br is None or len(br) != len(sc["system.chains"]):
            raise sc.fail("task.branches", f"needs one elbow branch (+1 or -1) per chain ({len(sc['system.chains'])})")
        return endpoint_chart(system, tuple(int(b) for b in br))

    return {"endpoint": endpoint}


def _geometry_model(sc: Scenario, params: dict, module: str, geometry: str, system: str, extra: str):
    """``system(geometry(**params))`` of ``conmech.backends.<module>`` (an MJCF model built from a
    geometry dataclass), with the scenario's errors: a missing extra, a bad parameter."""
    name = sc["system.model"]
    try:
        mod = importlib.import_module(f"..backends.{module}", __package__)
    except ImportError:
        raise sc.fail("system.model", f"= {name!r} needs the {extra!r} extra: pip install 'conmech[{extra}]'") \
            from None
    try:
        return getattr(mod, system)(_call(getattr(mod, geometry), params, "system.parameters", sc))
    except ImportError:  # the backend imports without its extra; building the model needs it
        raise sc.fail("system.model", f"= {name!r} needs the {extra!r} extra: pip install 'conmech[{extra}]'") \
            from None
    except ValueError as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise sc.fail("system.parameters", f": {exc}") from None


def _delta(sc: Scenario, params: dict):
    return _geometry_model(sc, params, "delta", "DeltaGeometry", "DeltaRobot", "pinocchio")


def _delta_charts(sc, system, params):
    from ..backends.delta import DELTA_TASK
    from ..backends.frame_chart import FrameTaskChart

    return {"platform": lambda: FrameTaskChart(system, DELTA_TASK)}


def _dual_arm(sc: Scenario, params: dict):
    return _geometry_model(sc, params, "dual_arm", "DualArmGeometry", "DualArmBox", "mujoco")


def _dual_arm_charts(sc, system, params):
    from ..backends.dual_arm import DUAL_ARM_TASK
    from ..backends.frame_chart import FrameTaskChart

    return {"object": lambda: FrameTaskChart(system, DUAL_ARM_TASK, seed=system.posture)}


def _three_finger(sc: Scenario, params: dict):
    return _geometry_model(sc, params, "three_finger", "HandGeometry", "ThreeFingerGrasp", "mujoco")


def _three_finger_charts(sc, system, params):
    return {"object": lambda: None}  # rolling contacts: the ball's own coordinates (no chart)


#: Built-in models: name -> (build(scenario, parameters), charts(scenario, system, parameters)).
MODELS: dict[str, tuple[Callable, Callable]] = {
    "ellipse-robot": (_ellipse, _ellipse_charts),
    "spherical-pendulum": (_pendulum, _pendulum_charts),
    "rigid-body": (_rigid_body, _rigid_body_charts),
    "closed-chain": (_closed_chain, _closed_chain_charts),
    "delta-robot": (_delta, _delta_charts),
    "dual-arm-box": (_dual_arm, _dual_arm_charts),
    "three-finger-grasp": (_three_finger, _three_finger_charts),
}


# -- robots -----------------------------------------------------------------------------------
def _robot_model(sc: Scenario):
    from ..backends.pinocchio import load_example_robot

    floating = bool(sc.get("system.floating", False))
    if "system.robot" in sc:
        try:
            return load_example_robot(sc["system.robot"], floating=floating)
        except KeyError as exc:
            raise sc.fail("system.robot", f"= {sc['system.robot']!r}: {exc.args[0]}") from None
    import pinocchio as pin

    path = (sc.base_dir / sc["system.urdf"]).resolve()
    if not path.is_file():
        raise sc.fail("system.urdf", f"= {sc['system.urdf']!r}: no file {str(path)!r}")
    return (pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer()) if floating
            else pin.buildModelFromUrdf(str(path)))


def _robot_constraints(sc: Scenario, model):
    from ..backends import pinocchio as bp

    frames = {f.name for f in model.frames}
    out = []
    for i, c in enumerate(sc.get("constraints", ())):
        at = f"constraints[{i}]"
        kind, frame = c["kind"], sc[f"{at}.frame"]
        if frame not in frames:
            raise sc.fail(f"{at}.frame", f"= {frame!r} is not a frame of the model; frames: "
                                         f"{', '.join(sorted(frames))}")
        if kind == "flat-tool-on-sphere" and (np.any(sc.array(f"{at}.velocity", (0.0, 0.0, 0.0)) != 0.0)
                                              or np.any(sc.array(f"{at}.sway_amplitude", (0.0, 0.0, 0.0)) != 0.0)):
            out.append(bp.MovingFlatToolOnSphere(frame, sc.array(f"{at}.center"), float(sc[f"{at}.radius"]),
                                                 sc.array(f"{at}.velocity", (0.0, 0.0, 0.0)), **_sway(sc, at)))
        elif kind == "flat-tool-on-sphere":
            out.append(bp.FlatToolOnSphere(frame, sc.array(f"{at}.center"), float(sc[f"{at}.radius"])))
        elif kind == "point-on-sphere":
            out.append(bp.PointOnSphere(frame, sc.array(f"{at}.center"), float(sc[f"{at}.radius"])))
        elif kind == "point-fixed":
            out.append(bp.PointFixed(frame, sc.array(f"{at}.target")))
        elif kind == "frame-welded":
            out.append(bp.FrameWelded(frame, sc.array(f"{at}.target")))
        elif kind == "frame-motion":
            try:
                out.append(bp.FrameMotion(frame, sc.array(f"{at}.basis"), axes=c.get("axes", "local"),
                                          target=sc.array(f"{at}.target", None), holonomic=c.get("holonomic")))
            except ValueError as exc:  # (ShapeError is one)
                raise sc.fail(at, str(exc)) from None
        elif kind == "planar-contact":
            out.append(bp.PlanarContact(frame, sc.array(f"{at}.normal"), float(c.get("offset", 0.0))))
        elif kind == "flat-tool-on-cylinder":
            try:
                out.append(bp.FlatToolOnCylinder(frame, sc.array(f"{at}.position"), sc.array(f"{at}.axis"),
                                                 float(sc[f"{at}.radius"]), c.get("zero")))
            except ValueError as exc:  # (ShapeError is one)
                raise sc.fail(at, str(exc)) from None
        elif kind == "tool-axis-along-normal":
            out.append(bp.ToolAxisAlongNormal(frame, sc.array(f"{at}.center")))
        elif kind == "point-on-surface":
            out.append(bp.PointOnSurface(frame, _surface(sc, at, "surface"), rotation=_rotation(sc, at),
                                         position=tuple(c.get("position", (0.0, 0.0, 0.0)))))
        elif kind in ("surface-contact", "surface-rolling"):
            cls = bp.SurfaceOnSurface if kind == "surface-contact" else bp.RollingOnSurface
            out.append(cls(frame, _surface(sc, at, "surface"), _surface(sc, at, "finger_surface", "plane"),
                           _contact_seed(sc, at), rotation=_rotation(sc, at),
                           position=sc.array(f"{at}.position", (0.0, 0.0, 0.0))))
        else:
            raise sc.fail(f"{at}.kind", f"= {kind!r} is not a constraint of a robot arm")
    return out


def _rotation(sc: Scenario, at: str) -> np.ndarray:
    """The rotation of ``at.rotation`` (roll, pitch, yaw [rad], ``R_z R_y R_x``; identity without it)."""
    rpy = sc.array(f"{at}.rotation", (0.0, 0.0, 0.0))
    if rpy.shape != (3,):
        raise sc.fail(f"{at}.rotation", f"= {np.atleast_1d(rpy).tolist()}: give roll, pitch, yaw (3 angles, rad)")
    from scipy.spatial.transform import Rotation

    return Rotation.from_euler("xyz", rpy).as_matrix()  # extrinsic x, y, z: R_z(yaw) R_y(pitch) R_x(roll)


def _contact_seed(sc: Scenario, at: str) -> np.ndarray:
    """Where a surface pair's contact solve starts: ``at.seed``, else ``task.start`` when the task
    chart is the contact chart (its coordinates are the contact's)."""
    seed = sc.array(f"{at}.seed", None)
    if seed is None and sc.get("task.chart") == "contact":
        seed = sc.array("task.start", None)
    if seed is None:
        raise sc.fail(f"{at}.seed", "is needed: the contact coordinates (u_o, v_o, u_f, v_f[, psi]) near the start "
                                    "where the contact solve begins (or give task.start with task.chart = 'contact')")
    if seed.shape not in ((4,), (5,)) or not np.all(np.isfinite(seed)):
        raise sc.fail(f"{at}.seed", f"= {np.atleast_1d(seed).tolist()}: give 4 or 5 finite contact coordinates")
    return seed


def _robot(sc: Scenario, params: dict):
    from ..backends.pinocchio import PinocchioSystem

    if params:
        raise sc.fail("system.parameters", "is not used for a robot (its parameters are in the URDF)")
    model = _robot_model(sc)
    return PinocchioSystem(model, _robot_constraints(sc, model))


def _robot_charts(sc, system, params):
    from ..backends.arm_chart import ArmContactChart

    def contact():
        pair = next((i for i, c in enumerate(sc.get("constraints", ())) if c.get("kind") == "surface-contact"), None)
        if pair is not None:  # any surface pair: the library's eta-chart (the compiled common-normal solve)
            from ..contact.charts import SurfaceContactChart

            at, gap = f"constraints[{pair}]", sc.get("task.gap_tolerance")
            eta = SurfaceContactChart(_surface(sc, at, "surface"), _surface(sc, at, "finger_surface", "plane"),
                                      rotation=_rotation(sc, at), position=sc.array(f"{at}.position", (0.0, 0.0, 0.0)),
                                      seed=_contact_seed(sc, at), **({} if gap is None else {"gap_tolerance": gap}))
            return ArmContactChart(system.model, sc[f"{at}.frame"], eta, system=system,
                                   seed=sc.array("task.seed", None))
        s = sphere_constraint(sc, ("flat-tool-on-sphere",))
        if s is None:
            raise sc.fail("task.chart", "= 'contact' needs a flat-tool-on-sphere or a surface-contact constraint")
        i, center, radius = s
        gap = sc.get("task.gap_tolerance")
        seed = sc.array("task.seed", None)
        return ArmContactChart(system.model, sc[f"constraints[{i}].frame"],
                               _sphere_chart(radius, tuple(center), gap), system=system, seed=seed,
                               velocity=sc.array(f"constraints[{i}].velocity", (0.0, 0.0, 0.0)),
                               spin=float(sc.get(f"constraints[{i}].spin", 0.0)), **_sway(sc, f"constraints[{i}]"))

    def frame():
        from ..backends.frame_chart import FrameTaskChart

        try:
            return FrameTaskChart(system, sc["task.coordinates"], seed=sc.array("task.seed", None))
        except ValueError as exc:
            raise sc.fail("task.coordinates", f"= {list(sc['task.coordinates'])}: {exc}") from None

    def frame_basis():
        from ..backends.frame_chart import FrameVelocityBasis

        coords = sc.get("task.coordinates")
        if coords is None and sc.get("task.basis") == "frame-velocity":
            raise sc.fail("task.coordinates", "is needed with task.basis = 'frame-velocity': the quasi-velocities "
                                              "(FRAME.wx|wy|wz, FRAME.x|y|z, q3 or a joint name)")
        if coords is None:
            roll = next((c for c in sc.get("constraints", ()) if c.get("kind") == "surface-rolling"), None)
            if roll is None:
                raise sc.fail("task.coordinates", "is needed: the quasi-velocities of the velocity basis "
                                                  "(FRAME.wx|wy|wz, FRAME.x|y|z, q3 or a joint name)")
            coords = [f"{roll['frame']}.wx", f"{roll['frame']}.wy"]  # rolling without spin: the tangent turn
        try:
            return FrameVelocityBasis(system, coords)
        except ValueError as exc:
            raise sc.fail("task.coordinates", f"= {list(coords)}: {exc}") from None

    return {"contact": contact, "frame": frame, "rolling": frame_basis, "frame-velocity": frame_basis}


_SPHERE_CHARTS: dict = {}


def _sphere_chart(radius: float, center: tuple, gap):
    """The sphere's contact chart, built once per process and geometry (its symbolic maps take a
    second; charts are immutable, so sharing one is safe)."""
    from ..contact.charts import FingerOnSphereChart

    key = (radius, center, gap)
    if key not in _SPHERE_CHARTS:
        _SPHERE_CHARTS[key] = FingerOnSphereChart(radius, center=np.asarray(center), gap_tolerance=gap)
    return _SPHERE_CHARTS[key]


# -- pieces -----------------------------------------------------------------------------------
def _system(sc: Scenario, params: dict):
    """(system, charts {name: factory}, chart from user code or None)."""
    if "system.robot" in sc or "system.urdf" in sc:
        system = _robot(sc, params)
        return system, _robot_charts(sc, system, params), None
    if sc.get("system.floating", False):
        raise sc.fail("system.floating", "applies to a robot (system.robot or system.urdf); a model has its own joints")
    spec = sc["system.model"]
    if spec in MODELS:
        make, charts = MODELS[spec]
        system = make(sc, params)
        return system, charts(sc, system, params), None
    if ":" not in spec:
        raise sc.fail("system.model", f"= {spec!r} is not a built-in model ({', '.join(MODELS)}) or "
                                      f"module:function")
    got = _call(load_callable(spec, sc.base_dir, "system.model", sc), params, "system.parameters", sc)
    chart = None
    if isinstance(got, tuple):
        got, chart = got
    elif isinstance(got, Mapping):
        got, chart = got["system"], got.get("chart")
    return got, {}, chart


def _chart(sc: Scenario, system, charts: dict, user_chart):
    name = sc.get("task.chart")
    if name is None:
        return user_chart
    if name in charts:
        chart = charts[name]()
        if chart is not None and not hasattr(chart, "psi"):  # (None: a grasped object's own coordinates)
            raise sc.fail("task.chart", f"= {name!r} is a velocity basis, not a chart: give it as task.basis")
        return chart
    if ":" in name:
        return load_callable(name, sc.base_dir, "task.chart", sc)(system)
    raise sc.fail("task.chart", f"= {name!r} is not a chart of this model; it has "
                                f"{', '.join(repr(c) for c in charts) or 'none built in'} (or give module:function)")


def _vector(sc: Scenario, key: str, dim: int, default=None) -> np.ndarray:
    v = sc.array(key, default)
    if v is None:
        return None
    v = np.broadcast_to(np.atleast_1d(v), (dim,)) if np.ndim(v) == 0 or np.size(v) == 1 else v
    if v.shape != (dim,):
        raise sc.fail(key, f"has {np.size(v)} components; {dim} are needed here")
    return np.array(v, float)


def make_reference(sc: Scenario, dim: int) -> Reference | None:
    """The reference of ``[reference]`` for a task of dimension ``dim`` (None without one)."""
    kind = sc.get("reference.kind")
    if kind is None:
        return None
    if kind == "constant":
        return ConstantReference(_vector(sc, "reference.value", dim))
    if kind == "harmonic":
        return HarmonicReference(_vector(sc, "reference.offset", dim), _vector(sc, "reference.amplitude", dim, 0.0),
                                 _vector(sc, "reference.omega", dim, 0.0), _vector(sc, "reference.phase", dim, 0.0),
                                 _vector(sc, "reference.rate", dim, 0.0))
    if kind in ("minimum-jerk", "spline"):
        pts = sc.array("reference.points")
        if pts.ndim != 2 or pts.shape[1] != dim:
            raise sc.fail("reference.points", f"must be rows of {dim} coordinates, got shape {pts.shape}")
        try:
            cls = MinimumJerkReference if kind == "minimum-jerk" else SplineReference
            return cls(sc.array("reference.times"), pts)
        except ValueError as exc:
            raise sc.fail("reference.times", f": {exc}") from None
    if kind == "function":
        ref = load_callable(sc["reference.function"], sc.base_dir, "reference.function", sc)()
        if getattr(ref, "dim", dim) != dim:
            raise sc.fail("reference.function", f"returned a reference of dimension {ref.dim}; {dim} are needed")
        return ref
    raise sc.fail("reference.kind", f"= {kind!r} is not handled")  # pragma: no cover - the schema checks


def _lam_d(sc: Scenario, system, q0) -> tuple[Any, dict]:
    """The force reference and a note on the newton conversion."""
    k = system.k
    if "force.lambda" in sc and "force.newtons" in sc:
        raise sc.fail("force.newtons", "conflicts with force.lambda: give one")
    if "force.squeeze" in sc:
        if "force.lambda" in sc or "force.newtons" in sc:
            raise sc.fail("force.squeeze", "conflicts with force.lambda / force.newtons: give the force one way")
        if not hasattr(system, "squeeze"):
            raise sc.fail("force.squeeze", "needs a model with point contacts and a squeeze(q, newtons) method "
                                           "(three-finger-grasp)")
        newtons = float(sc["force.squeeze"])
        return (lambda t, q: system.squeeze(q, newtons)), {"squeeze_newtons": newtons}
    if "force.lambda" not in sc and "force.newtons" not in sc:
        return None, {}
    note: dict = {}
    key = "force.lambda" if "force.lambda" in sc else "force.newtons"
    base = _vector(sc, key, k)
    amp = _vector(sc, "force.amplitude", k, 0.0)
    scale = np.ones(k)
    if key == "force.newtons":
        scale = _newton_scale(sc, system, q0)
        note = {"lambda_per_newton": (1.0 / scale).tolist(), "converted_at": "q0"}
    base, amp = base / scale, amp / scale
    if sc.get("force.kind", "constant") == "constant":
        return base, note
    w, ph = float(sc.get("force.omega", 0.0)), _vector(sc, "force.phase", k, 0.0)
    return HarmonicSignal(base, amp, w, ph), note


def _newton_scale(sc: Scenario, system, q0) -> np.ndarray:
    """Newtons per unit multiplier at ``q0``: 1 for rows that are signed distances, unit normals or
    point differences (systems with ``constraint_rows_in_newtons``: Pinocchio frame constraints,
    rigid-body contacts, closed-chain loops); ``|a_i|`` when ``force.cartesian`` says the coordinates
    are the contact point's Cartesian ones (:func:`~conmech.dynamics.constrained.row_force_scale`)."""
    if getattr(system, "constraint_rows_in_newtons", False):
        if sc.get("force.cartesian") is not None:
            raise sc.fail("force.cartesian", "is not needed: this model's multipliers are forces already")
        return np.ones(system.k)
    if not sc.get("force.cartesian", False):
        raise sc.fail("force.newtons", "needs to know how this model's constraint rows are written: set "
                                       "force.cartesian = true if q are the contact point's Cartesian coordinates, "
                                       "or give force.lambda")
    t = system.terms(q0, np.zeros(system.n))
    return row_force_scale(t.A)


def make_controller(sc: Scenario, model, chart, basis, ref, lam_d, kind: str | None = None, *, plant_inertia=None,
                    task=None, metric=None):
    """The controller of ``[controller]`` (or of ``kind``: a baseline on the same gains) for a
    model, chart or velocity basis, reference and force reference; ``plant_inertia`` (a function
    ``q -> M_plant(q)``) serves ``controller.metric = "plant"``; ``task`` the operational
    coordinates of ``operational-space`` (default: the pose of the first constraint's frame on a
    robot, else the joint coordinates); ``metric`` overrides ``controller.metric`` (the hybrid
    laws only)."""
    kind = kind or sc.get("controller.kind", "hybrid" if ref is not None else "none")
    if kind == "none":
        return None
    from ..control.baselines import ComputedTorqueController, RaibertCraigController
    from ..control.grasp import GraspController
    from ..control.hybrid import HybridPositionForceController
    from ..control.operational_space import OperationalSpaceController
    from ..control.redundant import InverseDynamicsFeedforward, MinimalNormTorqueController
    from ..control.velocity_force import HybridVelocityForceController

    if ref is None:
        raise sc.fail("reference.kind", f"is needed by controller.kind = {kind!r}")
    if kind != "grasp" and (chart is None and basis is None or "force.squeeze" in sc):
        key = "force.squeeze" if "force.squeeze" in sc else "task.chart"
        raise sc.fail(key, f"(the object's own coordinates, a squeeze along the contact normals) is for "
                           f"controller.kind = 'grasp', not {kind!r}")
    kp, kv, ki = (np.asarray(sc[f"controller.{g}"], float) if f"controller.{g}" in sc else None
                  for g in ("kp", "kv", "ki"))
    need = {"hybrid": ("kp", "kv", "ki"), "raibert-craig": ("kp", "kv", "ki"), "computed-torque": ("kp", "kv"),
            "min-norm": ("kp", "kv"), "velocity-force": ("kp", "ki"), "operational-space": ("kp", "kv", "ki"),
            "inverse-dynamics": (), "grasp": ("kp", "kv")}[kind]
    for g in need:
        sc[f"controller.{g}"]  # a missing gain names itself
    if kind in ("hybrid", "raibert-craig", "velocity-force", "operational-space", "grasp") and lam_d is None:
        raise sc.fail("force.lambda", f"(or force.newtons) is needed by controller.kind = {kind!r}")
    # the hybrid laws' metric (a baseline of the same file ignores it)
    metric = metric if metric is not None else sc.get("controller.metric", "model")
    if metric == "plant" and kind in ("hybrid", "velocity-force"):
        if plant_inertia is None:
            raise sc.fail("controller.metric", "= 'plant' needs the scenario's plant (build the scenario with build())")
        metric = plant_inertia
    try:
        if kind == "hybrid":
            return HybridPositionForceController(model, chart, kp, kv, ki, ref, lam_d=lam_d, metric=metric)
        if kind == "raibert-craig":
            return RaibertCraigController(model, chart, kp, kv, ki, ref, lam_d=lam_d)
        if kind == "computed-torque":
            return ComputedTorqueController(model, chart, kp, kv, ref, lam_d=lam_d)
        if kind == "min-norm":
            return MinimalNormTorqueController(model, chart, kp, kv, ref)
        if kind == "inverse-dynamics":
            return InverseDynamicsFeedforward(model, chart, ref)
        if kind == "grasp":
            cones = None
            if "controller.mu" in sc:
                from ..control.grasp import FrictionCones

                if not hasattr(model, "contact_normals"):
                    raise sc.fail("controller.mu", "needs a model with point contacts (contact_normals)")
                cones = FrictionCones(model.contact_normals, float(sc["controller.mu"]),
                                      rows=getattr(model, "contact_rows", None),
                                      min_margin=float(sc.get("controller.min_margin", 0.0)))
            elif "controller.min_margin" in sc:
                raise sc.fail("controller.min_margin", "is used only with controller.mu (the friction cones)")
            return GraspController(model, chart, kp, kv, ref, internal_force=lam_d, KI=0.0 if ki is None else ki,
                                   cones=cones)
        if kind == "operational-space":
            return OperationalSpaceController(model, chart, task if task is not None else default_task(model), kp, kv,
                                              ki, ref, lam_d=lam_d, KF=np.asarray(sc.get("controller.kf", 0.0), float))
        return HybridVelocityForceController(model, basis, kp, ki, ref, lam_d=lam_d, metric=metric)
    except (ValueError, TypeError) as exc:
        if isinstance(exc, ScenarioError):
            raise
        raise sc.fail("controller", f"({kind}): {exc}") from None


def default_task(model):
    """The operational coordinates a scenario's ``operational-space`` controller takes: the pose of
    the first constraint's frame on a robot (:class:`conmech.backends.pinocchio.FrameTask`), else
    the joint coordinates themselves (:class:`conmech.control.operational_space.LinearTask`)."""
    from ..control.operational_space import LinearTask

    frame = next((c.frame for c in getattr(model, "constraints", ()) if hasattr(c, "frame")), None)
    if hasattr(model, "model") and frame is not None:
        from ..backends.pinocchio import FrameTask

        return FrameTask(model, frame)
    return LinearTask(np.eye(model.n))


def _plant_inertia(sc: Scenario, system, plant):
    """``q -> M(q)`` of the plant (for ``controller.metric = "plant"``, an oracle of studies): a
    conmech plant's own inertia on its own data, or for MuJoCo the URDF's (times
    ``plant.mass_scale``), which is MuJoCo's joint-space inertia of the imported model."""
    if sc.get("controller.metric") != "plant":
        return None
    if not hasattr(plant, "terms"):
        from ..backends.pinocchio import PinocchioSystem, scaled_masses

        plant = PinocchioSystem(scaled_masses(system.model, float(sc.get("plant.mass_scale", 1.0))),
                                system.constraints)
    return plant_inertia_of(plant)


def plant_inertia_of(plant):
    """``q -> M(q)`` of a plant system (``controller.metric = "plant"``): its ``mass_matrix``, which
    evaluates on the calling thread's own data (no state shared with the plant's run)."""
    return plant.mass_matrix


def _plant(sc: Scenario, model, params: dict, system_maker):
    kind = sc.get("plant.kind", "conmech")
    if kind == "mujoco" and hasattr(model, "mjcf"):  # a model written in MJCF (Delta, dual arm): its own file
        from ..backends.mujoco import MjcfPlant

        for key in ("solref", "tool_frame", "mass_scale"):
            if f"plant.{key}" in sc:
                raise sc.fail(f"plant.{key}", "does not apply to an MJCF model's plant (its file sets it)")
        other = sc.table("mismatch.plant_parameters")
        mjcf = system_maker({**params, **other}).mjcf if other else model.mjcf  # the plant's own parameters
        return MjcfPlant(mjcf, timestep=sc.get("plant.timestep"),
                         joint_damping=float(sc.get("plant.joint_damping", 0.0)),
                         contact_pairs=getattr(model, "contact_pairs", ()))
    if kind == "mujoco":
        from ..backends.mujoco import CylinderObject, FlatTool, MujocoPlant, SphereObject

        s = sphere_constraint(sc, ("flat-tool-on-sphere",))
        cyl = next((i for i, c in enumerate(sc.get("constraints", ())) if c["kind"] == "flat-tool-on-cylinder"), None)
        if "system.robot" not in sc or (s is None and cyl is None) or (s is not None and cyl is not None):
            raise sc.fail("plant.kind", "= 'mujoco' needs system.robot and one flat-tool-on-sphere or "
                                        "flat-tool-on-cylinder constraint (the object MuJoCo models)")
        solref = tuple(sc.get("plant.solref", (0.01, 1.0)))
        if s is not None:
            i, center, radius = s
            if np.any(sc.array(f"constraints[{i}].sway_amplitude", (0.0, 0.0, 0.0)) != 0.0):
                raise sc.fail(f"constraints[{i}].sway_amplitude", "(a swaying sphere) runs on conmech's plant only: "
                                                                  "MuJoCo's driven sphere moves at a constant velocity")
            obj = SphereObject(center, radius, solref=solref,
                               velocity=tuple(sc.array(f"constraints[{i}].velocity", (0.0, 0.0, 0.0))),
                               spin=float(sc.get("plant.sphere_spin", sc.get(f"constraints[{i}].spin", 0.0))))
        else:
            i, at = cyl, f"constraints[{cyl}]"
            obj = CylinderObject(tuple(sc.array(f"{at}.position")), tuple(sc.array(f"{at}.axis")),
                                 float(sc[f"{at}.radius"]), float(sc.get("plant.half_length", 0.3)), solref=solref,
                                 zero=sc.get(f"{at}.zero"))
        tool = FlatTool(sc.get("plant.tool_frame", sc[f"constraints[{i}].frame"]),
                        float(sc.get("plant.tool_half_size", 0.06)))
        return MujocoPlant(sc["system.robot"], tool, obj, timestep=float(sc.get("plant.timestep", 5e-4)),
                           joint_damping=float(sc.get("plant.joint_damping", 0.0)),
                           mass_scale=float(sc.get("plant.mass_scale", 1.0)))
    scale = sc.get("plant.mass_scale")
    if scale is not None:
        if not hasattr(model, "model"):
            raise sc.fail("plant.mass_scale", "applies to robots; use mismatch.plant_parameters for a parametric "
                                              "model")
        from ..backends.pinocchio import PinocchioSystem, scaled_masses

        return PinocchioSystem(scaled_masses(model.model, float(scale)), model.constraints)
    other = sc.table("mismatch.plant_parameters")
    if not other:
        return model
    if "system.robot" in sc or "system.urdf" in sc:
        raise sc.fail("mismatch.plant_parameters", "applies to parametric models; a robot's plant is its URDF (use "
                                                   "mismatch.model_mass_scale for the controller's model)")
    return system_maker({**params, **other})


def _sensor(sc: Scenario) -> ForceSensor | None:
    if not sc.table("sensor"):
        return None
    return ForceSensor(noise_std=float(sc.get("sensor.noise", 0.0)), bias=float(sc.get("sensor.bias", 0.0)),
                       cutoff_hz=sc.get("sensor.cutoff_hz"), delay_steps=int(sc.get("sensor.delay_steps", 0)),
                       seed=int(sc.get("sensor.seed", sc.get("seed", 0))))


def build(sc: Scenario) -> Built:
    """Build the run a scenario describes.

    Parameters
    ----------
    sc : Scenario
        A validated scenario.

    Returns
    -------
    Built

    Raises
    ------
    ScenarioError
        A value that the model rejects (a dimension, a frame name, a chart the model does not have),
        naming the key and its line.
    """
    params = sc.table("system.parameters")
    for i, c in enumerate(sc.get("constraints", ())):  # a moving sphere exists for the arm's flat tool only
        for key in ("velocity", "spin", "sway_amplitude", "sway_omega", "sway_phase"):
            if key in c and (c.get("kind") != "flat-tool-on-sphere" or
                             not ("system.robot" in sc or "system.urdf" in sc)):
                raise sc.fail(f"constraints[{i}].{key}", "(a moving sphere) applies to a flat-tool-on-sphere "
                                                         "constraint of a robot (system.robot or system.urdf) only")
        if ("sway_omega" in c or "sway_phase" in c) and not np.any(np.asarray(c.get("sway_amplitude", 0.0)) != 0.0):
            raise sc.fail(f"constraints[{i}].{'sway_omega' if 'sway_omega' in c else 'sway_phase'}",
                          "acts only with a sway_amplitude that is not zero; give one, or leave the sway out")
    system, charts, user_chart = _system(sc, params)
    model = system
    scale = sc.get("mismatch.model_mass_scale")
    if scale is not None and scale != 1.0:
        if hasattr(system, "object_coordinates"):  # a grasp model: the scaled copy would lose its grasp
            raise sc.fail("mismatch.model_mass_scale", "does not apply to a grasp model (its scaled copy has no "
                                                       "object or contacts); use mismatch.plant_parameters for "
                                                       "the plant's object instead")
        if not hasattr(system, "model"):
            raise sc.fail("mismatch.model_mass_scale", "applies to robots; use mismatch.plant_parameters for a "
                                                       "parametric model")
        from ..backends.pinocchio import PinocchioSystem, scaled_masses

        model = PinocchioSystem(scaled_masses(system.model, float(scale)), system.constraints)
    chart = _chart(sc, model, charts, user_chart)
    # a built-in chart name that maps to no chart: the grasped object's own coordinates are the task
    object_task = chart is None and sc.get("task.chart") in charts
    basis = None
    if "task.basis" in sc:
        if sc["task.basis"] not in charts:
            raise sc.fail("task.basis", f"= {sc['task.basis']!r} is not a velocity basis of this model")
        basis = charts[sc["task.basis"]]()
    task_dim = (basis.m if basis is not None else chart.m if chart is not None
                else len(model.object_coordinates) if object_task else 0)
    ref = make_reference(sc, task_dim) if task_dim else None
    if sc.get("reference.kind") is not None and not task_dim:
        raise sc.fail("reference.kind", "needs task.chart (a position task) or task.basis (a velocity task)")
    # initial state
    if "system.q0" in sc:
        q0 = _vector(sc, "system.q0", system.nq if hasattr(system, "nq") else system.n)
    elif object_task:
        for key in ("task.start", "task.offset", "task.offset_spread", "task.velocity_offset"):
            if key in sc:
                raise sc.fail(key, "does not apply to the object's own coordinates (no chart places it): the run "
                                   "starts at the model's grasp posture, or give system.q0")
        q0 = np.array(system.posture, float)
    else:
        if chart is None:
            raise sc.fail("system.q0", "(or task.chart with task.start / task.offset) is needed for the initial state")
        if "task.start" in sc:
            phi0 = _vector(sc, "task.start", chart.m)
        elif ref is not None and basis is None:
            phi0 = ref(0.0).pos + _vector(sc, "task.offset", chart.m, 0.0)
        else:
            raise sc.fail("task.start", "is needed for the initial state (chart coordinates at t = 0)")
        if "task.offset_spread" in sc:  # a random initial error, reproducible from `seed`
            spread = _vector(sc, "task.offset_spread", chart.m)
            phi0 = phi0 + spread * np.random.default_rng([int(sc.get("seed", 0)), 1]).uniform(-1.0, 1.0, chart.m)
        q0 = chart.psi(phi0)
    if "system.v0" in sc:
        v0 = _vector(sc, "system.v0", system.n)
    elif basis is not None and ref is not None:
        v0 = basis.jacobian(q0) @ (ref(0.0).pos + _vector(sc, "task.velocity_offset", basis.m, 0.0))
    elif chart is not None and ref is not None and "task.velocity_offset" in sc:  # moving with the reference
        v0 = chart.velocity(chart.inverse(q0), ref(0.0).vel + _vector(sc, "task.velocity_offset", chart.m))
    elif chart is not None and chart.is_rheonomic:  # at rest in the chart: moving with the manifold
        v0 = chart.velocity(chart.inverse(q0), np.zeros(chart.m))
    else:
        v0 = np.zeros(system.n)
    lam_d, force_note = _lam_d(sc, model, q0)

    def remake(p):
        return _system(sc, p)[0]

    plant = _plant(sc, system, params, remake)
    controller = make_controller(sc, model, chart, basis, ref, lam_d, plant_inertia=_plant_inertia(sc, system, plant))
    stab = sc.get("simulation.stabilization", "projection")
    if stab == "projection" and "simulation.projection_tol" in sc:
        stab = Projection(tol=float(sc["simulation.projection_tol"]))
    kwargs = {"control_period": float(sc.get("control.period", 1e-3)),
              "integrator": sc.get("simulation.integrator", "rk4"), "substeps": int(sc.get("simulation.substeps", 1)),
              "stabilization": stab}
    if "simulation.project_initial" in sc:
        kwargs["project_initial"] = bool(sc["simulation.project_initial"])
    return Built(model, plant, chart, basis, ref, lam_d, controller, q0, v0, _sensor(sc), kwargs,
                 float(sc["duration"]), force_note)


def simulate_scenario(sc: Scenario, built: Built | None = None, *, progress: bool = False,
                      description: str | None = None, **changes) -> SimulationResult:
    """Simulate a scenario (``built`` from :func:`build` when given; ``changes`` override the keyword
    arguments of :func:`~conmech.simulation.simulate`)."""
    b = built if built is not None else build(sc)
    kw = dict(b.simulate_kwargs)
    if not isinstance(b.plant, ConstrainedSystem):  # an engine: its own integrator and stabilization
        kw = {"control_period": kw["control_period"]}
    kw.update(changes)
    return simulate(b.plant, b.controller, b.q0, b.v0, b.duration, sensor=b.sensor, progress=progress,
                    description=description or sc.name, **kw)
