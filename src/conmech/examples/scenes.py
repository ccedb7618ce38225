"""The 3-D replays of the built-in examples (``conmech run NAME --viewer``): what each draws.

Each function takes the main run's :class:`~conmech.simulation.SimulationResult` and returns a
:class:`conmech.viewer.Scene` (meshcat, the ``viewer`` extra, is imported only here, when a
replay is asked for). Forces are drawn in newtons on the point where they act.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ellipse_scene", "pendulum_scene", "closed_chain_scene", "body_on_sphere_scene", "grasp_scene"]


def _lam_d(res, idx, k):
    lam_d = res.signals.get("lam_d")
    return None if lam_d is None else np.asarray(lam_d)[idx, :k]


def ellipse_scene(res, x0: float, y0: float, title: str):
    """Example 2: the Cartesian robot (a carriage on a rail along x, a slide along y), the ellipse
    ``x^2 + 4 y^2 = 1``, the end point's path, and the constraint force ``A^T lambda`` [N] on the
    end point (measured, and desired ``A^T lambda_d``).

    Parameters
    ----------
    res : SimulationResult
        A run of the ellipse robot (``q`` the joint offsets).
    x0, y0 : float
        The end point's offsets [m] (``x = x0 + q1``, ``y = y0 + q2``).
    title : str
    """
    from ..viewer import Arrow, Scene, Trace, box_body, frame_indices, point_bodies, pose

    idx = frame_indices(res.t)
    x, y = res.q[idx, 0] + x0, res.q[idx, 1] + y0
    rail = -0.75
    P = np.stack([np.column_stack((x, np.full_like(x, rail), 0 * x)), np.column_stack((x, y, 0 * x))], axis=1)
    bodies = point_bodies(P, links=[(0, 1)], radius=0.035)
    bodies.append(box_body("rail", (2.6, 0.03, 0.03), pose(p=[0.0, rail, 0.0]), color=0x8A96A3))
    s = np.linspace(0, 2 * np.pi, 200)
    curve = Trace("ellipse", np.column_stack((np.cos(s), 0.5 * np.sin(s), 0 * s)), 0x333333, full=True)
    A = np.column_stack((x, 4 * y, 0 * x))  # the constraint row (x, 4y): the force direction
    arrows = []
    lam_d = _lam_d(res, idx, 1)
    if lam_d is not None:
        arrows.append(Arrow("desired", "desired constraint force A^T lambda_d", P[:, 1], A * lam_d, 0x2CA02C,
                            width=2.2, opacity=0.4))
    arrows.append(Arrow("measured", "constraint force A^T lambda on the end point", P[:, 1], A * res.lam[idx, :1]))
    return Scene(times=res.t[idx], bodies=bodies, arrows=arrows,
                 traces=[curve, Trace("end-point path", P[:, 1])], title=title, notes=["lengths in m"])


def pendulum_scene(res, r: float, title: str):
    """Example 1: the bob on the sphere of radius ``r`` [m], its rod, its path, and the rod's
    tension ``A^T lambda`` [N] on the bob.

    Parameters
    ----------
    res : SimulationResult
        A run of the spherical pendulum (``q`` the bob's position).
    r : float
        The rod's length [m].
    title : str
    """
    from ..viewer import Arrow, Scene, Trace, frame_indices, point_bodies, sphere_body

    idx = frame_indices(res.t)
    q = res.q[idx]
    P = np.stack([np.zeros_like(q), q], axis=1)
    bodies = point_bodies(P, links=[(0, 1)], radius=0.05) + [sphere_body("sphere", np.zeros(3), r, opacity=0.2)]
    return Scene(times=res.t[idx], bodies=bodies,
                 arrows=[Arrow("tension", "constraint force A^T lambda on the bob", q, q * res.lam[idx, :1])],
                 traces=[Trace("path", q * 1.01)], title=title)


def closed_chain_scene(res, mech, title: str):
    """Examples 5 and the five-bar: every chain's links and joints (planar, z = 0), the bases,
    and the end point's path.

    Parameters
    ----------
    res : SimulationResult
    mech : ClosedChainMechanism
        The mechanism run (its :meth:`~conmech.models.closed_chain.ClosedChainMechanism.joint_points`).
    title : str
    """
    from ..viewer import Scene, Trace, frame_indices, point_bodies

    idx = frame_indices(res.t)
    chains = [mech.joint_points(q) for q in res.q[idx]]
    pts, links, off = [], [], 0
    for c in range(len(chains[0])):
        npts = chains[0][c].shape[0]
        pts.append(np.array([fr[c] for fr in chains]))
        links += [(off + j, off + j + 1) for j in range(npts - 1)]
        off += npts
    P2 = np.concatenate(pts, axis=1)  # (F, points, 2)
    P = np.concatenate([P2, np.zeros(P2.shape[:2] + (1,))], axis=2)
    end = P[:, pts[0].shape[1] - 1]
    return Scene(times=res.t[idx], bodies=point_bodies(P, links=links, radius=0.015),
                 traces=[Trace("end-point path", end)], title=title, notes=["lengths in m"])


def body_on_sphere_scene(res, rho: float, title: str):
    """Examples 3 and 4: the fingertip body (a disc whose face touches the sphere at its frame's
    origin), the sphere of radius ``rho`` [m], the contact path, and the normal contact force
    [N] on the sphere (measured ``lambda_0``, desired ``lambda_d,0``).

    Parameters
    ----------
    res : SimulationResult
        A run of the rigid body (``q = (p, quat)``).
    rho : float
        The sphere's radius [m] (centre at the origin).
    title : str
    """
    from ..dynamics.rigid_body import pose as body_pose
    from ..viewer import Arrow, Body, Scene, Shape, Trace, frame_indices, meshcat_geometry, pose, sphere_body

    g = meshcat_geometry()
    idx = frame_indices(res.t)
    poses = np.array([pose(*body_pose(q)) for q in res.q[idx]])
    p = poses[:, :3, 3]
    n_in = -p / np.linalg.norm(p, axis=1, keepdims=True)  # into the sphere (centre at the origin)
    # the body's z axis points into the sphere: the disc sits outside, along -z
    disc = Shape(g.Cylinder(0.01, radius=0.03), 0x4A5A6A, 1.0,
                 pose(np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]]), [0.0, 0.0, -0.005]))
    arrows = []
    lam_d = _lam_d(res, idx, 1)
    if lam_d is not None:
        arrows.append(Arrow("desired", "desired normal force lambda_d (on the sphere)", p, n_in * lam_d, 0x2CA02C,
                            width=2.2, opacity=0.4))
    arrows.append(Arrow("measured", "normal contact force lambda_0 (on the sphere)", p, n_in * res.lam[idx, :1]))
    return Scene(times=res.t[idx], bodies=[Body("finger", (disc,), poses), sphere_body("sphere", np.zeros(3), rho)],
                 arrows=arrows, traces=[Trace("contact path", p * 1.01)], title=title)


def grasp_scene(res, model, title: str, *, contacts, object_frame: str, opacity: dict | None = None,
                extra_bodies=None):
    """A grasp (``dual-arm-box``, ``three-finger-grasp``): the MJCF model's own geoms (the arms or
    fingers and the object) at the logged configurations, the object's path, and at each contact the
    force on the object [N] measured by the plant (``-lam`` of the contact's 3 force rows) and its
    desired internal part.

    Parameters
    ----------
    res : SimulationResult
    model : PinocchioSystem
        The grasp model, with its MJCF text (``model.mjcf``).
    title : str
    contacts : sequence of (label, first row, callable ``data -> (3,)``)
        Each contact: a legend label, the first of its 3 force rows, and its point in the world from
        a ``pinocchio.Data`` after the frame placements.
    object_frame : str
        The object's frame (its origin's path is drawn).
    opacity : dict, optional
        Alpha of geoms by name (a translucent object shows the forces inside it).
    extra_bodies : callable ``qs -> list of Body``, optional
        More bodies at the frames' configurations ``qs`` (F, nq), e.g. a URDF's visual links.
    """
    import mujoco

    from ..backends.mujoco import qpos_from_pinocchio
    from ..viewer import Arrow, Scene, Trace, frame_indices, mujoco_bodies

    idx = frame_indices(res.t)
    qs = res.q[idx]
    mj = mujoco.MjModel.from_xml_string(model.mjcf)
    qpos = np.array([qpos_from_pinocchio(mj, q) for q in qs])  # a free object's quaternion in MuJoCo's order
    bodies = mujoco_bodies(mj, qpos, opacity=opacity)
    if extra_bodies is not None:
        bodies += extra_bodies(qs)
    fid = model.model.getFrameId(object_frame)
    points = np.empty((len(contacts), idx.size, 3))
    centre = np.empty((idx.size, 3))
    for f, q in enumerate(qs):
        data = model.frame_placements(q)
        centre[f] = data.oMf[fid].translation
        for c, (_, _, where) in enumerate(contacts):
            points[c, f] = where(data)
    lam, lam_d = np.nan_to_num(res.lam[idx]), res.signals.get("lam_int_d")
    arrows = []
    for c, (label, row, _) in enumerate(contacts):
        if lam_d is not None:
            arrows.append(Arrow(f"desired {c}", f"desired internal force on the object, {label}", points[c],
                                -np.asarray(lam_d)[idx, row:row + 3], 0x2CA02C, width=2.2, opacity=0.4))
        arrows.append(Arrow(f"measured {c}", f"contact force on the object, {label}", points[c],
                            -lam[:, row:row + 3], 0xD62728))
    return Scene(times=res.t[idx], bodies=bodies, arrows=arrows, traces=[Trace("object path", centre)], title=title)
