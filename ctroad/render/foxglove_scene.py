"""A run as Foxglove's 3D panel shows it: scene entities from ctroad's scene and states.

Pure translation, with no sockets and no GL (:mod:`ctroad.nodes.foxglove` serves it):
the obstacles, an avatar's body at a configuration (its collision shapes and legs as
cubes, spheres and cylinders, the shapes in contact red), ghost poses, the root's path.
Entities are in the frame ``world`` with ROS's axes, as Foxglove draws a scene (x ahead,
y left, z up): ctroad's (:mod:`ctroad.axes`: y up, the start heading +z, +x the left)
turned.

    painter = AvatarPainter(skeleton, scene, name="a0")
    entity = painter.body(q, t_s, colliding)        # foxglove.messages.SceneEntity
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import trimesh
from foxglove.messages import (Color, CubePrimitive, CylinderPrimitive, LinePrimitive, LinePrimitiveLineType, Point3,
                               Pose, Quaternion, SceneEntity, SpherePrimitive, Timestamp, TriangleListPrimitive,
                               Vector3)

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Shape, Skeleton
from ctroad.avatar.walk_cycle import leg_segments
from ctroad.collision.checker import NOT_A_BODY_PART, CollisionChecker
from ctroad.render.geometry import FOOT_SIZE, body_parts, finish_line, lane_frame
from ctroad.render.palette import COLOURS, part_colour
from ctroad.scene.model import Obstacle, Scene

FRAME = "world"
#: ctroad's world (x left, y up, z the start heading) -> Foxglove's (x ahead, y left,
#: z up): a rotation (det +1), so shapes keep their handedness.
TO_Z_UP = np.array([[0.0, 0.0, 1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
GHOST_ALPHA = 0.25
PATH_COLOUR = (0.98, 0.85, 0.10, 1.0)
PATH_LIFT_M = 0.02   # the root's path is drawn this far above the floor


IDENTITY = Pose(position=Vector3(x=0.0, y=0.0, z=0.0), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def quaternions(rotations: np.ndarray) -> np.ndarray:
    """Rotation matrices (m, 3, 3) -> unit quaternions (m, 4) as x, y, z, w (Shepperd's
    method: each from its largest component, so none is lost near a half turn)."""
    r = np.asarray(rotations, float)
    m00, m01, m02 = r[:, 0, 0], r[:, 0, 1], r[:, 0, 2]
    m10, m11, m12 = r[:, 1, 0], r[:, 1, 1], r[:, 1, 2]
    m20, m21, m22 = r[:, 2, 0], r[:, 2, 1], r[:, 2, 2]
    four = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], axis=1)
    k = np.argmax(four, axis=1)
    s = 2 * np.sqrt(np.maximum(four[np.arange(len(r)), k], 1e-300))     # 4 times the largest component
    cases = [np.stack([m21 - m12, m02 - m20, m10 - m01, s * s / 4], axis=1),       # w largest
             np.stack([s * s / 4, m01 + m10, m02 + m20, m21 - m12], axis=1),       # x
             np.stack([m01 + m10, s * s / 4, m12 + m21, m02 - m20], axis=1),       # y
             np.stack([m02 + m20, m12 + m21, s * s / 4, m10 - m01], axis=1)]       # z
    q = np.choose(k[:, None], cases) / s[:, None]
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def poses(frames: np.ndarray) -> list[Pose]:
    """ctroad world transforms (m, 4, 4) as Foxglove's poses (z up)."""
    m = TO_Z_UP @ np.asarray(frames, float)
    quats = quaternions(m[:, :3, :3]).tolist()
    return [Pose(position=Vector3(x=p[0], y=p[1], z=p[2]), orientation=Quaternion(x=x, y=y, z=z, w=w))
            for p, (x, y, z, w) in zip(m[:, :3, 3].tolist(), quats)]


def pose(matrix: np.ndarray) -> Pose:
    """A ctroad world transform (4, 4) as Foxglove's pose (z up)."""
    return poses(np.asarray(matrix, float)[None])[0]


def point(p: np.ndarray) -> Point3:
    """A ctroad world point (3,) in Foxglove's axes."""
    x, y, z = TO_Z_UP[:3, :3] @ np.asarray(p, float)
    return Point3(x=float(x), y=float(y), z=float(z))


