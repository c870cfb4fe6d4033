"""The no-planning baseline: play the goal function as it is (what games do)."""
from __future__ import annotations

from ctroad.planning.base import LocalProblem, PlanResult, PlanStats


class CannedPlanner:
    name = "canned"
    # Games show canned animation unchecked; playback runs without its guard for it.
    plays_unchecked = True
    lookahead_frames = 0
    adaptive_lookahead = 0

    def solve(self, problem: LocalProblem, budget: int) -> PlanResult:
        return PlanResult(True, problem.goals[1:].copy(), PlanStats())
