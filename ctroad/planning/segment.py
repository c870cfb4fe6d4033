"""One segment of key frames: what is asked, what is answered, and one group's planner.

A :class:`SegmentRequest` asks for key frames 1..n of all four groups; a
:class:`SegmentPlan` answers it. :class:`GroupPlanner` is one local group's planner
with its activity graph and goal function: the local-planner node wraps exactly one
of these. The order in which the groups are planned and how their answers make a
segment (the segment protocol) is :mod:`ctroad.session.protocol`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ctroad.avatar.skeleton import LOCAL_GROUPS
from ctroad.collision.checker import CollisionChecker
from ctroad.collision.others import planned_around, right_of_way
from ctroad.motion.activity_graph import ActivityGraph
from ctroad.motion.goal import goal_functions
from ctroad.motion.library import ClipLibrary, bundled_library
from ctroad.params import Params, ParamsError
from ctroad.planning.base import Budget, LocalProblem, PlanResult, PlanStats, PreviousAnswer
from ctroad.planning.context import ClearanceCache, SegmentContext, group_reach, lipschitz, lipschitz_units
from ctroad.planning.global_planner import Command, Lane

GROUP_SEED = {"root": 0, "waist": 1, "hl": 2, "hr": 3}


@dataclass
class SegmentRequest:
    """Plan key frames 1..n after the start (key frame 0).

    start: (D,) full configuration at times_s[0]; start_distance: walked distance
    there (m); times_s: (n+1,) key-frame times (s); others: the other avatars'
    committed near futures (:class:`ctroad.collision.others.Track`) to plan around."""

    segment_id: int
    start: np.ndarray
    start_distance: float
    times_s: np.ndarray
    command: Command
    lane: Lane
    others: tuple = ()


@dataclass
class SegmentPlan:
    segment_id: int
    success: bool
    frames: dict[str, np.ndarray] = field(default_factory=dict)  # group -> (n, dof) key frames 1..n
    distances: np.ndarray | None = None
    stats: dict[str, PlanStats] = field(default_factory=dict)
    root_checks: int = 0
    failed_group: str | None = None
    reason: str = ""
    partial: bool = False   # fewer key frames than asked for (an anytime prefix)
    attempts: int = 1       # the waist's answers it took (more than one: an arm found no path under one)
    root_elapsed_s: float = 0.0   # the global planner's own time on it


def build_graph(group: str, library: ClipLibrary, params: Params) -> ActivityGraph:
    names = library.waist if group == "waist" else library.arm
    missing = [n for n in names if n not in library.clips]
    if missing:
        raise ParamsError(f"parameter {'waist_clips' if group == 'waist' else 'arm_clips'}: no clip {', '.join(map(repr, missing))} in clip library {library.name!r} (it has: {', '.join(sorted(library.clips))})")
    r = params.r_waist if group == "waist" else params.r_arm
    return ActivityGraph.from_clips([library.clips[n] for n in names], params.k_per_clip, r,
                                    max_added=params.max_added)


class GroupPlanner:
    """One local group's planner: its activity graph, goal function and search."""

    def __init__(self, group: str, checker: CollisionChecker, params: Params, planner, *, seed: int,
                 library: ClipLibrary | None = None, yields_to: tuple[str, ...] = ()):
        if group not in LOCAL_GROUPS:
            raise ValueError(f"not a local group: {group!r}")
        self.group = group
        self.checker = checker
        self.skeleton = checker.skeleton
        self.params = params
        self.planner = planner
        self.seed = int(seed)
        self.yields_to = right_of_way(yields_to, params)
        library = library or bundled_library(params.arm_clips, params.waist_clips)
        self.graph = build_graph(group, library, params)
        self.goal = goal_functions(self.skeleton, library)[group]
        self.lower, self.upper = self.skeleton.group_limits(group)
        self._lip = lipschitz(self.skeleton, group)
        self._lip_units = lipschitz_units(self.skeleton, group, checker.bodies[group])
        self._reach = group_reach(self.skeleton, group)
        # The improved search keeps collision results across calls; the paper's does not.
        self.cache = ClearanceCache(memoize_env=planner.specs.memoize)
        self.previous: PreviousAnswer | None = None   # the last answer, offered to the next call

    def plan(self, segment_id: int, parents: np.ndarray, start: np.ndarray, times_s: np.ndarray,
             distances: np.ndarray, deadline: float | None = None,
             conflict: dict[int, np.ndarray] | None = None, others: tuple = ()) -> PlanResult:
        """parents: (n+1, D) full configurations with the groups above this one filled in;
        deadline: a ``time.perf_counter()`` value to answer by (wall-clock runs only;
        otherwise the work budget alone ends the call, so runs are deterministic);
        conflict: configurations not to take, per key frame (see LocalProblem);
        others: the other avatars' tracks to plan around."""
        movers = self.checker.movers(planned_around(others, self.yields_to))
        context = SegmentContext(self.checker, self.group, parents, lipschitz_env=self._lip, lipschitz_self=self._lip,
                                 reach=self._reach, cache=self.cache, times_s=np.asarray(times_s, float),
                                 lipschitz_per_unit=self._lip_units, movers=movers)
        problem = LocalProblem(
            group=self.group, start=np.asarray(start, float), times_s=np.asarray(times_s, float),
            goals=self.goal.sample(times_s, distances), context=context, graph=self.graph,
            lower=self.lower, upper=self.upper,
            seed=(self.seed, int(segment_id), GROUP_SEED[self.group]),
            margin=self.params.margin_m, conflict=conflict, previous=self.previous,
        )
        result = self.planner.solve(problem, Budget(self.params.check_budget, deadline))
        if result.success and result.keyframes is not None and len(result.keyframes):
            self.previous = PreviousAnswer.of(times_s, result.keyframes)
        return result
