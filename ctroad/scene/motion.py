"""How a moving obstacle moves: its pose as a function of time.

Two kinds, both rigid:

* a **path**: timed key poses (centre and yaw about the vertical at times), linear
  between them;
* a **hinge**: a rotation about an axis (a door): from one angle to another between two
  times.

Before its first time an obstacle holds its first pose, after its last time it holds
its last one (``once``), starts over (``loop``), or goes back the way it came
(``back_and_forth``).

A planner checks a key frame, and the motion between two key frames, against
something that holds the obstacle at *every* instant of an interval of time:
:meth:`Motion.sweep` gives a pose and a growth along the obstacle's axes such that the
obstacle grown by it contains the obstacle throughout (a rigid motion moves a point at
distance ``rho`` from the rotation axis by its centre's displacement plus at most
``rho |dtheta|``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MODES = ("once", "loop", "back_and_forth")


def _yaw_matrix(yaw: float) -> np.ndarray:
    """Rotation about world y by `yaw` (radians): the heading convention of ctroad."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _axis_matrix(axis: np.ndarray, angle: float) -> np.ndarray:
    x, y, z = axis
    c, s, k = math.cos(angle), math.sin(angle), 1 - math.cos(angle)
    return np.array([[c + x * x * k, x * y * k - z * s, x * z * k + y * s],
                     [y * x * k + z * s, c + y * y * k, y * z * k - x * s],
                     [z * x * k - y * s, z * y * k + x * s, c + z * z * k]])


@dataclass(frozen=True)
class Motion:
    """kind "path": times (k,), centres (k, 3), yaws (k,) rad. kind "hinge": times (2,)
    the swing's start and end, angles (2,) rad, axis_point (3,), axis (3,) unit.
    The obstacle's pose in the scene file is its pose at rest: a path moves it to
    the key poses (its rotation turned by each key's yaw), a hinge rotates that pose."""

    kind: str
    mode: str
    times: np.ndarray
    centres: np.ndarray | None = None
    yaws: np.ndarray | None = None
    angles: np.ndarray | None = None
    axis_point: np.ndarray | None = None
    axis: np.ndarray | None = None

    @property
    def period(self) -> float:
        return float(self.times[-1] - self.times[0])

    def _local_time(self, t: float) -> float:
        """Time folded into [times[0], times[-1]] by the mode."""
        t0, t1 = float(self.times[0]), float(self.times[-1])
        if t <= t0 or self.period <= 0:
            return t0
        if t >= t1:
            if self.mode == "once":
                return t1
            u = (t - t0) % (2 * self.period if self.mode == "back_and_forth" else self.period)
            if self.mode == "back_and_forth" and u > self.period:
                u = 2 * self.period - u
            return t0 + u
        return t

    def _state(self, t: float) -> tuple[np.ndarray, float]:
        """(centre or zeros, angle): the path's centre and yaw, or the hinge's angle."""
        u = self._local_time(t)
        if self.kind == "path":
            centre = np.array([np.interp(u, self.times, self.centres[:, i]) for i in range(3)])
            return centre, float(np.interp(u, self.times, self.yaws))
        return np.zeros(3), float(np.interp(u, self.times, self.angles))

    def pose_at(self, rest: np.ndarray, t: float) -> np.ndarray:
        """The (4, 4) pose at time t (s) of an obstacle whose rest pose is `rest`."""
        centre, angle = self._state(t)
        out = np.array(rest, float, copy=True)
        if self.kind == "path":
            out[:3, :3] = _yaw_matrix(angle) @ rest[:3, :3]
            out[:3, 3] = centre
            return out
        r = _axis_matrix(self.axis, angle)
        out[:3, :3] = r @ rest[:3, :3]
        out[:3, 3] = self.axis_point + r @ (rest[:3, 3] - self.axis_point)
        return out

    def _corners(self, a: float, b: float) -> list[float]:
        """The instants in (a, b) where the motion turns a corner: where the folded
        clock meets a key time (each cycle of a loop or a back-and-forth has its own)."""
        if self.period <= 0:
            return []
        t0 = float(self.times[0])
        keys = [float(k) - t0 for k in self.times]
        if self.mode == "once":
            return [t0 + k for k in keys if a < t0 + k < b]
        span = 2 * self.period if self.mode == "back_and_forth" else self.period
        found = []
        for cycle in range(math.floor((a - t0) / span), math.ceil((b - t0) / span) + 1):
            base = t0 + cycle * span
            offsets = keys + ([2 * self.period - k for k in keys] if self.mode == "back_and_forth" else [])
            found += [base + k for k in offsets if a < base + k < b]
        return found

    def sweep(self, rest: np.ndarray, corners_local: np.ndarray, t0: float, t1: float
              ) -> tuple[np.ndarray, np.ndarray]:
        """A pose and a growth (3,) along the obstacle's own axes such that the
        obstacle at that pose, grown by that much on each side of each axis, holds it at
        every instant of [t0, t1]. `corners_local` (m, 3): points whose hull holds the
        obstacle in its own frame.

        A point of the body moves by its centre's displacement plus at most
        ``rho |dtheta|`` from the turning: the centre's displacements over the interval
        (linear between the motion's corners) span a box along the axes of the middle
        pose, the turning adds the same on every side."""
        mid = 0.5 * (t0 + t1)
        pose = self.pose_at(rest, mid)
        marks = sorted([t0, t1, mid] + self._corners(t0, t1))
        states = [self._state(t) for t in marks]
        angles = np.array([a for _, a in states])
        turn = float(np.max(np.abs(angles - self._state(mid)[1])))
        pts = corners_local @ pose[:3, :3].T + pose[:3, 3]
        if self.kind == "path":
            rho = float(np.max(np.hypot(pts[:, 0] - pose[0, 3], pts[:, 2] - pose[2, 3])))
            shift = (np.array([c for c, _ in states]) - pose[:3, 3]) @ pose[:3, :3]   # in the middle pose's axes
            lo, hi = shift.min(axis=0), shift.max(axis=0)
            pose = pose.copy()
            pose[:3, 3] += pose[:3, :3] @ ((lo + hi) / 2)
            return pose, (hi - lo) / 2 + rho * turn
        rel = pts - self.axis_point
        rho = float(np.max(np.linalg.norm(rel - np.outer(rel @ self.axis, self.axis), axis=1)))
        # Turning about the axis moves points across it only: along each of the
        # obstacle's axes by at most the part of that axis across the hinge's.
        across = np.sqrt(np.clip(1.0 - (pose[:3, :3].T @ self.axis) ** 2, 0.0, 1.0))
        return pose, rho * turn * across
