"""Compare the two FCL bindings on ctroad's own query mix.

The planner's unit of work is a distance query between one moving body part
(capsule or box) and one obstacle (box, cylinder or triangle mesh), with the
part's transform set anew for every query. This times that mix, side by side,
for coal and python-fcl, and prints medians and the ratio.

    python benchmarks/collision_backends.py
"""
from __future__ import annotations

import statistics
import time

import numpy as np
import trimesh


def _poses(n: int, rng: np.random.Generator) -> list[tuple[np.ndarray, np.ndarray]]:
    out = []
    for _ in range(n):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        if np.linalg.det(q) < 0:
            q[:, 0] *= -1
        out.append((q, rng.uniform(-0.5, 0.5, size=3)))
    return out


def bench_coal(poses, mesh, reps):
    import coal

    part = coal.Capsule(0.045, 0.29)
    obstacles = {
        "box": coal.Box(0.4, 1.0, 0.3),
        "cylinder": coal.Cylinder(0.05, 1.2),
    }
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(len(mesh.faces), len(mesh.vertices))
    bvh.addVertices(np.asarray(mesh.vertices, float))
    bvh.addTriangles(np.asarray(mesh.faces, np.int64))
    bvh.endModel()
    obstacles["mesh"] = bvh
    fixed = coal.Transform3s()
    fixed.setTranslation(np.array([0.25, 0.0, 0.0]))
    req = coal.DistanceRequest()
    res = coal.DistanceResult()
    tf = coal.Transform3s()
    out = {}
    for name, geom in obstacles.items():
        samples = []
        for _ in range(reps):
            t0 = time.perf_counter()
            for rot, pos in poses:
                tf.setRotation(rot)
                tf.setTranslation(pos)
                res.clear()
                coal.distance(part, tf, geom, fixed, req, res)
            samples.append((time.perf_counter() - t0) / len(poses) * 1e6)
        out[name] = statistics.median(samples)
    return out


def bench_fcl(poses, mesh, reps):
    import fcl

    part = fcl.CollisionObject(fcl.Capsule(0.045, 0.29))
    bvh = fcl.BVHModel()
    bvh.beginModel(len(mesh.vertices), len(mesh.faces))
    bvh.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, int))
    bvh.endModel()
    fixed = fcl.Transform(np.eye(3), np.array([0.25, 0.0, 0.0]))
    obstacles = {
        "box": fcl.CollisionObject(fcl.Box(0.4, 1.0, 0.3), fixed),
        "cylinder": fcl.CollisionObject(fcl.Cylinder(0.05, 1.2), fixed),
        "mesh": fcl.CollisionObject(bvh, fixed),
    }
    req = fcl.DistanceRequest()
    out = {}
    for name, obj in obstacles.items():
        samples = []
        for _ in range(reps):
            t0 = time.perf_counter()
            for rot, pos in poses:
                part.setTransform(fcl.Transform(rot, pos))
                fcl.distance(part, obj, req, fcl.DistanceResult())
            samples.append((time.perf_counter() - t0) / len(poses) * 1e6)
        out[name] = statistics.median(samples)
    return out


def main() -> None:
    rng = np.random.default_rng(0)
    poses = _poses(2000, rng)
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=0.3)  # 1,280 triangles
    reps = 7
    c = bench_coal(poses, mesh, reps)
    f = bench_fcl(poses, mesh, reps)
    print(f"distance query, new part transform each time; median of {reps} x {len(poses)} (us/query)")
    print(f"{'obstacle':<10}{'coal':>10}{'python-fcl':>14}{'fcl/coal':>10}")
    for name in c:
        print(f"{name:<10}{c[name]:>10.2f}{f[name]:>14.2f}{f[name] / c[name]:>10.2f}")


if __name__ == "__main__":
    main()
