"""Other avatars as moving bodies, swept once into the arrays the bounds kernels read.

Each avatar publishes its committed near future (:class:`~ctroad.collision.others.Track`:
its shown configuration now, then its queue's key frames). Another avatar's planners and
playback guard check against that future. A track's body parts (the skeleton's shapes and
its legs as drawn, each grown by ``pad``) are swept over every half key-frame interval
into one box a part (:func:`~ctroad.collision.sweep_kernels.sweep_intervals`: the box
around the part's corners at eight instants an interval, in the axes of its middle
pose, grown by how far a corner strays from the chord between two instants), tagged by
the interval's times; before its first time a track holds its first pose, after its
last its last. A query over a window of time takes, per part, the box around the boxes
of the sub-intervals the window meets (:func:`~ctroad.collision.sweep_kernels.merge_windows`):
the part is inside it at every instant of the window.

Playback moves the joints linearly between key frames, so a body part's pose is not
linear in time: between two instants the part is taken to move rigidly, and ``pad``
holds the difference (well under a millimetre at the arms' fastest; tested).

What is swept is kept by the interval it was swept over (:class:`TrackSweeper`): an
avatar's track changes every frame in its first interval only (it starts where the
avatar stands now), so a frame sweeps one or two intervals of each track, not all.
A query's others (:class:`MovingBodies`) are culled by space and time: a track whose
window boxes stay farther than a distance from a region is left out.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ctroad.avatar.chain import FkArrays, fk_frames, joint_arrays
from ctroad.avatar.skeleton import Shape, Skeleton
from ctroad.avatar.walk_cycle import leg_angles, leg_segments
from ctroad.collision.batched import Obstacles
from ctroad.collision.others import NOT_A_BODY_PART, PAD_M, Track
from ctroad.collision.sweep_kernels import merge_windows, sweep_intervals
from ctroad.collision import kernels

#: Instants a key-frame interval is swept at (its ends included: one more).
SAMPLES_PER_INTERVAL = 8
#: Sub-intervals a key-frame interval is swept into: a window meets boxes of half an
#: interval, not of a whole one, so what it takes is at most a quarter interval longer
#: than the window at either end.
SUBINTERVALS = 8
#: Swept intervals kept per sweeper (a crowd's tracks of the last frames, a few
#: hundred intervals; past this the older half is forgotten).
KEEP_INTERVALS = 4096


def part_half(shape: Shape, pad: float) -> np.ndarray:
    """The half extents (3,) of the box that holds a body shape grown by `pad`, in the
    shape's own frame (a capsule's axis is its z)."""
    if shape.kind == "box":
        return np.asarray(shape.size, float) / 2 + pad
    r = shape.radius + pad
    return np.array([r, r, (shape.length if shape.kind == "capsule" else 0.0) / 2 + r])


@dataclass(frozen=True)
class SweptTrack:
    """A track's body parts swept: R sub-intervals [t0, t1] (the first from -inf, the
    last to inf: the holds), increasing, and each part's box over each (centre (R, P, 3),
    axes (R, P, 3, 3), half (R, P, 3))."""

    name: str
    t0: np.ndarray
    t1: np.ndarray
    centre: np.ndarray
    axes: np.ndarray
    half: np.ndarray

    def windows(self, spans: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Each part's box over each window [a, b] of spans (W, 2): (centre (W, P, 3),
        axes (W, P, 3, 3), half (W, P, 3), the axis-aligned box around all the parts
        (W, 2, 3))."""
        w, p = len(spans), self.centre.shape[1]
        centre, axes, half, lohi = np.empty((w, p, 3)), np.empty((w, p, 3, 3)), np.empty((w, p, 3)), np.empty((w, 2, 3))
        merge_windows(self.t0, self.t1, self.centre, self.axes, self.half, np.ascontiguousarray(spans, float), centre,
                      axes, half, lohi)
        return centre, axes, half, lohi


