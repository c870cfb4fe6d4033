"""A body shape and a pose as coal (the collision library) takes them."""
from __future__ import annotations

import coal
import numpy as np

from ctroad.avatar.skeleton import Shape


def shape_geometry(shape: Shape) -> coal.CollisionGeometry:
    if shape.kind == "box":
        return coal.Box(*shape.size)
    if shape.kind == "capsule":
        return coal.Capsule(shape.radius, shape.length)
    return coal.Sphere(shape.radius)


def transform(m: np.ndarray, out: coal.Transform3s | None = None) -> coal.Transform3s:
    """(4, 4) homogeneous matrix -> coal transform (reusing `out` when given). The
    binding copies strided views as they are (half the cost of contiguous copies first)."""
    tf = out if out is not None else coal.Transform3s()
    tf.setRotation(m[:3, :3])
    tf.setTranslation(m[:3, 3])
    return tf
