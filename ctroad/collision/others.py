"""Other avatars as moving bodies: what one avatar's planners and guard check against.

Each avatar publishes the key frames it has committed: its own near future
(:class:`Track`: its shown configuration now, then its queue's key frames; after the
last one it stands). Another avatar's planners and playback guard check against that
future as a set of time-indexed moving obstacles, one per body part
(:func:`track_obstacles`): the collision shapes of its skeleton and its legs as drawn,
each posed by forward kinematics along the track.

Playback moves the joints linearly between key frames, so a body part's pose is not
linear in time. The track is sampled :data:`SAMPLES_PER_INTERVAL` times between key
frames, a body part's pose between two samples is taken rigidly between them, and every
part is grown by :data:`PAD_M`, which holds the difference (measured in the tests: well
under a millimetre at the arms' fastest). Over an interval of time a part is held by
the box, in the axes of its middle pose, around its corners at every sample and at
both ends (:class:`SampledPoses.sweep`), grown by how far a corner can leave the chord
between two samples.

A capsule becomes the cylinder that holds it, the batched kernels' and coal's shape
for a scene obstacle.
"""
from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, replace
from functools import cached_property

import coal
import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Shape, Skeleton
from ctroad.avatar.walk_cycle import leg_angles, leg_segments
from ctroad.collision.geometry import shape_geometry, transform
from ctroad.datafile import DataFileError
from ctroad.rotations import rotation_matrices, rotation_vectors
from ctroad.scene.obstacle import Obstacle

