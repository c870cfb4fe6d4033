"""The exact reference: coal's distance for every (shape, obstacle) pair that a cheap
bound does not already put beyond the cap.

This was ctroad's collision path before the batched kernels
(:mod:`ctroad.collision.batched`); it stays as the reference they are measured and
tested against: ``benchmarks/batched_clearance.py`` times both on the same
configurations and compares their verdicts, and the tests check that the checker's
clearances never exceed these.
"""
from __future__ import annotations

import coal
import numpy as np

from ctroad.collision.geometry import obstacle_geometry, shape_geometry, transform


class ExactClearance:
    """Exact clearances (m, capped at `cap`) of a skeleton's shapes from a scene's
    obstacles, and of the arms from the waist group's shapes and from the pelvis (the
    checker's self and root pairs)."""

    def __init__(self, checker, cap: float | None = None):
        self.checker = checker
        self.cap = checker.cap if cap is None else float(cap)
        scene, skeleton = checker.scene, checker.skeleton
        self._ob_geom = [obstacle_geometry(o) for o in scene.obstacles]
        self._ob_tf = [transform(o.pose) for o in scene.obstacles]
        boxes = [o.aabb() for o in scene.obstacles]
        self._ob_lo = np.array([b[0] for b in boxes]).reshape(-1, 3)
        self._ob_hi = np.array([b[1] for b in boxes]).reshape(-1, 3)
        self._geom = {name: shape_geometry(s) for name, s in skeleton.shapes.items()}
        self._geom.update((name, shape_geometry(s)) for name, s in checker.root_shapes.items())
        self._bound = {name: s.bound_radius for name, s in skeleton.shapes.items()}
        self._req, self._res, self._ta, self._tb = (coal.DistanceRequest(), coal.DistanceResult(), coal.Transform3s(),
                                                    coal.Transform3s())

    def env(self, group: str, world: np.ndarray) -> np.ndarray:
        """(N, S, 4, 4) world transforms of the group's shapes -> (N,) clearances."""
        names = self.checker.kin.group_shape_names(group)
        n = world.shape[0]
        out = np.full(n, self.cap)
        if not len(self._ob_geom):
            return out
        centres = world[:, :, :3, 3]
        radii = np.array([self._bound[s] for s in names])
        gap = np.maximum(self._ob_lo - centres[:, :, None, :], 0) + np.maximum(centres[:, :, None, :] - self._ob_hi, 0)
        near = np.linalg.norm(gap, axis=-1) - radii[None, :, None] < self.cap
        res, req, tf = self._res, self._req, self._ta
        for i, j in zip(*np.nonzero(near.any(axis=2))):
            transform(world[i, j], tf)
            for k in np.nonzero(near[i, j])[0]:
                res.clear()
                out[i] = min(out[i], coal.distance(self._geom[names[j]], tf, self._ob_geom[k], self._ob_tf[k], req, res))
        return out

    def self_(self, group: str, local: np.ndarray) -> np.ndarray:
        """(N, S, 4, 4) the arm's shapes in its base frame -> (N,) clearances from the
        torso, shoulders, neck and head."""
        names = self.checker.kin.group_shape_names(group)
        targets = self.checker._self_targets
        out = np.full(local.shape[0], self.cap)
        res, req, ta, tb = self._res, self._req, self._ta, self._tb
        for i in range(local.shape[0]):
            for j, other in self.checker._self_pairs[group]:
                transform(local[i, j], ta)
                transform(targets[other], tb)
                res.clear()
                out[i] = min(out[i], coal.distance(self._geom[names[j]], ta, self._geom[other], tb, req, res))
        return out

    def root(self, group: str, shapes_root: np.ndarray) -> np.ndarray:
        """(N, S, 4, 4) the arm's shapes in the root joint's frame -> (N,) clearances
        from the pelvis and the boxes that hold the legs (the checker's root pairs)."""
        names = self.checker.kin.group_shape_names(group)
        shapes = self.checker.root_shapes
        out = np.full(shapes_root.shape[0], self.cap)
        res, req, ta, tb = self._res, self._req, self._ta, self._tb
        for i in range(shapes_root.shape[0]):
            for j, other in self.checker._root_pairs[group]:
                transform(shapes_root[i, j], ta)
                transform(shapes[other].local, tb)
                res.clear()
                out[i] = min(out[i], coal.distance(self._geom[names[j]], ta, self._geom[other], tb, req, res))
        return out
