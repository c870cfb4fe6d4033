"""Humanoids imported from URDF files, through a bone map.

A URDF file (a simulated character's kinematic tree: links with collision geometry,
joints with origins, axes and limits) does not say which of its joints is a shoulder, or
how a planner should group them. A *bone map* (YAML, ``scenes/avatars/*.yaml``) says so:

* ``urdf``: the file (``pybullet_data:...`` is inside the pybullet package's data);
  ``scale``: its length unit in metres; ``forward``: the axis its character faces at rest
  (+y up), so the import lands in ctroad's axes (H-Anim: +y up, facing +z, +x left);
* ``joints``: ctroad's (H-Anim) joint names, each the file's ``joint`` whose child link
  it is (the first, the avatar's root: a ``link``), the DOFs it turns about, and names
  for that link's collision shapes in the file's order. The DOFs carry ctroad's names
  and meanings, so the hand-written clips, the goal functions and the captured-motion
  maps written for ctroad's avatar apply to the imported one unchanged;
* ``dofs`` (a revolute joint's may leave its axis and limits to the file), ``groups``,
  ``walk_cycle`` and ``self_collision_exclude`` as in a skeleton file, and ``shapes``
  the map adds where the file's geometry leaves a gap the planners must see (a physics
  model's torso rarely covers the shoulder girdle, which only the waist can move).

Every joint frame of the imported skeleton is aligned with the world at rest (a joint's
rest rotation is folded into its children's offsets, its axes and its shapes), which is
the form :class:`ctroad.avatar.skeleton.Skeleton` takes; motion is unchanged by that:
``R Rot(a, q) = Rot(R a, q) R``.

Collision geometry: boxes, spheres and capsules (pybullet's extension) as they are; a
cylinder as the capsule that holds it (ctroad's shapes have no cylinder; a conservative
cover); a mesh is refused. Links the map does not name move with the nearest named
ancestor, their joints held at rest. The legs group's shapes are how the legs are drawn
(``Skeleton.leg_shapes``): the legs are animated, never planned. Neighbouring shapes that
touch at rest are never checked against each other (added to the exclusions).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ctroad.avatar.gltf import bind_skin, load_skin_model
from ctroad.avatar.imported import REQUIRED_SHAPES, standing_height, topological, touching
from ctroad.avatar.skeleton import (Dof, Joint, Shape, Skeleton, _load_exclude, _load_groups, _load_shapes,
                                    assemble_skeleton, load_walk_cycle)
from ctroad.avatar.urdf_model import Urdf, UrdfGeometry, UrdfJoint
from ctroad.axes import FORWARD_AXES, basis
from ctroad.datafile import DataFileError, Document


@dataclass(frozen=True)
class Visual(Shape):
    """How an imported humanoid's link is drawn (a URDF's <visual>), placed as a Shape is
    in the frame of the ctroad joint it moves with; its kind may also be a cylinder
    (along z, `length` long) or a mesh file (scaled); rgba its colour, if the file gives
    one. Drawn only, never checked."""

    mesh: Path | None = None
    mesh_scale: np.ndarray | None = None
    rgba: tuple | None = None


def _floats(text: str | None, n: int, default: list[float], where: str, urdf_file: Path) -> np.ndarray:
    if text is None:
        return np.array(default, float)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        values = []
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise DataFileError(urdf_file, where, f"expected {n} numbers, got {text!r}")
    return np.array(values)


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF's fixed-axis roll, pitch, yaw: Rz(y) Ry(p) Rx(r)."""
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _origin(element: ET.Element | None, where: str, file: Path) -> np.ndarray:
    m = np.eye(4)
    if element is not None:
        m[:3, :3] = _rpy(*_floats(element.get("rpy"), 3, [0, 0, 0], f"{where}.origin.rpy", file))
        m[:3, 3] = _floats(element.get("xyz"), 3, [0, 0, 0], f"{where}.origin.xyz", file)
    return m


def _positive(element: ET.Element, attribute: str, where: str, file: Path) -> float:
    value = _floats(element.get(attribute), 1, [], f"{where}.{attribute}", file)[0]
    if value <= 0:
        raise DataFileError(file, f"{where}.{attribute}", f"expected a positive number, got {value:g}")
    return float(value)


