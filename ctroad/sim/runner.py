"""One pass test, in one process, deterministically: ``ctroad run``.

:func:`run_pass_test` runs one avatar; :func:`run_avatars` every avatar of a scene with
several, in one world (each a :class:`Walker`: its session, planners and user).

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

from ctroad import CtroadError
from ctroad.avatar.skeleton import Skeleton
from ctroad.collision.meter import AvatarContacts
from ctroad.params import Params
from ctroad.planning import registry
from ctroad.planning.global_planner import Command
from ctroad.playback.loop import ShownFrame
from ctroad.scene.model import Scene, load_scene
from ctroad.session import Session, World
from ctroad.session.avatars import standing, world_summary
from ctroad.session.world import avatar_worlds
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


class Walker:
    """One avatar of an in-process run: its session, its planners and its user."""

    def __init__(self, name: str, world: World, queue_size: int, seed: int, planner: str, *, guard, driver,
                 stop_at_finish: bool, max_time_s: float | None, keep_frames: bool, on_call=None,
                 planner_options: dict | None = None):
        self.name = name
        options = dict(planner_options or {})
        specs = registry.specs(planner, **options)  # fails early, listing the known names
        self.session = Session(world, queue_size, seed, planner, specs, guard=guard, stop_at_finish=stop_at_finish,
                               time_limit_s=max_time_s, keep_history=keep_frames)
        self.planners = SegmentPlanner(world, lambda: registry.create(planner, **options), seed=seed)
        # The compiled kernels load (or, on a fresh machine, compile) now, as the nodes'
        # do before a graph starts: not in the first call, whose latency is counted.
        world.checker.warm_up()
        self.driver = driver if driver is not None else PassTestDriver(world.params)
        self.record = RunRecord(summary={})
        self.keep_frames = keep_frames
        self.on_call = on_call
        # The command used at a frame answers the previous frame's state, exactly as the
        # input node answers /avatar/state in the process graph.
        self.cmd = Command()
        self.last: ShownFrame | None = None

    def tick(self, now_ns: int, others: tuple = ()) -> ShownFrame:
        session = self.session
        frame, request = session.tick(now_ns, self.cmd, others)
        self.last = frame
        if self.keep_frames:
            self.record.frames.append(frame)
        if session.finished:
            return frame
        if request is not None:
            t0 = time.perf_counter()
            plan = self.planners.plan(request)
            latency_s = time.perf_counter() - t0
            if self.on_call is not None:
                self.on_call(now_ns / NS, plan, latency_s)
            session.answer(plan, now_ns, latency_s)
        self.cmd = self.driver.command(now_ns / NS, session.progress)
        return frame

    def finish(self, sim_time_s: float, wall_time_s: float) -> RunRecord:
        session, record, planners = self.session, self.record, self.planners
        record.history = session.playback.queue.history or []
        record.call_latencies_s = session.tally.call_latencies_s
        record.call_checks = session.tally.call_checks
        record.summary = session.summary(
            stuck_times=self.driver.stuck_times, sim_time_s=sim_time_s, wall_time_s=wall_time_s,
            extra={"graph_vertices": {g: gp.graph.size for g, gp in planners.groups.items()},
                   "vertices_added": {g: gp.graph.total_added for g, gp in planners.groups.items()}})
        return record


def run_pass_test(scene: str | Scene, queue_size: int, seed: int, planner: str = "ctroadmap", *,
                  params: Params | None = None, keep_frames: bool = False, guard: bool | None = None,
                  skeleton: Skeleton | None = None, max_time_s: float | None = None, driver=None,
                  stop_at_finish: bool = True, on_call=None, planner_options: dict | None = None) -> RunRecord:
    """One run. `driver` defaults to the paper's pass-test user; a ScriptedDriver
    plays a timeline instead. `on_call(t_s, plan, latency_s)` sees every call.
    `planner_options`: keyword options of the planner's constructor (e.g.
    ``{"reuse": False}`` for ``ctroadmap``)."""
    world = World.build(scene, params or Params(), skeleton=skeleton)   # refuses a scene with several avatars
    walker = Walker("avatar", world, queue_size, seed, planner, guard=guard, driver=driver,
                    stop_at_finish=stop_at_finish, max_time_s=max_time_s, keep_frames=keep_frames, on_call=on_call,
                    planner_options=planner_options)
    dt_ns = int(round(NS / world.params.frame_rate))
    wall0 = time.perf_counter()
    tick = 0
    while not walker.session.over(tick * dt_ns):
        walker.tick(tick * dt_ns)
        if walker.session.finished:
            break
        tick += 1
    return walker.finish(tick * dt_ns / NS, time.perf_counter() - wall0)


@dataclass
class WorldRecord:
    """A run of several avatars: each one's record (by name), and the world's summary."""

    summary: dict
    avatars: dict[str, RunRecord]


def run_avatars(scene: str | Scene, queue_size: int, seed: int, planner: str = "ctroadmap", *,
                params: Params | None = None, keep_frames: bool = False, guard: bool | None = None,
                max_time_s: float | None = None) -> WorldRecord:
    """The pass test of every avatar of a scene with several, in one world, in one
    process. Every tick each avatar in the scene's order shows its frame and plans
    what it asks for against the others' tracks as they were after the tick before
    (what the process graph's avatars have heard from each other by then); an avatar
    past its finish line stands there. Deterministic, like :func:`run_pass_test`.

    Raises:
        CtroadError: a scene without avatars, or avatars that touch where they start.
    """
    params = params or Params()
    base = scene if isinstance(scene, Scene) else load_scene(scene)
    if not base.avatars:
        raise CtroadError(f"scene {base.name!r} has no avatars (run it with run_pass_test, ctroad run)")
    walkers = [Walker(name, world, queue_size, seed, planner, guard=guard, driver=None, stop_at_finish=True,
                      max_time_s=max_time_s, keep_frames=keep_frames)
               for name, world in avatar_worlds(base, params).items()]   # checked to stand apart
    meter = AvatarContacts(walkers[0].session.world.skeleton)
    dt_ns = int(round(NS / params.frame_rate))
    wall0 = time.perf_counter()
    tick = 0
    tracks = {w.name: w.session.track(w.name, 0) for w in walkers}
    while not all(w.session.finished or w.session.over(tick * dt_ns) for w in walkers):
        now_ns = tick * dt_ns
        for w in walkers:
            if not w.session.finished:
                w.tick(now_ns, tuple(t for n, t in tracks.items() if n != w.name))
        tracks = {w.name: w.session.track(w.name, now_ns) if not w.session.finished else
                  standing(w.name, now_ns, w.last.q, w.last.distance) for w in walkers}
        meter.check(now_ns, {w.name: w.last for w in walkers})
        tick += 1
    wall = time.perf_counter() - wall0
    records = {w.name: w.finish(tick * dt_ns / NS, wall) for w in walkers}
    summary = world_summary({n: r.summary for n, r in records.items()}, scene=base.name, queue_size=queue_size,
                            seed=seed, planner=planner, contacts=meter, sim_time_s=tick * dt_ns / NS,
                            wall_time_s=wall)
    return WorldRecord(summary, records)
