"""One pass test, in one process, deterministically: ``ctroad run``.

The clock is simulated: playback ticks at ``frame_rate``; a plan requested in a
tick is computed at once and committed in the same tick (zero planning latency
in simulated time, as the lockstep clock of the process graph has it). So a run
depends only on the scene, the queue size, the seed, the planner and the
parameters, and its ``keyframes_sha256`` is its fingerprint.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from ctroad.avatar.skeleton import Skeleton, load_skeleton
from ctroad.collision.checker import CollisionChecker
from ctroad.params import Params
from ctroad.planning import registry
from ctroad.planning.global_planner import Command, Lane
from ctroad.planning.segment import SegmentPlanner
from ctroad.playback.loop import NS, Playback, ShownFrame
from ctroad.scene.model import Scene, load_scene
from ctroad.sim.driver import PassTestDriver
from ctroad.sim.summary import RunTally, summarize


@dataclass
class RunRecord:
    summary: dict
    frames: list[ShownFrame] = field(default_factory=list)  # kept when asked (tests, rendering)
    history: list = field(default_factory=list)  # (KeyFrame, "reset" | "commit"), kept when asked
    call_latencies_s: list[float] = field(default_factory=list)
    call_checks: list[int] = field(default_factory=list)


def initial_configuration(skeleton: Skeleton, scene: Scene, planner_core: SegmentPlanner) -> np.ndarray:
    """Standing at the start pose, arms at the swing's phase 0, waist upright."""
    q = np.zeros(len(skeleton.dof_index))
    q[skeleton.group_slice("root")] = scene.start
    for group, gp in planner_core.groups.items():
        q[skeleton.group_slice(group)] = gp.goal.sample(np.zeros(1), np.zeros(1))[0]
    return q


def departure(skeleton: Skeleton, goals: dict, frame: ShownFrame) -> float:
    """How far what is shown departs from the goal functions: the Euclidean distance
    (rad) of the waist's and both arms' values from their goals, summed over groups."""
    t = np.array([frame.time_ns / NS])
    d = np.array([frame.distance])
    return float(sum(np.linalg.norm(frame.q[skeleton.group_slice(g)] - goal.sample(t, d)[0])
                     for g, goal in goals.items()))


def run_pass_test(scene: str | Scene, queue_size: int, seed: int, planner: str = "ctroadmap", *,
                  params: Params | None = None, keep_frames: bool = False, guard: bool | None = None,
                  skeleton: Skeleton | None = None, max_time_s: float | None = None, driver=None,
                  stop_at_finish: bool = True, on_call=None) -> RunRecord:
    """One run. `driver` defaults to the paper's pass-test user; a ScriptedDriver
    plays a timeline instead. `on_call(t_s, plan, latency_s)` sees every call."""
    params = params or Params()
    scene = scene if isinstance(scene, Scene) else load_scene(scene)
    skeleton = skeleton or load_skeleton()
    registry.create(planner)  # fail early, listing the known names
    checker = CollisionChecker(skeleton, scene)
    core = SegmentPlanner(skeleton, checker, params, lambda: registry.create(planner), seed=seed)
    local = next(iter(core.groups.values())).planner
    guard = (not local.specs.plays_unchecked) if guard is None else guard
    start = initial_configuration(skeleton, scene, core)
    lane = Lane(scene.start[:2].copy(), float(scene.start[2]))
    pb = Playback(skeleton, checker, params, queue_size, start=start, lane=lane, guard=guard,
                  lookahead_frames=local.specs.lookahead_frames,
                  adaptive_lookahead=local.specs.adaptive_lookahead, keep_history=keep_frames)
    driver = driver if driver is not None else PassTestDriver(params)
    dt_ns = int(round(NS / params.frame_rate))
    limit_s = scene.time_limit_s if max_time_s is None else max_time_s
    record = RunRecord(summary={})
    passed_at = None
    tally = RunTally()
    progress = 0.0
    goals = {g: gp.goal for g, gp in core.groups.items()}
    wall0 = time.perf_counter()
    tick = 0
    # The command used at a frame answers the previous frame's state, exactly as the
    # input node answers /avatar/state in the process graph.
    cmd = Command()
    while True:
        now_ns = tick * dt_ns
        t_s = now_ns / NS
        if t_s > limit_s + 1e-9:
            break
        pb.command(now_ns, cmd)
        frame = pb.show(now_ns)
        tally.departure.append(departure(skeleton, goals, frame))
        if keep_frames:
            record.frames.append(frame)
        root = frame.q[skeleton.group_slice("root")]
        progress = scene.progress(root[0], root[1])
        if passed_at is None and scene.passed(root[0], root[1]):
            passed_at = t_s
            if stop_at_finish:
                break
        req = pb.want_plan(now_ns)
        if req is not None:
            t0 = time.perf_counter()
            plan = core.plan(req)
            record.call_latencies_s.append(time.perf_counter() - t0)
            if on_call is not None:
                on_call(t_s, plan, record.call_latencies_s[-1])
            record.call_checks.append(sum(s.checks for s in plan.stats.values()))
            tally.root_checks += plan.root_checks
            tally.slack_s.append((pb.queue.tail.time_ns - now_ns) / NS)
            pb.on_plan(plan, now_ns)
        cmd = driver.command(t_s, progress)
        tick += 1
    record.history = pb.queue.history or []
    tally.call_latencies_s = record.call_latencies_s
    tally.call_checks = record.call_checks
    record.summary = summarize(
        scene=scene.name, queue_size=queue_size, seed=seed, planner=planner, guard=guard, params=params, pb=pb,
        tally=tally, passed_at=passed_at, stuck_times=driver.stuck_times, sim_time_s=tick * dt_ns / NS,
        wall_time_s=time.perf_counter() - wall0,
        extra={"graph_vertices": {g: gp.graph.size for g, gp in core.groups.items()},
               "vertices_added": {g: gp.graph.total_added for g, gp in core.groups.items()}})
    return record
