"""The avatar's skeleton as data: joints, DOFs, groups, collision shapes.

Loaded from a YAML file (``scenes/avatar.yaml``) and validated field by field; a bad
file raises :class:`ctroad.datafile.DataFileError` naming the file, line and field.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import ctroad.scenes
from ctroad.datafile import DataFileError, Document

# The paper's groups, in planning order (root first, then waist, then the arms).
PLANNED_GROUPS = ("root", "waist", "hl", "hr")
LOCAL_GROUPS = ("waist", "hl", "hr")
ANIMATED_GROUPS = ("legs",)
SHAPE_TYPES = ("box", "capsule", "sphere")


@dataclass(frozen=True)
class Dof:
    name: str
    kind: str  # "rotation" | "translation"
    axis: np.ndarray  # (3,) unit vector in the joint's frame
    lower: float
    upper: float


@dataclass(frozen=True)
class Joint:
    name: str
    parent: str | None
    offset: np.ndarray  # (3,) metres, in the parent's frame
    dofs: tuple[str, ...]


@dataclass(frozen=True)
class Shape:
    """A collision shape fixed in a joint's frame.

    ``local`` is the (4, 4) transform from the shape's own frame to the joint's
    frame; in the shape's frame a box is centred with edge lengths ``size``, a
    capsule runs along z with ``length`` between its sphere centres, a sphere is
    centred. ``bound_radius`` is the radius of a sphere around the shape's centre
    that contains it.
    """

    name: str
    joint: str
    kind: str
    local: np.ndarray
    size: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0

    @property
    def bound_radius(self) -> float:
        if self.kind == "box":
            return float(np.linalg.norm(self.size) / 2)
        if self.kind == "capsule":
            return self.length / 2 + self.radius
        return self.radius


@dataclass(frozen=True)
class Skeleton:
    name: str
    joints: dict[str, Joint]  # in topological order (parents first)
    dofs: dict[str, Dof]
    groups: dict[str, tuple[str, ...]]
    shapes: dict[str, Shape]
    self_exclude: frozenset[frozenset[str]]
    walk_cycle: dict[str, float]
    source: Path | None = None
    # The legs' cycle as a periodic clip of the legs group (phase = distance / stride),
    # from captured motion (ctroad.motion.library); None: the sinusoid of `walk_cycle`.
    leg_cycle: object | None = None
    # The legs as the file draws them (an imported humanoid's own leg shapes, in the legs
    # group's joints); empty: capsules along the leg bones (walk_cycle.leg_segments).
    # Never collision shapes of the planners: the legs are animated, not planned.
    leg_shapes: tuple = ()
    # A skinned mesh that draws the avatar (ctroad.avatar.gltf.Skin: an imported glTF
    # character's); None: the renderer draws its shapes.
    skin: object | None = None
    # How an imported URDF humanoid's links are drawn (ctroad.avatar.urdf.Visual: its
    # <visual> geometry); empty: the renderer draws the collision shapes.
    visuals: tuple = ()
    # derived
    dof_index: dict[str, int] = field(default_factory=dict)
    joint_group: dict[str, str] = field(default_factory=dict)
    shape_group: dict[str, str] = field(default_factory=dict)

    @property
    def dof_names(self) -> tuple[str, ...]:
        return tuple(self.dof_index)

    def group_slice(self, group: str) -> slice:
        names = self.groups[group]
        first = self.dof_index[names[0]]
        return slice(first, first + len(names))

    def group_limits(self, group: str) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) arrays of shape (dof,) for the group's DOFs."""
        names = self.groups[group]
        return (np.array([self.dofs[n].lower for n in names]), np.array([self.dofs[n].upper for n in names]))

    def group_shapes(self, group: str) -> tuple[str, ...]:
        return tuple(name for name, g in self.shape_group.items() if g == group)


def default_skeleton_path() -> Path:
    return Path(ctroad.scenes.__file__).parent / "avatar.yaml"


def load_skeleton(path: str | Path | None = None) -> Skeleton:
    """Load and validate a skeleton file. Raises DataFileError on any bad field."""
    doc = Document.load(path or default_skeleton_path())
    top = doc.mapping((), ["name", "groups", "joints", "dofs", "shapes", "self_collision_exclude", "walk_cycle"],
                      required=["groups", "joints", "dofs", "shapes"])
    dofs = _load_dofs(doc)
    joints = _load_joints(doc, dofs)
    groups = _load_groups(doc, dofs)
    shapes = _load_shapes(doc, joints)
    exclude = _load_exclude(doc, shapes) if "self_collision_exclude" in top else frozenset()
    walk = load_walk_cycle(doc) if "walk_cycle" in top else {}
    return assemble_skeleton(name=str(top.get("name", "avatar")), joints=joints, dofs=dofs, groups=groups,
                             shapes=shapes, exclude=exclude, walk=walk, source=doc.file, error=doc.error)


