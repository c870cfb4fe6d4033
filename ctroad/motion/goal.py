"""Goal functions GF_x: the configuration a group would rather be in.

The paper has two kinds: *fixed* (the waist upright, (0, 0)) and *periodic* (an
animation plus an interpolator: the arm swing). ctroad phase-locks periodic goals
to the distance walked rather than to time, so the arms swing in step with the
legs whatever the speed, and stand still when the avatar does.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.motion.clips import Clip
from ctroad.motion.library import ClipLibrary


class GoalFunction(Protocol):
    def sample(self, times_s: np.ndarray, distances_m: np.ndarray) -> np.ndarray:
        """(n,) key-frame times and walked distances -> (n, dof) goal configurations."""


class FixedGoal:
    def __init__(self, value):
        self.value = np.asarray(value, dtype=float)

    def sample(self, times_s, distances_m):
        return np.broadcast_to(self.value, (len(np.atleast_1d(times_s)), self.value.size)).copy()


#: A periodic goal's phase is taken on a grid of this many steps a stride (some 20 um
#: of walking for a 1.2 m stride: no arm angle a viewer could tell apart). The phase of
#: a key frame one stride after another is then the same number, not one that differs in
#: its last bits, so the goal's configurations repeat exactly stride after stride and
#: what the planners know about them (an arm against its own body, the motions between
#: them) is found again instead of checked again.
PHASE_STEPS = 1 << 16

#: How many steps' configurations a periodic goal keeps (some 4 strides' key frames).
_STEPS_KEPT = 4096


class PeriodicGoal:
    """clip(distance / stride_length + phase_offset), the phase on a grid of
    :data:`PHASE_STEPS` a stride."""

    def __init__(self, clip: Clip, stride_length: float, phase_offset: float = 0.0):
        if not clip.periodic:
            raise ValueError(f"clip {clip.name!r} is not periodic")
        self.clip = clip
        self.stride_length = float(stride_length)
        self.phase_offset = float(phase_offset)
        # The configuration at each step of the grid, once sampled: a call samples the
        # key frames the last one did again, and the clip's interpolation is a good part
        # of an arm call's set-up. A step k's phase k / PHASE_STEPS is exact, and so is the
        # clip's wrap of it, so step k and k + PHASE_STEPS sample the same: one entry a step.
        self._at_step: dict[int, np.ndarray] = {}

    def sample(self, times_s, distances_m):
        phase = np.atleast_1d(np.asarray(distances_m, dtype=float)) / self.stride_length + self.phase_offset
        steps = np.round(phase * PHASE_STEPS)
        if not len(steps):
            return self.clip.sample(steps)
        at = self._at_step
        if len(at) > _STEPS_KEPT:   # bounded over a long walk
            at.clear()
        keys = [int(k) % PHASE_STEPS for k in steps.tolist()]
        todo = [i for i, k in enumerate(keys) if k not in at]
        if todo:
            for i, row in zip(todo, self.clip.sample(steps[todo] / PHASE_STEPS)):
                at[keys[i]] = row
        return np.array([at[k] for k in keys])


def goal_functions(skeleton: Skeleton, library: ClipLibrary) -> dict[str, GoalFunction]:
    """The paper's goals: the waist upright and untwisted; each arm its natural swing
    (the library's: the hand-written one with the right arm half a stride behind the
    left, or a captured walk's), phase-locked to the distance walked."""
    stride = skeleton.walk_cycle["stride_length"]
    return {
        "waist": FixedGoal(np.zeros(len(skeleton.groups["waist"]))),
        **{arm: PeriodicGoal(clip, stride, phase) for arm, (clip, phase) in library.swing.items()},
    }
