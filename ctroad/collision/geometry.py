"""coal (FCL) geometry for body shapes and obstacles.

coal was chosen over python-fcl after measuring both on ctroad's own query mix
(`benchmarks/collision_backends.py`): a distance query with a new part transform
is 2.7x faster with coal for boxes and cylinders, 2x for triangle meshes.
"""
from __future__ import annotations

import coal
import numpy as np

from ctroad.avatar.coal_shapes import shape_geometry, transform  # re-exported: shapes are the avatar's
from ctroad.scene.obstacle import Obstacle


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
