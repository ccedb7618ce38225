"""See a run: a self-contained 3-D replay in the browser (``replay.html``).

A replay is one HTML file that opens offline — no network, no CDN: meshcat's three.js viewer
(``meshcat`` package, its bundled ``main.min.js``) inlined, followed by the scene as meshcat
commands (msgpack, base64) that run synchronously at load. Geometry is stored once; every frame
stores poses only (a three.js animation clip), so a 10 s arm replay is a few MB. The viewer's
own controls (the "Animations" folder: play, pause, reset, a time slider) play it back; the
page also plays it on load and honours ``#t=SECONDS`` in the address (pause at that time —
what the browser test and the documentation's screenshots use).

What a replay shows is a :class:`Scene`: moving :class:`Body` objects (shapes with a pose per
frame — robot links from URDF meshes through Pinocchio's geometry model, MuJoCo geoms, simple
primitives), static bodies (the constraint surface), :class:`Trace` objects (the contact path so
far) and :class:`Arrow` objects (the measured and the desired constraint force, scaled in m/N and
labelled in a legend). :func:`write_replay` writes one; :func:`replay` builds the scene of any
:class:`~conmech.simulation.SimulationResult` of a Pinocchio arm, a rigid body, or any system
with a ``points(q)`` function, and writes it.

Frames: the logged samples decimated to at least ``fps`` frames per simulated second
(:func:`frame_indices`), the last sample always included.
"""

from __future__ import annotations

import base64
import html as html_lib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Shape", "Body", "Arrow", "Trace", "Scene", "ReplayInfo", "write_replay", "replay", "frame_indices",
           "pinocchio_bodies", "mujoco_bodies", "surface_mesh", "point_bodies", "sphere_body", "box_body", "pose",
           "MissingViewerError", "meshcat_geometry", "screenshot", "find_browser"]


class MissingViewerError(ImportError):
    """The replay needs the ``viewer`` extra (meshcat)."""


def _meshcat():
    try:
        import meshcat.geometry as g
        import umsgpack
    except ImportError as exc:  # pragma: no cover - the extra is missing
        raise MissingViewerError("a replay needs the 'viewer' extra (meshcat): pip install 'conmech[viewer]'") from exc
    return g, umsgpack


def meshcat_geometry():
    """``meshcat.geometry`` (the shapes a :class:`Shape` holds); raises
    :class:`MissingViewerError` with the install command when the ``viewer`` extra is missing."""
    return _meshcat()[0]


# ---------------------------------------------------------------------------------------------
# the scene
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Shape:
    """One drawable in a body's frame.

    Attributes
    ----------
    geometry : meshcat geometry
        ``meshcat.geometry.Box``, ``Sphere``, ``Cylinder`` (along its local y axis), a
        ``TriangularMeshGeometry``, …
    color : int
        ``0xRRGGBB``.
    opacity : float
        1 opaque, < 1 transparent.
    offset : ndarray (4, 4), optional
        The shape's placement in the body frame (identity when None).
    """

    geometry: Any
    color: int = 0x9AA7B8
    opacity: float = 1.0
    offset: np.ndarray | None = None


@dataclass(frozen=True)
class Body:
    """Shapes that move together: ``poses`` (F, 4, 4) world poses per frame, or (4, 4) for a
    static body."""

    name: str
    shapes: tuple[Shape, ...]
    poses: np.ndarray


@dataclass(frozen=True)
class Arrow:
    """A force arrow: ``origins`` (F, 3) [m] and ``vectors`` (F, 3) [N], drawn at the scene's
    ``force_scale`` [m/N]; ``label`` goes into the legend; ``width`` scales its thickness (a
    wide translucent arrow around a thin opaque one shows a desired and a measured force)."""

    name: str
    label: str
    origins: np.ndarray
    vectors: np.ndarray
    color: int = 0xD62728
    width: float = 1.0
    opacity: float = 1.0


@dataclass(frozen=True)
class Trace:
    """A path drawn up to the current frame: ``points`` (F, 3) [m]; ``full``: a static curve
    drawn whole from the start (``points`` (P, 3), e.g. the constraint curve)."""

    name: str
    points: np.ndarray
    color: int = 0x1F77B4
    full: bool = False


