"""Distances between the avatar's body parts and the scene, and between body parts.

The unit of work the paper counts is a *collision check*: one configuration of one
group tested against the whole scene (and, for an arm, against the avatar's own
torso, head and pelvis). :class:`CollisionChecker` counts exactly that, per group.

Every query returns a *clearance*: a lower bound of the distance (m) between the
group's shapes and the obstacles, capped at ``cap`` (distances beyond it are
never needed). A clearance <= 0 is a collision. Far pairs are bounded cheaply
(distance from a bounding sphere to the obstacle's bounding box) and only near
pairs get an exact coal distance query; a lower bound is all a caller can rely
on, and all the planner's motion check needs.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import coal
import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import LOCAL_GROUPS, Skeleton
from ctroad.collision.geometry import obstacle_geometry, shape_geometry, transform
from ctroad.scene.model import Scene

# Arms are checked against the waist group's shapes (torso, shoulders, neck, head):
# their relative pose depends on the arm's own DOFs only. The pelvis and the legs
# are not (the legs are animated, not planned); the stride box is a swept volume
# for the global planner, not a body part.
SELF_TARGET_GROUPS = ("waist",)
NOT_A_BODY_PART = frozenset({"stride"})


@dataclass(frozen=True)
class Contact:
    shape: str
    other: str  # obstacle name, or "self:<shape>"
    distance: float


class CollisionChecker:
    """Clearance queries for one skeleton in one scene.

    Attributes ``checks`` (Counter by group) and ``guard_checks`` count work.
    """

    def __init__(self, skeleton: Skeleton, scene: Scene, *, cap: float = 0.5):
        self.skeleton = skeleton
        self.scene = scene
        self.kin = Kinematics(skeleton)
        self.cap = float(cap)
        self.checks: Counter[str] = Counter()
        self.self_checks: Counter[str] = Counter()
        self.guard_checks = 0
        self._ob_geom = [obstacle_geometry(o) for o in scene.obstacles]
        self._ob_tf = [transform(o.pose) for o in scene.obstacles]
        self._ob_mesh = [o.kind == "mesh" for o in scene.obstacles]
        boxes = [o.aabb() for o in scene.obstacles]
        self._ob_lo = np.array([b[0] for b in boxes]).reshape(-1, 3)
        self._ob_hi = np.array([b[1] for b in boxes]).reshape(-1, 3)
        self._geom = {name: shape_geometry(s) for name, s in skeleton.shapes.items()}
        self._bound = {name: s.bound_radius for name, s in skeleton.shapes.items()}
        self._group_shapes = {g: self.kin.group_shape_names(g) for g in skeleton.groups}
        self._self_pairs = {g: self._pairs_for(g) for g in skeleton.groups}
        self._body_in_waist = self._waist_frame_shapes()
        self._req = coal.DistanceRequest()
        self._res = coal.DistanceResult()
        self._tf_a = coal.Transform3s()
        self._tf_b = coal.Transform3s()

    def _pairs_for(self, group: str) -> list[tuple[int, str]]:
        """(index of own shape, other shape) pairs a group is self-checked against."""
        if group not in ("hl", "hr"):
            return []
        targets = [s for g in SELF_TARGET_GROUPS for s in self._group_shapes[g] if s not in NOT_A_BODY_PART]
        return [
            (i, t) for i, s in enumerate(self._group_shapes[group]) for t in targets
            if frozenset((s, t)) not in self.skeleton.self_exclude
        ]

    def _waist_frame_shapes(self) -> dict[str, np.ndarray]:
        """The waist group's shapes in the frame the arms hang from (constant)."""
        q = np.zeros((1, len(self.skeleton.dof_index)))
        world = self.kin.world(q)
        names = self._group_shapes["waist"]
        frame = np.linalg.inv(world[self.kin.group_parent_joint("hl")][0])
        return {s: frame @ world[self.skeleton.shapes[s].joint][0] @ self.skeleton.shapes[s].local for s in names}

    # -- the planner's queries ------------------------------------------------------------
    def env_clearance(self, group: str, shapes_world: np.ndarray) -> np.ndarray:
        """Clearances (m) of n configurations of one group from the scene: (n, S, 4, 4)
        world transforms of the group's shapes (:meth:`Kinematics.group_shape_names`
        order) -> (n,). Counts n collision checks for the group."""
        self.checks[group] += shapes_world.shape[0]
        return self._env_clearance(self._group_shapes[group], shapes_world)

    def self_clearance(self, group: str, shapes_local: np.ndarray) -> np.ndarray:
        """Clearances (m) of n arm configurations from the avatar's own torso, shoulders,
        neck and head: (n, S, 4, 4) shapes relative to the group's base (the waist
        joint's frame) -> (n,). Depends on the arm's DOFs only, so callers cache it.
        Counts n self checks."""
        n = shapes_local.shape[0]
        out = np.full(n, self.cap)
        pairs = self._self_pairs[group]
        if not pairs:
            return out
        self.self_checks[group] += n
        names = self._group_shapes[group]
        res, req, ta, tb = self._res, self._req, self._tf_a, self._tf_b
        for i in range(n):
            best = self.cap
            for j, other in pairs:
                pw = self._body_in_waist[other]
                if np.linalg.norm(shapes_local[i, j, :3, 3] - pw[:3, 3]) - self._bound[names[j]] - self._bound[other] >= best:
                    continue
                transform(shapes_local[i, j], ta)
                transform(pw, tb)
                res.clear()
                d = coal.distance(self._geom[names[j]], ta, self._geom[other], tb, req, res)
                if d < best:
                    best = d
            out[i] = best
        return out

    def env_pairs(self, group: str, shapes_world: np.ndarray) -> tuple[np.ndarray, list[dict]]:
        """Like :meth:`env_clearance`, with the near pairs of each configuration:
        ``{(shape index, obstacle index): (distance, n)}`` where n (3,) is the unit
        direction from the obstacle to the shape across their separating plane, or
        None for a mesh obstacle (not convex: no such plane). Counts n checks."""
        self.checks[group] += shapes_world.shape[0]
        details: list[dict] = [dict() for _ in range(shapes_world.shape[0])]
        return self._env_clearance(self._group_shapes[group], shapes_world, details), details

    def _env_clearance(self, names: tuple[str, ...], world: np.ndarray, details: list[dict] | None = None) -> np.ndarray:
        n, s = world.shape[:2]
        out = np.full(n, self.cap)
        if not len(self._ob_geom):
            return out
        centres = world[:, :, :3, 3]  # (n, S, 3)
        radii = np.array([self._bound[name] for name in names])
        gap = np.maximum(self._ob_lo - centres[:, :, None, :], 0) + np.maximum(centres[:, :, None, :] - self._ob_hi, 0)
        lower = np.linalg.norm(gap, axis=-1) - radii[None, :, None]  # (n, S, O)
        near = lower < self.cap
        if not near.any():
            return out
        res, req, tf = self._res, self._req, self._tf_a
        for i, j in zip(*np.nonzero(near.any(axis=2))):
            transform(world[i, j], tf)
            geom = self._geom[names[j]]
            best = out[i]
            for k in np.nonzero(near[i, j])[0]:
                res.clear()
                d = coal.distance(geom, tf, self._ob_geom[k], self._ob_tf[k], req, res)
                if details is not None:
                    normal = None if self._ob_mesh[k] or d <= 0 else -np.array(res.normal, dtype=float)
                    details[i][(int(j), int(k))] = (float(d), normal)
                if d < best:
                    best = d
            out[i] = best
        return out

    # -- the playback guard's query ------------------------------------------------------
    def contacts(self, q_full: np.ndarray, *, margin: float = 0.0) -> list[Contact]:
        """Every (shape, obstacle-or-own-shape) pair closer than `margin` for one full
        configuration (D,). Exact for all near pairs; counts one guard check."""
        self.guard_checks += 1
        q = np.atleast_2d(np.asarray(q_full, dtype=float))
        world = self.kin.shapes_world(q)
        found: list[Contact] = []
        res, req, ta, tb = self._res, self._req, self._tf_a, self._tf_b
        for name, m in world.items():
            if name in NOT_A_BODY_PART:
                continue
            transform(m[0], ta)
            for k, ob in enumerate(self.scene.obstacles):
                lo, hi = self._ob_lo[k], self._ob_hi[k]
                c = m[0, :3, 3]
                if np.linalg.norm(np.maximum(lo - c, 0) + np.maximum(c - hi, 0)) - self._bound[name] > margin:
                    continue
                res.clear()
                d = coal.distance(self._geom[name], ta, self._ob_geom[k], self._ob_tf[k], req, res)
                if d <= margin:
                    found.append(Contact(name, ob.name, float(d)))
        for group in LOCAL_GROUPS:
            names = self._group_shapes[group]
            for j, other in self._self_pairs[group]:
                transform(world[names[j]][0], ta)
                transform(world[other][0], tb)
                res.clear()
                d = coal.distance(self._geom[names[j]], ta, self._geom[other], tb, req, res)
                if d <= margin:
                    found.append(Contact(names[j], f"self:{other}", float(d)))
        return found

    def root_clear(self, poses: np.ndarray, *, margin: float) -> np.ndarray:
        """Footprint test for the global planner: (n, 3) root (x, z, yaw) with the waist
        upright -> (n,) bool, True where the root's shapes and the upright torso are
        farther than `margin` from every obstacle. Counts n root checks."""
        poses = np.atleast_2d(poses)
        q = np.zeros((poses.shape[0], len(self.skeleton.dof_index)))
        q[:, self.skeleton.group_slice("root")] = poses
        names = tuple(s for s in self._group_shapes["root"]) + ("torso",)
        world_d = self.kin.shapes_world(q, names)
        world = np.stack([world_d[s] for s in names], axis=1)
        self.checks["root"] += poses.shape[0]
        return self._env_clearance(names, world) > margin
