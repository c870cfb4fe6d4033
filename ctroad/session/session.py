"""The pass test's session: one avatar's control loop, sans IO.

A :class:`Session` owns what the paper's loop decides and what a run reports: the
key-frame queue and flows A/B/C (:class:`ctroad.playback.Playback`), the initial
configuration, the finish line and the time limit, the tally of every shown frame
and planning call, and the summary. It never plans, never waits, never reads a
clock: a driver gives it the time and the user's command, plans what it asks for
however it likes, and hands the answers back::

    frame, request = session.tick(now_ns, command)   # flow B, then flow A if due
    ...                                              # somebody plans `request`
    session.answer(plan, now_ns, latency_s)          # commit if all four succeeded

``ctroad run`` (:mod:`ctroad.sim.runner`) drives it with a loop and plans in process;
the playback node drives it with its timer and the planner nodes' messages. Both run
this code, so the lockstep graph commits what ``ctroad run`` commits by construction.
"""
from __future__ import annotations

import numpy as np

from ctroad.avatar.skeleton import Skeleton
from ctroad.motion.goal import GoalFunction, goal_functions
from ctroad.planning.base import PlannerSpecs
from ctroad.planning.global_planner import Command, Lane
from ctroad.planning.segment import SegmentPlan, SegmentRequest
from ctroad.playback.loop import Playback, ShownFrame
from ctroad.session.naturalness import NaturalnessTally
from ctroad.session.summary import RunTally, summarize
from ctroad.session.world import World, initial_configuration
from ctroad.units import NS


def departure(skeleton: Skeleton, goals: dict[str, GoalFunction], frame: ShownFrame) -> float:
    """How far what is shown departs from the goal functions: the Euclidean distance
    (rad) of the waist's and both arms' values from their goals, summed over groups."""
    t = np.array([frame.time_ns / NS])
    d = np.array([frame.distance])
    return float(sum(np.linalg.norm(frame.q[skeleton.group_slice(g)] - goal.sample(t, d)[0])
                     for g, goal in goals.items()))


def departures(frames, params=None) -> np.ndarray:
    """Each frame's :func:`departure` (rad) under the goal functions of a run with
    `params` (a :class:`ctroad.params.Params`, overrides in any form it reads, or None):
    what a contact sheet shows most of."""
    from ctroad.params import Params
    from ctroad.session.world import avatar_skeleton, clip_library

    params = params if isinstance(params, Params) else Params().with_overrides(params)
    skeleton = avatar_skeleton(params)
    goals = goal_functions(skeleton, clip_library(params, skeleton))
    return np.array([departure(skeleton, goals, f) for f in frames])