#: Samples of a track between two of its key frames.
SAMPLES_PER_INTERVAL = 8
#: How much every body part of another avatar is grown (m): holds the difference
#: between forward kinematics along the joints' linear motion and the rigid motion
#: between samples.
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
        committed key frames an avatar stands, if anything."""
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
    """What a planner plans around of other avatars' tracks: each as predicted (walking
    on past its committed key frames, :meth:`Track.predicted`) and, for one that yields
    to this avatar (not in `yields_to`, the avatars this one yields to), also as it
    stands at its last committed key frame where that differs. It may stand there: it
    waits with what it has committed for this one's key frames (the right of way,
    :mod:`ctroad.playback.loop`), and so it does when its next call fails. Planned
    around its walking on alone, this one's arms were planned through where it stood
    (the two-avatar corridor at |Q| = 3: five frames refused). One this avatar yields
    to needs no such alternative: near it, this one commits nothing past its track.
    `yields_to` None (no right of way: Params.right_of_way_m 0): the predicted tracks
    alone."""
    out = [t.predicted() for t in tracks]
    if yields_to is None:
        return out
    return out + [t for t, p in zip(tracks, out) if p is not t and t.name not in yields_to]


def track_key(tracks, pad: float = PAD_M) -> bytes:
    """One digest for several tracks grown by `pad` (b"" for none)."""
    return b"".join(t.key for t in tracks) + (np.float64(pad).tobytes() if tracks else b"")


class PartsMotion:
    """The poses (P, k, 4, 4) of P rigid bodies at the same increasing times (k,): the
    body parts of one avatar's track. Rotation is interpolated along the shortest arc,
    translation linearly; before the first time the first pose, after the last the
    last. Each part moves an :class:`~ctroad.scene.obstacle.Obstacle` through a
    :class:`SampledPoses` view; what a query needs is worked out for all parts at once
    (a time view asks for every part over the same window in turn), when first asked.

    corners: (P, c, 3) points whose hull holds each part, in its own frame."""

    def __init__(self, times: np.ndarray, poses: np.ndarray, corners: np.ndarray):
        self.times = np.asarray(times, float)
        self.poses = np.asarray(poses, float)
        self.corners = np.asarray(corners, float)
        self._steps_: np.ndarray | None = None
        self._turns: np.ndarray | None = None
        self._world_corners: np.ndarray | None = None
        self._last_pose: tuple[float, np.ndarray] | None = None
        self._last_sweep: tuple[tuple[float, float], tuple[np.ndarray, np.ndarray]] | None = None

    def part(self, index: int) -> "SampledPoses":
        return SampledPoses(self, index)

    @property
    def _steps(self) -> np.ndarray:
        """(P, k-1, 3) the rotation vector from each sample to the next, in its frame."""
        if self._steps_ is None:
            r = self.poses[:, :, :3, :3]
            n, k = r.shape[:2]
            if k > 1:
                rel = (np.swapaxes(r[:, :-1], 2, 3) @ r[:, 1:]).reshape(-1, 3, 3)
                self._steps_ = rotation_vectors(rel).reshape(n, k - 1, 3)
            else:
                self._steps_ = np.zeros((n, 0, 3))
            self._turns = np.linalg.norm(self._steps_, axis=2)
        return self._steps_

    def _segment(self, t: float) -> tuple[int, float]:
        k = int(np.searchsorted(self.times, t, side="right")) - 1
        if k < 0:
            return 0, 0.0
        if k >= len(self.times) - 1:
            return len(self.times) - 1, 0.0
        return k, (t - self.times[k]) / (self.times[k + 1] - self.times[k])

    def poses_at(self, t: float) -> np.ndarray:
        """(P, 4, 4) every part's pose at time t (the last instant asked is kept)."""
        t = float(t)
        if self._last_pose is not None and self._last_pose[0] == t:
            return self._last_pose[1]
        k, s = self._segment(t)
        if s == 0.0:
            out = self.poses[:, k].copy()
        else:
            a, b = self.poses[:, k], self.poses[:, k + 1]
            out = np.broadcast_to(np.eye(4), a.shape).copy()
            out[:, :3, :3] = a[:, :3, :3] @ rotation_matrices(s * self._steps[:, k])
            out[:, :3, 3] = (1 - s) * a[:, :3, 3] + s * b[:, :3, 3]
        self._last_pose = (t, out)
        return out

    def _poses_at_times(self, times: list[float]) -> list[np.ndarray]:
        """:meth:`poses_at` at a few times, the rotations of all of them in one call."""
        segments = [self._segment(float(t)) for t in times]
        out = [self.poses[:, k].copy() for k, _ in segments]
        between = [j for j, (_, s) in enumerate(segments) if s != 0.0]
        if between:
            n = len(self.poses)
            turns = rotation_matrices(np.concatenate([segments[j][1] * self._steps[:, segments[j][0]]
                                                      for j in between])).reshape(len(between), n, 3, 3)
            for m, j in enumerate(between):
                k, s = segments[j]
                a, b = self.poses[:, k], self.poses[:, k + 1]
                pose = np.broadcast_to(np.eye(4), a.shape).copy()
                pose[:, :3, :3] = a[:, :3, :3] @ turns[m]
                pose[:, :3, 3] = (1 - s) * a[:, :3, 3] + s * b[:, :3, 3]
                out[j] = pose
        return out

    def sweeps(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Poses (P, 4, 4) and growths (P, 3) along each part's axes such that each part
        at its pose grown by that much holds it at every instant of [t0, t1]: the box
        around its corners at both ends and at every sample between, in the middle
        pose's axes, grown by the most a corner strays from the chord between two
        samples (``rho (1 - cos(dtheta / 2))`` for a turn of dtheta)."""
        key = (float(t0), float(t1))
        if self._last_sweep is not None and self._last_sweep[0] == key:
            return self._last_sweep[1]
        corners = self.corners
        at = self._poses_at_times([0.5 * (t0 + t1), t0] + ([t1] if t1 > t0 else []))
        mid = at[0]
        if self._world_corners is None:
            rot = self.poses[:, :, :3, :3]
            self._world_corners = corners[:, None] @ np.swapaxes(rot, 2, 3) + self.poses[:, :, None, :3, 3]
        inside = np.flatnonzero((self.times > t0) & (self.times < t1))
        ends = at[1:]
        n = len(corners)
        # (batched matmul: numpy's einsum is several times slower on stacks of 3x3s)
        pts = np.concatenate([corners @ np.swapaxes(e[:, :3, :3], 1, 2) + e[:, None, :3, 3] for e in ends]
                             + [self._world_corners[:, inside].reshape(n, -1, 3)], axis=1)
        local = (pts - mid[:, None, :3, 3]) @ mid[:, :3, :3]
        lo, hi = local.min(axis=1), local.max(axis=1)
        half = np.abs(corners).max(axis=1)
        stray = np.zeros(n)
        if t1 > t0:
            touched = (self.times[:-1] < t1) & (self.times[1:] > t0)
            if touched.any():
                self._steps
                turn = self._turns[:, touched].max(axis=1)
                rho = np.linalg.norm(corners, axis=2).max(axis=1)
                stray = rho * (1.0 - np.cos(turn / 2))
        pose = mid
        pose[:, :3, 3] = mid[:, :3, 3] + (mid[:, :3, :3] @ ((lo + hi) / 2)[:, :, None])[:, :, 0]
        grow = np.maximum((hi - lo) / 2 - half, 0.0) + stray[:, None]
        self._last_sweep = (key, (pose, grow))
        return pose, grow


class SampledPoses:
    """One part of a :class:`PartsMotion`: the motion of an
    :class:`~ctroad.scene.obstacle.Obstacle` (the obstacle's own pose is unused: the poses
    are absolute)."""

    kind = "sampled"

    def __init__(self, parts: PartsMotion, index: int):
        self.parts = parts
        self.index = int(index)

    @property
    def times(self) -> np.ndarray:
        return self.parts.times

    def pose_at(self, rest: np.ndarray, t: float) -> np.ndarray:
        return self.parts.poses_at(t)[self.index].copy()

    def sweep(self, rest: np.ndarray, corners_local: np.ndarray, t0: float, t1: float
              ) -> tuple[np.ndarray, np.ndarray]:
        """See :meth:`PartsMotion.sweeps` (`corners_local` are the part's own, which the
        parts were given)."""
        pose, grow = self.parts.sweeps(t0, t1)
        return pose[self.index].copy(), grow[self.index].copy()


def _as_obstacle_shape(shape: Shape, pad: float) -> dict:
    """The obstacle that holds a body shape grown by `pad`, in the shape's own frame."""
    if shape.kind == "box":
        return {"kind": "box", "size": np.asarray(shape.size, float) + 2 * pad}
    if shape.kind == "capsule":
        r = shape.radius + pad
        return {"kind": "cylinder", "radius": r, "height": shape.length + 2 * r}
    r = shape.radius + pad    # a sphere: the cylinder around it
    return {"kind": "cylinder", "radius": r, "height": 2 * r}


class TrackBodies:
    """Turns tracks of avatars with `skeleton` into moving obstacles."""

    def __init__(self, skeleton: Skeleton, *, pad: float = PAD_M, samples: int = SAMPLES_PER_INTERVAL):
        self.skeleton = skeleton
        self.kin = Kinematics(skeleton)
        self.pad = float(pad)
        self.samples = int(samples)
        self.shapes = [s for n, s in skeleton.shapes.items() if n not in NOT_A_BODY_PART] + leg_segments(skeleton)
        self._legs = skeleton.group_slice("legs") if "legs" in skeleton.groups else None

    def _times(self, track: Track) -> np.ndarray:
        t = track.times_s
        if len(t) == 1:
            return t.copy()
        steps = np.linspace(0.0, 1.0, self.samples, endpoint=False)
        inner = (t[:-1, None] + steps[None, :] * np.diff(t)[:, None]).ravel()
        return np.concatenate([inner, t[-1:]])

    def poses(self, track: Track, times_s: np.ndarray) -> dict[str, np.ndarray]:
        """{shape name: (m, 4, 4) world pose of its own frame} at the times, as drawn."""
        q, dist = track.sample(times_s)
        if self._legs is not None:
            q[:, self._legs] = leg_angles(self.skeleton, dist)
        world = self.kin.world(q)
        return {s.name: world[s.joint] @ s.local for s in self.shapes}

    def obstacles(self, track: Track) -> list[Obstacle]:
        """One moving obstacle per body part, named ``<avatar>:<part>``."""
        times = self._times(track)
        poses = self.poses(track, times)
        still = []
        for s in self.shapes:
            geom = _as_obstacle_shape(s, self.pad)
            still.append(Obstacle(f"{track.name}:{s.name}", geom["kind"], poses[s.name][0].copy(),
                                  size=geom.get("size"), radius=geom.get("radius", 0.0),
                                  height=geom.get("height", 0.0)))
        parts = PartsMotion(times, np.stack([poses[s.name] for s in self.shapes]),
                            np.stack([o.corners_local() for o in still]))
        return [replace(o, motion=parts.part(i)) for i, o in enumerate(still)]


class AvatarContacts:
    """Exact distances between avatars as shown (no pad), frame by frame: what a run
    reports as ``avatar_contacts_shown`` (frames where two avatars touch) and
    ``closest_avatars_m``."""

    def __init__(self, skeleton: Skeleton):
        self.bodies = TrackBodies(skeleton, pad=0.0)
        self._geom = {s.name: shape_geometry(s) for s in self.bodies.shapes}
        self._bound = {s.name: s.bound_radius for s in self.bodies.shapes}
        self.frames = 0
        self.closest = math.inf
        self.first: list[str] = []

    def distance(self, qa: np.ndarray, qb: np.ndarray, *, da: float = 0.0, db: float = 0.0) -> tuple[float, str]:
        """The least distance (m) between two avatars' body parts and the pair."""
        pa, pb = self.bodies.poses(Track.still("", 0.0, qa, da), np.zeros(1)), \
            self.bodies.poses(Track.still("", 0.0, qb, db), np.zeros(1))
        best, pair = math.inf, ""
        req, res = coal.DistanceRequest(), coal.DistanceResult()
        names_a, names_b = list(pa), list(pb)
        # Every pair's bounding-sphere gap at once, a lower bound of its distance: coal
        # is asked nearest gap first, until the next gap is no nearer than the best.
        ca = np.array([pa[a][0, :3, 3] for a in names_a])
        cb = np.array([pb[b][0, :3, 3] for b in names_b])
        gap = (np.linalg.norm(ca[:, None, :] - cb[None, :, :], axis=2)
               - np.array([self._bound[a] for a in names_a])[:, None] - np.array([self._bound[b] for b in names_b])[None, :])
        for flat in np.argsort(gap, axis=None, kind="stable").tolist():
            i, j = divmod(flat, len(names_b))
            if gap[i, j] >= best:
                break
            a, b = names_a[i], names_b[j]
            res.clear()
            d = coal.distance(self._geom[a], transform(pa[a][0]), self._geom[b], transform(pb[b][0]), req, res)
            if d < best:
                best, pair = float(d), f"{a}~{b}"
        return best, pair

    def check(self, now_ns: int, shown: dict) -> None:
        """Every pair of avatars at one frame: {name: the frame it showed (q, distance)}."""
        names = list(shown)
        touching = False
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                fa, fb = shown[a], shown[b]
                d, pair = self.distance(fa.q, fb.q, da=fa.distance, db=fb.distance)
                self.closest = min(self.closest, d)
                if d <= 0:
                    touching = True
                    if len(self.first) < 5:
                        self.first.append(f"{a}:{pair.split('~')[0]}~{b}:{pair.split('~')[1]} at {now_ns / 1e9:.3f} s")
        self.frames += touching

    def check_start(self, tracks: dict[str, Track], scene) -> None:
        """Raises DataFileError: two avatars that touch where they start."""
        names = list(tracks)
        for i, a in enumerate(names):
            for b in names[i + 1:]:
                d, pair = self.distance(tracks[a].q[0], tracks[b].q[0], da=tracks[a].distances[0],
                                        db=tracks[b].distances[0])
                if d <= 0:
                    raise DataFileError(scene.source or scene.name, "avatars",
                                        f"expected avatars that stand apart at their starts; {a} and {b} touch "
                                        f"({pair})")