class TrackSweeper:
    """Sweeps the tracks of avatars with one skeleton, each part grown by `pad`, and keeps
    what it swept by interval (see the module notes)."""

    def __init__(self, skeleton: Skeleton, pad: float = PAD_M, *, samples: int = SAMPLES_PER_INTERVAL,
                 subs: int = SUBINTERVALS):
        if samples % subs:
            raise ValueError(f"samples ({samples}) must be a multiple of subs ({subs})")
        self.skeleton = skeleton
        self.pad = float(pad)
        self.samples, self.subs = int(samples), int(subs)
        #: the body parts: the skeleton's shapes and the legs as drawn, in the order of the boxes
        self.shapes = [s for n, s in skeleton.shapes.items() if n not in NOT_A_BODY_PART] + leg_segments(skeleton)
        shapes = self.shapes
        self.parts = tuple(s.name for s in shapes)
        self.half = np.ascontiguousarray([part_half(s, self.pad) for s in shapes], float).reshape(-1, 3)
        joints = list(skeleton.joints)
        index = {j: i for i, j in enumerate(joints)}
        self._fk = FkArrays(*joint_arrays(skeleton, joints, skeleton.dof_index),
                            np.array([index[s.joint] for s in shapes], np.int64),
                            np.ascontiguousarray([s.local for s in shapes], float).reshape(-1, 4, 4))
        self._legs = skeleton.group_slice("legs") if "legs" in skeleton.groups else None
        # the boxes swept over an interval, and the poses of a row held, by what decides them
        self._kept: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._holds: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._swept: dict[bytes, SweptTrack] = {}
        self._names: dict[str, tuple[str, ...]] = {}
        self.intervals_swept = 0

    @cached_property
    def reach(self) -> float:
        """How far (m) any point of the parts can be from the root joint's origin, whatever
        the configuration: along the chain of joints to the part, then to its farthest point."""
        joints = self.skeleton.joints
        best = 0.0
        for s, h in zip(self.shapes, self.half):
            r = float(np.linalg.norm(s.local[:3, 3]) + np.linalg.norm(h))
            j = s.joint
            while joints[j].parent is not None:
                r += float(np.linalg.norm(joints[j].offset))
                j = joints[j].parent
            best = max(best, r)
        return best

    def part_names(self, avatar: str) -> tuple[str, ...]:
        """The parts of `avatar` as obstacles are named: ``<avatar>:<part>``."""
        got = self._names.get(avatar)
        if got is None:
            got = self._names[avatar] = tuple(f"{avatar}:{part}" for part in self.parts)
        return got

    def poses(self, q: np.ndarray, distance: np.ndarray) -> np.ndarray:
        """The parts' world poses (m, P, 4, 4) of configurations (m, D), the legs as drawn
        for the distances walked (m,)."""
        q = np.array(q, float)
        if self._legs is not None:
            q[:, self._legs] = leg_angles(self.skeleton, distance)
        base = np.empty((len(q), 4, 4))
        base[:] = np.eye(4)
        out = np.empty((len(q), len(self.parts), 4, 4))
        fk_frames(q, base, self._fk, out)
        return out

    def sweep(self, track: Track) -> SweptTrack:
        """The track's parts swept (kept for the last few tracks asked)."""
        got = self._swept.get(track.key)
        if got is not None:
            return got
        for table in (self._kept, self._holds):   # bounded: the older half forgotten
            if len(table) > KEEP_INTERVALS:
                for key in list(table)[: len(table) // 2]:
                    del table[key]
        t, q, d = track.times_s, track.q, track.distances
        k, subs = len(t), self.subs
        blob = np.ascontiguousarray(np.column_stack([t, q, d])).tobytes()
        width = len(blob) // k
        rows = [blob[i:i + width] for i in range(0, len(blob), width)]
        keys = [rows[i] + rows[i + 1] for i in range(k - 1)]
        todo = [i for i, key in enumerate(keys) if key not in self._kept]
        holds = [i for i in {0, k - 1} if rows[i] not in self._holds]
        if todo or holds:
            self._sweep_intervals(track, todo, [keys[i] for i in todo], holds, [rows[i] for i in holds])
        first, last = self._holds[rows[0]], self._holds[rows[-1]]
        blocks = [first] + [self._kept[key] for key in keys] + [last]
        centre = np.concatenate([b[0] for b in blocks])
        axes = np.concatenate([b[1] for b in blocks])
        half = np.concatenate([b[2] for b in blocks])
        edges = (t[:-1, None] + (np.arange(subs + 1) / subs)[None, :] * np.diff(t)[:, None])
        t0 = np.concatenate([[-np.inf], edges[:, :-1].ravel(), t[-1:]])
        t1 = np.concatenate([t[:1], edges[:, 1:].ravel(), [np.inf]])
        out = SweptTrack(track.name, t0, t1, centre, axes, half)
        if len(self._swept) > 256:
            self._swept.clear()
        self._swept[track.key] = out
        return out

    def _sweep_intervals(self, track: Track, todo: list[int], keys: list[bytes], holds: list[int],
                         hold_keys: list[bytes]) -> None:
        """Sweep the track's intervals `todo` and pose the rows `holds` (all in one batch),
        and keep them."""
        s, subs, p = self.samples, self.subs, len(self.parts)
        u = np.arange(s + 1) / s
        i = np.array(todo, np.int64)
        q0, q1 = track.q[i], track.q[i + 1]
        d0, d1 = track.distances[i], track.distances[i + 1]
        q = (q0[:, None, :] * (1 - u)[None, :, None] + q1[:, None, :] * u[None, :, None]).reshape(-1, q0.shape[1])
        d = (d0[:, None] * (1 - u)[None, :] + d1[:, None] * u[None, :]).ravel()
        poses = self.poses(np.concatenate([track.q[holds], q]), np.concatenate([track.distances[holds], d]))
        for j, key in enumerate(hold_keys):   # a track stands still before and after it
            self._holds[key] = (poses[j, None, :, :3, 3].copy(), poses[j, None, :, :3, :3].copy(), self.half[None])
        if not todo:
            return
        poses = np.ascontiguousarray(poses[len(holds):].reshape(len(i), s + 1, p, 4, 4))
        n = len(i) * subs
        centre, axes, half = np.empty((n, p, 3)), np.empty((n, p, 3, 3)), np.empty((n, p, 3))
        sweep_intervals(poses, self.half, subs, centre, axes, half)
        for j, key in enumerate(keys):
            rows = slice(j * subs, (j + 1) * subs)
            self._kept[key] = (centre[rows], axes[rows], half[rows])
        self.intervals_swept += len(todo)


#: One sweeper per skeleton and pad, shared by every world of a process (the avatars of
#: one run have one skeleton: a track is swept once for all of them).
_SWEEPERS: dict[tuple[int, float], TrackSweeper] = {}


def sweeper(skeleton: Skeleton, pad: float = PAD_M) -> TrackSweeper:
    """The process's :class:`TrackSweeper` for `skeleton` and `pad`."""
    key = (id(skeleton), float(pad))
    got = _SWEEPERS.get(key)
    if got is None or got.skeleton is not skeleton:
        if len(_SWEEPERS) > 16:
            _SWEEPERS.clear()
        got = _SWEEPERS[key] = TrackSweeper(skeleton, pad)
    return got


@dataclass(frozen=True)
class MoverRows:
    """Other avatars' parts over W windows, as obstacles: `obstacles` (W windows of the
    kept tracks' parts, boxes, named ``<avatar>:<part>``), which tracks were kept, and
    per window a digest of the tracks that come within reach of the region then (b""
    for none): what a clearance there depends on."""

    obstacles: Obstacles
    kept: tuple[str, ...]
    keys: tuple[bytes, ...]


class MovingBodies:
    """Other avatars' tracks as a query takes them: swept (by the process's sweeper for
    their skeleton and `pad`), culled by space and time, as obstacle rows.

    Args:
        cull: leave out the tracks that come nowhere near a query's region (False: keep
            them all; the verdicts are the same, which the tests hold it to).
    """

    def __init__(self, skeleton: Skeleton, tracks, pad: float = PAD_M, *, cull: bool = True):
        self.tracks = tuple(tracks)
        self.sweeper = sweeper(skeleton, pad)
        self.cull = cull

    def __bool__(self) -> bool:
        return bool(self.tracks)

    @cached_property
    def key(self) -> bytes:
        """A digest of the tracks and the pad (b"" for none)."""
        if not self.tracks:
            return b""
        return hashlib.blake2b(b"".join(t.key for t in self.tracks) + np.float64(self.sweeper.pad).tobytes(),
                               digest_size=16).digest()

    def rows(self, spans: np.ndarray, lo, hi, reach: float, *, with_keys: bool = True) -> MoverRows:
        """The parts over each window [a, b] of spans (W, 2) of the tracks that come within
        `reach` of the box lo..hi (3 floats each) in some window (all tracks without
        culling); `with_keys`: each window's key too (else none)."""
        spans = np.asarray(spans, float).reshape(-1, 2)
        lo, hi = np.asarray(lo, float) - reach, np.asarray(hi, float) + reach
        w = len(spans)
        body = self.sweeper.reach
        kept, boxes, near_by_window = [], [], [[] for _ in range(w)]
        first, last = float(spans[:, 0].min()), float(spans[:, 1].max())
        for track in self.tracks:
            # first by where its root goes (x, z) during the windows: a track far from the
            # region all along is not swept at all
            x0, z0, x1, z1 = track.extent(first, last)
            if self.cull and (x0 - body > hi[0] or x1 + body < lo[0] or z0 - body > hi[2] or z1 + body < lo[2]):
                continue
            centre, axes, half, lohi = self.sweeper.sweep(track).windows(spans)
            near = np.all((lohi[:, 0] <= hi) & (lohi[:, 1] >= lo), axis=1)
            if not near.any() and self.cull:
                continue
            kept.append(track.name)
            boxes.append((centre, axes, half))
            for j in np.nonzero(near)[0]:
                near_by_window[j].append(len(boxes) - 1)
        names = tuple(n for name in kept for n in self.sweeper.part_names(name))
        o = len(names)
        if o:
            centre = np.concatenate([b[0] for b in boxes], axis=1).reshape(w * o, 3)
            axes = np.concatenate([b[1] for b in boxes], axis=1).reshape(w * o, 3, 3)
            half = np.concatenate([b[2] for b in boxes], axis=1).reshape(w * o, 3)
        else:
            centre, axes, half = np.zeros((0, 3)), np.zeros((0, 3, 3)), np.zeros((0, 3))
        zeros = np.zeros(w * o)
        obstacles = Obstacles(names, np.full(w * o, kernels.BOX, np.int64), centre, axes, half, zeros, zeros.copy(),
                              np.zeros(w * o, np.int64), np.zeros(w * o, np.int64), np.zeros((0, 3)), np.zeros(0),
                              windows=w)
        keys = []
        for j, near in enumerate(near_by_window if with_keys else ()):
            if not near:
                keys.append(b"")
                continue
            h = hashlib.blake2b(digest_size=16)
            for b in near:
                for a in boxes[b]:
                    h.update(np.ascontiguousarray(a[j]).tobytes())
            keys.append(h.digest())
        return MoverRows(obstacles, tuple(kept), tuple(keys))