def _rgba(material: ET.Element) -> tuple | None:
    colour = material.find("color")
    if colour is None or colour.get("rgba") is None:
        return None
    values = [float(v) for v in colour.get("rgba").split()]
    return tuple(values) if len(values) == 4 else None


def _geometry(element: ET.Element, where: str, file: Path, colours: dict) -> UrdfGeometry:
    """One <collision> or <visual>: its origin and geometry (a mesh: its file, resolved
    beside the URDF; ``package://NAME/...`` in a folder NAME above it)."""
    origin = _origin(element.find("origin"), where, file)
    geometry = element.find("geometry")
    child = geometry[0] if geometry is not None and len(geometry) else None
    if child is None:
        raise DataFileError(file, where, "expected a <geometry> with a box, sphere, capsule, cylinder or mesh")
    material = element.find("material")
    rgba = None
    if material is not None:
        rgba = _rgba(material) or colours.get(material.get("name"))
    g = f"{where}.{child.tag}"
    if child.tag == "box":
        size = _floats(child.get("size"), 3, [], f"{g}.size", file)
        if (size <= 0).any():
            raise DataFileError(file, f"{g}.size", f"expected 3 positive numbers, got {child.get('size')!r}")
        return UrdfGeometry("box", origin, size=size, rgba=rgba)
    if child.tag == "sphere":
        return UrdfGeometry("sphere", origin, radius=_positive(child, "radius", g, file), rgba=rgba)
    if child.tag in ("capsule", "cylinder"):
        return UrdfGeometry(child.tag, origin, radius=_positive(child, "radius", g, file),
                            length=_positive(child, "length", g, file), rgba=rgba)
    if child.tag == "mesh":
        return UrdfGeometry("mesh", origin, mesh=_mesh_file(child.get("filename"), f"{g}.filename", file),
                            mesh_scale=_floats(child.get("scale"), 3, [1, 1, 1], f"{g}.scale", file), rgba=rgba)
    raise DataFileError(file, g, "expected a box, sphere, capsule, cylinder or mesh")


def _mesh_file(name: str | None, where: str, file: Path) -> Path | None:
    if not name:
        raise DataFileError(file, where, "expected a mesh file name")
    if name.startswith("package://"):
        package, _, rest = name[len("package://"):].partition("/")
        for folder in file.resolve().parents:
            if folder.name == package:
                return folder / rest
        return file.parent / rest
    if name.startswith("file://"):
        name = name[len("file://"):]
    return Path(name) if Path(name).is_absolute() else file.parent / name


def load_urdf(path: str | Path) -> Urdf:
    """The links (collision geometry) and joints of a URDF file.

    Raises:
        DataFileError: missing, not XML, or an element without what URDF requires."""
    file = Path(path)
    try:
        # Trailing NUL bytes (pybullet's humanoid.urdf has some) are padding, not XML.
        root = ET.fromstring(file.read_bytes().rstrip(b"\x00 \r\n\t"))
    except OSError as exc:
        raise DataFileError(file, "", f"cannot read the file ({exc.strerror or exc})") from None
    except ET.ParseError as exc:
        raise DataFileError(file, "", f"not an XML file ({exc})", exc.position[0]) from None
    if root.tag != "robot":
        raise DataFileError(file, "", f"expected a URDF file (a <robot> element), got <{root.tag}>")
    colours = {m.get("name"): _rgba(m) for m in root.findall("material") if m.get("name")}
    links: dict[str, list[UrdfGeometry]] = {}
    visuals: dict[str, list[UrdfGeometry]] = {}
    for link in root.findall("link"):
        name = link.get("name")
        if not name:
            raise DataFileError(file, "link", "expected a name attribute")
        links[name] = [_geometry(element, f"link[{name}].collision[{i}]", file, colours)
                       for i, element in enumerate(link.findall("collision"))]
        visuals[name] = [_geometry(element, f"link[{name}].visual[{i}]", file, colours)
                         for i, element in enumerate(link.findall("visual"))]
    joints: dict[str, UrdfJoint] = {}
    for joint in root.findall("joint"):
        name, kind = joint.get("name"), joint.get("type")
        where = f"joint[{name}]"
        if not name or not kind:
            raise DataFileError(file, where, "expected name and type attributes")
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None or parent.get("link") not in links or child.get("link") not in links:
            raise DataFileError(file, where, "expected <parent link=...> and <child link=...> naming links of the file")
        axis = _floats(joint.find("axis").get("xyz") if joint.find("axis") is not None else None, 3, [1, 0, 0],
                       f"{where}.axis.xyz", file)
        if np.linalg.norm(axis) < 1e-9:
            raise DataFileError(file, f"{where}.axis.xyz", "expected a non-zero axis")
        limit = joint.find("limit")
        lower = upper = None
        if limit is not None and limit.get("lower") is not None and limit.get("upper") is not None:
            lower = float(_floats(limit.get("lower"), 1, [], f"{where}.limit.lower", file)[0])
            upper = float(_floats(limit.get("upper"), 1, [], f"{where}.limit.upper", file)[0])
        joints[name] = UrdfJoint(name, kind, parent.get("link"), child.get("link"),
                                 _origin(joint.find("origin"), where, file), axis / np.linalg.norm(axis), lower, upper)
    return Urdf(file, links, joints, visuals)