def colour(name_or_rgba, alpha: float | None = None) -> Color:
    r, g, b, a = COLOURS[name_or_rgba] if isinstance(name_or_rgba, str) else name_or_rgba
    return Color(r=float(r), g=float(g), b=float(b), a=float(a if alpha is None else alpha))


def now() -> Timestamp:
    """An entity's time stamp: the wall clock, as a live viewer's messages are."""
    return Timestamp.from_epoch_secs(time.time())


@dataclass(frozen=True)
class BodyShape:
    """One drawn part of the body: `shape` in its joint's frame, drawn in `colour`;
    `contact`: the collision shape's name (None: drawn only, never red)."""

    name: str
    shape: Shape
    colour: str
    contact: str | None


def body_shapes(skeleton: Skeleton) -> list[BodyShape]:
    """The avatar as the planners and the guard see it: its collision shapes (swept
    volumes left out), and its legs and feet as drawn (the bundled avatar's capsules and
    foot boxes, an imported humanoid's own)."""
    out = [BodyShape(s.name, s, part_colour(s.name), s.name)
           for s in skeleton.shapes.values() if s.name not in NOT_A_BODY_PART]
    if skeleton.leg_shapes:
        for s in skeleton.leg_shapes:
            name = f"{'foot' if s.kind == 'box' else 'leg'}:{s.name}"
            out.append(BodyShape(name, s, part_colour(name), None))
        return out
    out += [BodyShape(s.name, s, part_colour(s.name), None) for s in leg_segments(skeleton)]
    for part in body_parts(skeleton):      # the feet, where the renderer puts them
        if part.name.startswith("foot:"):
            foot = Shape(part.name, part.joint, "box", part.local, size=FOOT_SIZE)
            out.append(BodyShape(part.name, foot, part_colour(part.name), None))
    return out


def _pieces(kind: str, frame: np.ndarray, shape) -> list[tuple[str, np.ndarray, tuple]]:
    """A shape (a Shape, or an obstacle) posed at `frame` (4, 4, world) as Foxglove
    primitives: (list name, frame, size) each."""
    if kind == "box":
        return [("cubes", frame, tuple(float(v) for v in shape.size))]
    if kind == "sphere":
        d = 2 * float(shape.radius)
        return [("spheres", frame, (d, d, d))]
    if kind == "capsule":     # a cylinder between its two spheres, along its frame's z
        d, half = 2 * float(shape.radius), float(shape.length) / 2
        out = [("cylinders", frame, (d, d, 2 * half))]
        for end in (-half, half):
            tip = frame.copy()
            tip[:3, 3] = frame[:3, 3] + frame[:3, 2] * end
            out.append(("spheres", tip, (d, d, d)))
        return out
    if kind == "cylinder":    # an obstacle's: its axis is its frame's z
        d = 2 * float(shape.radius)
        return [("cylinders", frame, (d, d, float(shape.height)))]
    raise ValueError(f"cannot draw a {kind!r} as primitives")


_MAKE = {"cubes": CubePrimitive, "spheres": SpherePrimitive,
         "cylinders": lambda **kw: CylinderPrimitive(bottom_scale=1.0, top_scale=1.0, **kw)}


def _primitives(pieces: list[tuple[str, np.ndarray, tuple, Color]]) -> dict[str, list]:
    """(list name, frame, size, colour) pieces as the primitive lists of an entity, their
    poses worked out in one batch."""
    out: dict[str, list] = {"cubes": [], "spheres": [], "cylinders": []}
    if not pieces:
        return out
    for (kind, _, (x, y, z), rgba), at in zip(pieces, poses(np.stack([f for _, f, _, _ in pieces]))):
        out[kind].append(_MAKE[kind](pose=at, size=Vector3(x=x, y=y, z=z), color=rgba))
    return out


def _entity(entity_id: str, **primitives) -> SceneEntity:
    return SceneEntity(timestamp=now(), frame_id=FRAME, id=entity_id, **primitives)


def _triangles(mesh: trimesh.Trimesh, frame: np.ndarray, rgba: Color) -> TriangleListPrimitive:
    return TriangleListPrimitive(pose=pose(frame), points=[Point3(x=float(a), y=float(b), z=float(c))
                                                           for a, b, c in mesh.vertices],
                                 indices=[int(i) for i in mesh.faces.reshape(-1)], color=rgba)