def load_walk_cycle(doc: Document) -> dict[str, float]:
    """A file's `walk_cycle` field (the legs' sinusoids, when no captured walk drives them)."""
    doc.mapping(("walk_cycle",), ["stride_length", "hip_amplitude", "knee_amplitude"],
                required=["stride_length", "hip_amplitude", "knee_amplitude"])
    return {
        "stride_length": doc.number(("walk_cycle", "stride_length"), positive=True),
        "hip_amplitude": doc.number(("walk_cycle", "hip_amplitude"), minimum=0),
        "knee_amplitude": doc.number(("walk_cycle", "knee_amplitude"), minimum=0),
    }


def assemble_skeleton(*, name: str, joints: dict[str, Joint], dofs: dict[str, Dof],
                      groups: dict[str, tuple[str, ...]], shapes: dict[str, Shape],
                      exclude: frozenset[frozenset[str]], walk: dict[str, float], source: Path | None,
                      error, leg_shapes: tuple[Shape, ...] = ()) -> Skeleton:
    """A Skeleton from its parts, with what derives from them (the DOF order, each joint's
    and shape's group), checked: every planned group present, every DOF in a group, each
    joint's DOFs in one group. `error(field_path, message)` makes the exception to raise
    (a skeleton file's or an importer's, naming its own file and fields)."""
    for group in PLANNED_GROUPS:
        if group not in groups:
            raise error(("groups",), f"missing required group '{group}'")
    # DOF order of a full configuration vector: group by group, in the file's order.
    dof_index: dict[str, int] = {}
    for group in groups.values():
        for dof in group:
            dof_index[dof] = len(dof_index)
    joint_group = {}
    dof_group = {d: g for g, names in groups.items() for d in names}
    for jname, joint in joints.items():
        if joint.dofs:
            for i, d in enumerate(joint.dofs):
                if d not in dof_group:
                    raise error(("joints", jname, "dofs", i), f"DOF {d!r} is in no group; expected it under 'groups'")
            owners = {dof_group[d] for d in joint.dofs}
            if len(owners) != 1:
                raise error(("joints", jname, "dofs"), f"expected DOFs of one group, got DOFs of {sorted(owners)}")
            joint_group[jname] = owners.pop()
        elif joint.parent is not None:
            joint_group[jname] = joint_group[joint.parent]
        else:
            raise error(("joints", jname, "dofs"), "expected the root joint to have DOFs")
    for group, names in groups.items():
        if not any(d in j.dofs for j in joints.values() for d in names):
            raise error(("groups", group), f"group {group!r} moves no joint: none of its DOFs {list(names)} "
                                           f"is a joint's")
    shape_group = {s.name: joint_group[s.joint] for s in shapes.values()}
    if not walk and "legs" in groups:
        raise error((), "missing required field 'walk_cycle' (the skeleton has a legs group)")
    return Skeleton(
        name=name, joints=joints, dofs=dofs, groups=groups, shapes=shapes,
        self_exclude=exclude, walk_cycle=walk, source=source, leg_shapes=tuple(leg_shapes),
        dof_index=dof_index, joint_group=joint_group, shape_group=shape_group,
    )


def _load_dofs(doc: Document) -> dict[str, Dof]:
    out = {}
    for name in doc.mapping(("dofs",), doc.get(("dofs",)) if isinstance(doc.get(("dofs",)), dict) else []):
        p = ("dofs", name)
        doc.mapping(p, ["type", "axis", "limits"], required=["type", "axis", "limits"])
        kind = doc.string(p + ("type",), ("rotation", "translation"))
        axis = np.array(doc.vector(p + ("axis",), 3))
        if np.linalg.norm(axis) < 1e-9:
            raise doc.error(p + ("axis",), "expected a non-zero axis")
        lo, hi = doc.vector(p + ("limits",), 2)
        if lo > hi:
            raise doc.error(p + ("limits",), f"expected [lower, upper] with lower <= upper, got [{lo}, {hi}]")
        out[name] = Dof(name, kind, axis / np.linalg.norm(axis), lo, hi)
    return out


