"""Other avatars: what one avatar knows of the others, and the rules it plans by.

Each avatar publishes the key frames it has committed: its own near future
(:class:`Track`: its shown configuration now, then its queue's key frames; after the
last one it stands). Another avatar's planners and playback guard check against that
future as moving bodies (:mod:`ctroad.collision.swept`); its planners also against where
it is expected to walk on (:meth:`Track.predicted`) and, for the right of way, where it
may stand (:func:`planned_around`). How close avatars come as shown is measured by
:mod:`ctroad.collision.meter`.
"""
from __future__ import annotations

import bisect
import hashlib
import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

#: How much every body part of another avatar is grown (m): holds the difference
#: between forward kinematics along the joints' linear motion and the rigid motion
#: between the instants it is swept at (:mod:`ctroad.collision.swept`).
PAD_M = 0.01
#: How far ahead (s) a planner expects another avatar to go on past the key frames it
#: has committed: at the pace and heading of its last committed key frames
#: (:meth:`Track.predicted`). So avatars walking towards each other see each other
#: coming from further than one queue away, and step aside early.
PREDICT_S = 2.0
#: How much more room (m) the global planner keeps from another avatar than from a
#: wall: the torso's footprint is what it plans, and the shoulders and both arms of
#: two avatars passing need room beside it.
ROOT_ROOM_M = 0.08
#: Body parts that are volumes for the planner, not of the body.
NOT_A_BODY_PART = frozenset({"stride"})


@dataclass(frozen=True)
class Track:
    """An avatar's committed near future. name: which avatar; times_s (k,) increasing;
    q (k, D) its configurations there (the joints move linearly between them);
    distances (k,) walked (the legs follow them, as drawn). Before the first time it
    holds the first, after the last the last."""

    name: str
    times_s: np.ndarray
    q: np.ndarray
    distances: np.ndarray

    @classmethod
    def still(cls, name: str, t_s: float, q: np.ndarray, distance: float) -> "Track":
        """An avatar standing at `q` from `t_s` on."""
        return cls(name, np.array([float(t_s)]), np.asarray(q, float)[None, :].copy(), np.array([float(distance)]))

    def predicted(self, horizon_s: float = PREDICT_S, interval_s: float = 0.2) -> "Track":
        """The track with what the avatar is expected to do after it: its root going on
        along its heading at the pace of its last two key frames (standing, if it stood) for
        `horizon_s`, every other joint held. The guard never uses this: past its
        committed key frames an avatar stands, if anything. Made once per track and
        horizon (every planner of a crowd asks for the same tracks' predictions, and the
        sweeps of the other avatars' bodies are kept by the tracks' keys)."""
        kept = self.__dict__.setdefault("_predicted", {})
        got = kept.get((horizon_s, interval_s))
        if got is None:
            got = kept[(horizon_s, interval_s)] = self._predict(horizon_s, interval_s)
        return got

    def _predict(self, horizon_s: float, interval_s: float) -> "Track":
        if len(self.times_s) < 2 or horizon_s <= 0:
            return self
        dt = float(self.times_s[-1] - self.times_s[-2])
        if dt <= 0:
            return self
        vd = (self.distances[-1] - self.distances[-2]) / dt
        if abs(vd) < 1e-6:
            return self
        # along its heading (not its last step's direction: a step aside, as when it
        # keeps right, would send it on across the corridor)
        yaw = float(self.q[-1, 2])
        v = vd * np.array([math.sin(yaw), math.cos(yaw)])
        steps = np.arange(1, int(np.ceil(horizon_s / interval_s)) + 1) * interval_s
        q = np.repeat(self.q[-1:], len(steps), axis=0)
        q[:, :2] += steps[:, None] * v
        return Track(self.name, np.concatenate([self.times_s, self.times_s[-1] + steps]),
                     np.concatenate([self.q, q]), np.concatenate([self.distances, self.distances[-1] + vd * steps]))

    def extent(self, t0: float = -math.inf, t1: float = math.inf) -> tuple[float, float, float, float]:
        """The axis-aligned box (x0, z0, x1, z1) of the root over [t0, t1] (s): with the
        body's reach about the root, where the avatar can be then (the root moves
        linearly between the track's times, and stands before and after them)."""
        t, x, z = self._roots
        i0 = max(bisect.bisect_right(t, t0) - 1, 0)
        i1 = min(bisect.bisect_left(t, t1), len(t) - 1)
        xs, zs = x[i0:i1 + 1], z[i0:i1 + 1]
        return min(xs), min(zs), max(xs), max(zs)

    @cached_property
    def _roots(self) -> tuple[list[float], list[float], list[float]]:
        """The times and the root's x and z, as Python floats (a query of a crowd's
        tracks asks each for its extent: a few list operations, not a dozen numpy calls)."""
        return self.times_s.tolist(), self.q[:, 0].tolist(), self.q[:, 1].tolist()

    @cached_property
    def key(self) -> bytes:
        """A digest of the track: equal tracks, equal keys (caches are keyed by it)."""
        h = hashlib.sha256(self.name.encode())
        for a in (self.times_s, self.q, self.distances):
            h.update(np.ascontiguousarray(a, "<f8").tobytes())
        return h.digest()[:16]

    def sample(self, t_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(configurations (m, D), distances (m,)) at times (m,), as playback shows them."""
        t = np.clip(np.asarray(t_s, float), self.times_s[0], self.times_s[-1])
        if len(self.times_s) == 1:
            return np.repeat(self.q, len(t), axis=0), np.repeat(self.distances, len(t))
        q = np.stack([np.interp(t, self.times_s, self.q[:, j]) for j in range(self.q.shape[1])], axis=1)
        return q, np.interp(t, self.times_s, self.distances)


def right_of_way(yields_to, params) -> frozenset[str] | None:
    """The avatars one avatar yields to (``World.yields_to``) as its planners and playback
    take them: None where the right of way is off (``Params.right_of_way_m`` 0)."""
    return frozenset(yields_to) if params.right_of_way_m > 0 else None


def planned_around(tracks, yields_to: frozenset[str] | None) -> list[Track]:
    """What a planner plans around of other avatars' tracks. One this avatar yields to
    (in `yields_to`: it comes before this one in the scene's order) as predicted: walking
    on past its committed key frames (:meth:`Track.predicted`), for it will not wait for
    this one. One that yields to this avatar as committed: its key frames, then standing
    where they end (it waits with what it has committed for this one's, the right of way,
    :mod:`ctroad.playback.loop`). So of two that meet, one walks on and the other waits
    or steps aside: the same rule on both sides, planned around each other's walking on,
    made both wait (two avatars crossing at a right angle both slowed, and stood).
    `yields_to` None (no right of way: Params.right_of_way_m 0): every track predicted."""
    if yields_to is None:
        return [t.predicted() for t in tracks]
    return [t.predicted() if t.name in yields_to else t for t in tracks]