# -- the bone map --------------------------------------------------------------------------------

def load_urdf_bone_map(doc: Document) -> Skeleton:
    """A ctroad skeleton from a bone map (its document) and the URDF or glTF file it
    names (module notes).

    Raises:
        DataFileError: the bone map's or the URDF's file, the field and what was expected
            (a joint the URDF lacks, a group the map leaves empty, an unsupported shape...)."""
    top = doc.mapping((), ["name", "urdf", "gltf", "scale", "forward", "height", "joints", "dofs", "groups",
                           "shapes", "walk_cycle", "self_collision_exclude"],
                      required=["joints", "dofs", "groups"])
    if ("urdf" in top) == ("gltf" in top):
        raise doc.error((), "expected one of 'urdf' (a URDF file) and 'gltf' (a glTF file with a skin)")
    skin_mesh = None
    if "urdf" in top:
        urdf = load_urdf(doc.file_field(("urdf",), needs="this humanoid"))
    else:
        urdf, skin_mesh = load_skin_model(doc.file_field(("gltf",)))
    scale = doc.number(("scale",), positive=True) if "scale" in top else 1.0
    forward = doc.string(("forward",), FORWARD_AXES) if "forward" in top else "+z"
    b = basis(forward)
    mapped = _mapped(doc, urdf)
    root_name, root_link = next(iter(mapped.items()))
    rest = _rest_frames(urdf, root_link[0], b, scale)
    dofs = _dofs(doc, urdf, mapped, rest)
    groups = _load_groups(doc, dofs)
    legs_dofs = set(groups.get("legs", ()))

    by_link = {link: name for name, (link, _) in mapped.items()}
    joints: dict[str, Joint] = {}
    for name, (link, _) in mapped.items():
        if name == root_name:
            continue
        parent = _mapped_ancestor(urdf, link, by_link)
        if parent is None:
            raise doc.error(("joints", name, "joint"), f"{urdf.file}: the joint's link {link!r} does not hang "
                                                       f"from the root link {root_link[0]!r}")
        joints[name] = Joint(name, by_link[parent], rest[link][:3, 3] - rest[parent][:3, 3],
                             tuple(doc.sequence(("joints", name, "dofs"))) if "dofs" in doc.get(("joints", name)) else ())
    joints = {root_name: Joint(root_name, None, np.zeros(3), tuple(doc.sequence(("joints", root_name, "dofs")))),
              **topological(joints)}
    shapes, leg_shapes = _shapes(doc, urdf, mapped, by_link, rest, joints, legs_dofs, scale)
    if "shapes" in top:     # shapes the map adds (in a skeleton file's form) where the file has none
        for name, shape in _load_shapes(doc, joints).items():
            if name in shapes or any(s.name == name for s in leg_shapes):
                raise doc.error(("shapes", name), f"the file's shapes already have one named {name!r}")
            shapes[name] = shape
    if "height" in top:
        height = doc.number(("height",), positive=True)
    elif skin_mesh is not None:     # a skin stands on its own soles (its capsules hold them, a little lower)
        g = np.linalg.inv(skin_mesh.frames[root_link[0]])
        height = -float(((skin_mesh.vertices @ g[:3, :3].T + g[:3, 3]) @ b.T)[:, 1].min() * scale)
    else:
        height = standing_height([*shapes.values(), *leg_shapes], joints)
    joints[root_name] = Joint(root_name, None, np.array([0.0, height, 0.0]), joints[root_name].dofs)
    for required in REQUIRED_SHAPES:
        if required not in shapes:
            raise doc.error(("joints",), f"expected a shape named {required!r} among the joints' shapes (the global "
                                         f"planner's footprint holds it); the map names {sorted(shapes) or 'none'}")
    exclude = set(_load_exclude(doc, shapes)) if "self_collision_exclude" in top else set()
    exclude |= touching(shapes, joints)
    walk = load_walk_cycle(doc) if "walk_cycle" in top else {}
    skeleton = assemble_skeleton(name=str(top.get("name", urdf.file.stem)), joints=joints, dofs=dofs,
                                 groups=groups, shapes=shapes, exclude=frozenset(exclude), walk=walk,
                                 source=doc.file, error=doc.error, leg_shapes=tuple(leg_shapes))
    visuals = _visuals(urdf, by_link, rest, scale)
    if visuals:
        skeleton = replace(skeleton, visuals=visuals)
    if skin_mesh is not None:
        owner = {}
        for bone in skin_mesh.bones:
            if bone in by_link:
                owner[bone] = by_link[bone]
            else:
                above = _mapped_ancestor(urdf, bone, by_link) if bone in rest else None
                owner[bone] = by_link[above] if above is not None else root_name
        skeleton = replace(skeleton, skin=bind_skin(skin_mesh, skeleton, owner, root_link[0], b, scale))
    return skeleton


