"""The segment protocol: how one segment of key frames is planned, group by group.

The paper plans the groups one after another (decoupled planning): the root (the
global planner's path for the torso) first, then the waist on top of the root, then
both arms on top of the waist's answer for the same segment (the two arms
independently: in the process graph they run in parallel). A segment is committed
only when all four succeeded. When an arm finds no path under the waist's answer,
the waist is planned again with that conflict known (cross-group backtracking: its
key frames where the arm got stuck are forbidden), and both arms again on the new
answer, up to :data:`WAIST_ATTEMPTS` waist answers per segment.

This module is that protocol, written once, as pure functions and small
bookkeeping classes:

* :func:`plan_root`, :func:`plan_group`: one group's call, built from what the groups
  above it answered (:func:`parents_for`);
* :func:`decide`: the answers so far -> the segment's plan, or None while waiting;
* :class:`GroupInbox`: a local planner's side (which call its inputs make ready);
* :class:`WaistRetry`: the waist's side of backtracking (when to plan again, avoiding what);
* :class:`SegmentAnswers`: playback's side (gathering answers per segment);
* :class:`SegmentPlanner`: all four groups in one process (``ctroad run``), through
  the very same bookkeeping.

The planner nodes call :func:`plan_root` / :func:`plan_group` on what
:class:`GroupInbox` and :class:`WaistRetry` hand them, and the playback node gathers
with :class:`SegmentAnswers`; ``ctroad bag rerun`` replays a log through the inbox
and the retry rule. Messages are converted at the edges (:mod:`ctroad.session.wire`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.planning.base import PlanResult, PlanStats
from ctroad.planning.global_planner import GlobalPlanner, RootPlan
from ctroad.planning.segment import GroupPlanner, SegmentPlan, SegmentRequest
from ctroad.runtime.collector import collection_deferred
from ctroad.units import NS

#: The local groups in planning order; the arms hang from the waist.
LOCAL_ORDER = ("waist", "hl", "hr")
ARMS = ("hl", "hr")
#: How many times the waist is planned for one segment: its first answer, and a
#: re-plan each time an arm finds no path under the one before.
WAIST_ATTEMPTS = 3
#: Segments a planner's bookkeeping keeps: requests are answered in order, so older
#: ones are superseded (and their state is dropped, bounding memory).
KEEP_SEGMENTS = 4


@dataclass(frozen=True)
class RootAnswer:
    """The root's answer for a segment, with the request's start (D,), key-frame times
    (n+1,) s, deadline (wall clock ns, 0: none) and the other avatars' tracks: all a
    local group needs besides the waist's answer."""

    segment: int
    start: np.ndarray
    times_s: np.ndarray
    plan: RootPlan
    deadline_ns: int = 0
    others: tuple = ()


@dataclass(frozen=True)
class GroupCall:
    """One local group's call: the root's (successful) answer and, for an arm, the
    waist's key frames 1..m (m, 2) (m < n when the waist answered a prefix: the arm
    then plans those m key frames). `attempt` numbers the waist's answers to the
    segment; `conflict` is what the waist must avoid when it is planned again."""

    group: str
    root: RootAnswer
    waist: np.ndarray | None = None
    attempt: int = 0
    conflict: dict[int, np.ndarray] | None = None

    @property
    def segment(self) -> int:
        return self.root.segment

    @property
    def n(self) -> int:
        """Key frames to plan."""
        return len(self.root.times_s) - 1 if self.waist is None else len(self.waist)


def plan_root(planner: GlobalPlanner, skeleton: Skeleton, req: SegmentRequest) -> RootPlan:
    """The root's path for the request, at its key-frame times (timed)."""
    t0 = time.perf_counter()
    plan = planner.plan(req.start[skeleton.group_slice("root")], req.start_distance, req.lane, req.command,
                        req.times_s, req.others)
    plan.elapsed_s = time.perf_counter() - t0
    return plan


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


#: Of the time left when a group's call starts, the share it may use: the waist leaves
#: time for the arms after it (and for a re-plan); the last arms leave time to deliver.
_SHARE = {"waist": 0.4, "hl": 0.5, "hr": 0.5, "last": 0.9}


def call_deadline(call: GroupCall) -> float | None:
    """The ``time.perf_counter()`` deadline of a call in a wall-clock run (None without
    one): its share of the time left until the request's deadline."""
    if not call.root.deadline_ns:
        return None
    left = (call.root.deadline_ns - time.time_ns()) / NS
    share = _SHARE["last"] if call.group != "waist" and call.attempt == WAIST_ATTEMPTS - 1 else _SHARE[call.group]
    return time.perf_counter() + max(left, 0.0) * share


