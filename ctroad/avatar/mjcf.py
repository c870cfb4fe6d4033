"""Humanoids imported from MJCF (MuJoCo's model format), read by MuJoCo's own parser.

``mujoco.MjModel.from_xml_path`` resolves what MJCF leaves implicit (defaults and
classes, includes, ``fromto``, frames, angles in degrees), so nothing of MJCF is parsed
here: the compiled model and its forward kinematics at ``qpos0`` give every body's and
joint's pose at rest. A *bone map* (YAML, ``scenes/avatars/*.yaml``) says what the
file does not:

* ``mjcf``: the file; ``scale``: its length unit in metres (1); ``forward`` and ``up``:
  the axes its character faces and stands along at rest (``+x`` and ``+z``, MuJoCo's
  habit), so the import lands in ctroad's axes (H-Anim: +y up, facing +z, +x left);
* ``joints``: ctroad's (H-Anim) joint names, each the file's ``body`` it is and the DOFs
  it turns about (the first, the avatar's root, takes ctroad's ``x, z, yaw``: a free
  joint's place);
* ``dofs``: each DOF the file's ``joint`` it is. A hinge gives its axis and range (the
  map's ``axis`` only says which way is positive: within 10 degrees of the file's axis or
  its reverse; ``limits`` may narrow the range); a ball joint is up to three DOFs, each
  with its ``axis`` and ``limits`` from the map (a ball has neither);
* ``geoms``: ctroad's names for the file's geoms (the planners look some up by name:
  ``torso``); ``groups``, ``shapes`` (added where the file leaves a gap the planners
  must see), ``walk_cycle`` and ``self_collision_exclude`` as in a skeleton file.

ctroad's root need not be the file's: a MuJoCo humanoid usually hangs from its torso
(the free joint's body), where ctroad's legs and waist hang from the pelvis. The body
tree is re-rooted at the root's body; a joint on the way up to the file's root turns
the body above it instead, by the opposite angle, the joints of one body in reverse
order (``(R1 R2)^-1 = R2^-1 R1^-1``). The DOFs of one ctroad joint are joints between
its body and the body above it, about one anchor: the joint's origin. Every frame is
aligned with the world at rest, as :class:`ctroad.avatar.skeleton.Skeleton` wants.
Joints the map does not name are held at ``qpos0``; bodies it does not name move with
the nearest named body above them.

Geoms (those that collide: contype or conaffinity set) are the collision shapes:
capsules, spheres and boxes as they are, a cylinder as the capsule that holds it, an
ellipsoid as the smaller of the capsule and the box that hold it; a mesh (or plane,
height field, SDF) is refused, naming it. Pairs MuJoCo never checks are the
self-collision exclusions: geoms of one body (or of bodies welded together), of a body
and its parent (unless the file disables that filter), of ``<exclude>``'d bodies, and
those whose contype and conaffinity do not meet.

:class:`MjcfImport` keeps where each body is in ctroad's frames, so a ctroad
configuration can be turned into the file's ``qpos`` (:meth:`MjcfImport.qpos`):
MuJoCo's ``mj_kinematics`` then puts every body where ctroad's kinematics does.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.mjcf_shapes import mjcf_shapes, never_checked
from ctroad.avatar.skeleton import (Dof, Joint, Skeleton, _load_exclude, _load_groups, _load_shapes,
                                    assemble_skeleton, load_walk_cycle)
from ctroad.avatar.imported import REQUIRED_SHAPES, standing_height, topological, touching
from ctroad.datafile import DataFileError, Document
from ctroad.rotations import axis_rotations, rotation_vectors

_AXES = {"+x": (1.0, 0, 0), "-x": (-1.0, 0, 0), "+y": (0, 1.0, 0), "-y": (0, -1.0, 0),
         "+z": (0, 0, 1.0), "-z": (0, 0, -1.0)}
#: The map's axis for a hinge says which way is positive; it must lie this close to the
#: file's axis or its reverse (cos 10 degrees). The file's exact axis is used.
_SAME_AXIS_COS = float(np.cos(np.radians(10.0)))
#: DOFs of one ctroad joint turn about one point: anchors this close (m) are one.
_SAME_ANCHOR_M = 1e-9
_ROOT_DOFS = ("x", "z", "yaw")


def mjcf_basis(forward: str, up: str) -> np.ndarray:
    """The file's axes into ctroad's (rows: ctroad's x, y, z in the file's axes) for a
    character facing `forward` and standing along `up` at rest.

    Raises:
        ValueError: an axis that is not one of +x, -x, +y, -y, +z, -z, or two parallel ones."""
    if forward not in _AXES or up not in _AXES:
        raise ValueError(f"expected axes among {', '.join(_AXES)}, got forward {forward!r}, up {up!r}")
    f, u = np.array(_AXES[forward]), np.array(_AXES[up])
    if abs(f @ u) > 0:
        raise ValueError(f"forward {forward} and up {up} are parallel")
    return np.stack([np.cross(u, f), u, f])


def load_mjcf(path: str | Path):
    """The compiled MuJoCo model of an MJCF file.

    Raises:
        DataFileError: mujoco is not installed, or the file is missing or not valid MJCF
            (MuJoCo's message, which names the element and its line)."""
    path = Path(path)
    try:
        # MuJoCo is an optional dependency (the mjcf extra): loaded only to import MJCF.
        import mujoco
    except ImportError:
        raise DataFileError(path, "", "reading MJCF needs the mujoco package (pip install 'ctroad[mjcf]')") from None
    if not path.is_file():
        raise DataFileError(path, "", "no such file")
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:
        raise DataFileError(path, "", f"MuJoCo cannot load it: {exc}".strip()) from None


@dataclass(frozen=True)
class _DofSource:
    """Where a ctroad DOF's value goes in the file's qpos."""
    dof: str
    joint: str
    kind: str           # hinge | ball
    sign: float         # hinge: qpos = qpos0 + sign * value (the map's sign, the edge's direction)
    address: int        # the joint's first qpos index


@dataclass(frozen=True)
class _Ball:
    """A ball joint the map turns: its DOFs (in order) and the frame its quaternion is in."""
    joint: str
    address: int
    dofs: tuple[str, ...]
    rest: np.ndarray    # (3, 3) the ball's body's frame at rest, in ctroad's axes
    inverted: bool      # on the way up to the file's root: the body above turns


@dataclass(frozen=True)
class MjcfImport:
    """A skeleton imported from an MJCF file, and how its frames sit in the file's.

    ``bodies``: each body of the humanoid -> (the ctroad joint it moves with, (4, 4) its
    frame in that joint's frame at rest, ctroad's axes and metres)."""
    file: Path
    skeleton: Skeleton
    basis: np.ndarray           # (3, 3) rows: ctroad's axes in the file's
    scale: float
    origin: np.ndarray          # (3,) the file's point (its units) where ctroad's root stands at rest
    bodies: dict[str, tuple[str, np.ndarray]]
    free_body: str | None       # the body whose free joint ctroad's root motion drives
    free_address: int
    qpos0: np.ndarray           # (nq,)
    hinges: tuple[_DofSource, ...]
    balls: tuple[_Ball, ...]

    def file_poses(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """(n, dof) ctroad configurations -> {body: (n, 4, 4)} each body's pose in the
        file's world (its axes and units), as MuJoCo's xpos / xmat would give it."""
        world = Kinematics(self.skeleton).world(np.atleast_2d(q))
        height = self.skeleton.joints[next(iter(self.skeleton.joints))].offset
        out = {}
        for body, (joint, local) in self.bodies.items():
            m = world[joint] @ local
            pose = np.zeros_like(m)
            pose[:, :3, :3] = self.basis.T @ m[:, :3, :3]
            pose[:, :3, 3] = (m[:, :3, 3] - height) @ self.basis / self.scale + self.origin
            pose[:, 3, 3] = 1.0
            out[body] = pose
        return out

    def qpos(self, q: np.ndarray) -> np.ndarray:
        """(n, dof) ctroad configurations -> (n, nq) the file's qpos that poses its bodies
        where ctroad's kinematics does: the free joint from the pose of its body, hinges
        and balls from their DOFs, joints the map leaves at qpos0. (A file without a free
        joint keeps its base where it is.)"""
        q = np.atleast_2d(q)
        dof = self.skeleton.dof_index
        out = np.tile(self.qpos0, (len(q), 1))
        for h in self.hinges:
            out[:, h.address] = self.qpos0[h.address] + h.sign * q[:, dof[h.dof]]
        for ball in self.balls:
            r = np.broadcast_to(np.eye(3), (len(q), 3, 3)).copy()
            for d in ball.dofs:
                r = r @ axis_rotations(self.skeleton.dofs[d].axis, q[:, dof[d]])
            if ball.inverted:
                r = np.swapaxes(r, 1, 2)
            out[:, ball.address:ball.address + 4] = _quaternions(ball.rest.T @ r @ ball.rest)
        if self.free_body is not None:
            pose = self.file_poses(q)[self.free_body]
            out[:, self.free_address:self.free_address + 3] = pose[:, :3, 3]
            out[:, self.free_address + 3:self.free_address + 7] = _quaternions(pose[:, :3, :3])
        return out


def _quaternions(r: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations -> (n, 4) unit quaternions (w, x, y, z), MuJoCo's order."""
    v = rotation_vectors(r)
    angle = np.linalg.norm(v, axis=1)
    axis = np.divide(v, angle[:, None], out=np.zeros_like(v), where=angle[:, None] > 1e-15)
    return np.column_stack([np.cos(angle / 2), axis * np.sin(angle / 2)[:, None]])


def load_mjcf_bone_map(path: str | Path) -> Skeleton:
    """A ctroad skeleton from a bone map and the MJCF file it names (module notes).

    Raises:
        DataFileError: the map's or the MJCF file's, naming the field or element."""
    return import_mjcf(path).skeleton


class _Model:
    """The compiled model, at rest, with names: what the import reads of it."""

    def __init__(self, file: Path):
        import mujoco

        self.file = file
        self.m = m = load_mjcf(file)
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        self.d = d
        self.mujoco = mujoco
        self.body = {m.body(i).name: i for i in range(m.nbody)}
        self.body_name = {i: m.body(i).name or f"body{i}" for i in range(m.nbody)}
        self.joint = {m.joint(j).name: j for j in range(m.njnt) if m.joint(j).name}
        self.joint_name = {j: m.joint(j).name or f"joint{j}" for j in range(m.njnt)}
        self.body_joints = {i: [j for j in range(m.njnt) if m.jnt_bodyid[j] == i] for i in range(m.nbody)}

    def error(self, element: str, message: str) -> DataFileError:
        return DataFileError(self.file, element, message)

    def kind(self, j: int) -> str:
        t = self.mujoco.mjtJoint
        return {int(t.mjJNT_FREE): "free", int(t.mjJNT_BALL): "ball", int(t.mjJNT_SLIDE): "slide",
                int(t.mjJNT_HINGE): "hinge"}[int(self.m.jnt_type[j])]

    def top(self, b: int) -> int:
        while self.m.body_parentid[b] != 0:
            b = int(self.m.body_parentid[b])
        return b


def import_mjcf(path: str | Path) -> MjcfImport:
    """The skeleton of a bone map's MJCF humanoid, with its frames in the file's.

    Raises:
        DataFileError: the map's file and field (a body or joint the file lacks, DOFs
            that are not the body's own joints, a slide joint, a group left empty, a
            missing torso) or the MJCF file's, naming the element (a mesh geom, a file
            MuJoCo cannot load)."""
    doc = Document.load(path)
    top = doc.mapping((), ["name", "mjcf", "scale", "forward", "up", "height", "joints", "geoms", "dofs", "groups",
                           "shapes", "walk_cycle", "self_collision_exclude"],
                      required=["mjcf", "joints", "dofs", "groups", "walk_cycle"])
    model = _Model(doc.file_field(("mjcf",), needs="this humanoid"))
    scale = doc.number(("scale",), positive=True) if "scale" in top else 1.0
    forward = doc.string(("forward",), tuple(_AXES)) if "forward" in top else "+x"
    up = doc.string(("up",), tuple(_AXES)) if "up" in top else "+z"
    try:
        b = mjcf_basis(forward, up)
    except ValueError as exc:
        raise doc.error(("up",), str(exc)) from None
    mapped = _mapped_bodies(doc, model)
    root_name, root_body = next(iter(mapped.items()))
    tree = _Tree(model, root_body)
    by_body = {body: name for name, body in mapped.items()}
    for name, body in mapped.items():
        if body not in tree.parent:
            raise doc.error(("joints", name, "body"), f"{model.file}: body {model.body_name[body]!r} is not in "
                                                      f"the humanoid of the root body {model.body_name[root_body]!r}")
    owner = tree.owners(by_body)

    dofs, sources = _dofs(doc, model, tree, mapped, b)
    groups = _load_groups(doc, dofs)
    pivot = {name: _pivot(doc, model, tree, name, body, sources) for name, body in mapped.items()}

    def at(point: np.ndarray) -> np.ndarray:      # a file point (world, at rest) in ctroad's axes, metres
        return scale * (b @ point)

    joints: dict[str, Joint] = {}
    for name, body in mapped.items():
        listed = tuple(doc.sequence(("joints", name, "dofs"))) if "dofs" in doc.get(("joints", name)) else ()
        if name == root_name:
            if listed != _ROOT_DOFS:
                raise doc.error(("joints", name, "dofs"), f"expected the root's DOFs {list(_ROOT_DOFS)} (ctroad "
                                                          f"steers the root), got {list(listed)}")
            joints[name] = Joint(name, None, np.zeros(3), listed)
            continue
        parent = by_body[owner[tree.parent[body]]]
        order = tree.dof_order(body, listed, sources)
        joints[name] = Joint(name, parent, at(pivot[name]) - at(pivot[parent]), tuple(order))
    joints = topological(joints)
    frames = {body: _frame(model, body, b, scale, at(pivot[by_body[owner[body]]])) for body in tree.parent}

    shapes, leg_shapes, shape_geom = mjcf_shapes(doc, model, tree, owner, by_body, frames, joints, groups, scale)
    added = {}
    if "shapes" in top:     # shapes the map adds (in a skeleton file's form) where the file has none
        for name, shape in _load_shapes(doc, joints).items():
            if name in shapes or any(s.name == name for s in leg_shapes):
                raise doc.error(("shapes", name), f"the file's geoms already have a shape named {name!r}")
            shapes[name] = added[name] = shape
    height = doc.number(("height",), positive=True) if "height" in top else \
        standing_height([*shapes.values(), *leg_shapes], joints)
    joints[root_name] = Joint(root_name, None, np.array([0.0, height, 0.0]), joints[root_name].dofs)
    for required in REQUIRED_SHAPES:
        if required not in shapes:
            raise doc.error(("geoms",), f"expected a shape named {required!r} (the global planner's footprint holds "
                                        f"it): name one of the file's geoms so; the shapes are "
                                        f"{', '.join(sorted(shapes)) or 'none'}")
    exclude = set(_load_exclude(doc, shapes)) if "self_collision_exclude" in top else set()
    exclude |= never_checked(model, shape_geom)
    exclude |= {pair for pair in touching(shapes, joints) if pair & set(added)}
    skeleton = assemble_skeleton(name=str(top.get("name", model.file.stem)), joints=joints, dofs=dofs,
                                 groups=groups, shapes=shapes, exclude=frozenset(exclude),
                                 walk=load_walk_cycle(doc), source=doc.file, error=doc.error,
                                 leg_shapes=tuple(leg_shapes))
    free = [j for j in range(model.m.njnt) if model.kind(j) == "free" and model.m.jnt_bodyid[j] == tree.top]
    hinges = tuple(s for s in sources.values() if s.kind == "hinge")
    balls = []
    for j in sorted({s.joint for s in sources.values() if s.kind == "ball"}):
        jid = model.joint[j]
        body = int(model.m.jnt_bodyid[jid])
        balls.append(_Ball(j, int(model.m.jnt_qposadr[jid]), tuple(d for n in joints.values() for d in n.dofs
                                                                   if d in sources and sources[d].joint == j),
                           b @ model.d.xmat[body].reshape(3, 3), tree.inverted(body)))
    return MjcfImport(model.file, skeleton, b, scale, pivot[root_name].copy(),
                      {model.body_name[body]: (by_body[owner[body]], frames[body]) for body in tree.parent},
                      model.body_name[tree.top] if free else None,
                      int(model.m.jnt_qposadr[free[0]]) if free else -1,
                      model.m.qpos0.copy(), hinges, tuple(balls))


def _mapped_bodies(doc: Document, model: _Model) -> dict[str, int]:
    """Avatar joint -> the file's body it is (the first: the root)."""
    raw = doc.get(("joints",))
    if not isinstance(raw, dict) or not raw:
        raise doc.error(("joints",), "expected a mapping of ctroad joint names to the file's bodies")
    out: dict[str, int] = {}
    used: dict[int, str] = {}
    for name in raw:
        p = ("joints", name)
        doc.mapping(p, ["body", "dofs"], required=["body"] + (["dofs"] if not out else []))
        body = doc.string(p + ("body",))
        if body not in model.body or model.body[body] == 0:
            known = ", ".join(n for n in model.body if n and n != "world")
            raise doc.error(p + ("body",), f"{model.file} has no body {body!r} (its bodies: {known})")
        if model.body[body] in used:
            raise doc.error(p + ("body",), f"the file's body {body!r} is already ctroad's joint "
                                           f"{used[model.body[body]]!r}")
        used[model.body[body]] = name
        out[name] = model.body[body]
    return out


class _Tree:
    """The humanoid's bodies (the file's tree holding the root body) re-rooted at the
    root body: each body's parent, and whether that edge runs against the file's."""

    def __init__(self, model: _Model, root: int):
        m = model.m
        self.model = model
        self.top = model.top(root)
        members = [i for i in range(1, m.nbody) if model.top(i) == self.top]
        children: dict[int, list[int]] = {}
        for i in members:
            if i != self.top:
                children.setdefault(int(m.body_parentid[i]), []).append(i)
        self.parent: dict[int, int | None] = {root: None}
        self._up: set[int] = set()       # bodies whose edge to their parent is the file's edge reversed
        stack = [root]
        while stack:
            u = stack.pop()
            near = [(c, False) for c in children.get(u, ())]
            if u != self.top:
                near.append((int(m.body_parentid[u]), True))
            for v, up in near:
                if v not in self.parent:
                    self.parent[v] = u
                    if up:
                        self._up.add(v)
                    stack.append(v)

    def inverted(self, body_of_joint: int) -> bool:
        """Whether a joint of `body_of_joint` turns the body above it (its file parent)
        in the re-rooted tree."""
        parent = int(self.model.m.body_parentid[body_of_joint])
        return parent in self._up and self.parent.get(parent) == body_of_joint

    def edge_joints(self, body: int) -> list[int]:
        """The file's joints between `body` and its parent in the re-rooted tree, in the
        order they turn `body` (reversed, and each by the opposite angle, up the file's tree)."""
        if self.parent[body] is None:
            return []
        if body in self._up:
            return list(reversed(self.model.body_joints[self.parent[body]]))
        return list(self.model.body_joints[body])

    def dof_order(self, body: int, listed: tuple[str, ...], sources: dict[str, _DofSource]) -> list[str]:
        """The DOFs `listed` for `body` in the order they turn it: its edge's joints in
        order, a ball's DOFs as listed."""
        out = []
        for j in self.edge_joints(body):
            out += [d for d in listed if d in sources and sources[d].joint == self.model.joint_name[j]]
        return out

    def owners(self, by_body: dict[int, str]) -> dict[int, int]:
        """Each body -> the nearest body at or above it that is a ctroad joint."""
        out: dict[int, int] = {}

        def owner(b: int) -> int:
            if b not in out:
                out[b] = b if b in by_body else owner(self.parent[b])
            return out[b]

        for b in self.parent:
            owner(b)
        return out


def _dofs(doc: Document, model: _Model, tree: _Tree, mapped: dict[str, int], b: np.ndarray
          ) -> tuple[dict[str, Dof], dict[str, _DofSource]]:
    """The map's DOFs: the root's as a skeleton file gives them, the others the file's
    hinges (axis and range from the file, the map's axis their sign) and balls' axes."""
    raw = doc.get(("dofs",))
    if not isinstance(raw, dict):
        raise doc.error(("dofs",), "expected a mapping of DOF name to {joint, axis, limits}")
    owner_of: dict[str, str] = {}
    for name in mapped:
        p = ("joints", name)
        for i, d in enumerate(doc.sequence(p + ("dofs",)) if "dofs" in doc.get(p) else []):
            if d not in raw:
                raise doc.error(p + ("dofs", i), f"expected a DOF defined under 'dofs', got {d!r}")
            if d in owner_of:
                raise doc.error(p + ("dofs", i), f"DOF {d!r} is already joint {owner_of[d]!r}'s")
            owner_of[d] = name
    root_name = next(iter(mapped))
    m, data = model.m, model.d
    dofs: dict[str, Dof] = {}
    sources: dict[str, _DofSource] = {}
    for name in raw:
        p = ("dofs", name)
        if owner_of.get(name) == root_name or ("joint" not in (raw[name] or {}) and name in _ROOT_DOFS):
            doc.mapping(p, ["type", "axis", "limits"], required=["type", "axis", "limits"])
            axis = np.array(doc.vector(p + ("axis",), 3))
            if np.linalg.norm(axis) < 1e-9:
                raise doc.error(p + ("axis",), "expected a non-zero axis")
            lo, hi = doc.vector(p + ("limits",), 2)
            dofs[name] = Dof(name, doc.string(p + ("type",), ("rotation", "translation")),
                             axis / np.linalg.norm(axis), lo, hi)
            continue
        doc.mapping(p, ["joint", "axis", "limits"], required=["joint"])
        jname = doc.string(p + ("joint",))
        if jname not in model.joint:
            raise doc.error(p + ("joint",), f"{model.file} has no joint {jname!r} "
                                            f"(its joints: {', '.join(model.joint)})")
        j = model.joint[jname]
        kind = model.kind(j)
        if kind not in ("hinge", "ball"):
            raise doc.error(p + ("joint",), f"{model.file}: joint {jname!r} is a {kind} joint; a DOF is a hinge "
                                            f"or one of a ball joint's three axes (the root's free joint is "
                                            f"ctroad's x, z, yaw)")
        if name not in owner_of:
            raise doc.error(p, f"DOF {name!r} is no joint's: list it under the 'dofs' of the ctroad joint whose "
                               f"body joint {jname!r} turns")
        body = mapped[owner_of[name]]
        if j not in tree.edge_joints(body):
            turns = int(m.jnt_bodyid[j])
            raise doc.error(("joints", owner_of[name], "dofs"),
                            f"{model.file}: joint {jname!r} (of body {model.body_name[turns]!r}) does not turn body "
                            f"{model.body_name[body]!r} against the body above it; its joints are "
                            f"{', '.join(model.joint_name[k] for k in tree.edge_joints(body)) or 'none'}")
        inverted = tree.inverted(int(m.jnt_bodyid[j]))
        limits = doc.vector(p + ("limits",), 2) if "limits" in raw[name] else None
        if kind == "ball":
            if "axis" not in raw[name] or limits is None:
                raise doc.error(p, f"{model.file}: joint {jname!r} is a ball joint: give the DOF its axis and "
                                   f"limits (a ball has neither)")
            axis = np.array(doc.vector(p + ("axis",), 3))
            if np.linalg.norm(axis) < 1e-9:
                raise doc.error(p + ("axis",), "expected a non-zero axis")
            axis = axis / np.linalg.norm(axis)
            sources[name] = _DofSource(name, jname, "ball", 1.0, int(m.jnt_qposadr[j]))
        else:
            file_axis = b @ data.xaxis[j]
            file_axis /= np.linalg.norm(file_axis)
            sign = 1.0
            if "axis" in raw[name]:
                given = np.array(doc.vector(p + ("axis",), 3))
                if np.linalg.norm(given) < 1e-9:
                    raise doc.error(p + ("axis",), "expected a non-zero axis")
                cos = float(given @ file_axis / np.linalg.norm(given))
                if abs(cos) < _SAME_AXIS_COS:
                    raise doc.error(p + ("axis",), f"expected the axis of {model.file}'s joint {jname!r} "
                                                   f"({np.round(file_axis, 3).tolist()} in ctroad's axes) or its "
                                                   f"reverse, within 10 degrees")
                sign = 1.0 if cos > 0 else -1.0
            # The DOF turns by `value` about sign * file_axis; the file's joint turns its
            # body by (qpos - qpos0) about file_axis, or the body above by the opposite.
            axis = sign * file_axis
            k = -sign if inverted else sign
            if limits is None:
                if not m.jnt_limited[j]:
                    raise doc.error(p, f"missing required field 'limits' ({model.file}'s joint {jname!r} has no range)")
                qpos0 = float(m.qpos0[m.jnt_qposadr[j]])
                limits = sorted(k * (float(v) - qpos0) for v in m.jnt_range[j])
            sources[name] = _DofSource(name, jname, "hinge", k, int(m.jnt_qposadr[j]))
        lo, hi = limits
        if lo > hi:
            raise doc.error(p + ("limits",), f"expected [lower, upper] with lower <= upper, got [{lo}, {hi}]")
        dofs[name] = Dof(name, "rotation", axis, float(lo), float(hi))
    for name in owner_of:
        if name not in dofs:
            raise doc.error(("dofs",), f"missing DOF {name!r} (joint {owner_of[name]!r} turns about it)")
    return dofs, sources


def _pivot(doc: Document, model: _Model, tree: _Tree, name: str, body: int, sources: dict[str, _DofSource]
           ) -> np.ndarray:
    """Where a ctroad joint turns, in the file's world at rest: the anchor of its DOFs'
    joints (one point), else of its body's first joint, else its body's origin."""
    mine = [model.joint[s.joint] for s in sources.values() if model.joint[s.joint] in tree.edge_joints(body)]
    anchors = [model.d.xanchor[j] for j in mine]
    for j, a in zip(mine[1:], anchors[1:]):
        if np.linalg.norm(a - anchors[0]) > _SAME_ANCHOR_M:
            raise doc.error(("joints", name, "dofs"),
                            f"{model.file}: joints {model.joint_name[mine[0]]!r} and {model.joint_name[j]!r} turn "
                            f"about different points; one ctroad joint's DOFs turn about one")
    if anchors:
        return anchors[0].copy()
    edge = tree.edge_joints(body)
    return model.d.xanchor[edge[0]].copy() if edge else model.d.xpos[body].copy()


def _frame(model: _Model, body: int, b: np.ndarray, scale: float, joint_origin: np.ndarray) -> np.ndarray:
    """A body's frame at rest in its ctroad joint's (aligned) frame."""
    f = np.eye(4)
    f[:3, :3] = b @ model.d.xmat[body].reshape(3, 3)
    f[:3, 3] = scale * (b @ model.d.xpos[body]) - joint_origin
    return f
