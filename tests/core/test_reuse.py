"""Carrying the last answer on (the improved search's ``reuse``): where it still holds it
is the answer, unchanged, and where it does not the search answers as before."""
from __future__ import annotations

import dataclasses

import numpy as np

from ctroad.planning import ctroadmap
from ctroad.planning.base import Budget, PreviousAnswer
from ctroad.scene.model import load_scene
from ctroad.sim.runner import run_pass_test
from tests.planners.harness import PARAMS, build_in, violations

BUDGET = Budget(PARAMS.check_budget)


def _next_call(scene, group: str, z0: float, n: int, answer: np.ndarray, committed: int):
    """The call after one that answered `answer` (n key frames from z0) and had its
    first `committed` key frames committed: it starts at the last of them, and the last
    answer is on the same grid of times, `committed` key frames earlier."""
    dt = PARAMS.t_interval_s
    p = build_in(scene, group, z0 + committed * dt * PARAMS.walk_speed, n)
    before = np.arange(1, n + 1) * dt - committed * dt
    previous = PreviousAnswer(np.round(before * 1e9).astype(np.int64), answer)
    return dataclasses.replace(p, start=answer[committed - 1].copy(), previous=previous)


def test_the_last_answer_is_carried_on_where_it_still_holds():
    """Scene A's post, the right hand passing it: the first call searches its way round
    the post; the next call (two key frames committed) gets the key frames it planned
    beyond the commit as they were, then steps toward the goal, with no expansion (the
    search takes some twenty), and the answer passes every check an answer must
    (limits, one edge a key frame, free key frames, motions free where coal samples
    them)."""
    scene, n, committed = load_scene("A"), 8, 2
    first = build_in(scene, "hr", 3.4, n)
    answer = ctroadmap.improved().solve(first, BUDGET)
    assert answer.success and not answer.partial and answer.stats.expanded > 0   # it had to search

    p = _next_call(scene, "hr", 3.4, n, answer.keyframes, committed)
    searched = ctroadmap.improved(reuse=False).solve(dataclasses.replace(p, previous=None), BUDGET)
    assert searched.stats.expanded > 0, "the goal itself is a path here: nothing to carry on"
    result = ctroadmap.improved().solve(p, BUDGET)
    assert result.success and not result.partial and result.stats.expanded == 0
    kept = n - committed
    assert np.array_equal(result.keyframes[:kept], answer.keyframes[committed:])
    assert violations(p, result) == []
    # beyond the last answer's key frames: a step of 0.9 r toward the goal, or the goal
    r = p.graph.r
    for d in range(kept + 1, n + 1):
        before, now, goal = result.keyframes[d - 2], result.keyframes[d - 1], p.goals[d]
        assert np.allclose(now, goal) or np.isclose(np.linalg.norm(now - before), 0.9 * r)
        # nearer the goal than the frame before, unless that one was at the goal already
        # (the swing's goal can be the same at two key frames in a row, either side of a turn)
        assert np.linalg.norm(goal - now) < np.linalg.norm(goal - before) or np.array_equal(before, goal)


def test_a_last_answer_that_collides_now_is_not_taken():
    """The last answer's key frames are the right hand's natural swing, which the post is
    in the way of: the call does not take them, and its answer passes every check."""
    scene, n = load_scene("A"), 6
    p = build_in(scene, "hr", 3.2, n)
    dt = PARAMS.t_interval_s
    previous = PreviousAnswer(np.round(np.arange(1, n + 1) * dt * 1e9).astype(np.int64), p.goals[1:].copy())
    p = dataclasses.replace(p, previous=previous)
    env, own = p.context.clearance_many(np.arange(1, n + 1), p.goals[1:])
    assert np.min(np.minimum(env, own)) <= p.margin        # the swing does meet the post
    result = ctroadmap.improved().solve(p, BUDGET)
    assert result.success and violations(p, result) == []
    assert not np.array_equal(result.keyframes, p.goals[1:])


def test_a_last_answer_at_other_times_is_not_used():
    """A last answer none of whose key frames is at this call's first key frame (after a
    reset the grid of times moves) is not used: the call answers as the search does."""
    scene, n = load_scene("A"), 6
    p = build_in(scene, "hr", 3.2, n)
    shifted = np.round((np.arange(1, n + 1) * PARAMS.t_interval_s + 0.0137) * 1e9).astype(np.int64)
    other = dataclasses.replace(p, previous=PreviousAnswer(shifted, np.zeros((n, p.start.size))))
    result = ctroadmap.improved().solve(other, BUDGET)
    plain = ctroadmap.improved().solve(build_in(scene, "hr", 3.2, n), BUDGET)
    assert np.array_equal(result.keyframes, plain.keyframes)
    assert result.stats.checks == plain.stats.checks


def test_a_run_carries_answers_on_and_shows_no_collision(monkeypatch):
    """Over scene C at |Q| 5, calls are answered by carrying the last answer on, and the
    run is as it must be: it passes straight, and playback's guard showed no collision."""
    carried = []
    reuse = ctroadmap._Search._reuse_path

    def counted(self):
        found = reuse(self)
        if found is not None:
            carried.append(self.p.group)
        return found

    monkeypatch.setattr(ctroadmap._Search, "_reuse_path", counted)
    summary = run_pass_test("C", 5, 0, "ctroadmap").summary
    assert summary["passed"] and summary["straight"] and summary["collisions_shown"] == 0
    assert len(carried) >= 5 and {"hl", "hr"} <= set(carried), carried


def test_key_frame_times_go_onto_the_ns_grid_as_numpy_rounds_them():
    """A last answer is matched to a call's key frames by their times on the ns grid:
    rounded one by one, they are numpy's rounding of them, halves to even included."""
    from ctroad.planning.base import _grid_ns

    rng = np.random.default_rng(3)
    times = np.concatenate([rng.uniform(0, 600, 500), np.arange(0, 60, 0.2), np.array([0.5e-9, 1.5e-9, 2.5e-9, 1e4])])
    np.testing.assert_array_equal(_grid_ns(times), np.round(times * 1e9).astype(np.int64))