def plan_group(planner: GroupPlanner, call: GroupCall) -> PlanResult:
    """One local group's plan for its call (key frames 1..call.n), by its deadline."""
    sk, root = planner.skeleton, call.root
    m = call.n + 1
    parents = parents_for(sk, root.start, root.plan.poses[:m], call.waist)
    started_ns = time.time_ns()
    result = planner.plan(root.segment, parents, root.start[sk.group_slice(call.group)], root.times_s[:m],
                          root.plan.distances[:m], call_deadline(call), call.conflict, root.others)
    result.stats.started_ns = started_ns
    return result


def waist_conflict(waist: np.ndarray, arms: Mapping[str, PlanResult],
                   before: Mapping[int, np.ndarray] | None = None) -> dict[int, np.ndarray] | None:
    """What the waist must avoid when it is planned again because an arm found no path
    under its answer `waist` (m, 2): its own key frames around where each failed arm
    got stuck (the arm reached key frame r and nothing further: the waist's frames r to
    r+2 are forbidden), added to the conflict `before`. None when no arm failed."""
    failed = [a for a in arms.values() if not a.success]
    if not failed:
        return None
    out = {d: np.atleast_2d(q) for d, q in (before or {}).items()}
    for arm in failed:
        r = arm.stats.reached
        for d in range(max(1, r), min(len(waist), r + 2) + 1):
            q = waist[d - 1][None, :]
            out[d] = np.vstack([out[d], q]) if d in out else q
    return out


def _summed(results: list[PlanResult]) -> PlanStats:
    """One group's statistics over all its calls for a segment."""
    out = PlanStats()
    for r in results:
        s = r.stats
        out.expanded += s.expanded
        out.checks += s.checks
        out.added += s.added
        out.elapsed_s += s.elapsed_s
        out.budget_exhausted |= s.budget_exhausted
        out.reached = s.reached
        out.started_ns = out.started_ns or s.started_ns   # the first call's
    return out


def decide(segment: int, root: RootPlan, attempts: list[Mapping[str, PlanResult]]) -> SegmentPlan | None:
    """The segment's plan once the answers so far decide it, else None (waiting).

    attempts[k]: the groups' answers on the waist's k-th answer. Failed as soon as the
    root or a waist answer failed; succeeds with the first attempt whose waist and both
    arms succeeded; an arm's failure waits for the waist's next answer, unless it was
    the last allowed. A prefix answer (anytime) shortens the segment to the shortest
    group's key frames. The statistics count every attempt."""
    if not root.success:
        return _decided(segment, root, attempts, failed_group="root", reason=root.reason)
    for k, answers in enumerate(attempts):
        waist = answers.get("waist")
        if waist is None:
            return None
        if not waist.success:
            return _decided(segment, root, attempts, failed_group="waist", reason=waist.reason)
        if any(g not in answers for g in ARMS):
            return None
        failed = [g for g in ARMS if not answers[g].success]
        if not failed:
            m = min(len(answers[g].keyframes) for g in LOCAL_ORDER)
            return _decided(segment, root, attempts, success=True, partial=m < len(root.poses) - 1,
                            distances=np.asarray(root.distances, float)[:m + 1],
                            frames={"root": np.asarray(root.poses, float)[1:m + 1],
                                    **{g: np.asarray(answers[g].keyframes, float)[:m] for g in LOCAL_ORDER}})
        if k == WAIST_ATTEMPTS - 1:
            return _decided(segment, root, attempts, failed_group=failed[0], reason=answers[failed[0]].reason)
    return None


def _decided(segment: int, root: RootPlan, attempts: list[Mapping[str, PlanResult]], **outcome) -> SegmentPlan:
    """The plan :func:`decide` decided on, its statistics summed over every attempt (made
    only once the segment is decided: it is asked after every answer)."""
    plan = SegmentPlan(segment, outcome.pop("success", False), root_checks=root.checks,
                       root_elapsed_s=root.elapsed_s, attempts=sum("waist" in a for a in attempts), **outcome)
    plan.stats = {g: _summed([a[g] for a in attempts if g in a]) for g in LOCAL_ORDER
                  if any(g in a for a in attempts)}
    return plan