@dataclass(frozen=True)
class Scene:
    """Everything a replay draws, over the frame times ``times`` (F,) [s].

    Attributes
    ----------
    force_scale : float, optional
        Arrow length per newton [m/N]; None: the 95th percentile of the forces is drawn as a
        quarter of the scene's extent.
    notes : list of str
        Extra legend lines (units, what the colours mean).
    """

    times: np.ndarray
    bodies: list[Body] = field(default_factory=list)
    arrows: list[Arrow] = field(default_factory=list)
    traces: list[Trace] = field(default_factory=list)
    title: str = "conmech replay"
    force_scale: float | None = None
    notes: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class ReplayInfo:
    """What :func:`write_replay` wrote: ``path``, its size [bytes], ``frames``, the frame rate
    [1/s] and the simulated duration [s]."""

    path: Path
    bytes: int
    frames: int
    fps: float
    duration: float


def pose(R=None, p=None) -> np.ndarray:
    """The homogeneous transform (4, 4) of a rotation and a position.

    Parameters
    ----------
    R : array_like (3, 3), optional
        Rotation (identity when None).
    p : array_like (3,), optional
        Position [m] (zero when None).
    """
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def frame_indices(t: np.ndarray, fps: float = 30.0) -> np.ndarray:
    """Indices of the samples ``t`` (N,) to show: every ``step``-th sample with ``step`` the
    largest that keeps at least ``fps`` frames per simulated second, and the last sample."""
    t = np.asarray(t, float)
    if t.size < 2:
        return np.arange(t.size)
    dt = float(np.median(np.diff(t)))
    step = max(1, int(math.floor(1.0 / (fps * dt) + 1e-9))) if dt > 0 else 1
    idx = np.arange(0, t.size, step)
    if idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    return idx


# ---------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------
def _quat_xyzw(R: np.ndarray) -> list[float]:
    """three.js quaternion (x, y, z, w) of a rotation matrix (Shepperd's method)."""
    m = R
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        w, x, y, z = 0.25 * s, (m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        w, x, y, z = (m[2, 1] - m[1, 2]) / s, 0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        w, x, y, z = (m[0, 2] - m[2, 0]) / s, (m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        w, x, y, z = (m[1, 0] - m[0, 1]) / s, (m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s
    return [float(x), float(y), float(z), float(w)]


def _y_to(d: np.ndarray) -> np.ndarray:
    """A rotation taking the y axis onto the unit vector ``d`` (three.js cylinders lie along y)."""
    y = np.array([0.0, 1.0, 0.0])
    c = float(y @ d)
    if c < -1 + 1e-12:
        return np.diag([1.0, -1.0, -1.0])
    k = np.cross(y, d)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + K + K @ K / (1 + c)


class _Track:
    """One animated property of one node: keys (time [s], value) in three.js' clip layout."""

    def __init__(self, prop: str, jstype: str):
        self.prop, self.jstype, self.keys = prop, jstype, []

    def add(self, time: float, value):
        self.keys.append({"time": float(time), "value": value})

    def lower(self):
        return {"name": "." + self.prop, "type": self.jstype, "keys": self.keys}


class _Writer:
    """meshcat commands for one scene (lowered to msgpack)."""

    def __init__(self):
        self.g, self.msgpack = _meshcat()
        self.commands: list[bytes] = []
        self.clips: dict[str, dict[str, _Track]] = {}

    def send(self, cmd: dict):
        self.commands.append(self.msgpack.packb(cmd))

    def set_object(self, path: str, geometry, color: int, opacity: float):
        g = self.g
        mat = g.MeshLambertMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)
        obj = g.Mesh(geometry, mat)
        self.send({"type": "set_object", "path": path, "object": obj.lower()})

    def set_line(self, path: str, points: np.ndarray, color: int):
        g = self.g
        obj = g.Line(g.PointsGeometry(np.asarray(points, np.float32).T), g.LineBasicMaterial(color=color, linewidth=2))
        self.send({"type": "set_object", "path": path, "object": obj.lower()})

    def set_transform(self, path: str, T: np.ndarray):
        self.send({"type": "set_transform", "path": path, "matrix": [float(x) for x in np.asarray(T).T.ravel()]})

    def set_property(self, path: str, key: str, value):
        self.send({"type": "set_property", "path": path, "property": key, "value": value})

    def track(self, path: str, prop: str, jstype: str) -> _Track:
        tracks = self.clips.setdefault(path, {})
        if prop not in tracks:
            tracks[prop] = _Track(prop, jstype)
        return tracks[prop]

    def animate(self):
        anims = [{"path": path, "clip": {"fps": 1.0, "name": "default",  # key times in seconds
                                         "tracks": [t.lower() for t in tracks.values()]}}
                 for path, tracks in self.clips.items()]
        self.send({"type": "set_animation", "path": "", "animations": anims,
                   "options": {"play": True, "repetitions": 1}})


def _extent(scene: Scene) -> tuple[np.ndarray, float]:
    pts = []
    for b in scene.bodies:
        P = np.asarray(b.poses)[..., :3, 3].reshape(-1, 3)
        pts.append(P)
        for s in b.shapes:  # a large static shape (the constraint sphere) widens the view
            r = getattr(s.geometry, "radius", None)
            if isinstance(r, (int, float)) and P.shape[0] == 1:
                pts.append(P + np.array([[r, r, r], [-r, -r, -r]]))
    for tr in scene.traces:
        pts.append(np.asarray(tr.points).reshape(-1, 3))
    for a in scene.arrows:
        pts.append(np.asarray(a.origins).reshape(-1, 3))
    P = np.concatenate(pts) if pts else np.zeros((1, 3))
    lo, hi = P.min(axis=0), P.max(axis=0)
    return (lo + hi) / 2, float(max(np.max(hi - lo), 0.2))


_HTML = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#conmech-legend {{ position: absolute; left: 10px; bottom: 10px; padding: 6px 10px; background: rgba(255,255,255,0.85);
  font: 13px sans-serif; border-radius: 4px; pointer-events: none; }}