def _mapped(doc: Document, urdf: Urdf) -> dict[str, tuple[str, UrdfJoint | None]]:
    """Avatar joint -> (the URDF link it is, the URDF joint above that link; None: the root)."""
    raw = doc.get(("joints",))
    if not isinstance(raw, dict) or not raw:
        raise doc.error(("joints",), "expected a mapping of ctroad joint names to the file's joints")
    out: dict[str, tuple[str, UrdfJoint | None]] = {}
    links_used: dict[str, str] = {}
    for i, name in enumerate(raw):
        p = ("joints", name)
        if i == 0:
            doc.mapping(p, ["link", "dofs", "shapes"], required=["link", "dofs"])
            link = doc.string(p + ("link",))
            if link not in urdf.links:
                raise doc.error(p + ("link",), f"{urdf.file} has no link {link!r} (its links: {', '.join(urdf.links)})")
            out[name] = (link, None)
        else:
            doc.mapping(p, ["joint", "dofs", "shapes"], required=["joint"])
            jname = doc.string(p + ("joint",))
            if jname not in urdf.joints:
                raise doc.error(p + ("joint",), f"{urdf.file} has no joint {jname!r} "
                                                f"(its joints: {', '.join(urdf.joints)})")
            joint = urdf.joints[jname]
            link = joint.child
            out[name] = (link, joint)
        if link in links_used:
            raise doc.error(p, f"the file's link {link!r} is already ctroad's joint {links_used[link]!r}")
        links_used[link] = name
    return out


def _rest_frames(urdf: Urdf, root_link: str, b: np.ndarray, scale: float) -> dict[str, np.ndarray]:
    """Every link under `root_link`: its frame at rest in ctroad's axes and metres (the
    root link at the origin, its axes the file's turned by the basis)."""
    children: dict[str, list[UrdfJoint]] = {}
    for j in urdf.joints.values():
        children.setdefault(j.parent, []).append(j)
    top = np.eye(4)
    top[:3, :3] = b
    out = {root_link: top}
    stack = [root_link]
    while stack:
        link = stack.pop()
        for j in children.get(link, ()):
            if j.child in out:
                raise urdf.error(f"joint[{j.name}]", f"link {j.child!r} has two parents (a URDF is a tree)")
            origin = j.origin.copy()
            origin[:3, 3] *= scale
            out[j.child] = out[link] @ origin
            stack.append(j.child)
    return out


