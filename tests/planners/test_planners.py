"""Every registered planner on the same problems: a collision-free, speed-limited
answer or an honest failure; and each planner by name through a whole pass test."""
from __future__ import annotations

import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ctroad.planning import registry
from ctroad.planning.base import Budget, PlanResult
from ctroad.sim.runner import run_pass_test

from tests.core.fields import obstacle_fields

from .harness import PARAMS, PROBLEMS, build, build_in, violations

PLANNERS = registry.usable()


def unchecked(planner) -> bool:
    return planner.specs.plays_unchecked


def keyframes_only(planner) -> bool:
    """The paper's figure 6 tests key frames only, not the motion between them."""
    return not planner.specs.exact_motions


@pytest.mark.parametrize("problem", sorted(PROBLEMS))
@pytest.mark.parametrize("name", PLANNERS)
def test_answer_is_free_or_an_honest_failure(name, problem):
    planner = registry.create(name)
    p = build(problem)
    result = planner.solve(p, PARAMS.check_budget)
    assert isinstance(result, PlanResult)
    # The budget bounds the work (one expansion may finish what it started).
    assert result.stats.checks <= PARAMS.check_budget + 200
    if not result.success:
        assert result.keyframes is None and result.reason
        return
    if unchecked(planner):
        # Canned animation is shown unchecked (playback's guard is off for it):
        # only the speed limit and the shape are its promise.
        frames = np.vstack([p.start, result.keyframes])
        assert np.all(np.linalg.norm(np.diff(frames, axis=0), axis=1) < p.graph.r)
        return
    assert violations(p, result, motions=not keyframes_only(planner)) == []


@pytest.mark.parametrize("name", PLANNERS)
def test_unobstructed_swing_is_planned(name):
    result = registry.create(name).solve(build("free"), PARAMS.check_budget)
    assert result.success, result.reason


@pytest.mark.parametrize("name", [n for n in PLANNERS if not unchecked(registry.create(n))])
def test_a_start_in_collision_is_a_failure(name):
    result = registry.create(name).solve(build("starts-in-collision"), PARAMS.check_budget)
    assert not result.success


@pytest.mark.parametrize("name", PLANNERS)
def test_same_problem_same_answer(name):
    a = registry.create(name).solve(build("post-right-hand"), PARAMS.check_budget)
    b = registry.create(name).solve(build("post-right-hand"), PARAMS.check_budget)
    assert a.success == b.success
    if a.success:
        np.testing.assert_array_equal(a.keyframes, b.keyframes)


def test_the_checks_catch_a_colliding_answer():
    # The natural swing into the table: what the harness must refuse.
    p = build("table-left-hand")
    problems = violations(p, PlanResult(True, p.goals[1:].copy()))
    assert any("margin" in v or "contact" in v for v in problems)
    too_fast = p.goals[1:].copy()
    too_fast[0] = p.start + 1.2 * p.graph.r * np.eye(p.start.size)[0]
    assert any("speed limit" in v for v in violations(p, PlanResult(True, too_fast)))


@pytest.mark.parametrize("name", PLANNERS)
def test_planner_by_name_in_a_pass_test(name):
    # OMPL's calls are the slowest by far: a few of them show it plans in a pass test.
    rec = run_pass_test("A", 5, 0, name, max_time_s=0.7 if name.startswith("ompl") else 1.5)
    s = rec.summary
    assert s["planner"] == name and s["planner_calls_total"] > 0
    planner = registry.create(name)
    if not unchecked(planner):
        # The guard refuses what collides; only the key-frame-only search may meet it.
        assert s["collisions_shown"] == 0 or keyframes_only(planner)
    else:
        assert s["collisions_shown"] > 0  # scene A's obstacles meet the canned swing


ANYTIME = [n for n in PLANNERS if registry.create(n).specs.anytime]
OBSTRUCTED = ["table-left-hand", "post-right-hand", "beam-waist"]


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(name=st.sampled_from(ANYTIME), problem=st.sampled_from(OBSTRUCTED), checks=st.integers(1, 400))
def test_an_anytime_answer_at_any_budget_is_a_free_prefix_or_the_whole(name, problem, checks):
    """Whatever the budget, an answer cut short is a collision-free, speed-limited prefix
    (key frames 1..m, m < n), checked like a whole answer: playback may commit it."""
    p = build(problem)
    result = registry.create(name).solve(p, Budget(checks))
    if not result.success:
        assert result.keyframes is None and not result.partial
        return
    frames = np.asarray(result.keyframes)
    assert (1 <= len(frames) < p.n) if result.partial else len(frames) == p.n
    assert violations(p, result) == []


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scene=obstacle_fields(), group=st.sampled_from(["waist", "hl", "hr"]), z0=st.floats(0.0, 3.0),
       checks=st.integers(1, 300))
def test_an_anytime_answer_in_a_random_scene_is_a_free_prefix_or_the_whole(scene, group, z0, checks):
    p = build_in(scene, group, z0, 6)
    result = registry.create("ctroadmap").solve(p, Budget(checks))
    if result.success:
        assert (1 <= len(result.keyframes) < p.n) if result.partial else len(result.keyframes) == p.n
        assert violations(p, result) == []
    else:
        assert result.keyframes is None


@pytest.mark.parametrize("name", ANYTIME)
def test_a_passed_deadline_gets_a_free_prefix_at_once(name):
    """A wall-clock call whose deadline has passed answers what it has once it has a key
    frame (a prefix, or the whole when that came first), checked like a whole answer."""
    p = build("post-right-hand")
    result = registry.create(name).solve(p, Budget(PARAMS.check_budget, deadline=time.perf_counter()))
    assert result.success and (result.partial or len(result.keyframes) == p.n), result.reason
    assert result.stats.checks < PARAMS.check_budget
    assert violations(p, result) == []


@pytest.mark.parametrize("name", ANYTIME)
def test_a_small_budget_gets_a_prefix_and_a_larger_one_the_whole(name):
    whole = registry.create(name).solve(build("post-right-hand"), Budget(PARAMS.check_budget))
    assert whole.success and not whole.partial
    p = build("post-right-hand")
    # The same call cut short (a third of what the whole took: RRT-Connect's shortcuts
    # after it found a path are a good part of its checks).
    cut = registry.create(name).solve(p, Budget(whole.stats.checks // 3))
    assert cut.success and cut.partial and 1 <= len(cut.keyframes) < p.n
    assert violations(p, cut) == []
