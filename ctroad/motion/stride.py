"""A looping stride cut from a captured walk that does not loop.

A capture of a person walking starts and stops; what the avatar plays is one cycle of
it (a stride: two steps), played over and over. As motion-matching tools pick a loop,
the stride is the pair of frames a cycle apart whose poses and velocities match best:
for frames i < j, the seam's cost is, summed over the source's joints (each joint's
rotation relative to its parent; the root's tilt, not its heading),

    angle(R_i, R_j)^2 + (tau * |w_i - w_j|)^2

with w a joint's angular velocity (rad/s, from the frame to the next) and tau
(:data:`VELOCITY_S`) weighing a velocity mismatch as the angle it makes over that
long. Standing still matches itself perfectly, so only spans that move are cycles: a
span whose joints turn, on the mean, at least :data:`LIVELY` of as fast as in the
liveliest span of its length (the sum of their squared angular speeds), which leaves out
standing and the steps that start and end a walk. A cycle's multiples match too (two strides are a loop as well): of the lags
whose best seam is a local minimum, the shortest whose cost is within
:data:`MULTIPLE_SLACK` of the best is the stride. The seam's residual, the RMS over
the joints of the angle left between frame i and frame j, is what the loop's closing
costs (``ctroad clips`` reports it).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctroad.motion.capture import CapturedMotion
from ctroad.rotations import axis_rotations, heading_yaw, rotation_vectors

#: A human walk's stride lasts 0.8-1.6 s; the search looks a little beyond (s).
SHORTEST_S, LONGEST_S = 0.5, 2.5
#: A velocity mismatch counts as the angle it makes over this long (s).
VELOCITY_S = 0.1
#: A span is a cycle candidate when it moves at least this share of the liveliest one.
LIVELY = 0.5
#: A shorter lag is taken over the best one when its seam costs at most this much more
#: (a factor, plus the last term in rad^2 for seams that are all but exact).
MULTIPLE_SLACK = (1.5, 1e-4)


@dataclass(frozen=True)
class Stride:
    """Frames `first`..`last` of the motion are one cycle (frame `last` is frame `first`
    again, to within the seam's residual)."""
    first: int
    last: int
    period_s: float
    residual_rad: float      # RMS over the joints of the angle between frame first and last
    worst_joint: str
    worst_rad: float

    def report(self, motion: CapturedMotion) -> str:
        t = motion.times_s
        return (f"stride auto: frames {self.first}..{self.last} of {motion.n_frames} ({t[self.first]:.2f}.."
                f"{t[self.last]:.2f} s), a cycle of {self.period_s:.3f} s; the seam's residual "
                f"{self.residual_rad:.4f} rad RMS over {len(motion.rotations)} joints (largest "
                f"{self.worst_rad:.4f}, {self.worst_joint})")


def _poses(motion: CapturedMotion) -> tuple[list[str], np.ndarray]:
    """Joint names and their rotations (n, J, 3, 3); the root's without its heading."""
    names = list(motion.rotations)
    rs = []
    for name in names:
        r = motion.rotations[name]
        if name == "root":
            r = np.swapaxes(axis_rotations(np.array([0.0, 1.0, 0.0]), heading_yaw(r)), 1, 2) @ r
        rs.append(r)
    return names, np.stack(rs, axis=1)


def find_stride(motion: CapturedMotion, shortest_s: float = SHORTEST_S, longest_s: float = LONGEST_S) -> Stride:
    """The stride of a walk (module notes).

    Raises:
        ValueError: the motion holds no pair of frames `shortest_s`..`longest_s` apart."""
    t = motion.times_s
    dt = np.diff(t)
    names, r = _poses(motion)
    n = len(t)
    # angular velocity of each joint from frame k to k + 1 (the last frame repeats the one before)
    rel = np.swapaxes(r[:-1], 2, 3) @ r[1:]
    w = rotation_vectors(rel.reshape(-1, 3, 3)).reshape(n - 1, len(names), 3) / dt[:, None, None]
    w = np.concatenate([w, w[-1:]], axis=0)
    step = float(np.median(dt))
    lags = list(range(max(1, int(np.ceil(shortest_s / step - 1e-9))), min(n - 1, int(longest_s / step + 1e-9)) + 1))
    if not lags:
        raise ValueError(f"{motion.source}: a motion of {t[-1]:.2f} s holds no stride of {shortest_s:g}-"
                         f"{longest_s:g} s (it needs frames that far apart)")
    best_cost = np.empty(len(lags))
    best_first = np.empty(len(lags), int)
    moving = np.concatenate([[0.0], np.cumsum((w[:-1] ** 2).sum(axis=(1, 2)))])   # up to each frame
    for k, lag in enumerate(lags):
        cos = (np.einsum("njab,njab->nj", r[:-lag], r[lag:]) - 1.0) / 2.0
        angle = np.arccos(np.clip(cos, -1.0, 1.0))
        cost = (angle ** 2).sum(axis=1) + (VELOCITY_S ** 2) * ((w[:-lag] - w[lag:]) ** 2).sum(axis=(1, 2))
        liveliness = moving[lag:] - moving[:-lag]
        cost[liveliness < LIVELY * liveliness.max()] = np.inf
        i = int(np.argmin(cost))
        best_cost[k], best_first[k] = cost[i], i
    factor, extra = MULTIPLE_SLACK
    lowest = float(best_cost.min())
    minima = [k for k in range(len(lags))
              if (k == 0 or best_cost[k] <= best_cost[k - 1]) and (k == len(lags) - 1 or best_cost[k] <= best_cost[k + 1])]
    k = next(k for k in minima if best_cost[k] <= lowest * factor + extra)
    first, last = int(best_first[k]), int(best_first[k] + lags[k])
    cos = (np.einsum("jab,jab->j", r[first], r[last]) - 1.0) / 2.0
    seam = np.arccos(np.clip(cos, -1.0, 1.0))
    worst = int(np.argmax(seam))
    return Stride(first, last, float(t[last] - t[first]), float(np.sqrt((seam ** 2).mean())), names[worst],
                  float(seam[worst]))
