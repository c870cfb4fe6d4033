"""The global planner: straight where the torso fits, around what it cannot pass."""
from __future__ import annotations

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from ctroad.avatar import load_skeleton
from ctroad.collision import CollisionChecker
from ctroad.params import Params
from ctroad.planning.global_planner import Command, GlobalPlanner, Lane, _gradient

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


@given(st.lists(st.floats(-1.0, 1.0), min_size=2, max_size=40), st.floats(0.01, 0.3), st.booleans(),
       st.integers(0, 2**32 - 1))
def test_the_heading_slope_is_numpys_gradient(values, step, uniform, seed):
    """The root faces along its path by the slope of its lateral profile: the planner's
    own one-dimensional gradient gives numpy's, bit for bit, on a uniform grid and on one
    whose first step differs (where the start lies between two stations)."""
    f = np.round(np.array(values) / 0.05) * 0.05
    x = np.arange(len(f)) * step
    if not uniform:
        x[1:] += np.random.default_rng(seed).uniform(0.001, step)
    assert np.array_equal(_gradient(f, x), np.gradient(f, x))
