"""The local-planner interface, in OMPL's shape: a problem, a budget, a result.

A planner is set up with nothing but its options (its constructor does no work);
:meth:`LocalPlanner.solve` takes a :class:`LocalProblem` (one group, one segment of
key frames) and a work budget and returns a :class:`PlanResult`. Failure is a normal
result with statistics, never an exception.

What a planner can do is declared once, as :class:`PlannerSpecs` (OMPL's
``Planner::getSpecs()``), and read by the caller once; nobody probes attributes.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ctroad.motion.activity_graph import ActivityGraph
from ctroad.planning.context import SegmentContext


@dataclass(frozen=True)
class PlannerSpecs:
    """What a local planner declares about itself (read once, by playback and the
    group planner).

    plays_unchecked: its key frames are shown without playback's collision guard
        (the canned animation: what games do).
    lookahead_frames: key frames searched beyond the queue's free slots (only what
        fits in the queue is committed).
    adaptive_lookahead: key frames added to the request after a failed call, until
        the avatar is a metre past the failure (at most twice this).
    memoize: collision results may be kept across calls (the group planner's cache).
    exact_motions: the motion between consecutive key frames of an answer is checked
        collision-free at every instant, not only the key frames.
    """

    plays_unchecked: bool = False
    lookahead_frames: int = 0
    adaptive_lookahead: int = 0
    memoize: bool = False
    exact_motions: bool = False

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass
class LocalProblem:
    """Plan `group` over key frames 1..n, starting from `start` at key frame 0.

    times_s: (n+1,) key-frame times; goals: (n+1, dof) the goal function sampled
    there; context: collision queries along the segment (root and parent groups
    fixed); graph: the group's activity graph (a planner may Enhance it);
    lower/upper: (dof,) joint limits; rng: the call's own seeded generator.
    """

    group: str
    start: np.ndarray
    times_s: np.ndarray
    goals: np.ndarray
    context: SegmentContext
    graph: ActivityGraph
    lower: np.ndarray
    upper: np.ndarray
    rng: np.random.Generator
    margin: float = 0.01

    @property
    def n(self) -> int:
        return len(self.times_s) - 1


@dataclass
class PlanStats:
    expanded: int = 0          # nodes whose successors were generated
    checks: int = 0            # collision checks (one configuration of the group vs the scene)
    added: int = 0             # vertices added by random expansion (Enhance)
    elapsed_s: float = 0.0
    budget_exhausted: bool = False

    def to_dict(self) -> dict:
        return dict(expanded=self.expanded, checks=self.checks, added=self.added,
                    elapsed_s=self.elapsed_s, budget_exhausted=self.budget_exhausted)


@dataclass
class PlanResult:
    success: bool
    keyframes: np.ndarray | None  # (n, dof) for key frames 1..n when success
    stats: PlanStats = field(default_factory=PlanStats)
    reason: str = ""


class LocalPlanner(Protocol):
    name: str
    specs: PlannerSpecs

    def solve(self, problem: LocalProblem, budget: int) -> PlanResult:
        """Plan within `budget` collision checks. Never raises for a hard problem."""