class Session:
    """One pass test of one avatar in one world.

    Args:
        world: the skeleton, scene, parameters and collision checker.
        queue_size: |Q|, the paper's n.
        seed, planner: recorded in the summary (the planners themselves are the
            driver's).
        specs: what the planner declares (:class:`PlannerSpecs`): the guard and the
            look-ahead follow from it.
        guard: override the playback guard (default: on unless the planner plays
            unchecked).
        stop_at_finish: the run ends at the finish line (False: it goes on, and the
            first crossing is still recorded).
        time_limit_s: the run ends after this much time (None: the scene's limit;
            math.inf: never).
        keep_history: keep every committed and reset key frame (tests, analysis).
    """

    def __init__(self, world: World, queue_size: int, seed: int, planner: str, specs: PlannerSpecs, *,
                 guard: bool | None = None, stop_at_finish: bool = True, time_limit_s: float | None = None,
                 keep_history: bool = False) -> None:
        self.world = world
        self.queue_size = int(queue_size)
        self.seed = int(seed)
        self.planner = planner
        self.specs = specs
        self.guard = (not specs.plays_unchecked) if guard is None else bool(guard)
        self.stop_at_finish = stop_at_finish
        self.time_limit_s = world.scene.time_limit_s if time_limit_s is None else float(time_limit_s)
        sk, scene = world.skeleton, world.scene
        self.goals = goal_functions(sk, world.library)
        self.playback = Playback(sk, world.checker, world.params, queue_size,
                                 start=initial_configuration(sk, scene, self.goals),
                                 lane=Lane.of_scene(scene), guard=self.guard,
                                 lookahead_frames=specs.lookahead_frames,
                                 adaptive_lookahead=specs.adaptive_lookahead, keep_history=keep_history,
                                 yields_to=world.yields_to)
        self.tally = RunTally()
        self.naturalness = NaturalnessTally(sk, self.goals)
        self.passed_at: float | None = None   # s, when the shown root first crossed the finish line
        self.progress = 0.0                   # m along the scene's heading, of the last shown frame
        self._root = sk.group_slice("root")

    # -- the loop ---------------------------------------------------------------------------
    def over(self, now_ns: int) -> bool:
        """The time limit has passed."""
        return now_ns / NS > self.time_limit_s + 1e-9

    @property
    def finished(self) -> bool:
        """The shown avatar crossed the finish line and the run stops there."""
        return self.stop_at_finish and self.passed_at is not None

    def tick(self, now_ns: int, command: Command, others: tuple = ()) -> tuple[ShownFrame, SegmentRequest | None]:
        """One frame: apply the user's command, show the interpolated, guarded
        configuration (flow B, or C), and return it with the plan request that is due
        now (flow A), if any. No request once the run has finished. `others`: the
        other avatars' tracks as they sent them last (:meth:`track`): the guard checks
        against them and the request carries them to the planners."""
        pb, scene = self.playback, self.world.scene
        pb.others = tuple(others)
        pb.command(now_ns, command)
        waiting = pb.outstanding is not None
        dry = pb.stats.starvations
        frame = pb.show(now_ns)
        if pb.stats.starvations > dry and waiting:
            self.tally.latency_starvations += 1   # ran dry while its plan was still being computed
        self.naturalness.add(frame.time_ns / NS, frame.q, frame.distance)
        root = frame.q[self._root]
        self.progress = scene.progress(root[0], root[1])
        if self.passed_at is None and scene.passed(root[0], root[1]):
            self.passed_at = now_ns / NS
        if self.finished:
            return frame, None
        request = pb.want_plan(now_ns)
        if request is not None:
            self.tally.slack_s.append(self.slack_s(now_ns))
        return frame, request

    def track(self, name: str, now_ns: int):
        """This avatar's committed near future after its frame at `now_ns`, named
        `name`: what the other avatars plan around."""
        return self.playback.track(name, now_ns)

    def slack_s(self, now_ns: int) -> float:
        """How long the queue can still play from `now_ns` (s)."""
        return (self.playback.queue.tail.time_ns - now_ns) / NS

    def answer(self, plan: SegmentPlan, now_ns: int, latency_s: float) -> bool:
        """A planning call's answer (all four groups decided), `latency_s` after it was
        asked for. Counted whatever it is; committed if it answers the outstanding
        request and every group succeeded. Returns whether it was committed."""
        self.tally.call_latencies_s.append(latency_s)
        self.tally.call_checks.append(sum(s.checks for s in plan.stats.values()))
        self.tally.root_checks += plan.root_checks
        return self.playback.on_plan(plan, now_ns)

    def expire(self, now_ns: int, timeout_ns: int) -> int | None:
        """Abandon the outstanding request if its answer is more than `timeout_ns`
        overdue (a planner died): counted as a failed call, retried one T_interval
        later. Returns the abandoned segment id, or None."""
        out = self.playback.outstanding
        if out is None or now_ns - out.times_s[0] * NS <= timeout_ns:
            return None
        self.playback.abandon(now_ns)
        return out.segment_id

    # -- the report -------------------------------------------------------------------------
    def summary(self, *, stuck_times: int, sim_time_s: float, wall_time_s: float, extra: dict | None = None) -> dict:
        """The run's summary (the keys README documents)."""
        return summarize(scene=self.world.scene.name, queue_size=self.queue_size, seed=self.seed,
                         planner=self.planner, guard=self.guard, params=self.world.params, pb=self.playback,
                         tally=self.tally, passed_at=self.passed_at, stuck_times=stuck_times,
                         sim_time_s=sim_time_s, wall_time_s=wall_time_s, departure=self.naturalness.mean_departure(),
                         extra={**self.naturalness.summary(), "clip_library": self.world.library.name,
                                "skeleton": self.world.skeleton.name, **(extra or {})})
