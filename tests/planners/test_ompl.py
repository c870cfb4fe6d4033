"""OMPL's RRT-Connect on the default planner's checker: every answer of a whole pass
test checked again, motions included, and its OMPL setup kept across a group's calls."""
from __future__ import annotations

import pytest

from ctroad.planning import registry
from ctroad.sim.runner import run_pass_test

from .harness import violations

pytest.importorskip("ompl")
from ctroad.planning.ompl_rrtconnect import OMPLRRTConnect  # noqa: E402


def test_every_answer_of_a_pass_test_is_free_by_the_same_checker(monkeypatch):
    """Scene C at |Q| 5 (what it failed before it checked through the compiled batched
    checker): it passes straight, and each answer's key frames and the motions between
    them are free by SegmentContext.motion_free (deeper than the planner bisects) and by
    the exact contacts at 8 instants of every motion."""
    calls = []
    solve = OMPLRRTConnect.solve

    def recorded(self, problem, budget):
        result = solve(self, problem, budget)
        calls.append((id(self), id(self._problem), problem, result))
        return result

    monkeypatch.setattr(OMPLRRTConnect, "solve", recorded)
    summary = run_pass_test("C", 5, 0, "ompl-rrtconnect").summary
    assert summary["passed"] and summary["straight"] and summary["collisions_shown"] == 0
    answered = [(p, r) for _, _, p, r in calls if r.success]
    assert len(answered) >= 3 * summary["planner_calls_total"] * summary["planner_success_rate"]
    for problem, result in answered:
        assert violations(problem, result) == [], (problem.group, result.reason)
    setups = {}
    for planner, setup, _, _ in calls:
        setups.setdefault(planner, set()).add(setup)
    assert len(setups) == 3 and all(len(s) == 1 for s in setups.values())   # one per group, kept


def test_its_specs_match_the_default_planners_horizon():
    mine, default = registry.specs("ompl-rrtconnect"), registry.specs("ctroadmap")
    assert (mine.lookahead_frames, mine.adaptive_lookahead) == (default.lookahead_frames, default.adaptive_lookahead)
    assert mine.anytime and mine.memoize and mine.exact_motions