def _parent_joint(urdf: Urdf, link: str) -> UrdfJoint | None:
    return next((j for j in urdf.joints.values() if j.child == link), None)


def _mapped_ancestor(urdf: Urdf, link: str, by_link: dict[str, str]) -> str | None:
    """The nearest link above `link` that is one of ctroad's joints."""
    j = _parent_joint(urdf, link)
    while j is not None:
        if j.parent in by_link:
            return j.parent
        j = _parent_joint(urdf, j.parent)
    return None



def _dofs(doc: Document, urdf: Urdf, mapped: dict, rest: dict) -> dict[str, Dof]:
    """The map's DOFs; a revolute or prismatic joint's axis and limits default to the file's
    (its axis turned into ctroad's axes; limits negated where the map's axis is the file's
    reversed)."""
    owner: dict[str, UrdfJoint | None] = {}
    for name, (link, joint) in mapped.items():
        p = ("joints", name)
        names = doc.sequence(p + ("dofs",)) if "dofs" in doc.get(p) else []
        if joint is not None:
            if joint.kind == "fixed" and names:
                raise doc.error(p + ("dofs",), f"{urdf.file}: joint {joint.name!r} is fixed; it turns about nothing")
            if joint.kind in ("revolute", "continuous", "prismatic") and len(names) > 1:
                raise doc.error(p + ("dofs",), f"{urdf.file}: joint {joint.name!r} is {joint.kind}: one DOF, "
                                               f"got {len(names)}")
        for d in names:
            owner[d] = joint
    raw = doc.get(("dofs",))
    if not isinstance(raw, dict):
        raise doc.error(("dofs",), "expected a mapping of DOF name to {type, axis, limits}")
    out = {}
    for name in raw:
        p = ("dofs", name)
        doc.mapping(p, ["type", "axis", "limits"])
        joint = owner.get(name)
        from_file = joint is not None and joint.kind in ("revolute", "continuous", "prismatic")
        kind = doc.string(p + ("type",), ("rotation", "translation")) if "type" in raw[name] else (
            "translation" if from_file and joint.kind == "prismatic" else "rotation")
        file_axis = rest[joint.child][:3, :3] @ joint.axis if from_file else None
        if "axis" in raw[name]:
            axis = np.array(doc.vector(p + ("axis",), 3))
            if np.linalg.norm(axis) < 1e-9:
                raise doc.error(p + ("axis",), "expected a non-zero axis")
            axis /= np.linalg.norm(axis)
            if file_axis is not None and abs(abs(axis @ file_axis) - 1) > 1e-6:
                raise doc.error(p + ("axis",), f"expected the axis of {urdf.file}'s joint {joint.name!r} "
                                               f"({np.round(file_axis, 4).tolist()} in ctroad's axes) or its reverse")
        elif file_axis is not None:
            axis = file_axis
        else:
            raise doc.error(p, "missing required field 'axis' (the file's joint gives none)")
        if "limits" in raw[name]:
            lo, hi = doc.vector(p + ("limits",), 2)
        elif from_file and joint.lower is not None:
            lo, hi = (joint.lower, joint.upper) if axis @ file_axis > 0 else (-joint.upper, -joint.lower)
        else:
            raise doc.error(p, "missing required field 'limits' (the file's joint gives none)")
        if lo > hi:
            raise doc.error(p + ("limits",), f"expected [lower, upper] with lower <= upper, got [{lo}, {hi}]")
        out[name] = Dof(name, kind, axis, float(lo), float(hi))
    for name in owner:
        if name not in out:
            raise doc.error(("dofs",), f"missing DOF {name!r} (a joint above turns about it)")
    return out


