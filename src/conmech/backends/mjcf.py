"""Writing MJCF scenes that Pinocchio and MuJoCo read alike: robots from URDF files attached to one
root body, floating objects, numbers written in full precision.

Pinocchio's MJCF parser reads the first top-level body of ``<worldbody>`` and skips what lies inside
``<frame>`` elements, so a scene is one root body and the frames MuJoCo's model editor writes when
it attaches a robot are flattened away (:func:`flatten_frames`). A floating object is a top-level
body on a free joint (:func:`add_free_body`: MuJoCo allows free joints on top-level bodies only);
Pinocchio reads the same file with those bodies moved into the root body
(:func:`pinocchio_mjcf`), where its parser makes the free joint a free flyer in the same place of
``q``. An object may also hang on six joints — three slides along the world axes, then hinges
about z, y and x (``R = R_z R_y R_x``, singular at pitch = ±pi/2) — so that ``nq = nv`` and its
joints are chart coordinates of its pose (:func:`add_body_on_six_joints`).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

__all__ = ["num", "nums", "flatten_frames", "add_body_on_six_joints", "add_free_body", "pinocchio_mjcf",
           "SIX_JOINTS"]

#: Attributes that place a body (none may be on the root body of :func:`pinocchio_mjcf`).
_PLACEMENT = ("pos", "quat", "euler", "axisangle", "xyaxes", "zaxis")

#: The suffixes of an object's joints: ``NAME_x`` ... ``NAME_roll`` (slides, then yaw/pitch/roll).
SIX_JOINTS = ("x", "y", "z", "yaw", "pitch", "roll")


def num(x) -> str:
    """A float as MJCF text, in full precision."""
    return f"{float(x):.17g}"


def nums(xs) -> str:
    """Floats as MJCF text (space separated), in full precision."""
    return " ".join(num(x) for x in xs)


def flatten_frames(e: ET.Element) -> None:
    """In place: replace each ``<frame>`` element without a transform by its children.

    Raises
    ------
    ValueError
        For a frame with attributes (a transform that flattening would lose).
    """
    for c in list(e):
        flatten_frames(c)
        if c.tag == "frame":
            if c.attrib:
                raise ValueError(f"a <frame> with attributes {c.attrib} cannot be flattened")
            i = list(e).index(c)
            e.remove(c)
            for j, g in enumerate(list(c)):
                e.insert(i + j, g)


def add_body_on_six_joints(parent: ET.Element, name: str, pos, mass: float, diaginertia, *, link_mass: float = 1e-3,
                           geom: dict | None = None) -> ET.Element:
    """Append a rigid body on six joints to ``parent`` and return its element.

    Parameters
    ----------
    parent : xml.etree.ElementTree.Element
        The MJCF body it hangs from.
    name : str
        The body's name; its joints are ``NAME_x``, ``NAME_y``, ``NAME_z`` (slides along the world
        axes) and ``NAME_yaw``, ``NAME_pitch``, ``NAME_roll`` (hinges about z, y, x), measured from
        the body's placement at ``pos`` (world-aligned).
    pos : sequence of 3 floats
        The body's origin at zero joint values [m].
    mass : float
        [kg]
    diaginertia : sequence of 3 floats
        Its principal inertia about its origin, in its axes [kg m^2].
    link_mass : float
        Mass of each of the five small bodies between the joints [kg] (MuJoCo needs moving bodies
        to have mass; their inertia is 1e-7 kg m^2).
    geom : dict, optional
        Attributes of a ``<geom>`` of the body (its shape, contact settings).
    """
    chain = (("slide", "1 0 0"), ("slide", "0 1 0"), ("slide", "0 0 1"), ("hinge", "0 0 1"), ("hinge", "0 1 0"),
             ("hinge", "1 0 0"))
    body = parent
    for i, ((kind, axis), suffix) in enumerate(zip(chain, SIX_JOINTS)):
        attrs = {"name": name if i == 5 else f"{name}_{suffix}_link"}
        if i == 0:
            attrs["pos"] = nums(pos)
        body = ET.SubElement(body, "body", attrs)
        ET.SubElement(body, "joint", {"name": f"{name}_{suffix}", "type": kind, "axis": axis})
        if i < 5:
            ET.SubElement(body, "inertial", {"pos": "0 0 0", "mass": num(link_mass),
                                             "diaginertia": "1e-07 1e-07 1e-07"})
    ET.SubElement(body, "inertial", {"pos": "0 0 0", "mass": num(mass), "diaginertia": nums(diaginertia)})
    if geom:
        ET.SubElement(body, "geom", dict(geom))
    return body


def add_free_body(worldbody: ET.Element, name: str, pos, mass: float, diaginertia, *,
                  geom: dict | None = None) -> ET.Element:
    """Append a floating rigid body to ``worldbody`` — a top-level ``<body>`` on a free joint
    ``NAME_free`` — and return its element.

    Parameters
    ----------
    worldbody : xml.etree.ElementTree.Element
        The model's ``<worldbody>``.
    name : str
        The body's name (and Pinocchio's frame of it).
    pos : sequence of 3 floats
        Its origin at ``qpos0`` (world axes) [m]; its axes are the world's there.
    mass : float
        [kg]
    diaginertia : sequence of 3 floats
        Its principal inertia about its origin, in its axes [kg m^2].
    geom : dict, optional
        Attributes of a ``<geom>`` of the body (its shape, contact settings).
    """
    body = ET.SubElement(worldbody, "body", {"name": name, "pos": nums(pos)})
    ET.SubElement(body, "freejoint", {"name": f"{name}_free"})
    ET.SubElement(body, "inertial", {"pos": "0 0 0", "mass": num(mass), "diaginertia": nums(diaginertia)})
    if geom:
        ET.SubElement(body, "geom", dict(geom))
    return body


def pinocchio_mjcf(text: str) -> str:
    """MJCF ``text`` as Pinocchio's parser must see it: every top-level body after the first moved,
    in order, to the end of the first (Pinocchio reads the first top-level body only; its free
    joints become free flyers there, after the root body's joints, as in MuJoCo's ``qpos``).

    Raises
    ------
    ValueError
        If there are several top-level bodies and the first is placed (``pos``, ``quat``, ...) or
        has joints: moving the others into it would move them.
    """
    root = ET.fromstring(text)
    world = root.find("worldbody")
    bodies = world.findall("body") if world is not None else []
    if len(bodies) < 2:
        return text
    first = bodies[0]
    placed = [a for a in _PLACEMENT if a in first.attrib]
    if placed or first.findall("joint") or first.findall("freejoint"):
        raise ValueError(f"the first top-level body {first.get('name')!r} must sit at the world's origin without "
                         f"joints to hold the other top-level bodies for Pinocchio (it has "
                         f"{placed or 'joints'}); wrap the scene in a root body at the origin")
    for b in bodies[1:]:
        world.remove(b)
        first.append(b)
    return ET.tostring(root, encoding="unicode")
