"""How close avatars come as shown: exact distances between their bodies, frame by frame.

What a run reports as ``avatar_contacts_shown`` (frames where two avatars touch) and
``closest_avatars_m``. Every avatar's body parts (its shapes and its legs as drawn, no
pad) are posed in one call; a pair of avatars whose roots are farther apart than their
bodies can reach is bounded by that alone, and only a pair that could touch, or come
closer than the closest yet, has its parts' bounding-sphere gaps worked out and coal's
exact distance asked for, nearest gap first, until the next gap is no nearer than the
best.
"""
from __future__ import annotations

import math

import coal
import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.collision.geometry import shape_geometry, transform
from ctroad.collision.swept import sweeper
from ctroad.datafile import DataFileError


class AvatarContacts:
    """Exact distances between avatars as shown (no pad), frame by frame (module notes).

    Attributes: ``frames`` (frames where two avatars touched), ``closest`` (m, the least
    distance seen), ``first`` (the first few contacts, for a summary), ``pairs_measured``
    (pairs of avatars whose parts were measured: the rest were too far apart to)."""

    def __init__(self, skeleton: Skeleton):
        self.bodies = sweeper(skeleton, 0.0)
        shapes = self.bodies.shapes
        self._geom = [shape_geometry(s) for s in shapes]
        self._bound = np.array([s.bound_radius for s in shapes])
        self._names = [s.name for s in shapes]
        self._req, self._res = coal.DistanceRequest(), coal.DistanceResult()
        self.frames = 0
        self.closest = math.inf
        self.first: list[str] = []
        self.pairs_measured = 0

    def _pair(self, pa: np.ndarray, pb: np.ndarray, below: float) -> tuple[float, str]:
        """The least distance between two posed bodies (P, 4, 4) each, and the pair of
        parts, where it is below `below` (else `below` or more, and "")."""
        # every pair's bounding-sphere gap at once, a lower bound of its distance: coal is
        # asked nearest gap first, until the next gap is no nearer than the best
        ca, cb = pa[:, :3, 3], pb[:, :3, 3]
        gap = np.linalg.norm(ca[:, None, :] - cb[None, :, :], axis=2) - self._bound[:, None] - self._bound[None, :]
        best, pair = below, ""
        n = gap.shape[1]
        req, res = self._req, self._res
        for flat in np.argsort(gap, axis=None, kind="stable").tolist():
            i, j = divmod(flat, n)
            if gap[i, j] >= best:
                break
            res.clear()
            d = coal.distance(self._geom[i], transform(pa[i]), self._geom[j], transform(pb[j]), req, res)
            if d < best:
                best, pair = float(d), f"{self._names[i]}~{self._names[j]}"
        return best, pair

    def distance(self, qa: np.ndarray, qb: np.ndarray, *, da: float = 0.0, db: float = 0.0) -> tuple[float, str]:
        """The least distance (m) between two avatars' body parts and the pair."""
        poses = self.bodies.poses(np.stack([qa, qb]), np.array([da, db], float))
        return self._pair(poses[0], poses[1], math.inf)

    def check(self, now_ns: int, shown: dict) -> None:
        """Every pair of avatars at one frame: {name: the frame it showed (q, distance)}."""
        names = list(shown)
        if len(names) < 2:
            return
        q = np.stack([np.asarray(shown[n].q, float) for n in names])
        d = np.array([float(shown[n].distance) for n in names])
        # roots farther apart than two bodies' reach: that far apart at least
        xz = q[:, :2]
        apart = np.linalg.norm(xz[:, None, :] - xz[None, :, :], axis=2) - 2 * self.bodies.reach
        near = [(i, j) for i, j in zip(*np.nonzero(np.triu(apart < max(self.closest, 0.0), 1)))]
        if not near:      # none can touch, nor come nearer than the closest yet
            return
        used = sorted({i for pair in near for i in pair})
        poses = dict(zip(used, self.bodies.poses(q[used], d[used])))
        touching = False
        for i, j in near:
            self.pairs_measured += 1
            dist, pair = self._pair(poses[i], poses[j], max(self.closest, 0.0) + 1e-9)
            if not pair:      # no nearer than the closest yet, and apart
                continue
            self.closest = min(self.closest, dist)
            if dist <= 0:
                touching = True
                if len(self.first) < 5:
                    a, b = pair.split("~")
                    self.first.append(f"{names[i]}:{a}~{names[j]}:{b} at {now_ns / 1e9:.3f} s")
        self.frames += touching

    def check_start(self, tracks: dict, scene) -> None:
        """Raises DataFileError: two avatars that touch where they start ({name: Track})."""
        names = list(tracks)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                d, pair = self.distance(tracks[a].q[0], tracks[b].q[0], da=tracks[a].distances[0],
                                        db=tracks[b].distances[0])
                if d <= 0:
                    raise DataFileError(scene.source or scene.name, "avatars",
                                        f"expected avatars that stand apart at their starts; {a} and {b} touch "
                                        f"({pair})")
