"""The segment protocol: how one segment of key frames is planned, group by group.

The paper plans the groups one after another (decoupled planning): the root (the
global planner's path for the torso) first, then the waist on top of the root, then
both arms on top of the waist's answer for the same segment (the two arms
independently: in the process graph they run in parallel). A segment is committed
only when all four succeeded. This module is that protocol, written once, as pure
functions and two small bookkeeping classes:

* :func:`plan_root`, :func:`plan_group`: one group's call, built from what the groups
  above it answered (:func:`parents_for`);
* :func:`assemble`: the answers so far -> the segment's plan, or None while waiting;
* :class:`GroupInbox`: a local planner's side (which call its inputs make ready);
* :class:`SegmentAnswers`: playback's side (gathering answers per segment);
* :class:`SegmentPlanner`: all four groups in one process (``ctroad run``).

``ctroad run`` plans with :class:`SegmentPlanner`; the planner nodes call
:func:`plan_root` / :func:`plan_group` on what :class:`GroupInbox` hands them and the
playback node gathers with :class:`SegmentAnswers`; ``ctroad bag rerun`` replays a
log through :class:`GroupInbox` and :func:`plan_group`. Messages are converted at
the edges (:mod:`ctroad.session.wire`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.planning.base import PlanResult
from ctroad.planning.global_planner import GlobalPlanner, RootPlan
from ctroad.planning.segment import GroupPlanner, SegmentPlan, SegmentRequest

#: The local groups in planning order; the arms hang from the waist.
LOCAL_ORDER = ("waist", "hl", "hr")
ARMS = ("hl", "hr")


@dataclass(frozen=True)
class RootAnswer:
    """The root's answer for a segment, with the request's start (D,) and key-frame
    times (n+1,) s: all a local group needs besides the waist's answer."""

    segment: int
    start: np.ndarray
    times_s: np.ndarray
    plan: RootPlan


@dataclass(frozen=True)
class GroupCall:
    """One local group's call: the root's (successful) answer and, for an arm, the
    waist's key frames 1..n (n, 2)."""

    group: str
    root: RootAnswer
    waist: np.ndarray | None = None

    @property
    def segment(self) -> int:
        return self.root.segment


def plan_root(planner: GlobalPlanner, skeleton: Skeleton, req: SegmentRequest) -> RootPlan:
    """The root's path for the request, at its key-frame times."""
    return planner.plan(req.start[skeleton.group_slice("root")], req.start_distance, req.lane, req.command,
                        req.times_s)


def parents_for(skeleton: Skeleton, start: np.ndarray, root_poses: np.ndarray,
                waist: np.ndarray | None = None) -> np.ndarray:
    """(n+1, D) full configurations with the groups above a local group filled in:
    the start everywhere, the root's poses (n+1, 3) at every key frame, and the
    waist's key frames 1..n (n, 2) when given (an arm's call)."""
    parents = np.repeat(np.asarray(start, float)[None, :], len(root_poses), axis=0)
    parents[:, skeleton.group_slice("root")] = root_poses
    if waist is not None:
        parents[1:, skeleton.group_slice("waist")] = waist
    return parents


def plan_group(planner: GroupPlanner, call: GroupCall) -> PlanResult:
    """One local group's plan for its call."""
    sk, root = planner.skeleton, call.root
    parents = parents_for(sk, root.start, root.plan.poses, call.waist)
    return planner.plan(root.segment, parents, root.start[sk.group_slice(call.group)], root.times_s,
                        root.plan.distances)


def assemble(segment: int, root: RootPlan, answers: Mapping[str, PlanResult]) -> SegmentPlan | None:
    """The segment's plan once the answers so far decide it, else None (waiting).

    Failed as soon as the root or the waist failed (the arms are then never planned);
    otherwise it waits for the waist and both arms, and succeeds when all did."""
    plan = SegmentPlan(segment, False, root_checks=root.checks)
    plan.stats = {g: answers[g].stats for g in LOCAL_ORDER if g in answers}
    if not root.success:
        plan.failed_group, plan.reason = "root", root.reason
        return plan
    waist = answers.get("waist")
    if waist is not None and not waist.success:
        plan.failed_group, plan.reason = "waist", waist.reason
        return plan
    if any(g not in answers for g in LOCAL_ORDER):
        return None
    for g in ARMS:
        if not answers[g].success:
            plan.failed_group, plan.reason = g, answers[g].reason
            return plan
    plan.success = True
    plan.distances = np.asarray(root.distances, float)
    plan.frames = {"root": np.asarray(root.poses, float)[1:],
                   **{g: np.asarray(answers[g].keyframes, float) for g in LOCAL_ORDER}}
    return plan


