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


#: Frames a tally holds before working them out together (one batch of numpy calls
#: instead of a dozen calls a frame; a crowd shows thousands of frames a second).
BATCH = 256


class NaturalnessTally:
    """The figures of a run's shown frames (:meth:`add` each; :meth:`summary`), and each
    frame's departure from the goal functions (rad, summed over the groups: what the
    summary's ``naturalness_rad`` averages). Frames are held and worked out a batch at a
    time."""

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
        self._held: list[tuple[float, np.ndarray, float]] = []   # frames not worked out yet
        self._recent: list[tuple[float, np.ndarray]] = []      # the last three: (t, upper-body values)
        self._last_feet: tuple[float, np.ndarray] | None = None
        self.jerk: list[float] = []
        self.departure: list[float] = []
        self._sq = {g: 0.0 for g in self._groups}
        self._count = 0
        self.skating = 0
        self.pairs = 0

    def add(self, t_s: float, q: np.ndarray, distance: float) -> None:
        """One shown frame: its time (s), configuration (D,) and distance walked (m)."""
        self._held.append((float(t_s), q, float(distance)))
        if len(self._held) >= BATCH:
            self._work_out()

    def _work_out(self) -> None:
        """The held frames' departures, errors, jerk and feet, in one batch."""
        if not self._held:
            return
        t = np.array([f[0] for f in self._held])
        q = np.stack([f[1] for f in self._held])
        d = np.array([f[2] for f in self._held])
        self._held = []
        away = np.zeros(len(t))
        for g in self._groups:
            err = q[:, self._slices[g]] - self.goals[g].sample(t, d)
            away += np.sqrt(np.einsum("ij,ij->i", err, err))
            self._sq[g] += float(np.einsum("ij,ij->", err, err)) / err.shape[1]
        self.departure.extend(away.tolist())
        self._count += len(t)
        upper = q[:, self._upper]
        for i, ti in enumerate(t.tolist()):
            recent = self._recent
            if recent and ti <= recent[-1][0]:
                recent.clear()       # a repeated or earlier time: differences start again
            recent.append((ti, upper[i]))
            if len(recent) == 4:
                self.jerk.append(_jerk(recent))
                recent.pop(0)
        if self._feet:
            world = self._kin.world(q, frozenset(self._feet))
            feet = np.stack([world[f][:, :3, 3] for f in self._feet], axis=1)   # (n, feet, 3)
            if self._last_feet is not None:
                t = np.concatenate([[self._last_feet[0]], t])
                feet = np.concatenate([self._last_feet[1][None], feet])
            step = np.diff(t)
            ok = step > 0
            low = (feet[:-1, :, 1] - self._ground < CONTACT_M) & (feet[1:, :, 1] - self._ground < CONTACT_M)
            speed = np.linalg.norm((feet[1:] - feet[:-1])[:, :, [0, 2]], axis=2) / np.where(ok, step, 1.0)[:, None]
            self.pairs += int(ok.sum())
            self.skating += int(np.sum(ok & np.any(low & (speed > SKATE_SPEED), axis=1)))
            self._last_feet = (float(t[-1]), feet[-1])

    def summary(self) -> dict:
        self._work_out()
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

    def mean_departure(self) -> float | None:
        """The mean departure over the frames shown so far (rad; None before any)."""
        self._work_out()
        return float(np.mean(self.departure)) if self.departure else None


def _jerk(recent) -> float:
    (t0, q0), (t1, q1), (t2, q2), (t3, q3) = recent
    # Six times the third divided difference: exact for a cubic at any frame times.
    d1 = [(q1 - q0) / (t1 - t0), (q2 - q1) / (t2 - t1), (q3 - q2) / (t3 - t2)]
    d2 = [(d1[1] - d1[0]) / (t2 - t0), (d1[2] - d1[1]) / (t3 - t1)]
    return float(np.linalg.norm(6.0 * (d2[1] - d2[0]) / (t3 - t0)))
