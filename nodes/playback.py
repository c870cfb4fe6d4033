"""playback: the key-frame queue and the paper's control loop (flows A, B, C).

Every frame (a timer at ``frame_rate``): apply the latest /cmd, show the interpolated,
collision-checked configuration on /avatar/state, and ask for a plan on /plan/request
when one is due. Answers on /plan/root, /plan/waist, /plan/hl, /plan/hr are gathered
per segment; a segment is committed only when all four groups answered it and
succeeded; stale or partial answers are dropped. The run ends at the finish line or
the scene's time limit: the node writes ``summary.json`` into ``out``, publishes
/run/summary, prints the summary and stops (the launch file marks it required, so the
graph stops with it).

Parameters: scene, queue_size (5), seed (0), planner ("ctroadmap"), params (JSON
overrides, ""), out ("": runs/<timestamp>), await_cmd (false: in lockstep, hold each
frame until the input node answered it), answer_timeout_s (2.0, wall clock only: a
request unanswered this long — a planner died — is abandoned and retried), endless
(false: true for interactive use, no finish line and no time limit).
"""
from __future__ import annotations

import json
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from ctroad.messages.avatar import (AVATAR_STATE, CMD, PLAN_HL, PLAN_HR, PLAN_REQUEST, PLAN_ROOT, PLAN_WAIST,
                                    RUN_SUMMARY, SCENE, AvatarState, Cmd, GroupPlan, PlanRequest, RootPlan,
                                    RunSummary, SceneInfo)
from ctroad.messages.viewer import PLAN_LATENCY, PlanLatency
from ctroad.motion.clips import load_clips
from ctroad.planning import registry
from ctroad.planning.base import PlanStats
from ctroad.planning.global_planner import Command, Lane
from ctroad.planning.segment import SegmentPlan, goal_functions
from ctroad.playback.loop import NS, Playback
from ctroad.runtime.node import Node, run_node
from ctroad.sim.runner import departure
from ctroad.sim.summary import RunTally, summarize
from ctroad.sim.world import World


def run_folder(out: str) -> Path:
    return Path(out) if out else Path("runs") / datetime.now().strftime("%Y%m%d-%H%M%S")


