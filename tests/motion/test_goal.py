"""The arms' periodic goal, as the planners sample it."""
from __future__ import annotations

import numpy as np

from ctroad.motion.goal import PHASE_STEPS, PeriodicGoal, goal_functions
from ctroad.motion.library import bundled_library
from ctroad.params import Params
from ctroad.session import World


def test_the_swing_repeats_exactly_stride_after_stride():
    """Key frames a stride apart, their distances walked added up as a walk adds them
    (0.2 s at 1.3 m/s, each step's rounding kept), ask for the same configuration bit for
    bit: what the planners keep about an arm's configuration (its clearance from its own
    body, the motions between) is keyed by its bytes, and found again a stride later."""
    world = World.build("C")
    stride = world.skeleton.walk_cycle["stride_length"]
    goals = goal_functions(world.skeleton, bundled_library(Params().arm_clips, Params().waist_clips))
    distance = np.cumsum(np.full(400, 0.26)) + 0.1234567
    for arm in ("hl", "hr"):
        rows = goals[arm].sample(np.zeros(len(distance)), distance)
        by_phase: dict[int, set[bytes]] = {}
        for d, row in zip(distance, rows):
            by_phase.setdefault(round(d / stride * PHASE_STEPS) % PHASE_STEPS, set()).add(row.tobytes())
        assert len(by_phase) < len(distance) // 4          # phases come round again
        assert all(len(seen) == 1 for seen in by_phase.values())


def test_the_swing_is_the_clip_within_a_step_of_its_phase():
    """The phase's grid moves the arm by no more than the clip does over one grid step."""
    world = World.build("C")
    clip, offset = bundled_library(Params().arm_clips, Params().waist_clips).swing["hr"]
    stride = world.skeleton.walk_cycle["stride_length"]
    goal = PeriodicGoal(clip, stride, offset)
    distance = np.random.default_rng(0).uniform(0.0, 50.0, 2000)
    exact = clip.sample(distance / stride + offset)
    grid = clip.sample(np.linspace(0.0, 1.0, PHASE_STEPS + 1))
    step = np.abs(np.diff(grid, axis=0)).max()
    assert np.abs(goal.sample(np.zeros(len(distance)), distance) - exact).max() <= step


def test_the_swing_sampled_again_is_the_clip_sampled_afresh_bit_for_bit():
    """A periodic goal keeps the configuration of each step of its phase grid once it has
    sampled it (a call samples again the key frames the call before it did): whatever it
    kept and in whatever order it is asked, forward, backward, across strides and below
    zero, it answers the clip's own interpolation of that phase, bit for bit, and keeps a
    bounded number of steps."""
    library = bundled_library(Params().arm_clips, Params().waist_clips)
    clip, phase = library.swing["hl"]
    stride = 1.2
    kept, fresh = PeriodicGoal(clip, stride, phase), PeriodicGoal(clip, stride, phase)
    rng = np.random.default_rng(3)
    walk = np.cumsum(np.full(60, 0.26)) - 2.0
    asks = [walk[i:i + 9] for i in range(50)] + [walk[::-1][:9], rng.uniform(-5, 40, 30), walk[:0]]
    for distances in asks:
        got = kept.sample(np.zeros(len(distances)), distances)
        fresh._at_step.clear()                                 # nothing kept: the clip's interpolation
        want = fresh.sample(np.zeros(len(distances)), distances)
        direct = clip.sample(np.round((distances / stride + phase) * PHASE_STEPS) / PHASE_STEPS)
        assert got.shape == want.shape == direct.shape == (len(distances), clip.values.shape[1])
        assert got.tobytes() == want.tobytes() == direct.tobytes()
    for _ in range(3):                                         # a long walk keeps a bounded table
        kept.sample(None, rng.uniform(0, 1e4, 3000))
    assert len(kept._at_step) <= 4096 + 3000