def obstacle_entity(obstacle: Obstacle, frame: np.ndarray) -> SceneEntity:
    """An obstacle at `frame` (4, 4, world), as entity ``obstacle/<name>``."""
    rgba = colour(obstacle.kind if obstacle.kind in COLOURS else "mesh")
    if obstacle.kind in ("box", "cylinder"):
        pieces = [(*piece, rgba) for piece in _pieces(obstacle.kind, frame, obstacle)]
        return _entity(f"obstacle/{obstacle.name}", **_primitives(pieces))
    mesh = trimesh.Trimesh(vertices=obstacle.vertices, faces=obstacle.faces, process=False)
    return _entity(f"obstacle/{obstacle.name}", triangles=[_triangles(mesh, frame, rgba)])


def scene_entities(scene: Scene, t_s: float) -> list[SceneEntity]:
    """Every obstacle where it is at `t_s` (moving ones too), and the finish line."""
    out = [obstacle_entity(ob, ob.pose_at(t_s)) for ob in scene.obstacles]
    out.append(_entity("finish", triangles=[_triangles(finish_line(scene), lane_frame(scene),
                                                            colour("finish"))]))
    return out


class AvatarPainter:
    """One avatar's entities: ``<name>/body`` (posed at each frame, the shapes in contact
    red), ``<name>/keyframes`` (ghost poses) and ``<name>/path`` (the root's path).
    `name`: the avatar's ("" for the only one: then ``avatar/...``); `shirt`: its
    colour (a key of COLOURS)."""

    def __init__(self, skeleton: Skeleton, scene: Scene, *, name: str = "", shirt: str = "shirt",
                 checker: CollisionChecker | None = None):
        self.skeleton = skeleton
        self.prefix = name or "avatar"
        self.kin = Kinematics(skeleton)
        self.shapes = body_shapes(skeleton)
        self.shirt = shirt
        self.checker = checker or CollisionChecker(skeleton, scene)

    def contacts(self, q: np.ndarray, t_s: float) -> set[str]:
        """The collision shapes of configuration q (D,) in contact at `t_s` (with an
        obstacle or the avatar's own body)."""
        found = self.checker.at(t_s).contacts(np.asarray(q, float))
        return {c.shape for c in found} | {c.other[5:] for c in found if c.other.startswith("self:")}

    def _posed(self, q: np.ndarray, red: set[str], alpha: float | None) -> list[tuple]:
        """The body's pieces at configuration q (D,): (list name, frame, size, colour)."""
        world = self.kin.world(np.asarray(q, float)[None])
        out = []
        for part in self.shapes:
            name = "collision" if part.contact in red else (self.shirt if part.colour == "shirt" else part.colour)
            rgba = colour(name, alpha)
            frame = world[part.shape.joint][0] @ part.shape.local
            out += [(*piece, rgba) for piece in _pieces(part.shape.kind, frame, part.shape)]
        return out

    def body(self, q: np.ndarray, t_s: float, colliding: bool) -> SceneEntity:
        """The body at configuration q (D,), shown at run time `t_s` (s); where the guard
        found it `colliding`, the shapes in contact are red."""
        pieces = self._posed(q, self.contacts(q, t_s) if colliding else set(), None)
        return _entity(f"{self.prefix}/body", **_primitives(pieces))

    def ghosts(self, qs: list[np.ndarray]) -> SceneEntity:
        """The key frames ahead (each (D,)) as see-through poses, in one entity."""
        pieces = [piece for q in qs for piece in self._posed(q, set(), GHOST_ALPHA)]
        return _entity(f"{self.prefix}/keyframes", **_primitives(pieces))

    def path(self, roots: np.ndarray) -> SceneEntity:
        """The root's planned path through its poses (m, 3) (x, z, yaw), on the floor."""
        points = [point([x, PATH_LIFT_M, z]) for x, z, _ in np.asarray(roots, float)]
        line = LinePrimitive(type=LinePrimitiveLineType.LineStrip, thickness=0.03, points=points,
                             color=colour(PATH_COLOUR), pose=IDENTITY)
        return _entity(f"{self.prefix}/path", lines=[line])