class PlaybackNode(Node):
    def setup(self) -> None:
        scene_arg = self.param("scene")
        overrides = self.param("params", "")
        self.world = w = World.build(scene_arg, overrides)
        self.queue_size = self.param("queue_size", 5)
        self.seed = self.param("seed", 0)
        self.planner = self.param("planner", "ctroadmap")
        self.await_cmd = self.param("await_cmd", False)
        self.answer_timeout_ns = int(self.param("answer_timeout_s", 2.0) * NS)
        # Interactive use: no finish line and no time limit; the summary is written at stop.
        self.endless = self.param("endless", False)
        self.out_dir = run_folder(self.param("out", ""))
        self.out_dir.mkdir(parents=True, exist_ok=True)
        local = registry.create(self.planner)
        self.guard = not local.specs.plays_unchecked
        sk = w.skeleton
        self.goals = goal_functions(sk, load_clips())
        start = np.zeros(len(sk.dof_index))
        start[sk.group_slice("root")] = w.scene.start
        for g, goal in self.goals.items():
            start[sk.group_slice(g)] = goal.sample(np.zeros(1), np.zeros(1))[0]
        self.pb = Playback(sk, w.checker, w.params, self.queue_size, start=start,
                           lane=Lane(w.scene.start[:2].copy(), float(w.scene.start[2])), guard=self.guard,
                           lookahead_frames=local.specs.lookahead_frames,
                           adaptive_lookahead=local.specs.adaptive_lookahead)
        self.tally = RunTally()
        self.cmd = Command()
        self.stuck_times = 0
        self.t0: int | None = None
        self.now = 0
        self.answers: dict[int, dict] = {}
        self.sent_at: dict[int, float] = {}
        self.slack_at: dict[int, float] = {}  # per call, for /plan/latency (the live viewer's plot)
        self.passed_at: float | None = None
        self.wall0 = time.perf_counter()
        self.done = False
        self.state_pub = self.publisher(AVATAR_STATE)
        self.request_pub = self.publisher(PLAN_REQUEST)
        self.summary_pub = self.publisher(RUN_SUMMARY)
        self.latency_pub = self.publisher(PLAN_LATENCY)
        scene_path = Path(w.scene.source) if w.scene.source else None
        self.publisher(SCENE).publish(SceneInfo(
            w.scene.name, str(scene_path or scene_arg), scene_path.read_text() if scene_path else "",
            self.queue_size, self.seed, self.planner, json.dumps(w.params.to_dict()), str(self.out_dir)))
        self.subscribe(CMD, self.on_cmd)
        self.subscribe(PLAN_ROOT, self.on_root)
        for t in (PLAN_WAIST, PLAN_HL, PLAN_HR):
            self.subscribe(t, self.on_group)
        self.create_timer(int(round(NS / w.params.frame_rate)), self.step)

    # -- inputs ------------------------------------------------------------------------
    def on_cmd(self, msg: Cmd) -> None:
        self.cmd = Command(msg.speed, msg.turn)
        self.stuck_times = msg.stuck_times
        self.release(("cmd", msg.stamp_ns))

    def on_root(self, msg: RootPlan) -> None:
        entry = self._entry(msg.segment)
        if entry is None:
            return
        self.tally.root_checks += msg.checks
        entry["root"] = msg
        self._complete(msg.segment)

    def on_group(self, msg: GroupPlan) -> None:
        entry = self._entry(msg.segment)
        if entry is None:
            return
        entry[msg.group] = msg
        self._complete(msg.segment)

    def _entry(self, segment: int) -> dict | None:
        return self.answers.get(segment)

    def _complete(self, segment: int) -> None:
        """Commit or fail the segment once its answers are all in."""
        e = self.answers[segment]
        root = e.get("root")
        if root is None:
            return
        failed = not root.success
        if not failed and "waist" in e and not e["waist"].success:
            failed = True
        elif not failed and not ("waist" in e and "hl" in e and "hr" in e):
            return  # still waiting (both arms always answer once the waist succeeded)
        del self.answers[segment]
        plan = SegmentPlan(segment, False)
        plan.root_checks = root.checks
        if not failed and all(e[g].success for g in ("hl", "hr")):
            plan.success = True
            plan.distances = np.asarray(root.distances, float)
            plan.frames = {"root": np.asarray(root.poses, float)[1:]}
            for g in ("waist", "hl", "hr"):
                plan.frames[g] = np.asarray(e[g].keyframes, float)
        plan.stats = {g: PlanStats(e[g].expanded, e[g].checks, e[g].added, e[g].elapsed_s, e[g].budget_exhausted)
                      for g in ("waist", "hl", "hr") if g in e}
        self.tally.call_latencies_s.append(time.perf_counter() - self.sent_at.pop(segment, time.perf_counter()))
        self.tally.call_checks.append(sum(s.checks for s in plan.stats.values()))
        self.latency_pub.publish(PlanLatency(self.now, segment, plan.success, self.tally.call_latencies_s[-1] * 1e3,
                                             self.slack_at.pop(segment, 0.0) * 1e3))
        self.pb.on_plan(plan, self.now if self.clock.mode == "lockstep" else self._rel(self.clock.now_ns()))
        self.release(("plan", segment))

    # -- the loop ----------------------------------------------------------------------
    def _rel(self, now_abs: int) -> int:
        return now_abs - (self.t0 or now_abs)

    def step(self) -> None:
        if self.done:
            return
        now_abs = self.clock.now_ns()
        if self.t0 is None:
            self.t0 = now_abs
        self.now = now = now_abs - self.t0
        w, pb = self.world, self.pb
        t_s = now / NS
        if t_s > w.scene.time_limit_s + 1e-9 and not self.endless:
            return self.finish(t_s)
        out = pb.outstanding
        if out is not None and self.clock.mode != "lockstep" and now - out.times_s[0] * NS > self.answer_timeout_ns:
            self.log(f"no complete answer for segment {out.segment_id} in time; retrying", "warning")
            self.answers.pop(out.segment_id, None)
            pb.abandon(now)
        pb.command(now, self.cmd)
        waiting = pb.outstanding is not None
        dry0 = pb.stats.starvations
        frame = pb.show(now)
        if pb.stats.starvations > dry0 and waiting:
            self.tally.latency_starvations += 1
        self.tally.departure.append(departure(w.skeleton, self.goals, frame))
        root = frame.q[w.skeleton.group_slice("root")]
        progress = w.scene.progress(root[0], root[1])
        if self.await_cmd and self.clock.mode == "lockstep":
            self.hold(("cmd", now))
        self.state_pub.publish(AvatarState(now, frame.q, frame.distance, progress, frame.flow.value,
                                           frame.queue_length, frame.colliding, pb.stats.collisions_shown,
                                           pb.stats.starvations))
        if self.passed_at is None and w.scene.passed(root[0], root[1]):
            self.passed_at = t_s
            if not self.endless:
                return self.finish(t_s)
        req = pb.want_plan(now)
        if req is not None:
            self.tally.slack_s.append((pb.queue.tail.time_ns - now) / NS)
            self.slack_at[req.segment_id] = self.tally.slack_s[-1]
            self.answers[req.segment_id] = {}
            self.sent_at[req.segment_id] = time.perf_counter()
            self.hold(("plan", req.segment_id))
            self.request_pub.publish(PlanRequest(
                req.segment_id, now, req.start, req.start_distance,
                np.round(req.times_s * NS).astype(np.int64), req.command.speed, req.command.turn,
                np.asarray(req.lane.origin, float), float(req.lane.yaw)))

    def on_stop(self) -> None:
        if not self.done:  # stopped from outside (Ctrl-C): still leave a readable summary
            self.finish(self.now / NS, interrupted=True)

    def finish(self, t_s: float, interrupted: bool = False) -> None:
        self.done = True
        summary = summarize(
            scene=self.world.scene.name, queue_size=self.queue_size, seed=self.seed, planner=self.planner,
            guard=self.guard, params=self.world.params, pb=self.pb, tally=self.tally, passed_at=self.passed_at,
            stuck_times=self.stuck_times, sim_time_s=t_s, wall_time_s=time.perf_counter() - self.wall0,
            extra={"clock": self.clock.mode, "timeouts": self.pb.stats.timeouts, "stale_answers":
                   self.pb.stats.stale_answers, "interrupted": interrupted, "out": str(self.out_dir)})
        text = json.dumps(summary, indent=2)
        (self.out_dir / "summary.json").write_text(text + "\n")
        self.summary_pub.publish(RunSummary(self.now, text))
        from ctroad.cli.run_cmd import format_summary

        print(format_summary(summary), flush=True)
        if not interrupted:
            self.stop("run finished")


def main() -> None:
    run_node(PlaybackNode, "playback")


if __name__ == "__main__":
    main()
