"""Naturalness as character animation measures it, frame by frame as a run is shown.

Beside ctroad's departure from the goal (rad), three figures of the field:

* **Upper-body jerk** (rad/s^3): the third time derivative of the waist's and both
  arms' DOF values, by finite differences over consecutive shown frames (their
  times as shown, so uneven wall-clock frames are differentiated correctly), its
  norm over the DOFs per frame; reported as mean, median and p98.
* **RMS deviation from the reference**, per group (rad): how far each group is from
  its goal function — the natural swing of the library in use (the captured walk's,
  with a captured library) and the upright waist.
* **Foot-skating ratio**: the share of consecutive frame pairs in which a foot is
  within :data:`CONTACT_M` of the height it has standing, in both frames, and moves
  faster than :data:`SKATE_SPEED` horizontally (the definition of Guided Motion
  Diffusion's metrics). A foot is the end joint of a leg (the ankle).
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import LOCAL_GROUPS, Skeleton
from ctroad.motion.goal import GoalFunction

CONTACT_M = 0.05
SKATE_SPEED = 0.5    # m/s


def foot_joints(skeleton: Skeleton) -> tuple[str, ...]:
    """The joints that end the legs: those without children below a legs DOF."""
    legs = set(skeleton.groups.get("legs", ()))
    moved = {n for n, j in skeleton.joints.items() if legs & set(j.dofs)}
    below: set[str] = set()
    for name, joint in skeleton.joints.items():
        if joint.parent in moved or joint.parent in below:
            below.add(name)
    parents = {j.parent for j in skeleton.joints.values()}
    return tuple(n for n in skeleton.joints if n in below and n not in parents)


class NaturalnessTally:
    def __init__(self, skeleton: Skeleton, goals: dict[str, GoalFunction]):
        self.skeleton = skeleton
        self.goals = goals
        self._groups = [g for g in LOCAL_GROUPS if g in goals]
        self._slices = {g: skeleton.group_slice(g) for g in self._groups}
        self._upper = np.concatenate([np.arange(skeleton.group_slice(g).start, skeleton.group_slice(g).stop)
                                      for g in self._groups])
        self._kin = Kinematics(skeleton)
        self._feet = foot_joints(skeleton)
        standing = self._kin.world(np.zeros((1, len(skeleton.dof_index))), frozenset(self._feet))
        self._ground = np.array([standing[f][0, 1, 3] for f in self._feet])
        self._recent: deque = deque(maxlen=4)      # (t, upper-body values)
        self._last_feet: tuple[float, np.ndarray] | None = None
        self.jerk: list[float] = []
        self._sq = {g: 0.0 for g in self._groups}
        self._count = 0
        self.skating = 0
        self.pairs = 0

    def add(self, t_s: float, q: np.ndarray, distance: float) -> None:
        t = np.array([t_s])
        d = np.array([distance])
        for g in self._groups:
            err = q[self._slices[g]] - self.goals[g].sample(t, d)[0]
            self._sq[g] += float(err @ err) / len(err)
        self._count += 1
        if self._recent and t_s <= self._recent[-1][0]:
            self._recent.clear()       # a repeated or earlier time: differences start again
        self._recent.append((t_s, q[self._upper].copy()))
        if len(self._recent) == 4:
            self.jerk.append(_jerk(self._recent))
        if self._feet:
            world = self._kin.world(q[None], frozenset(self._feet))
            feet = np.array([world[f][0, :3, 3] for f in self._feet])
            if self._last_feet is not None and t_s > self._last_feet[0]:
                t0, before = self._last_feet
                low = (before[:, 1] - self._ground < CONTACT_M) & (feet[:, 1] - self._ground < CONTACT_M)
                speed = np.linalg.norm((feet - before)[:, [0, 2]], axis=1) / (t_s - t0)
                self.pairs += 1
                self.skating += int(np.any(low & (speed > SKATE_SPEED)))
            self._last_feet = (t_s, feet)

    def summary(self) -> dict:
        jerk = np.array(self.jerk) if self.jerk else None
        out = {
            "upper_jerk_mean_rad_s3": round(float(jerk.mean()), 3) if jerk is not None else None,
            "upper_jerk_median_rad_s3": round(float(np.median(jerk)), 3) if jerk is not None else None,
            "upper_jerk_p98_rad_s3": round(float(np.percentile(jerk, 98)), 3) if jerk is not None else None,
            "foot_skating_ratio": round(self.skating / self.pairs, 4) if self.pairs else None,
        }
        for g in self._groups:
            out[f"rms_from_reference_{g}_rad"] = round(float(np.sqrt(self._sq[g] / self._count)), 5) if self._count else None
        return out


def _jerk(recent) -> float:
    (t0, q0), (t1, q1), (t2, q2), (t3, q3) = recent
    # Six times the third divided difference: exact for a cubic at any frame times.
    d1 = [(q1 - q0) / (t1 - t0), (q2 - q1) / (t2 - t1), (q3 - q2) / (t3 - t2)]
    d2 = [(d1[1] - d1[0]) / (t2 - t0), (d1[2] - d1[1]) / (t3 - t1)]
    return float(np.linalg.norm(6.0 * (d2[1] - d2[0]) / (t3 - t0)))