class GroupInbox:
    """A local group's inputs, per segment, until they make a call.

    The waist needs the root's answer; an arm needs the root's and the waist's. A
    failed root or waist answer makes no call (the segment has failed already). When
    a segment's call is made, that segment and every older one still waiting are
    dropped: their requests were superseded."""

    def __init__(self, group: str) -> None:
        if group not in LOCAL_ORDER:
            raise ValueError(f"not a local group: {group!r}")
        self.group = group
        self._roots: dict[int, RootAnswer] = {}
        self._waists: dict[int, np.ndarray] = {}

    def add_root(self, root: RootAnswer) -> GroupCall | None:
        if root.plan.success:
            self._roots[root.segment] = root
            return self._ready(root.segment)
        return None

    def add_waist(self, segment: int, waist: PlanResult) -> GroupCall | None:
        if self.group != "waist" and waist.success:
            self._waists[segment] = waist.keyframes
            return self._ready(segment)
        return None

    @property
    def waiting(self) -> int:
        """Segments with some input held."""
        return len(self._roots.keys() | self._waists.keys())

    def _ready(self, segment: int) -> GroupCall | None:
        root, waist = self._roots.get(segment), self._waists.get(segment)
        if root is None or (self.group != "waist" and waist is None):
            return None
        for table in (self._roots, self._waists):
            for s in [s for s in table if s <= segment]:
                del table[s]
        return GroupCall(self.group, root, waist)


class SegmentAnswers:
    """Playback's side: the answers to the segments it asked for, until each is decided."""

    def __init__(self) -> None:
        self._open: dict[int, tuple[RootPlan | None, dict[str, PlanResult]]] = {}

    def expect(self, segment: int) -> None:
        """A request for `segment` went out."""
        self._open[segment] = (None, {})

    def drop(self, segment: int) -> None:
        """Forget `segment` (abandoned): its answers, if any come, are ignored."""
        self._open.pop(segment, None)

    def __contains__(self, segment: int) -> bool:
        return segment in self._open

    def __len__(self) -> int:
        return len(self._open)

    def add_root(self, segment: int, root: RootPlan) -> SegmentPlan | None:
        """The root's answer; the segment's plan when that decides it."""
        if segment not in self._open:
            return None
        self._open[segment] = (root, self._open[segment][1])
        return self._decide(segment)

    def add_group(self, segment: int, group: str, result: PlanResult) -> SegmentPlan | None:
        """A local group's answer; the segment's plan when that decides it."""
        if segment not in self._open:
            return None
        self._open[segment][1][group] = result
        return self._decide(segment)

    def _decide(self, segment: int) -> SegmentPlan | None:
        root, answers = self._open[segment]
        if root is None:
            return None
        plan = assemble(segment, root, answers)
        if plan is not None:
            del self._open[segment]
        return plan


class SegmentPlanner:
    """All four groups in one process, in the paper's order: the protocol above with
    the answers passed straight on (``ctroad run``)."""

    def __init__(self, world, planner_factory: Callable[[], object], *, seed: int):
        self.skeleton = world.skeleton
        self.params = world.params
        self.global_planner = GlobalPlanner(world.checker, world.params)
        self.groups = {g: GroupPlanner(g, world.checker, world.params, planner_factory(), seed=seed,
                                       clips=world.clips)
                       for g in LOCAL_ORDER}

    def plan(self, req: SegmentRequest) -> SegmentPlan:
        root = plan_root(self.global_planner, self.skeleton, req)
        answer = RootAnswer(req.segment_id, req.start, req.times_s, root)
        results: dict[str, PlanResult] = {}
        for group in LOCAL_ORDER:
            decided = assemble(req.segment_id, root, results)
            if decided is not None:
                return decided  # the root or the waist failed: nothing more is planned
            waist = None if group == "waist" else results["waist"].keyframes
            results[group] = plan_group(self.groups[group], GroupCall(group, answer, waist))
        return assemble(req.segment_id, root, results)
