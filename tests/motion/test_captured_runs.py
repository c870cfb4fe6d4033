"""Runs with the captured library: the arms' goal is DeepMimic's walk, the legs play
its cycle, and the pass test still shows nothing in collision."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.avatar.skeleton import LOCAL_GROUPS
from ctroad.motion.goal import goal_functions
from ctroad.params import Params, ParamsError
from ctroad.session.world import World
from ctroad.sim.runner import run_pass_test

from tests.core.fields import scene_of

pytest.importorskip("pybullet_data")
CAPTURED = Params(clip_library="deepmimic")


def test_with_no_obstacles_the_arms_play_the_captured_walk_and_the_legs_its_cycle():
    run = run_pass_test(scene_of([]), 5, 0, "ctroadmap", params=CAPTURED, keep_frames=True, max_time_s=4)
    world = World.build(scene_of([]), CAPTURED)
    goals = goal_functions(world.skeleton, world.library)
    legs = world.skeleton.group_slice("legs")
    stride = world.skeleton.walk_cycle["stride_length"]
    frames = [f for f, kind in run.history if kind == "commit"]
    assert len(frames) > 10 and frames[-1].distance > 2.0
    for f in frames:
        for group in LOCAL_GROUPS:
            want = goals[group].sample(np.array([f.time_ns / 1e9]), np.array([f.distance]))[0]
            np.testing.assert_allclose(f.q[world.skeleton.group_slice(group)], want, atol=1e-12)
        np.testing.assert_allclose(f.q[legs], world.library.legs.sample(f.distance / stride)[0], atol=1e-12)
    # the captured swing, not the hand-written one (which holds twist 0, abduction 0.1)
    hl = np.array([f.q[world.skeleton.group_slice("hl")] for f in frames])
    assert np.ptp(hl[:, 2]) > 0.5 and np.ptp(hl[:, 1]) > 0.05


def test_scene_c_passes_with_the_captured_clips_and_the_captured_legs_skate_less():
    captured = run_pass_test("C", 5, 0, params=CAPTURED).summary
    bundled = run_pass_test(scene_of([]), 5, 0, max_time_s=4).summary     # the sinusoid, walking
    assert captured["passed"] and captured["straight"]
    assert captured["collisions_shown"] == 0 and captured["clip_library"] == "deepmimic"
    # a stance foot of the captured cycle stays put; the sinusoid's slides under the avatar
    assert captured["foot_skating_ratio"] < 0.1 < bundled["foot_skating_ratio"]


def test_a_clip_library_that_does_not_exist_or_clip_lists_beside_one_are_refused():
    with pytest.raises(ParamsError, match=r"clip_library: expected 'bundled', a library .* got 'mocap'"):
        World.build("A", "clip_library=mocap")
    with pytest.raises(ParamsError, match=r"arm_clips: applies to the bundled clips"):
        World.build("A", "clip_library=deepmimic arm_clips=arm_swing")