def latency_split(plan: SegmentPlan, latency_s: float, sent_ns: int = 0, received_ns: int = 0
                  ) -> dict[str, float]:
    """Where an answer's latency went (ms): the local planners' own time on its
    critical path — the waist's calls (every attempt; the arms wait for each) and the
    slower arm's — and the rest: the root planner, the messages between the processes
    and the time each waited for a CPU. (An arm's time over several attempts is summed:
    the split is exact with one attempt and close with more.)

    With the wall clock when the request was sent and the answer received, and one
    attempt whose calls say when they began, the rest is split hop by hop: to the
    waist's start (the request's message, the root planner — ``root_ms`` of it — the
    root's message, and waiting), from the waist's end to the start of the arm that
    finished last, and from that arm's end to the answer's arrival."""
    waist = plan.stats["waist"].elapsed_s if "waist" in plan.stats else 0.0
    arms = max((plan.stats[g].elapsed_s for g in ARMS if g in plan.stats), default=0.0)
    out = {"latency_ms": latency_s * 1e3, "waist_ms": waist * 1e3, "arms_ms": arms * 1e3,
           "graph_ms": (latency_s - waist - arms) * 1e3, "waist_attempts": plan.attempts,
           "root_ms": plan.root_elapsed_s * 1e3}
    stats = [plan.stats.get(g) for g in ("waist", *ARMS)]
    if plan.attempts != 1 or not (sent_ns and received_ns) or any(s is None or not s.started_ns for s in stats):
        return out
    w, last = stats[0], max(stats[1:], key=lambda s: s.started_ns + s.elapsed_s * NS)
    waist_end = w.started_ns + w.elapsed_s * NS
    arm_end = last.started_ns + last.elapsed_s * NS
    return {**out, "to_waist_ms": (w.started_ns - sent_ns) / 1e6, "waist_to_arm_ms": (last.started_ns - waist_end) / 1e6,
            "arm_to_answer_ms": (received_ns - arm_end) / 1e6}


class GroupInbox:
    """A local group's inputs, per segment, until they make a call.

    The waist needs the root's answer; an arm needs the root's and one of the waist's
    answers (each waist answer to a segment makes a call: the waist's re-plans are new
    attempts). A failed root or waist answer makes no call (the segment has failed
    already). Older segments are dropped once a newer one makes a call, and at most
    :data:`KEEP_SEGMENTS` roots are kept. A waist answer comes after its segment's
    root (the waist planned on that root, and the bus keeps order): one for a
    segment whose root is not here (:meth:`unknown`) is dropped at once."""

    def __init__(self, group: str) -> None:
        if group not in LOCAL_ORDER:
            raise ValueError(f"not a local group: {group!r}")
        self.group = group
        self._roots: dict[int, RootAnswer] = {}
        self._waists: dict[tuple[int, int], np.ndarray] = {}
        self._newest = -1   # the newest segment whose root came

    def add_root(self, root: RootAnswer) -> list[GroupCall]:
        if not root.plan.success:
            return []
        self._roots[root.segment] = root
        self._newest = max(self._newest, root.segment)
        for s in sorted(self._roots)[:-KEEP_SEGMENTS]:
            del self._roots[s]
        if self.group == "waist":
            return self._ready(root.segment, 0)
        return [call for (s, k) in sorted(self._waists) if s == root.segment for call in self._ready(s, k)]

    def unknown(self, segment: int) -> str | None:
        """Why an answer for `segment` has nothing to go with: "expired" (older than the
        newest root, and its own is gone) or "unknown" (no root for it came); None
        when its root is here."""
        if segment in self._roots:
            return None
        return "expired" if segment < self._newest else "unknown"

    def add_waist(self, segment: int, attempt: int, waist: PlanResult) -> list[GroupCall]:
        if self.group == "waist" or not waist.success or self.unknown(segment) is not None:
            return []
        self._waists[(segment, attempt)] = waist.keyframes
        return self._ready(segment, attempt)

    @property
    def waiting(self) -> int:
        """Inputs held (roots and waist answers)."""
        return len(self._roots) + len(self._waists)

    def _ready(self, segment: int, attempt: int) -> list[GroupCall]:
        root = self._roots.get(segment)
        waist = self._waists.pop((segment, attempt), None) if self.group != "waist" else None
        if root is None or (self.group != "waist" and waist is None):
            if waist is not None:
                self._waists[(segment, attempt)] = waist
            return []
        for s in [s for s in self._roots if s < segment]:
            del self._roots[s]
        for key in [key for key in self._waists if key[0] < segment]:
            del self._waists[key]
        return [GroupCall(self.group, root, waist, attempt=attempt)]


@dataclass
class _WaistSegment:
    root: RootAnswer
    answers: dict[int, tuple[PlanResult, dict | None]] = field(default_factory=dict)  # attempt -> (answer, conflict)
    arms: dict[int, dict[str, PlanResult]] = field(default_factory=dict)              # attempt -> arm answers


