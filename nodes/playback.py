"""playback: the session's driver in the process graph (key-frame queue, flows A, B, C).

Every frame (a timer at ``frame_rate``) it ticks the session (:mod:`ctroad.session`)
with the latest /cmd, publishes what it shows on /avatar/state and, when the session
asks for a plan, publishes it on /plan/request. The answers on /plan/root,
/plan/waist, /plan/hl and /plan/hr are gathered per segment by the segment protocol
(:class:`~ctroad.session.protocol.SegmentAnswers`) and handed to the session once the
segment is decided. The run ends at the finish line or the scene's time limit: the
node writes ``summary.json`` into ``out``, publishes /run/summary, prints the summary
and stops (the launch file marks it required, so the graph stops with it).

In a scene with several avatars (``avatar``: which one; ``launch/avatars.yaml`` runs a
pipeline per avatar, each in its own namespace) it publishes its track on
/avatars/track after every frame and plans around the others'
(:mod:`ctroad.session.avatars`: in lockstep a frame waits for the tracks it needs, so the
graph commits what ``ctroad run`` commits). It writes its summary into
``<out>/<avatar>`` and publishes it on /avatars/summary too. The scene's first avatar
keeps the world: it measures how close the avatars come at every frame and, once all
have finished, writes the world's ``summary.json`` into ``out`` and stops the graph.

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

import json
import math
import time
from pathlib import Path

from ctroad.messages.avatar import (AVATAR_STATE, AVATAR_SUMMARIES, AVATAR_TRACKS, CMD, GROUP_TOPICS,
                                    OBSTACLE_POSES, PLAN_REQUEST, PLAN_ROOT, RUN_SUMMARY, SCENE, AvatarState,
                                    AvatarTrack, Cmd, GroupPlan, ObstaclePose, ObstaclePoses, RootPlan, RunSummary,
                                    SceneInfo)
from ctroad.messages.runtime import RESPAWNS, Respawns
from ctroad.messages.viewer import PLAN_LATENCY, PlanLatency
from ctroad.planning import registry
from ctroad.planning.global_planner import Command
from ctroad.runtime.node import MessageRefused, Node, run_node
from ctroad.runtime.parameters import Param, Parameters
from ctroad.datafile import read_limited
from ctroad.scene.model import load_scene, scene_limits
from ctroad.session import Session
from ctroad.session import parameters as run_params
from ctroad.session.avatars import BEFORE_FIRST, format_world_summary
from ctroad.session.protocol import SegmentAnswers, latency_split
from ctroad.session.summary import format_summary
from ctroad.session.wire import (group_from_message, request_message, root_from_message, track_from_message,
                                 track_message)
from ctroad.session.world_session import WorldSession
from ctroad.units import NS


#: Late answers whose latency is split and logged (the rest are counted).
LATE_DETAILED = 10


class PlaybackNode(Node):
    PARAMETERS = Parameters(
        run_params.SCENE, run_params.AVATAR, run_params.AVATARS, run_params.QUEUE_SIZE, run_params.SEED,
        run_params.PLANNER, run_params.PARAMS, run_params.SKELETON,
        Param("out", "", doc="the run's folder (default runs/<timestamp>)"),
        run_params.AWAIT_CMD,
        Param("answer_timeout_s", 2.0, gt=0, doc="wall clock: a request unanswered this long (a planner died) "
                                                 "is abandoned and retried"),
        Param("endless", False, doc="interactive use: no finish line and no time limit"),
        Param("delivery_s", 0.03, ge=0, le=10, doc="wall clock: a request's deadline is its slack less this "
                                                   "(the time to deliver and commit the answer)"),
        Param("min_budget_s", 0.15, gt=0, le=60, doc="wall clock: the least time a request is given (when the "
                                                     "queue is empty, e.g. after a reset)"),
        rules=(run_params.avatar_in_scene, run_params.skeleton_in_scene, run_params.all_avatars_launched),
    )

    def setup(self) -> None:
        self.world = w = run_params.node_world(self)
        w.checker.warm_up()   # the guard's kernels load now, before the graph starts
        self.queue_size = self.param("queue_size")
        self.seed = self.param("seed")
        self.planner = self.param("planner")
        self.await_cmd = self.param("await_cmd")
        self.answer_timeout_ns = int(self.param("answer_timeout_s") * NS)
        self.delivery_s = self.param("delivery_s")
        self.min_budget_s = self.param("min_budget_s")
        self.failures_in_row = 0
        endless = self.param("endless")
        self.session = Session(w, self.queue_size, self.seed, self.planner, registry.specs(self.planner),
                               stop_at_finish=not endless, time_limit_s=math.inf if endless else None)
        self.run_dir = self.config.run_folder(self.param("out"))
        self.out_dir = self.run_dir / w.avatar if w.avatar else self.run_dir   # one folder per avatar
        self.out_dir.mkdir(parents=True, exist_ok=True)
        self.answers = SegmentAnswers()
        self.cmd = Command()
        self.stuck_times = 0
        self.t0: int | None = None
        self.now = 0
        self.sent_at: dict[int, float] = {}   # per call: wall clock when asked, for its latency
        self.sent_ns: dict[int, int] = {}     # the same as time.time_ns(), which the planners' stamps share
        self.slack_at: dict[int, float] = {}  # per call: for /plan/latency (the live viewer's plot)
        self.budget_at: dict[int, float] = {}  # per call: the time (s) its deadline gave it
        self.late_answers = 0                  # answers that came after their deadline
        self.late_detail: list[dict] = []      # where the time of the first of them went
        self.wall0 = time.perf_counter()
        self.done = False
        self.state_pub = self.publisher(AVATAR_STATE)
        self.poses_pub = self.publisher(OBSTACLE_POSES)
        self.request_pub = self.publisher(PLAN_REQUEST)
        self.summary_pub = self.publisher(RUN_SUMMARY)
        self.latency_pub = self.publisher(PLAN_LATENCY)
        scene_path = Path(w.scene.source) if w.scene.source else None
        self.publisher(SCENE).publish(SceneInfo(
            w.scene.name, str(scene_path or self.param("scene")),
            read_limited(scene_path, scene_limits(scene_path)) if scene_path else "",
            self.queue_size, self.seed, self.planner, json.dumps(w.params.to_dict()), str(self.out_dir)))
        self.respawns: dict[str, list[str]] = {}
        self.subscribe(RESPAWNS, self.on_respawns)
        self.subscribe(CMD, self.on_cmd)
        self.subscribe(PLAN_ROOT, self.on_root)
        for t in GROUP_TOPICS.values():
            self.subscribe(t, self.on_group)
        if w.avatar:
            self._setup_world()
        self.create_timer(int(round(NS / w.params.frame_rate)), self.step)

    # -- inputs ------------------------------------------------------------------------
    def on_cmd(self, msg: Cmd) -> None:
        self.cmd = Command(msg.speed, msg.turn)
        self.stuck_times = msg.stuck_times
        self.release(("cmd", msg.stamp_ns))

    def on_root(self, msg: RootPlan) -> None:
        self._asked(msg.segment)
        self._decided(msg.segment, self.answers.add_root(msg.segment, root_from_message(msg, self.world.skeleton).plan))

    def on_group(self, msg: GroupPlan) -> None:
        self._asked(msg.segment)
        self._decided(msg.segment, self.answers.add_group(msg.segment, msg.group, msg.attempt,
                                                          group_from_message(msg, self.world.skeleton)))

    def _asked(self, segment: int) -> None:
        """An answer is kept only for a segment still open: one decided, abandoned (its
        time ran out) or never asked for is refused, counted and logged once."""
        if segment not in self.answers:
            raise MessageRefused("an answer for a segment not open", f"segment {segment}")

    def on_respawns(self, msg: Respawns) -> None:
        self.respawns = {node: list(why) for node, why in msg.nodes.items()}

    def _decided(self, segment: int, plan) -> None:
        """Hand a decided segment to the session (at the current time)."""
        if plan is None:
            return
        latency_s = time.perf_counter() - self.sent_at.pop(segment, time.perf_counter())
        sent_ns, received_ns = self.sent_ns.pop(segment, 0), time.time_ns()
        budget_s = self.budget_at.pop(segment, None)
        if budget_s is not None and latency_s > budget_s:
            self._late(segment, plan, latency_s, budget_s, sent_ns, received_ns)
        self.latency_pub.publish(PlanLatency(self.now, segment, plan.success, latency_s * 1e3,
                                             self.slack_at.pop(segment, 0.0) * 1e3))
        now = self.now if self.clock.mode == "lockstep" else self._rel(self.clock.now_ns())
        committed = self.session.answer(plan, now, latency_s)
        self.failures_in_row = 0 if committed else self.failures_in_row + 1
        if self.exchange is not None:
            self._frame_done(self.now)   # this frame's plan is in: what the others plan around next
        self.release(("plan", segment))

    def _late(self, segment: int, plan, latency_s: float, budget_s: float, sent_ns: int, received_ns: int) -> None:
        """An answer came after its deadline: counted, and (the first few) where its time
        went logged and kept for the summary, so a late answer says whether a planner
        overran its share or the graph (the root planner, the messages, a process
        waiting for a CPU) took the time, and on which hop."""
        self.late_answers += 1
        if len(self.late_detail) >= LATE_DETAILED:
            return
        split = {"segment": segment, "budget_ms": round(budget_s * 1e3, 2),
                 **{k: round(v, 2) for k, v in latency_split(plan, latency_s, sent_ns, received_ns).items()}}
        self.late_detail.append(split)
        more = " (further late answers are only counted)" if len(self.late_detail) == LATE_DETAILED else ""
        hops = (f" = {split['to_waist_ms']:.1f} ms to the waist's start (root planner {split['root_ms']:.1f}), "
                f"{split['waist_to_arm_ms']:.1f} from the waist's end to the last arm's start, "
                f"{split['arm_to_answer_ms']:.1f} from its end to here") if "to_waist_ms" in split else ""
        self.log(f"segment {segment} answered in {split['latency_ms']:.1f} ms, {split['budget_ms']:.1f} ms given: "
                 f"waist {split['waist_ms']:.1f} ms ({split['waist_attempts']} attempt(s)), slower arm "
                 f"{split['arms_ms']:.1f} ms, the rest (root planner, messages, waiting for a CPU) "
                 f"{split['graph_ms']:.1f} ms{hops}{more}", "warning")

    # -- several avatars ---------------------------------------------------------------
    def _setup_world(self) -> None:
        """A scene with several avatars: this avatar's part of the world (the world
        session, :mod:`ctroad.session.world_session`): hear the others' tracks, publish
        ours; the first avatar of the scene keeps the world's meter and report."""
        names = load_scene(self.param("scene")).avatar_names
        me = self.world.avatar
        self.keeper = names[0] == me
        self.world_session = WorldSession({me: self.session}, names, exact=self.clock.mode == "lockstep",
                                          measure=self.keeper)
        self.summaries: dict[str, dict] = {}
        self.world_written = False
        self.pending_ns: int | None = None    # a lockstep frame waiting for the others' tracks
        self.track_pub = self.publisher(AVATAR_TRACKS)
        self.summaries_pub = self.publisher(AVATAR_SUMMARIES)
        self.subscribe(AVATAR_TRACKS, self.on_track)
        self.subscribe(AVATAR_SUMMARIES, self.on_summary)

    @property
    def exchange(self):
        """This avatar's view of the others (None: a world of one)."""
        ws = getattr(self, "world_session", None)
        return None if ws is None else ws.avatars[self.world.avatar].exchange

    @property
    def prev_ns(self) -> int:
        return self.world_session.avatars[self.world.avatar].prev_ns

    def on_start(self) -> None:
        if self.exchange is not None:   # where we stand, for the others' first frame
            self.track_pub.publish(track_message(self.session.track(self.world.avatar, 0), BEFORE_FIRST))

    def on_track(self, msg: AvatarTrack) -> None:
        if msg.name == self.world.avatar:
            return
        if not self.world_session.heard(track_from_message(msg, self.world.skeleton), msg.after_ns, msg.final):
            raise MessageRefused("a track of an avatar not in the scene",
                                 f"{msg.name!r}; the scene's: {', '.join(self.world_session.names)}")
        if self.pending_ns is not None:
            others = self.world_session.others(self.world.avatar)
            if others is not None:
                now, self.pending_ns = self.pending_ns, None
                self._frame(now)
                self.release(("tracks", now))
        self._try_end()

    def on_summary(self, msg: RunSummary) -> None:
        try:
            summary = json.loads(msg.json)
            name = summary["avatar"]
        except (ValueError, KeyError, TypeError):
            raise MessageRefused("a summary that names no avatar", msg.json[:80]) from None
        if name in self.world_session.names:
            self.summaries.setdefault(name, summary)
        self._try_end()

    def _publish_track(self, after_ns: int) -> None:
        """Our track after the frame at `after_ns`: the shown frame and the committed key
        frames; once our run has ended, where we stand (final)."""
        track, final = self.world_session.track_after(self.world.avatar, after_ns)
        self.track_pub.publish(track_message(track, after_ns, final))

    def _try_end(self) -> None:
        """The keeper, once every avatar has finished and said so: the last frame
        measured, the world's summary written; then the graph stops."""
        ws = self.world_session
        if not self.keeper or not self.done or self.world_written:
            return
        if not self.exchange.all_standing or not all(n in self.summaries for n in ws.names):
            return
        ws.measure()
        self._write_world(interrupted=False)
        self.stop("run finished")

    def _write_world(self, interrupted: bool) -> None:
        self.world_written = True
        ws = self.world_session
        per_avatar = {n: self.summaries[n] for n in ws.names if n in self.summaries}
        summary = ws.summary(per_avatar, scene=self.world.scene.name, queue_size=self.queue_size, seed=self.seed,
                             planner=self.planner,
                             sim_time_s=max((s["sim_time_s"] for s in per_avatar.values()), default=0.0),
                             wall_time_s=time.perf_counter() - self.wall0,
                             extra={"clock": self.clock.mode, "interrupted": interrupted, "out": str(self.run_dir)})
        (self.run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        print(format_world_summary(summary), flush=True)

    # -- the loop ----------------------------------------------------------------------
    def _rel(self, now_abs: int) -> int:
        return now_abs - (self.t0 or now_abs)

    def step(self) -> None:
        now_abs = self.clock.now_ns()
        if self.t0 is None:
            # Several avatars on a wall clock: time counts from the graph's start, the same
            # instant for every playback, so the tracks they send share one time axis.
            shared = self.exchange is not None and self.clock.mode != "lockstep" and self.graph_started_ns
            self.t0 = min(self.graph_started_ns, now_abs) if shared else now_abs
        if self.done and (self.exchange is None or not self.keeper or self.world_written):
            return
        self.now = now = now_abs - self.t0
        if self.exchange is not None and not self.done and self.world_session.others(self.world.avatar) is None:
            self.pending_ns = now              # lockstep: the frame waits for the others' tracks
            self.hold(("tracks", now))
            return
        self._frame(now)

    def _frame(self, now: int) -> None:
        """The frame at `now` (ns since the start)."""
        session = self.session
        if self.exchange is not None and self.done:   # the keeper stands; the others walk on
            self.world_session.measure()
            return self._try_end()
        if session.over(now):
            return self.finish(now / NS)
        if self.clock.mode != "lockstep":
            dropped = session.expire(now, self.answer_timeout_ns)
            if dropped is not None:
                self.log(f"no complete answer for segment {dropped} in time; retrying", "warning")
                self.answers.drop(dropped)
                for per_call in (self.sent_at, self.sent_ns, self.slack_at, self.budget_at):
                    per_call.pop(dropped, None)
        if self.exchange is not None:
            frame, request = self.world_session.tick(self.world.avatar, now, self.cmd)
        else:
            frame, request = session.tick(now, self.cmd)
        if self.await_cmd and self.clock.mode == "lockstep":
            self.hold(("cmd", now))
        pb = session.playback
        self.state_pub.publish(AvatarState(now, frame.q, frame.distance, session.progress, frame.flow.value,
                                           frame.queue_length, frame.colliding, pb.stats.collisions_shown,
                                           pb.stats.starvations))
        scene = session.world.scene
        if scene.moving:
            t = now / NS
            self.poses_pub.publish(ObstaclePoses(now, [ObstaclePose(scene.obstacles[i].name,
                                                                    scene.obstacles[i].pose_at(t))
                                                       for i in scene.moving]))
        if session.finished:
            return self.finish(now / NS)
        if request is None and self.exchange is not None:
            self._frame_done(now)
        if request is not None:
            segment = request.segment_id
            slack = session.tally.slack_s[-1]
            self.slack_at[segment] = slack
            self.sent_at[segment] = time.perf_counter()
            self.sent_ns[segment] = time.time_ns()
            self.answers.expect(segment)
            self.hold(("plan", segment))
            budget_s = self._budget_s(slack)
            if budget_s is not None:
                self.budget_at[segment] = budget_s
            deadline_ns = 0 if budget_s is None else time.time_ns() + int(budget_s * NS)
            self.request_pub.publish(request_message(request, now, deadline_ns))

    def _frame_done(self, after_ns: int) -> None:
        """Our frame at `after_ns` is shown and its plan (if any) in: our track after it,
        for the others to plan around next; the keeper measures what it can."""
        track, final = self.world_session.frame_done(after_ns).get(self.world.avatar) or \
            self.world_session.track_after(self.world.avatar, after_ns)
        self.track_pub.publish(track_message(track, after_ns, final))

    def _budget_s(self, slack_s: float) -> float | None:
        """Wall clock: the answer is needed before the queue runs dry, less the time to
        deliver and commit it (`delivery_s`), and never in less than `min_budget_s`,
        doubled for each call in a row that failed (a hard spot the avatar stands in is
        given the time to solve it; the work budget still bounds a call), up to half the
        answer timeout. Lockstep: none, so the work budget alone ends a call and runs
        repeat."""
        if self.clock.mode == "lockstep":
            return None
        floor = min(self.min_budget_s * 2 ** min(self.failures_in_row, 10), self.answer_timeout_ns / NS / 2)
        return max(slack_s - self.delivery_s, floor)

    def on_stop(self) -> None:
        if not self.done:  # stopped from outside (Ctrl-C): still leave a readable summary
            self.finish(self.now / NS, interrupted=True)
        if self.exchange is not None and self.keeper and not self.world_written:
            self._write_world(interrupted=True)   # what the avatars that finished said

    def finish(self, t_s: float, interrupted: bool = False) -> None:
        self.done = True
        pb = self.session.playback
        summary = self.session.summary(
            stuck_times=self.stuck_times, sim_time_s=t_s, wall_time_s=time.perf_counter() - self.wall0,
            extra={"clock": self.clock.mode, "timeouts": pb.stats.timeouts, "stale_answers": pb.stats.stale_answers,
                   "late_answers": self.late_answers if self.clock.mode != "lockstep" else None,
                   "late_answer_detail": self.late_detail,
                   "respawns": self.respawns, "interrupted": interrupted, "out": str(self.out_dir),
                   **({"avatar": self.world.avatar} if self.world.avatar else {})})
        text = json.dumps(summary, indent=2)
        (self.out_dir / "summary.json").write_text(text + "\n")
        self.summary_pub.publish(RunSummary(self.now, text))
        print(f"avatar {self.world.avatar}: " * bool(self.world.avatar) + format_summary(summary), flush=True)
        if self.exchange is not None:
            # Where we stand from now on, then what we did: the keeper ends the run.
            self.world_session.finish(self.world.avatar)
            self._publish_track(self.prev_ns)
            self.summaries_pub.publish(RunSummary(self.now, text))
            self.summaries.setdefault(self.world.avatar, summary)
            return self._try_end()
        if not interrupted:
            self.stop("run finished")


def main() -> None:
    run_node(PlaybackNode, "playback")


if __name__ == "__main__":
    main()