#conmech-legend span.sw {{ display: inline-block; width: 12px; height: 12px; margin-right: 6px; vertical-align: -1px; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
<div id="conmech-legend"><b>{title}</b> &nbsp; t = <span id="conmech-time">0.00</span> s<br>{legend}</div>
<script>
{mainjs}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var conmechCommands = {commands};
function conmechDecode(b64) {{ var s = atob(b64); var a = new Uint8Array(s.length);
  for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i); return a; }}
for (var i = 0; i < conmechCommands.length; i++) viewer.handle_command_bytearray(conmechDecode(conmechCommands[i]));
(function () {{
  var m = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
  if (m) {{ viewer.animator.pause(); viewer.animator.seek(parseFloat(m[1]) - {t0}); }}
  var label = document.getElementById("conmech-time");
  function show() {{
    var a = viewer.animator.actions; if (a.length) label.textContent = (a[0].time + {t0}).toFixed(2); }}
  show(); setInterval(show, 100);
}})();
</script>
</body>
</html>
"""


def write_replay(scene: Scene, path, *, fps: float | None = None) -> ReplayInfo:
    """Write ``scene`` as one self-contained HTML file.

    Parameters
    ----------
    scene : Scene
    path : str or Path
        The file to write (its folder must exist).
    fps : float, optional
        Only reported (the clip's keys are at ``scene.times``, played in simulated time);
        default: frames per simulated second of ``scene.times``.

    Returns
    -------
    ReplayInfo
    """
    import meshcat

    times = np.asarray(scene.times, float)
    F = times.size
    if F == 0:
        raise ValueError("the scene has no frames")
    if fps is None:
        fps = float((F - 1) / (times[-1] - times[0])) if F > 1 and times[-1] > times[0] else 30.0
    ft = times - times[0]  # key times of the clip [s]: the replay plays in simulated time
    w = _Writer()
    g = w.g
    center, size = _extent(scene)
    root = "/conmech"
    w.set_transform(root, pose(p=-center))  # the scene around the origin, where the camera looks
    w.set_property("/Cameras/default/rotated/<object>", "position",
                   [float(0.9 * size), float(0.55 * size), float(0.9 * size)])  # (y up in that frame)
    w.set_property("/Grid", "visible", False)
    w.set_property("/Axes", "visible", False)
    for b in scene.bodies:
        bp = f"{root}/bodies/{b.name}"
        for i, s in enumerate(b.shapes):
            sp_ = f"{bp}/{i}"
            w.set_object(sp_, s.geometry, s.color, s.opacity)
            if s.offset is not None:
                w.set_transform(sp_, s.offset)
        P = np.asarray(b.poses, float)
        if P.ndim == 2:
            w.set_transform(bp, P)
            continue
        tp, tq = w.track(bp, "position", "vector3"), w.track(bp, "quaternion", "quaternion")
        for f in range(F):
            tp.add(ft[f], [float(x) for x in P[f, :3, 3]])
            tq.add(ft[f], _quat_xyzw(P[f, :3, :3]))
    # the contact path so far: chunks that appear when the replay reaches them
    for tr in scene.traces:
        pts = np.asarray(tr.points, float)
        if tr.full:
            w.set_line(f"{root}/traces/{tr.name}/all", pts, tr.color)
            continue
        nchunk = min(60, max(1, F - 1))
        cuts = np.linspace(0, F - 1, nchunk + 1).round().astype(int)
        for c in range(nchunk):
            a, z = cuts[c], cuts[c + 1]
            if z <= a:
                continue
            cp = f"{root}/traces/{tr.name}/{c}"
            w.set_line(cp, pts[a:z + 1], tr.color)
            vis = w.track(cp, "visible", "boolean")
            vis.add(0.0, bool(a == 0))
            if a > 0:
                vis.add(ft[a], True)
    # force arrows: a unit shaft scaled to the force's length, and a head at its tip
    scale = scene.force_scale
    if scale is None:  # the 95th percentile of the forces (not an impact spike) as a quarter of the scene
        fmax = max([float(np.percentile(np.linalg.norm(a.vectors, axis=-1), 95)) for a in scene.arrows] or [0.0])
        scale = 0.25 * size / fmax if fmax > 0 else 1.0
    rad = 0.008 * size
    for a in scene.arrows:
        ap = f"{root}/arrows/{a.name}"
        r_a = rad * a.width
        w.set_object(f"{ap}/shaft/body", g.Cylinder(1.0, radius=r_a), a.color, a.opacity)
        w.set_transform(f"{ap}/shaft/body", pose(p=[0.0, 0.5, 0.0]))
        w.set_object(f"{ap}/head/body", g.Cylinder(4 * r_a, radiusTop=0.0, radiusBottom=2.2 * r_a), a.color, a.opacity)
        w.set_transform(f"{ap}/head/body", pose(p=[0.0, 2 * r_a, 0.0]))
        O, V = np.asarray(a.origins, float), np.asarray(a.vectors, float)
        tp, tq = w.track(ap, "position", "vector3"), w.track(ap, "quaternion", "quaternion")
        ts, th = w.track(f"{ap}/shaft", "scale", "vector3"), w.track(f"{ap}/head", "position", "vector3")
        hv = w.track(ap, "visible", "boolean")
        for f in range(F):
            L = float(np.linalg.norm(V[f]))
            d = V[f] / L if L > 0 else np.array([0.0, 0.0, 1.0])
            tp.add(ft[f], [float(x) for x in O[f]])
            tq.add(ft[f], _quat_xyzw(_y_to(d)))
            ts.add(ft[f], [1.0, max(L * scale, 1e-6), 1.0])
            th.add(ft[f], [0.0, float(L * scale), 0.0])
            if f == 0 or (L > 0) != (float(np.linalg.norm(V[f - 1])) > 0):
                hv.add(ft[f], bool(L > 0))
    w.animate()
    esc = html_lib.escape
    legend = [f'<span class="sw" style="background:#{a.color:06x}"></span>{esc(a.label)}' for a in scene.arrows]
    legend += [f'<span class="sw" style="background:#{t.color:06x}"></span>{esc(t.name)}' for t in scene.traces
               if not t.full]
    if scene.arrows:
        legend.append(f"arrows: {1.0 / scale:.3g} N per {1.0:g} m (1 cm = {0.01 / scale:.3g} N)")
    legend += [esc(n) for n in scene.notes]
    mainjs = (Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js").read_text(encoding="utf-8")
    html = _HTML.format(title=esc(scene.title), legend="<br>".join(legend), mainjs=mainjs, t0=f"{times[0]:.12g}",
                        commands=json.dumps([base64.b64encode(c).decode("ascii") for c in w.commands]))
    out = Path(path)
    out.write_text(html, encoding="utf-8")
    return ReplayInfo(out, out.stat().st_size, F, fps, float(times[-1] - times[0]))


# ---------------------------------------------------------------------------------------------
# bodies from models
# ---------------------------------------------------------------------------------------------
def _mesh_with_normals(vertices, faces):
    """A ``TriangularMeshGeometry`` that also carries area-weighted vertex normals (lit shading)."""
    g, _ = _meshcat()
    from meshcat.geometry import pack_numpy_array

    V = np.asarray(vertices, np.float32)
    Fc = np.asarray(faces, np.uint32)
    n = np.cross(V[Fc[:, 1]] - V[Fc[:, 0]], V[Fc[:, 2]] - V[Fc[:, 0]])
    N = np.zeros_like(V)
    for j in range(3):
        np.add.at(N, Fc[:, j], n)
    N /= np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-12)
    geom = g.TriangularMeshGeometry(V, Fc)
    base_lower = geom.lower

    def lower(object_data, _b=base_lower, _N=N.astype(np.float32)):
        out = _b(object_data)
        out["data"]["attributes"]["normal"] = pack_numpy_array(_N.T)
        return out

    geom.lower = lower
    return geom


def surface_mesh(surface, u_range, v_range, n: tuple[int, int] = (48, 24)):
    """A triangle mesh of a :class:`~conmech.contact.ParametricSurface` over a parameter box.

    Parameters
    ----------
    surface : ParametricSurface
    u_range, v_range : (float, float)
        The parameter ranges to sample (points outside the surface's domain are skipped).
    n : (int, int)
        Samples along u and v.
    """
    us, vs = np.linspace(*u_range, n[0]), np.linspace(*v_range, n[1])
    P = np.full((n[0], n[1], 3), np.nan)
    for i, u in enumerate(us):
        for j, v in enumerate(vs):
            try:
                P[i, j] = surface.point(np.array([u, v]))
            except Exception:  # outside the domain: a hole in the mesh
                pass
    idx = np.arange(n[0] * n[1]).reshape(n)
    faces = []
    ok = np.isfinite(P[..., 0])
    for i in range(n[0] - 1):
        for j in range(n[1] - 1):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            if ok[i, j] and ok[i + 1, j] and ok[i + 1, j + 1]:
                faces.append((a, b, c))
            if ok[i, j] and ok[i + 1, j + 1] and ok[i, j + 1]:
                faces.append((a, c, d))
    V = np.nan_to_num(P.reshape(-1, 3))
    faces = np.array(faces, dtype=np.uint32).reshape(-1, 3)
    return _mesh_with_normals(np.vstack([V, V]), np.vstack([faces, faces[:, ::-1] + V.shape[0]]))  # two-sided


def _fcl_shape(geom, scale):
    """A meshcat geometry (and a local offset) of a coal/hpp-fcl collision shape."""
    g, _ = _meshcat()
    kind = type(geom).__name__
    if kind.startswith("BVHModel") or kind == "Convex":
        V = np.asarray(geom.vertices(), float) * np.asarray(scale, float)
        nt = geom.num_tris if hasattr(geom, "num_tris") else geom.num_polygons
        tri = geom.tri_indices if hasattr(geom, "tri_indices") else geom.polygons
        Fc = np.array([[tri(i)[j] for j in range(3)] for i in range(nt)], dtype=np.uint32)
        return _mesh_with_normals(V, Fc), None
    if kind == "Box":
        return g.Box(list(2 * np.asarray(geom.halfSide))), None
    if kind == "Sphere":
        return g.Sphere(float(geom.radius)), None
    if kind in ("Cylinder", "Capsule"):  # along z in coal, along y in three.js
        R = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
        return g.Cylinder(2 * float(geom.halfLength), radius=float(geom.radius)), pose(R)
    return None, None


def pinocchio_bodies(model, qs: np.ndarray, visual_model=None, *, color: int = 0xB8C2CC) -> list[Body]:
    """The links of a Pinocchio model over configurations ``qs`` (F, nq).

    With a ``visual_model`` (a ``pinocchio.GeometryModel``, e.g. from a URDF's visual
    elements) each geometry object is drawn once — meshes as triangle meshes, primitives as
    primitives — and moved by ``updateGeometryPlacements``; without one, each joint is a sphere
    and each link a cylinder from its parent joint.
    """
    import pinocchio as pin

    g, _ = _meshcat()
    qs = np.asarray(qs, float)
    data = model.createData()
    bodies = []
    if visual_model is not None:
        gdata = pin.GeometryData(visual_model)
        poses = np.empty((len(visual_model.geometryObjects), qs.shape[0], 4, 4))
        for f, q in enumerate(qs):
            pin.forwardKinematics(model, data, q)
            pin.updateGeometryPlacements(model, data, visual_model, gdata)
            for i in range(len(visual_model.geometryObjects)):
                poses[i, f] = gdata.oMg[i].homogeneous
        for i, go in enumerate(visual_model.geometryObjects):
            geom, off = _fcl_shape(go.geometry, go.meshScale)
            if geom is None:
                continue
            rgba = np.asarray(go.meshColor)
            col = color if np.allclose(rgba[:3], 0.9) or np.allclose(rgba[:3], 0) else \
                int(rgba[0] * 255) << 16 | int(rgba[1] * 255) << 8 | int(rgba[2] * 255)
            bodies.append(Body(go.name, (Shape(geom, col, float(rgba[3]) if rgba[3] > 0 else 1.0, off),), poses[i]))
        return bodies
    P = np.empty((model.njoints, qs.shape[0], 3))
    for f, q in enumerate(qs):
        pin.forwardKinematics(model, data, q)
        for j in range(model.njoints):
            P[j, f] = data.oMi[j].translation
    size = float(max(np.ptp(P.reshape(-1, 3), axis=0).max(), 0.2))
    r = 0.025 * size
    for j in range(1, model.njoints):
        bodies.append(Body(f"joint_{model.names[j]}", (Shape(g.Sphere(1.4 * r), 0x4A5A6A),),
                           np.array([pose(p=p) for p in P[j]])))
        parent = model.parents[j]
        poses = []
        for f in range(qs.shape[0]):
            d = P[j, f] - P[parent, f]
            L = float(np.linalg.norm(d))
            poses.append(pose(_y_to(d / L) if L > 1e-9 else np.eye(3), (P[j, f] + P[parent, f]) / 2))
        L0 = float(np.linalg.norm(P[j, 0] - P[parent, 0]))
        if L0 > 1e-9:
            bodies.append(Body(f"link_{model.names[j]}", (Shape(g.Cylinder(L0, radius=r), color),), np.array(poses)))
    return bodies


def mujoco_bodies(model, qs: np.ndarray, *, color: int = 0xB8C2CC, skip_groups=(3, 4, 5),
                  opacity: dict[str, float] | None = None) -> list[Body]:
    """The geoms of a MuJoCo model (``mujoco.MjModel``) over configurations ``qs`` (F, nq):
    what the MuJoCo plant simulated. Geoms of the visual groups in ``skip_groups`` (collision
    proxies by convention) and planes are left out; ``opacity`` overrides the alpha of geoms by
    name (e.g. a translucent object, so the forces inside show)."""
    import mujoco

    g, _ = _meshcat()
    d = mujoco.MjData(model)
    qs = np.asarray(qs, float)
    G = model.ngeom
    poses = np.empty((G, qs.shape[0], 4, 4))
    for f, q in enumerate(qs):
        d.qpos[:] = q
        mujoco.mj_kinematics(model, d)
        for i in range(G):
            poses[i, f] = pose(d.geom_xmat[i].reshape(3, 3), d.geom_xpos[i])
    T = mujoco.mjtGeom
    bodies = []
    Rz2y = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)
    for i in range(G):
        if int(model.geom_group[i]) in skip_groups:
            continue
        kind, s = int(model.geom_type[i]), model.geom_size[i]
        rgba = model.geom_rgba[i]
        col = int(rgba[0] * 255) << 16 | int(rgba[1] * 255) << 8 | int(rgba[2] * 255)
        off = None
        if kind == T.mjGEOM_SPHERE:
            geom = g.Sphere(float(s[0]))
        elif kind == T.mjGEOM_BOX:
            geom = g.Box(list(2 * s[:3]))
        elif kind in (T.mjGEOM_CYLINDER, T.mjGEOM_CAPSULE):
            geom, off = g.Cylinder(2 * float(s[1]), radius=float(s[0])), pose(Rz2y)
        elif kind == T.mjGEOM_ELLIPSOID:
            geom = g.Ellipsoid(list(s[:3]))
        elif kind == T.mjGEOM_MESH:
            m = int(model.geom_dataid[i])
            va, vn = int(model.mesh_vertadr[m]), int(model.mesh_vertnum[m])
            fa, fn = int(model.mesh_faceadr[m]), int(model.mesh_facenum[m])
            geom = _mesh_with_normals(model.mesh_vert[va:va + vn], model.mesh_face[fa:fa + fn])
            if np.allclose(rgba[:3], 0.5):
                col = color
        else:  # planes, height fields, lines: not drawn
            continue
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, i) or f"geom{i}"
        alpha = (opacity or {}).get(name, float(rgba[3]) if rgba[3] > 0 else 1.0)
        bodies.append(Body(name, (Shape(geom, col, alpha, off),), poses[i]))
    return bodies


def sphere_body(name: str, center, radius: float, *, color: int = 0xE8C07A, opacity: float = 0.55) -> Body:
    """A static sphere (a constraint surface) of ``radius`` [m] at ``center`` (3,)."""
    g, _ = _meshcat()
    return Body(name, (Shape(g.Sphere(float(radius)), color, opacity),), pose(p=np.asarray(center, float)))


def box_body(name: str, lengths, poses, *, color: int = 0x4A5A6A, offset=None) -> Body:
    """A box body.

    Parameters
    ----------
    name : str
    lengths : array_like (3,)
        Side lengths [m].
    poses : array_like (F, 4, 4) or (4, 4)
        World poses per frame, or one static pose.
    color : int
        ``0xRRGGBB``.
    offset : array_like (4, 4), optional
        The box's placement in the body frame.
    """
    g, _ = _meshcat()
    return Body(name, (Shape(g.Box([float(x) for x in lengths]), color, 1.0, offset),), np.asarray(poses, float))


def point_bodies(points: np.ndarray, *, links: tuple = (), radius: float | None = None, color: int = 0x4A5A6A,
                 link_color: int = 0xB8C2CC, prefix: str = "p") -> list[Body]:
    """Spheres at moving points and cylinders between them — the picture of a planar linkage or
    a point mass.

    Parameters
    ----------
    points : array_like (F, P, 3)
        The points' positions per frame [m].
    links : sequence of (int, int)
        Pairs of point indices joined by a rigid cylinder (its length that of frame 0).
    radius : float, optional
        Sphere radius [m] (default 2 % of the points' extent).
    color, link_color : int
        ``0xRRGGBB`` of the spheres and of the links.
    prefix : str
        Body names' prefix.
    """
    g, _ = _meshcat()
    P = np.asarray(points, float)
    F, n = P.shape[:2]
    size = float(max(np.ptp(P.reshape(-1, 3), axis=0).max(), 0.2))
    r = radius if radius is not None else 0.02 * size
    bodies = [Body(f"{prefix}{i}", (Shape(g.Sphere(r), color),), np.array([pose(p=p) for p in P[:, i]]))
              for i in range(n)]
    for a, b in links:
        L0 = float(np.linalg.norm(P[0, b] - P[0, a]))
        if L0 <= 1e-9:
            continue
        poses = []
        for f in range(F):
            d = P[f, b] - P[f, a]
            L = float(np.linalg.norm(d))
            poses.append(pose(_y_to(d / L) if L > 1e-9 else np.eye(3), (P[f, a] + P[f, b]) / 2))
        bodies.append(Body(f"{prefix}link{a}_{b}", (Shape(g.Cylinder(L0, radius=0.45 * r), link_color),),
                           np.array(poses)))
    return bodies


def find_browser() -> str | None:
    """A headless-capable Chromium on the PATH (``chromium``, ``chromium-headless-shell``, …)."""
    import shutil

    for name in ("chromium", "chromium-headless-shell", "chromium-browser", "google-chrome"):
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(html, png, t: float, *, size=(1000, 700), browser: str | None = None, timeout: float = 180.0) -> Path:
    """A PNG of a replay paused at simulated time ``t`` [s], rendered by headless Chromium
    (software GL, every network request refused).

    Parameters
    ----------
    html, png : str or Path
        The replay and the image to write.
    t : float
    size : (int, int)
        Window size [px].
    browser : str, optional
        The Chromium executable (default :func:`find_browser`).
    """
    import subprocess

    browser = browser or find_browser()
    if browser is None:
        raise FileNotFoundError("no Chromium found: apt-get install -y chromium (Debian) or put one on the PATH")
    html, png = Path(html).resolve(), Path(png).resolve()
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--use-gl=swiftshader",
           "--enable-unsafe-swiftshader", "--proxy-server=127.0.0.1:9", "--host-resolver-rules=MAP * ~NOTFOUND",
           "--virtual-time-budget=4000", f"--window-size={size[0]},{size[1]}", f"--screenshot={png}", f"file://{html}#t={t}"]
    subprocess.run(cmd, check=True, capture_output=True, timeout=timeout)
    return png


# ---------------------------------------------------------------------------------------------
# any result
# ---------------------------------------------------------------------------------------------
def replay(result, system, path, *, fps: float = 30.0, visual_model=None, points=None, links=(),
           statics: list[Body] | None = None, arrows=None, traces=None, title: str | None = None,
           force_scale: float | None = None, notes=()) -> ReplayInfo:
    """Write the replay of a :class:`~conmech.simulation.SimulationResult`.

    Parameters
    ----------
    result : SimulationResult
    system : ConstrainedSystem
        A :class:`~conmech.backends.pinocchio.PinocchioSystem` (its links, from ``visual_model``
        when given), a :class:`~conmech.RigidBody` (a box at its pose), or any system when
        ``points`` is given.
    path : str or Path
        The HTML file.
    fps : float
        At least this many frames per simulated second.
    points : callable, optional
        ``points(q) -> (P, 3)``: points to draw as spheres (joined by ``links``, pairs of point
        indices) — for SymPy and planar models.
    statics : list of Body, optional
        Static bodies (the constraint surface).
    arrows, traces : callable, optional
        ``arrows(result, idx) -> list[Arrow]`` and ``traces(result, idx) -> list[Trace]`` over the
        frame sample indices ``idx``.
    title, force_scale, notes
        As in :class:`Scene`.

    Returns
    -------
    ReplayInfo
    """
    idx = frame_indices(result.t, fps)
    qs = np.asarray(result.q)[idx]
    bodies: list[Body] = []
    kind = type(system).__name__
    if points is not None:
        bodies = point_bodies(np.array([points(q) for q in qs]), links=links)
    elif hasattr(system, "model") and hasattr(system.model, "njoints"):  # a Pinocchio model
        bodies = pinocchio_bodies(system.model, qs, visual_model)
    elif kind == "RigidBody":
        from .dynamics.rigid_body import pose as body_pose

        bodies = [box_body("body", (0.06, 0.06, 0.02), np.array([pose(*body_pose(q)) for q in qs]))]
    else:
        raise TypeError(f"replay() has no built-in picture of a {kind}; pass points=lambda q: ... (P, 3) "
                        f"positions to draw, or build a Scene and call write_replay()")
    scene = Scene(times=np.asarray(result.t)[idx], bodies=bodies + list(statics or []),
                  arrows=list(arrows(result, idx)) if arrows else [],
                  traces=list(traces(result, idx)) if traces else [],
                  title=title or str(result.info.get("description", "conmech replay")), force_scale=force_scale,
                  notes=list(notes))
    return write_replay(scene, path)
