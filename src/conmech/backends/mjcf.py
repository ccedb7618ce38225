"""Writing MJCF scenes that Pinocchio and MuJoCo read alike: robots from URDF files attached to one
root body, floating objects, numbers written in full precision.

Pinocchio's MJCF parser reads the first top-level body of ``<worldbody>`` and skips what lies inside
``<frame>`` elements, so a scene is one root body and the frames MuJoCo's model editor writes when
it attaches a robot are flattened away (:func:`flatten_frames`). A floating object is a top-level
body on a free joint (:func:`add_free_body`: MuJoCo allows free joints on top-level bodies only);
Pinocchio reads the same file with those bodies moved into the root body
(:func:`pinocchio_mjcf`), where its parser makes the free joint a free flyer in the same place of
``q``. Both then read the free joint's position as the body's world position; Pinocchio's parser
ignores a free body's ``pos`` (MuJoCo takes it as ``qpos0``) and misreads its ``quat``, so a free
body is written at the origin, world-aligned, and a scene is placed around it.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

__all__ = ["num", "nums", "flatten_frames", "add_free_body", "pinocchio_mjcf"]

#: Attributes that place a body (none may be on the root body of :func:`pinocchio_mjcf`).
_PLACEMENT = ("pos", "quat", "euler", "axisangle", "xyaxes", "zaxis")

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


def add_free_body(worldbody: ET.Element, name: str, mass: float, diaginertia, *,
                  geom: dict | None = None) -> ET.Element:
    """Append a floating rigid body to ``worldbody`` — a top-level ``<body>`` on a free joint
    ``NAME_free``, at the origin and world-aligned at ``qpos0`` (Pinocchio's neutral
    configuration) — and return its element.

    Parameters
    ----------
    worldbody : xml.etree.ElementTree.Element
        The model's ``<worldbody>``.
    name : str
        The body's name (and Pinocchio's frame of it).
    mass : float
        [kg]
    diaginertia : sequence of 3 floats
        Its principal inertia about its origin, in its axes [kg m^2].
    geom : dict, optional
        Attributes of a ``<geom>`` of the body (its shape, contact settings).
    """
    body = ET.SubElement(worldbody, "body", {"name": name})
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
        has joints (moving the others into it would move them), or a free body is placed (Pinocchio
        ignores its ``pos``, where MuJoCo starts, and misreads its ``quat``).
    """
    root = ET.fromstring(text)
    world = root.find("worldbody")
    bodies = world.findall("body") if world is not None else []
    for b in bodies:
        placed = [a for a in _PLACEMENT if a in b.attrib]
        if placed and (b.findall("freejoint") or any(j.get("type") == "free" for j in b.findall("joint"))):
            raise ValueError(f"the free body {b.get('name')!r} has {placed}: write it at the origin, world-aligned "
                             f"(its pose is its free joint's), and place the scene around it")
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
