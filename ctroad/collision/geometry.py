"""coal (FCL) geometry for body shapes and obstacles.

coal was chosen over python-fcl after measuring both on ctroad's own query mix
(`benchmarks/collision_backends.py`): a distance query with a new part transform
is 2.7x faster with coal for boxes and cylinders, 2x for triangle meshes.
"""
from __future__ import annotations

import coal
import numpy as np

from ctroad.avatar.skeleton import Shape
from ctroad.scene.model import Obstacle


def shape_geometry(shape: Shape) -> coal.CollisionGeometry:
    if shape.kind == "box":
        return coal.Box(*shape.size)
    if shape.kind == "capsule":
        return coal.Capsule(shape.radius, shape.length)
    return coal.Sphere(shape.radius)


def obstacle_geometry(ob: Obstacle) -> coal.CollisionGeometry:
    if ob.kind == "box":
        return coal.Box(*ob.size)
    if ob.kind == "cylinder":
        return coal.Cylinder(ob.radius, ob.height)
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(ob.faces), len(ob.vertices))
    bvh.addVertices(np.ascontiguousarray(ob.vertices, dtype=float))
    bvh.addTriangles(np.ascontiguousarray(ob.faces, dtype=np.int64))
    bvh.endModel()
    return bvh


def transform(m: np.ndarray, out: coal.Transform3s | None = None) -> coal.Transform3s:
    """(4, 4) homogeneous matrix -> coal transform (reusing `out` when given). The
    binding copies strided views as they are (half the cost of contiguous copies first)."""
    tf = out if out is not None else coal.Transform3s()
    tf.setRotation(m[:3, :3])
    tf.setTranslation(m[:3, 3])
    return tf