def _shapes(doc: Document, urdf: Urdf, mapped: dict, by_link: dict, rest: dict, joints: dict[str, Joint],
            legs_dofs: set, scale: float) -> tuple[dict[str, Shape], list[Shape]]:
    """Every collision shape of the links under the root, in the frame of the ctroad joint
    it moves with (named by the map, or after its link); the legs group's apart."""
    names_given = {}
    for name, (link, _) in mapped.items():
        p = ("joints", name)
        if "shapes" in doc.get(p):
            seq = doc.sequence(p + ("shapes",))
            if len(seq) != len(urdf.links[link]):
                raise doc.error(p + ("shapes",), f"{urdf.file}: link {link!r} has {len(urdf.links[link])} collision "
                                                 f"shape(s), the map names {len(seq)}")
            names_given[link] = [str(s) for s in seq]
    frames = _link_frames(urdf, by_link, rest)
    dof_joint = {d: n for n, j in joints.items() for d in j.dofs}
    leg_joints = {dof_joint[d] for d in legs_dofs if d in dof_joint}
    in_legs = {}
    for n, j in joints.items():   # parents first
        in_legs[n] = n in leg_joints or (j.parent is not None and in_legs[j.parent] and not j.dofs)
    shapes: dict[str, Shape] = {}
    legs: list[Shape] = []
    for link, geometries in urdf.links.items():
        if link not in rest:
            continue
        joint, to_joint = frames[link]
        for i, g in enumerate(geometries):
            name = names_given.get(link, [None] * len(geometries))[i] or (
                link if len(geometries) == 1 else f"{link}:{i}")
            where = f"link[{link}].collision[{i}]"
            if g.kind == "mesh":
                raise urdf.error(where, "mesh collision geometry is not supported: give the link boxes, "
                                        "spheres, capsules or cylinders")
            origin = g.origin.copy()
            origin[:3, 3] *= scale
            local = to_joint @ origin
            if g.kind == "box":
                shape = Shape(name, joint, "box", local, size=g.size * scale)
            elif g.kind == "sphere":
                shape = Shape(name, joint, "sphere", local, radius=g.radius * scale)
            else:   # a capsule; a cylinder as the capsule that holds it
                shape = Shape(name, joint, "capsule", local, radius=g.radius * scale, length=g.length * scale)
            if name in shapes or any(s.name == name for s in legs):
                raise doc.error(("joints",), f"two shapes named {name!r}")
            if in_legs[joint]:
                legs.append(shape)
            else:
                shapes[name] = shape
    return shapes, legs


def _link_frames(urdf: Urdf, by_link: dict, rest: dict) -> dict[str, tuple[str, np.ndarray]]:
    """Every link under the root: the ctroad joint it moves with (itself if named, else
    the nearest named link above it) and its frame in that joint's (aligned) frame."""
    out = {}
    for link in rest:
        owner = link if link in by_link else _mapped_ancestor(urdf, link, by_link)
        to_joint = rest[link].copy()
        to_joint[:3, 3] -= rest[owner][:3, 3]
        out[link] = (by_link[owner], to_joint)
    return out


def _visuals(urdf: Urdf, by_link: dict, rest: dict, scale: float) -> tuple[Visual, ...]:
    """The file's visual geometry, in the frames of the ctroad joints it moves with."""
    frames = _link_frames(urdf, by_link, rest)
    out = []
    for link, geometries in (urdf.visuals or {}).items():
        if link not in rest:
            continue
        joint, to_joint = frames[link]
        for i, g in enumerate(geometries):
            if g.kind == "mesh" and not g.mesh.is_file():
                raise urdf.error(f"link[{link}].visual[{i}].mesh.filename", f"no such file: {g.mesh}")
            origin = g.origin.copy()
            origin[:3, 3] *= scale
            out.append(Visual(link if len(geometries) == 1 else f"{link}:{i}", joint, g.kind, to_joint @ origin,
                              size=None if g.size is None else g.size * scale, radius=g.radius * scale,
                              length=g.length * scale, mesh=g.mesh,
                              mesh_scale=None if g.mesh_scale is None else g.mesh_scale * scale, rgba=g.rgba))
    return tuple(out)


