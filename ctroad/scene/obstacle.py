"""An obstacle of a scene: its shape, its pose and how it moves."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ctroad.scene.motion import Motion


@dataclass(frozen=True)
class Obstacle:
    """A static obstacle. ``pose`` maps the obstacle's frame to the world.

    In its own frame a box is centred with edge lengths ``size``; a cylinder is
    centred with its axis along z (``radius``, ``height``); a mesh has
    ``vertices`` (v, 3) and ``faces`` (f, 3), already scaled.
    """

    name: str
    kind: str
    pose: np.ndarray
    size: np.ndarray | None = None
    radius: float = 0.0
    height: float = 0.0
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    motion: Motion | None = None      # None: it stands still; else `pose` is its rest pose

    def pose_at(self, t: float) -> np.ndarray:
        """(4, 4) pose at time t (s)."""
        return self.pose if self.motion is None else self.motion.pose_at(self.pose, t)

    def swept(self, t0: float, t1: float) -> "Obstacle":
        """An obstacle standing still that holds this one at every instant of [t0, t1]:
        itself posed at the middle, grown by how far it moves from there (itself, when
        it does not move)."""
        if self.motion is None:
            return self
        pose, grow = self.motion.sweep(self.pose, self.corners_local(), t0, t1)
        if self.kind == "box":
            return replace(self, pose=pose, size=self.size + 2 * grow, motion=None)
        if not np.any(grow > 0):
            return replace(self, pose=pose, motion=None)
        # A cylinder grown along some of its axes only is held by its box grown so.
        size = np.array([2 * self.radius, 2 * self.radius, self.height]) + 2 * grow
        return Obstacle(self.name, "box", pose, size=size)

    def corners_local(self) -> np.ndarray:
        """Points whose convex hull contains the obstacle, in its own frame: (m, 3)."""
        if self.kind == "box":
            half = self.size / 2
        elif self.kind == "cylinder":
            half = np.array([self.radius, self.radius, self.height / 2])
        else:
            return self.vertices
        signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
        return signs * half

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Which world points (m, 3) lie inside the obstacle (a mesh: inside its box)."""
        local = (np.asarray(points, float) - self.pose[:3, 3]) @ self.pose[:3, :3]
        if self.kind == "cylinder":
            return (np.hypot(local[:, 0], local[:, 1]) <= self.radius) & (np.abs(local[:, 2]) <= self.height / 2)
        if self.kind == "box":
            return np.all(np.abs(local) <= self.size / 2, axis=1)
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return np.all((local >= lo) & (local <= hi), axis=1)

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """World axis-aligned bounding box (lo (3,), hi (3,))."""
        pts = self.corners_local() @ self.pose[:3, :3].T + self.pose[:3, 3]
        return pts.min(axis=0), pts.max(axis=0)
