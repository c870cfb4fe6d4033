"""The no-planning baseline: play the goal function as it is (what games do)."""
from __future__ import annotations

from ctroad.planning.base import Budget, LocalProblem, PlannerSpecs, PlanResult, PlanStats


class CannedPlanner:
    name = "canned"
    # Games show canned animation unchecked; playback runs without its guard for it.
    specs = PlannerSpecs(plays_unchecked=True)

    def solve(self, problem: LocalProblem, budget: Budget | int) -> PlanResult:
        return PlanResult(True, problem.goals[1:].copy(), PlanStats())
