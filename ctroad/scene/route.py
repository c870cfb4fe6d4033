"""A scene's route: the course a pass test walks when it is not a straight line.

A route is a polyline on the ground (the start, then waypoints, in x, z) whose corners
are rounded by circular arcs of one radius, so it has a heading everywhere and a
walker on it turns at a bounded rate (walking speed / radius). It is parameterised by
arc length ``s`` from the start; before the start and past the last point it goes on
straight along its first and last legs, so a walker backing off or overshooting the
finish still has a place on it.

Headings follow the rest of ctroad: yaw 0 faces +z, yaw pi/2 faces +x, and the walker's
left is ``(cos yaw, -sin yaw)``. A left turn increases the yaw.
"""
from __future__ import annotations

import math

import numpy as np

from ctroad import CtroadError

#: Sharpest corner a route may turn at one waypoint (degrees).
MAX_TURN_DEG = 150.0


class RouteError(CtroadError):
    """The points do not make a route; ``index`` is the point at fault."""

    def __init__(self, index: int, message: str):
        super().__init__(message)
        self.index = index


def yaw_of(direction: np.ndarray) -> float:
    return math.atan2(float(direction[0]), float(direction[1]))


def left_of(yaw: np.ndarray | float) -> np.ndarray:
    yaw = np.asarray(yaw, float)
    return np.stack([np.cos(yaw), -np.sin(yaw)], axis=-1)


class Route:
    """points: (k+1, 2) the start then k waypoints; radius: the corners' radius (m).

    Raises:
        RouteError: two consecutive points closer than 5 cm, a corner sharper than
            :data:`MAX_TURN_DEG`, or a leg too short for the rounded corners at its ends.
    """

    def __init__(self, points, radius: float, start_yaw: float | None = None):
        pts = np.asarray(points, float).reshape(-1, 2)
        if len(pts) < 2:
            raise RouteError(0, "expected at least one point after the start")
        self.points = pts
        self.radius = float(radius)
        legs = np.diff(pts, axis=0)
        lengths = np.linalg.norm(legs, axis=1)
        for i, n in enumerate(lengths):
            if n < 0.05:
                raise RouteError(i, "expected a point at least 5 cm from the one before it")
        dirs = legs / lengths[:, None]
        # Unwrapped leg headings, the first one nearest the start's yaw (if given).
        yaws = [yaw_of(dirs[0])]
        if start_yaw is not None:
            yaws[0] += 2 * math.pi * round((start_yaw - yaws[0]) / (2 * math.pi))
        turns = []
        for i in range(1, len(dirs)):
            turn = math.remainder(yaw_of(dirs[i]) - yaws[-1], 2 * math.pi)
            if abs(math.degrees(turn)) > MAX_TURN_DEG:
                raise RouteError(i - 1, f"expected a turn of at most {MAX_TURN_DEG:g} degrees at this point, "
                                        f"the route turns {abs(math.degrees(turn)):.0f}")
            turns.append(turn)
            yaws.append(yaws[-1] + turn)
        cut = [0.0] + [self.radius * math.tan(abs(t) / 2) for t in turns] + [0.0]
        for i, n in enumerate(lengths):
            if cut[i] + cut[i + 1] > n + 1e-9:
                raise RouteError(i, f"expected the leg to this point to be at least {cut[i] + cut[i + 1]:.2f} m "
                                    f"long for corners of radius {self.radius:g} m, it is {n:.2f} m")
        # Pieces: (kind, s0, length, start point, start yaw, curvature)
        pieces = []
        s = 0.0
        for i in range(len(dirs)):
            a = pts[i] + cut[i] * dirs[i]
            n = lengths[i] - cut[i] - cut[i + 1]
            pieces.append(("line", s, n, a, yaws[i], 0.0))
            s += n
            if i < len(turns):
                t = turns[i]
                arc = self.radius * abs(t)
                if arc > 0:
                    pieces.append(("arc", s, arc, pts[i + 1] - cut[i + 1] * dirs[i], yaws[i],
                                   math.copysign(1.0 / self.radius, t)))
                    s += arc
        self._pieces = pieces
        self._starts = np.array([p[1] for p in pieces])
        self.length = s
        self.start_yaw = yaws[0]
        self.end_yaw = yaws[-1]
        self.key = (tuple(np.round(pts.ravel(), 6)), round(self.radius, 6))

    # -- sampling -------------------------------------------------------------------------
    def frame(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """At arc lengths s (n,): centre points (n, 2), headings (n,), signed curvature
        (n,) (positive: turning left). Beyond either end the route goes straight on."""
        s = np.atleast_1d(np.asarray(s, float))
        idx = np.clip(np.searchsorted(self._starts, s, side="right") - 1, 0, len(self._pieces) - 1)
        pts = np.empty((len(s), 2))
        yaw = np.empty(len(s))
        curv = np.zeros(len(s))
        for j in np.unique(idx):
            _, s0, _, a, psi0, k = self._pieces[j]
            m = idx == j
            d = s[m] - s0
            if k == 0.0:
                pts[m] = a + d[:, None] * np.array([math.sin(psi0), math.cos(psi0)])
                yaw[m] = psi0
            else:
                # A piece starting on an arc is never extended: arcs sit between lines.
                psi = psi0 + k * d
                pts[m] = a + np.column_stack([(math.cos(psi0) - np.cos(psi)) / k, (np.sin(psi) - math.sin(psi0)) / k])
                yaw[m] = psi
                curv[m] = k
        return pts, yaw, curv

    def project(self, xz) -> tuple[float, float]:
        """The arc length of the route's point nearest to `xz` and the signed lateral
        offset from it (positive: to the route's left)."""
        p = np.asarray(xz, float)
        best = (math.inf, 0.0)
        last = len(self._pieces) - 1
        for j, (kind, s0, n, a, psi0, k) in enumerate(self._pieces):
            if k == 0.0:
                u = np.array([math.sin(psi0), math.cos(psi0)])
                t = float((p - a) @ u)
                lo = -math.inf if j == 0 else 0.0
                hi = math.inf if j == last else n
                t = min(max(t, lo), hi)
                d = float(np.linalg.norm(p - (a + t * u)))
            else:
                centre = a + left_of(psi0) / k
                r = p - centre
                # Angle swept from the arc's start, in the turning direction.
                start = a - centre
                ang = math.atan2(start[0] * r[1] - start[1] * r[0], float(start @ r))
                sweep = -ang if k > 0 else ang
                t = min(max(sweep, 0.0), n * abs(k)) / abs(k)
                psi = psi0 + k * t
                q = a + np.array([(math.cos(psi0) - math.cos(psi)) / k, (math.sin(psi) - math.sin(psi0)) / k])
                d = float(np.linalg.norm(p - q))
            if d < best[0] - 1e-12:
                best = (d, s0 + t)
        s = best[1]
        c, yaw, _ = self.frame([s])
        return s, float((p - c[0]) @ left_of(yaw[0]))

    def polyline(self, step: float = 0.05, before: float = 0.0, after: float = 0.0) -> np.ndarray:
        """(m, 2) points along the route every `step` metres (for drawing)."""
        s = np.linspace(-before, self.length + after, max(2, int(math.ceil((self.length + before + after) / step)) + 1))
        return self.frame(s)[0]
