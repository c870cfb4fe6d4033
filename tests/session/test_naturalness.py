"""The naturalness figures on motions whose answers are known."""
from __future__ import annotations

import numpy as np

from ctroad.avatar import load_skeleton
from ctroad.motion.goal import FixedGoal
from ctroad.session.naturalness import NaturalnessTally, foot_joints

SKELETON = load_skeleton()
GOALS = {g: FixedGoal(np.zeros(len(SKELETON.groups[g]))) for g in ("waist", "hl", "hr")}


def _tally(times, q_of):
    tally = NaturalnessTally(SKELETON, GOALS)
    for t in times:
        tally.add(float(t), q_of(t), 0.0)
    return tally.summary()


def test_the_feet_are_the_ankles():
    assert set(foot_joints(SKELETON)) == {"l_ankle", "r_ankle"}


def test_jerk_of_a_cubic_is_six_times_its_coefficient_even_at_uneven_frame_times():
    col = SKELETON.dof_index["l_shoulder_flex"]
    rng = np.random.default_rng(0)
    times = np.cumsum(rng.uniform(0.02, 0.05, 40))

    def q_of(t):
        q = np.zeros(len(SKELETON.dof_index))
        q[col] = 0.5 * t ** 3 - t
        return q

    s = _tally(times, q_of)
    assert abs(s["upper_jerk_median_rad_s3"] - 3.0) < 1e-6 and abs(s["upper_jerk_p98_rad_s3"] - 3.0) < 1e-6


def test_rms_from_the_reference_is_the_offset_held():
    def q_of(t):
        q = np.zeros(len(SKELETON.dof_index))
        q[SKELETON.group_slice("waist")] = [0.3, 0.0]      # one of two DOFs 0.3 off
        return q

    s = _tally(np.arange(10) / 30, q_of)
    assert abs(s["rms_from_reference_waist_rad"] - 0.3 / np.sqrt(2)) < 1e-5   # rounded to 5 places
    assert s["rms_from_reference_hl_rad"] == 0.0 and s["upper_jerk_p98_rad_s3"] == 0.0


def test_feet_that_slide_on_the_ground_skate_and_feet_that_stand_do_not():
    z = SKELETON.dof_index["z"]

    def sliding(t):
        q = np.zeros(len(SKELETON.dof_index))
        q[z] = 1.0 * t          # legs straight, the root slides at 1 m/s
        return q

    assert _tally(np.arange(30) / 30, sliding)["foot_skating_ratio"] == 1.0
    assert _tally(np.arange(30) / 30, lambda t: np.zeros(len(SKELETON.dof_index)))["foot_skating_ratio"] == 0.0
    lifted = SKELETON.dof_index["l_hip_flex"], SKELETON.dof_index["r_hip_flex"]

    def sliding_with_feet_up(t):
        q = sliding(t)
        q[list(lifted)] = 0.6   # both feet well off the ground
        return q

    assert _tally(np.arange(30) / 30, sliding_with_feet_up)["foot_skating_ratio"] == 0.0
