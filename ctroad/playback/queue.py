"""The key-frame queue Q = {Q_root, Q_waist, Q_hl, Q_hr}, |Q| = n.

Key frames are ``T_interval`` apart; every committed key frame holds all four
groups (a segment is committed only when all four succeeded), so the sub-queues
always have the same times. The first frame in the queue is the one playback is
interpolating *from*; :meth:`sample` interpolates linearly between the two frames
around a time, exactly as the planner's motion check assumes.
"""
from __future__ import annotations

import hashlib
import struct
from dataclasses import dataclass

import numpy as np

from ctroad import CtroadError
from ctroad.avatar.skeleton import PLANNED_GROUPS, Skeleton


@dataclass(frozen=True)
class KeyFrame:
    time_ns: int
    q: np.ndarray  # (D,) full configuration (legs follow `distance`)
    distance: float  # signed distance walked (m)


class QueueError(CtroadError):
    pass


class KeyFrameQueue:
    def __init__(self, skeleton: Skeleton, size: int, interval_ns: int, *, keep_history: bool = False):
        if size < 1:
            raise QueueError(f"queue size must be >= 1, got {size}")
        self.skeleton = skeleton
        self.size = int(size)
        self.interval_ns = int(interval_ns)
        self._frames: list[KeyFrame] = []
        self._upper = np.concatenate([np.arange(len(skeleton.groups[g]))
                                      + skeleton.group_slice(g).start for g in PLANNED_GROUPS])
        self._hash = hashlib.sha256()
        self.committed = 0
        # (frame, "reset" | "commit") in order, when asked for (tests, analysis)
        self.history: list[tuple[KeyFrame, str]] | None = [] if keep_history else None

    # -- state ---------------------------------------------------------------------------
    @property
    def frames(self) -> tuple[KeyFrame, ...]:
        return tuple(self._frames)

    @property
    def tail(self) -> KeyFrame:
        if not self._frames:
            raise QueueError("the queue was never reset")
        return self._frames[-1]

    def pending(self, now_ns: int) -> int:
        """Key frames still ahead of `now_ns` (the queue's length as the paper counts it)."""
        return sum(1 for f in self._frames if f.time_ns > now_ns)

    def free_slots(self, now_ns: int) -> int:
        return max(0, self.size - self.pending(now_ns))

    def fingerprint(self) -> str:
        """sha256 over every committed key frame, in order (time and the 13 upper-body DOFs)."""
        return self._hash.hexdigest()

    # -- changes -------------------------------------------------------------------------
    def reset(self, now_ns: int, q: np.ndarray, distance: float) -> None:
        """Flow C: drop everything; the shown configuration becomes the only frame."""
        self._frames = [KeyFrame(int(now_ns), np.array(q, dtype=float), float(distance))]
        if self.history is not None:
            self.history.append((self._frames[0], "reset"))

    def commit(self, times_ns: list[int], qs: np.ndarray, distances: np.ndarray) -> None:
        """Append key frames (all four groups already filled in `qs`: (m, D)).
        Raises QueueError if they do not continue the tail T_interval apart."""
        expected = self.tail.time_ns
        for t, q, d in zip(times_ns, qs, distances):
            expected += self.interval_ns
            if int(t) != expected:
                raise QueueError(f"key frame at {t} ns does not follow the tail (expected {expected} ns)")
            frame = KeyFrame(int(t), np.array(q, dtype=float), float(d))
            self._frames.append(frame)
            if self.history is not None:
                self.history.append((frame, "commit"))
            self._hash.update(struct.pack("<q", frame.time_ns))
            self._hash.update(np.ascontiguousarray(frame.q[self._upper], dtype="<f8").tobytes())
            self.committed += 1

    def consume(self, now_ns: int) -> int:
        """Drop frames playback has passed (keeping the one it interpolates from).
        Returns how many were consumed."""
        dropped = 0
        while len(self._frames) >= 2 and self._frames[1].time_ns <= now_ns:
            self._frames.pop(0)
            dropped += 1
        return dropped

    def sample(self, now_ns: int) -> tuple[np.ndarray, float]:
        """(configuration (D,), distance) to show at `now_ns`; holds the tail past its end."""
        frames = self._frames
        if not frames:
            raise QueueError("the queue was never reset")
        if now_ns <= frames[0].time_ns:
            return frames[0].q.copy(), frames[0].distance
        for a, b in zip(frames, frames[1:]):
            if a.time_ns <= now_ns <= b.time_ns:
                s = (now_ns - a.time_ns) / (b.time_ns - a.time_ns)
                return (1 - s) * a.q + s * b.q, (1 - s) * a.distance + s * b.distance
        return frames[-1].q.copy(), frames[-1].distance
