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
import functools
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ctroad.motion.activity_graph import ActivityGraph
from ctroad.planning.context import SegmentContext
from ctroad.units import NS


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
    anytime: when its budget runs out it answers the longest collision-free prefix it
        has (``PlanResult.partial``) instead of failing.
    exact_motions: the motion between consecutive key frames of an answer is checked
        collision-free at every instant, not only the key frames.
    """

    plays_unchecked: bool = False
    lookahead_frames: int = 0
    adaptive_lookahead: int = 0
    memoize: bool = False
    anytime: bool = False
    exact_motions: bool = False

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class Budget:
    """What one call may spend: `checks` collision checks (the work budget, which
    keeps in-process and lockstep runs deterministic) and, in wall-clock runs, a
    `deadline` (a ``time.perf_counter()`` value) by which the answer must be ready.
    An anytime planner answers what it has when either runs out."""

    checks: int
    deadline: float | None = None

    @classmethod
    def of(cls, budget: "Budget | int") -> "Budget":
        """A Budget, or a number of checks as one (no deadline)."""
        return budget if isinstance(budget, Budget) else cls(int(budget))

    def out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def spent(self, checks_used: int) -> bool:
        return checks_used >= self.checks or self.out_of_time()


@dataclass
class LocalProblem:
    """Plan `group` over key frames 1..n, starting from `start` at key frame 0.

    times_s: (n+1,) key-frame times; goals: (n+1, dof) the goal function sampled
    there; context: collision queries along the segment (root and parent groups
    fixed); graph: the group's activity graph (a planner may Enhance it);
    lower/upper: (dof,) joint limits; seed: the call's own seed, and rng the generator
    made from it on first use (seeding one costs 20-45 us, a twentieth of a call that
    never draws a sample);
    conflict: {key frame: (k, dof) configurations} the group must not take there
    (what another group could not plan around; planners that cannot use it ignore it);
    previous: the group's last answer (:class:`PreviousAnswer`), which a planner may
    carry on where its key frames fall at this call's times (None: none yet).
    """

    group: str
    start: np.ndarray
    times_s: np.ndarray
    goals: np.ndarray
    context: SegmentContext
    graph: ActivityGraph
    lower: np.ndarray
    upper: np.ndarray
    seed: tuple[int, ...]
    margin: float = 0.01
    conflict: dict[int, np.ndarray] | None = None
    previous: "PreviousAnswer | None" = None

    @property
    def n(self) -> int:
        return len(self.times_s) - 1

    @functools.cached_property
    def rng(self) -> np.random.Generator:
        return np.random.default_rng(list(self.seed))


@dataclass(frozen=True)
class PreviousAnswer:
    """A group's last answer: its key frames (m, dof) and their times (m,) in integer
    nanoseconds (key frames lie on one grid of times, so a later call's key frame at the
    same time is found by equality, not by a tolerance)."""

    times_ns: np.ndarray
    keyframes: np.ndarray

    @classmethod
    def of(cls, times_s: np.ndarray, keyframes: np.ndarray) -> "PreviousAnswer":
        """From an answer's key frames 1..m and the call's times (n+1,) (s)."""
        return cls(_grid_ns(np.asarray(times_s, float)[1:len(keyframes) + 1]), np.array(keyframes, float))

    def at(self, times_s: np.ndarray) -> list[np.ndarray | None]:
        """Its key frame at each of `times_s` (None where it has none)."""
        index = {t: i for i, t in enumerate(self.times_ns.tolist())}
        return [self.keyframes[index[t]] if t in index else None for t in _grid_ns_list(times_s)]


def _grid_ns(times_s) -> np.ndarray:
    """Key-frame times (s) as the integer ns they were made from (one spelling for
    both sides of the equality :class:`PreviousAnswer` matches by)."""
    return np.array(_grid_ns_list(times_s), np.int64)


def _grid_ns_list(times_s) -> list[int]:
    """The same as Python ints: a segment's few times rounded one by one (round() rounds
    half to even, as np.round does), not in four numpy calls of fixed cost."""
    return [round(t * NS) for t in np.asarray(times_s, float).tolist()]


@dataclass
class PlanStats:
    expanded: int = 0          # nodes whose successors were generated
    checks: int = 0            # collision checks (one configuration of the group vs the scene)
    added: int = 0             # vertices added by random expansion (Enhance)
    elapsed_s: float = 0.0
    budget_exhausted: bool = False
    # where a failed search got stuck: the deepest key frame a path reached, or for paths
    # of full depth whose motions collide, the deepest it was free up to (n on success)
    reached: int = 0
    # the wall clock (time.time_ns()) when the call began (0: not known): where a late
    # answer's time went, process by process
    started_ns: int = 0

    def to_dict(self) -> dict:
        return dict(expanded=self.expanded, checks=self.checks, added=self.added,
                    elapsed_s=self.elapsed_s, budget_exhausted=self.budget_exhausted, reached=self.reached)


@dataclass
class PlanResult:
    """success: key frames were found; keyframes (m, dof) for key frames 1..m, m = n
    unless `partial`: an anytime answer, the longest collision-free prefix the planner
    had when its budget ran out (at least one key frame)."""

    success: bool
    keyframes: np.ndarray | None
    stats: PlanStats = field(default_factory=PlanStats)
    reason: str = ""
    partial: bool = False


class LocalPlanner(Protocol):
    name: str
    specs: PlannerSpecs

    def solve(self, problem: LocalProblem, budget: Budget | int) -> PlanResult:
        """Plan within `budget` (a Budget, or a number of checks: ``Budget.of``). Never
        raises for a hard problem."""
