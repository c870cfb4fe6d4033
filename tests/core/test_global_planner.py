"""The global planner: straight where the torso fits, around what it cannot pass."""
from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ctroad.avatar import load_skeleton
from ctroad.collision import CollisionChecker
from ctroad.params import Params
from ctroad.planning.global_planner import Command, GlobalPlanner, Lane
from ctroad.planning.root_timing import time_profile

from .fields import box, scene_of

SK = load_skeleton()
TIMES = np.arange(0, 4.01, 0.2)


def planner(obstacles):
    return GlobalPlanner(CollisionChecker(SK, scene_of(obstacles)), Params())


def test_straight_and_timed_at_walking_speed():
    plan = planner([]).plan(np.zeros(3), 0.0, Lane(np.zeros(2), 0.0), Command(1.0), TIMES)
    np.testing.assert_allclose(plan.poses[:, 1], TIMES * Params().walk_speed)
    np.testing.assert_allclose(plan.poses[:, 0], 0.0)
    np.testing.assert_allclose(plan.distances, TIMES)
    back = planner([]).plan(np.zeros(3), 5.0, Lane(np.zeros(2), 0.0), Command(-1.0), TIMES)
    np.testing.assert_allclose(back.poses[:, 1], -TIMES)
    np.testing.assert_allclose(back.distances, 5.0 - TIMES)  # the walk cycle plays backwards


def test_goes_around_what_the_torso_cannot_pass():
    block = box("crate", [0.1, 0.5, 2.0], [0.6, 1.0, 0.4])
    p = planner([block])
    plan = p.plan(np.zeros(3), 0.0, Lane(np.zeros(2), 0.0), Command(1.0), TIMES)
    assert plan.success
    assert np.abs(plan.poses[:, 0]).max() > 0.3  # went around
    free = p.checker.root_clear(plan.poses, margin=0.0)
    assert free.all()
    np.testing.assert_allclose(np.linalg.norm(np.diff(plan.poses[:, :2], axis=0), axis=1), 0.2, atol=0.02)


def test_a_wall_across_the_path_is_a_failure_not_a_collision():
    wall = box("wall", [0.0, 1.0, 1.0], [6.0, 2.0, 0.2])
    plan = planner([wall]).plan(np.zeros(3), 0.0, Lane(np.zeros(2), 0.0), Command(1.0), TIMES[:8])
    assert not plan.success and "no way past" in plan.reason


def test_turning_follows_an_arc():
    plan = planner([]).plan(np.zeros(3), 0.0, Lane(np.zeros(2), 0.0), Command(1.0, turn=0.5), TIMES)
    np.testing.assert_allclose(plan.poses[:, 2], 0.5 * TIMES)
    assert plan.poses[-1, 0] > 0.5  # turned left (+x)


def _timed_with_numpy(pts, profile, along, lane_yaw, arc, sign, width, start, facing=1.0):
    """The root's timing as numpy says it: interpolation at the arcs walked, the lateral
    slope by np.gradient, its edge-padded moving average."""
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    slope = np.gradient(profile, np.abs(along - along[0]))
    k = 2 * width + 1
    slope = np.convolve(np.pad(slope, width, mode="edge"), np.ones(k) / k, mode="valid")
    yaw = np.interp(arc, s, lane_yaw + facing * sign * np.arctan(slope))
    poses = np.stack([np.interp(arc, s, pts[:, 0]), np.interp(arc, s, pts[:, 1]), yaw], axis=1)
    poses[0] = start
    return poses


@given(st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=40), st.floats(0.01, 0.3), st.booleans(),
       st.sampled_from([1, -1]), st.integers(0, 2**32 - 1), st.sampled_from([1.0, 0.5, 0.0]))
def test_the_compiled_timing_is_numpys(values, step, uniform, sign, seed, facing):
    """The root's poses at the key frames from a lateral profile (compiled) are numpy's
    interpolation, gradient and moving average of it, to rounding, on a uniform grid of
    stations and on one whose first step differs (the start between two stations); the
    root turned all the way to the path's heading, half way, or not (facing the lane)."""
    rng = np.random.default_rng(seed)
    profile = np.round(np.array(values) / 0.05) * 0.05
    along = sign * np.arange(len(profile)) * step
    if not uniform:
        along[1:] += sign * rng.uniform(0.001, step)
    yaw0 = rng.uniform(-np.pi, np.pi)
    ahead, left = np.array([np.sin(yaw0), np.cos(yaw0)]), np.array([np.cos(yaw0), -np.sin(yaw0)])
    pts = np.ascontiguousarray(along[:, None] * ahead + profile[:, None] * left)
    lane_yaw = np.full(len(profile), yaw0)
    length = np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()
    arc = np.sort(rng.uniform(0.0, length, 9))
    arc[0] = 0.0
    start = np.array([pts[0, 0], pts[0, 1], yaw0])
    poses = np.empty((len(arc), 3))
    width = int(rng.integers(1, 4))
    assert time_profile(pts, profile, along, lane_yaw, arc, float(sign), width, facing, start, poses)
    np.testing.assert_allclose(poses, _timed_with_numpy(pts, profile, along, lane_yaw, arc, sign, width, start, facing),
                               rtol=0, atol=1e-9)
    # a path shorter than the walk is no plan
    assert not time_profile(pts, profile, along, lane_yaw, np.append(arc, length + 0.01), float(sign), width, 1.0, start,
                            np.empty((len(arc) + 1, 3)))


@given(st.one_of(st.floats(-2.0, 2.0), st.integers(-80, 80).map(lambda k: k * 0.025), st.just(-0.0),
                 st.floats(-0.03, 0.03)),
       st.sampled_from([0.025, 0.05, 0.1]))
def test_a_lateral_offset_goes_onto_the_grid_as_numpy_rounds_it(x, step):
    """The straight profile's offsets are rounded onto the lateral grid one float at a
    time: the value numpy's rounding gives, half to even and with the sign of a zero,
    so that the cells, and the poses made from them, are the same."""
    from ctroad.planning.global_planner import _on_grid

    want = float(np.round(x / step) * step)
    got = _on_grid(x, step)
    assert got == want and np.copysign(1.0, got) == np.copysign(1.0, want)