def _load_joints(doc: Document, dofs: dict[str, Dof]) -> dict[str, Joint]:
    raw = doc.mapping(("joints",), doc.get(("joints",)) if isinstance(doc.get(("joints",)), dict) else [])
    joints: dict[str, Joint] = {}
    roots = 0
    for name in raw:
        p = ("joints", name)
        doc.mapping(p, ["parent", "offset", "dofs"], required=["parent", "offset"])
        parent = doc.get(p + ("parent",))
        if parent is None:
            roots += 1
        elif not isinstance(parent, str) or parent not in joints:
            raise doc.error(p + ("parent",), f"expected the name of a joint listed above this one, got {parent!r}")
        offset = np.array(doc.vector(p + ("offset",), 3))
        names: tuple[str, ...] = ()
        if "dofs" in raw[name]:
            seq = doc.sequence(p + ("dofs",))
            for i, d in enumerate(seq):
                if d not in dofs:
                    raise doc.error(p + ("dofs", i), f"expected a DOF defined under 'dofs', got {d!r}")
            names = tuple(seq)
        joints[name] = Joint(name, parent, offset, names)
    if roots != 1:
        raise doc.error(("joints",), f"expected exactly one joint with parent null, got {roots}")
    return joints


def _load_groups(doc: Document, dofs: dict[str, Dof]) -> dict[str, tuple[str, ...]]:
    raw = doc.get(("groups",))
    if not isinstance(raw, dict):
        raise doc.error(("groups",), f"expected a mapping of group name to DOF list, got {raw!r}")
    seen: set[str] = set()
    out = {}
    for group in raw:
        seq = doc.sequence(("groups", group), min_length=1)
        for i, d in enumerate(seq):
            if d not in dofs:
                raise doc.error(("groups", group, i), f"expected a DOF defined under 'dofs', got {d!r}")
            if d in seen:
                raise doc.error(("groups", group, i), f"DOF {d!r} is already in another group")
            seen.add(d)
        out[group] = tuple(seq)
    if "root" in out and out["root"] != ("x", "z", "yaw"):
        raise doc.error(("groups", "root"), f"expected [x, z, yaw], got {list(out['root'])}")
    return out


def _load_shapes(doc: Document, joints: dict[str, Joint]) -> dict[str, Shape]:
    raw = doc.mapping(("shapes",), doc.get(("shapes",)) if isinstance(doc.get(("shapes",)), dict) else [])
    out = {}
    for name in raw:
        p = ("shapes", name)
        kind = doc.string(p + ("type",), SHAPE_TYPES) if isinstance(raw[name], dict) and "type" in raw[name] else None
        if kind is None:
            raise doc.error(p, "missing required field 'type' (box, capsule or sphere)")
        fields = {"box": ["center", "size"], "capsule": ["from", "to", "radius"], "sphere": ["center", "radius"]}[kind]
        doc.mapping(p, ["joint", "type", *fields], required=["joint", *fields])
        joint = doc.string(p + ("joint",))
        if joint not in joints:
            raise doc.error(p + ("joint",), f"expected the name of a joint, got {joint!r}")
        local = np.eye(4)
        if kind == "box":
            local[:3, 3] = doc.vector(p + ("center",), 3)
            out[name] = Shape(name, joint, kind, local, size=np.array(doc.vector(p + ("size",), 3, positive=True)))
        elif kind == "sphere":
            local[:3, 3] = doc.vector(p + ("center",), 3)
            out[name] = Shape(name, joint, kind, local, radius=doc.number(p + ("radius",), positive=True))
        else:
            a = np.array(doc.vector(p + ("from",), 3))
            b = np.array(doc.vector(p + ("to",), 3))
            length = float(np.linalg.norm(b - a))
            if length < 1e-6:
                raise doc.error(p + ("to",), "expected a point different from 'from'")
            local[:3, :3] = frame_with_z(b - a)
            local[:3, 3] = (a + b) / 2
            out[name] = Shape(name, joint, kind, local, radius=doc.number(p + ("radius",), positive=True), length=length)
    return out


def _load_exclude(doc: Document, shapes: dict[str, Shape]) -> frozenset[frozenset[str]]:
    out = set()
    for i, pair in enumerate(doc.sequence(("self_collision_exclude",))):
        if not isinstance(pair, list) or len(pair) != 2:
            raise doc.error(("self_collision_exclude", i), f"expected a pair of shape names, got {pair!r}")
        for j, s in enumerate(pair):
            if s not in shapes:
                raise doc.error(("self_collision_exclude", i, j), f"expected a shape name, got {s!r}")
        out.add(frozenset(pair))
    return frozenset(out)


def frame_with_z(direction: np.ndarray) -> np.ndarray:
    """A rotation whose z axis is `direction` (normalised)."""
    z = direction / np.linalg.norm(direction)
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])