class WaistRetry:
    """The waist's side of cross-group backtracking: it hears its own answers and the
    arms' answers to them, and says when to plan a segment again and what to avoid
    (:func:`waist_conflict`): when both arms answered attempt k, one failed, the
    waist's answer k had succeeded and k + 1 < WAIST_ATTEMPTS."""

    def __init__(self) -> None:
        self._segments: dict[int, _WaistSegment] = {}

    def add_own(self, call: GroupCall, answer: PlanResult) -> None:
        seg = self._segments.setdefault(call.segment, _WaistSegment(call.root))
        seg.answers[call.attempt] = (answer, call.conflict)
        for s in sorted(self._segments)[:-KEEP_SEGMENTS]:
            del self._segments[s]

    def knows(self, segment: int, attempt: int) -> bool:
        """Whether the waist answered `segment` at `attempt` (and still keeps it)."""
        seg = self._segments.get(segment)
        return seg is not None and attempt in seg.answers

    def add_arm(self, segment: int, group: str, attempt: int, answer: PlanResult) -> GroupCall | None:
        seg = self._segments.get(segment)
        if seg is None or attempt not in seg.answers:
            return None
        arms = seg.arms.setdefault(attempt, {})
        arms[group] = answer
        own, conflict = seg.answers[attempt]
        if (len(arms) < len(ARMS) or attempt + 1 >= WAIST_ATTEMPTS or attempt + 1 in seg.answers
                or not own.success or all(a.success for a in arms.values())):
            return None
        return GroupCall("waist", seg.root, attempt=attempt + 1,
                         conflict=waist_conflict(own.keyframes, arms, conflict))


class SegmentAnswers:
    """Playback's side: the answers to the segments it asked for, until each is decided."""

    def __init__(self) -> None:
        self._open: dict[int, tuple[RootPlan | None, list[dict[str, PlanResult]]]] = {}

    def expect(self, segment: int) -> None:
        """A request for `segment` went out."""
        self._open[segment] = (None, [])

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

    def add_group(self, segment: int, group: str, attempt: int, result: PlanResult) -> SegmentPlan | None:
        """A local group's answer (on the waist's answer `attempt`); the segment's plan
        when that decides it."""
        if segment not in self._open or not 0 <= attempt < WAIST_ATTEMPTS:
            return None
        attempts = self._open[segment][1]
        while len(attempts) <= attempt:
            attempts.append({})
        attempts[attempt][group] = result
        return self._decide(segment)

    def _decide(self, segment: int) -> SegmentPlan | None:
        root, attempts = self._open[segment]
        if root is None:
            return None
        plan = decide(segment, root, attempts)
        if plan is not None:
            del self._open[segment]
            for s in sorted(self._open)[:-KEEP_SEGMENTS]:   # answers that never completed
                del self._open[s]
        return plan


class SegmentPlanner:
    """All four groups in one process, in the paper's order: the protocol above, its
    bookkeeping included, with the answers passed straight on (``ctroad run``)."""

    def __init__(self, world, planner_factory: Callable[[], object], *, seed: int):
        self.skeleton = world.skeleton
        self.params = world.params
        self.global_planner = GlobalPlanner(world.checker, world.params, yields_to=world.yields_to)
        self.groups = {g: GroupPlanner(g, world.checker, world.params, planner_factory(), seed=seed,
                                       library=world.library, yields_to=world.yields_to)
                       for g in LOCAL_ORDER}

    def plan(self, req: SegmentRequest) -> SegmentPlan:
        with collection_deferred:   # a full collection would be most of the call (ctroad.runtime.collector)
            return self._plan(req)

    def _plan(self, req: SegmentRequest) -> SegmentPlan:
        seg = req.segment_id
        root = plan_root(self.global_planner, self.skeleton, req)
        answer = RootAnswer(seg, req.start, req.times_s, root, others=req.others)
        answers, retry = SegmentAnswers(), WaistRetry()
        answers.expect(seg)
        plan = answers.add_root(seg, root)
        call: GroupCall | None = GroupCall("waist", answer)
        while plan is None and call is not None:
            waist = plan_group(self.groups["waist"], call)
            retry.add_own(call, waist)
            plan = answers.add_group(seg, "waist", call.attempt, waist)
            attempt, call = call.attempt, None
            for arm in ARMS if plan is None else ():
                result = plan_group(self.groups[arm], GroupCall(arm, answer, waist.keyframes, attempt=attempt))
                plan = answers.add_group(seg, arm, attempt, result) or plan
                call = retry.add_arm(seg, arm, attempt, result) or call
        return plan
