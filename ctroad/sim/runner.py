"""One pass test, in one process, deterministically: ``ctroad run``.

A synchronous driver of the session (:mod:`ctroad.session`): the clock is simulated,
ticking at ``frame_rate``; a plan the session asks for is computed at once by the
in-process planners (:class:`ctroad.session.protocol.SegmentPlanner`) and answered in
the same tick (zero planning latency in simulated time, as the process graph's
lockstep clock has it). So a run depends only on the scene, the queue size, the
seed, the planner and the parameters, and its ``keyframes_sha256`` is its
fingerprint.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

from ctroad.avatar.skeleton import Skeleton
from ctroad.params import Params
from ctroad.planning import registry
from ctroad.planning.global_planner import Command
from ctroad.playback.loop import ShownFrame
from ctroad.scene.model import Scene
from ctroad.session import Session, World
from ctroad.session.protocol import SegmentPlanner
from ctroad.sim.driver import PassTestDriver
from ctroad.units import NS


@dataclass
class RunRecord:
    summary: dict
    frames: list[ShownFrame] = field(default_factory=list)  # kept when asked (tests, rendering)
    history: list = field(default_factory=list)  # (KeyFrame, "reset" | "commit"), kept when asked
    call_latencies_s: list[float] = field(default_factory=list)
    call_checks: list[int] = field(default_factory=list)


def run_pass_test(scene: str | Scene, queue_size: int, seed: int, planner: str = "ctroadmap", *,
                  params: Params | None = None, keep_frames: bool = False, guard: bool | None = None,
                  skeleton: Skeleton | None = None, max_time_s: float | None = None, driver=None,
                  stop_at_finish: bool = True, on_call=None) -> RunRecord:
    """One run. `driver` defaults to the paper's pass-test user; a ScriptedDriver
    plays a timeline instead. `on_call(t_s, plan, latency_s)` sees every call."""
    world = World.build(scene, params or Params(), skeleton=skeleton)
    specs = registry.specs(planner)  # fails early, listing the known names
    session = Session(world, queue_size, seed, planner, specs, guard=guard, stop_at_finish=stop_at_finish,
                      time_limit_s=max_time_s, keep_history=keep_frames)
    planners = SegmentPlanner(world, lambda: registry.create(planner), seed=seed)
    driver = driver if driver is not None else PassTestDriver(world.params)
    dt_ns = int(round(NS / world.params.frame_rate))
    record = RunRecord(summary={})
    wall0 = time.perf_counter()
    tick = 0
    # The command used at a frame answers the previous frame's state, exactly as the
    # input node answers /avatar/state in the process graph.
    cmd = Command()
    while not session.over(tick * dt_ns):
        now_ns = tick * dt_ns
        frame, request = session.tick(now_ns, cmd)
        if keep_frames:
            record.frames.append(frame)
        if session.finished:
            break
        if request is not None:
            t0 = time.perf_counter()
            plan = planners.plan(request)
            latency_s = time.perf_counter() - t0
            if on_call is not None:
                on_call(now_ns / NS, plan, latency_s)
            session.answer(plan, now_ns, latency_s)
        cmd = driver.command(now_ns / NS, session.progress)
        tick += 1
    record.history = session.playback.queue.history or []
    record.call_latencies_s = session.tally.call_latencies_s
    record.call_checks = session.tally.call_checks
    record.summary = session.summary(
        stuck_times=driver.stuck_times, sim_time_s=tick * dt_ns / NS, wall_time_s=time.perf_counter() - wall0,
        extra={"graph_vertices": {g: gp.graph.size for g, gp in planners.groups.items()},
               "vertices_added": {g: gp.graph.total_added for g, gp in planners.groups.items()}})
    return record
