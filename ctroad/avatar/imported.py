"""What every importer of a humanoid (URDF and glTF maps, :mod:`ctroad.avatar.urdf`;
MJCF maps, :mod:`ctroad.avatar.mjcf`) does the same way once it has ctroad's joints and
shapes: order the joints, stand the root on the floor, find the shapes that touch by
construction."""
from __future__ import annotations

import coal
import numpy as np

from ctroad.avatar.coal_shapes import shape_geometry, transform
from ctroad.avatar.skeleton import Joint, Shape

#: Shapes the planners treat by name: the global planner's footprint needs the torso.
REQUIRED_SHAPES = ("torso",)
#: Neighbouring shapes nearer than this at rest touch by construction (m).
TOUCHING_M = 0.02


def topological(joints: dict[str, Joint]) -> dict[str, Joint]:
    out: dict[str, Joint] = {}
    pending = dict(joints)
    while pending:
        ready = [n for n, j in pending.items() if j.parent not in pending]
        for n in ready:
            out[n] = pending.pop(n)
    return out


def lowest_point(shape: Shape, frame: np.ndarray) -> float:
    m = frame @ shape.local
    if shape.kind == "box":
        corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * shape.size / 2
        return float((corners @ m[:3, :3].T + m[:3, 3])[:, 1].min())
    if shape.kind == "capsule":
        ends = m[:3, 3] + np.outer([-0.5, 0.5], m[:3, 2]) * shape.length
        return float(ends[:, 1].min() - shape.radius)
    return float(m[1, 3] - shape.radius)


def rest_positions(joints: dict[str, Joint]) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for name, j in joints.items():
        out[name] = j.offset if j.parent is None else out[j.parent] + j.offset
    return out


def standing_height(shapes: list[Shape], joints: dict[str, Joint]) -> float:
    """How high the root stands so that the lowest shape at rest touches the floor."""
    at = rest_positions(joints)
    lowest = []
    for s in shapes:
        frame = np.eye(4)
        frame[:3, 3] = at[s.joint]
        lowest.append(lowest_point(s, frame))
    return -min(lowest)


def touching(shapes: dict[str, Shape], joints: dict[str, Joint]) -> set[frozenset[str]]:
    """Pairs of shapes on one joint or on a joint and its parent that are within
    :data:`TOUCHING_M` at rest: they touch by construction at the joint."""
    at = rest_positions(joints)
    out = set()
    items = list(shapes.values())
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    for i, a in enumerate(items):
        for b in items[i + 1:]:
            ja, jb = joints[a.joint], joints[b.joint]
            if not (a.joint == b.joint or ja.parent == b.joint or jb.parent == a.joint):
                continue
            frames = []
            for s in (a, b):
                f = np.eye(4)
                f[:3, 3] = at[s.joint]
                frames.append(transform(f @ s.local))
            res.clear()
            d = coal.distance(shape_geometry(a), frames[0], shape_geometry(b), frames[1], req, res)
            if d < TOUCHING_M:
                out.add(frozenset((a.name, b.name)))
    return out
