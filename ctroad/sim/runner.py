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
from ctroad.params import Params
from ctroad.planning import registry
from ctroad.planning.global_planner import Command
from ctroad.playback.loop import ShownFrame
from ctroad.scene.model import Scene, load_scene
from ctroad.session.protocol import SegmentPlanner
from ctroad.session.session import Session
from ctroad.session.world import World, avatar_worlds
from ctroad.session.world_session import WorldSession
from ctroad.sim.driver import PassTestDriver
from ctroad.units import NS


@dataclass
class RunRecord:
    summary: dict
    frames: list[ShownFrame] = field(default_factory=list)  # kept when asked (tests, rendering)
    history: list = field(default_factory=list)  # (KeyFrame, "reset" | "commit"), kept when asked
    call_latencies_s: list[float] = field(default_factory=list)
    call_checks: list[int] = field(default_factory=list)
    timings: dict = field(default_factory=dict)     # where the wall time went (Timings)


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

    def plan(self, world: WorldSession, request, now_ns: int, timings: "Timings") -> None:
        """Plan `request` at once, in process, and hand the answer to the world."""
        t0 = time.perf_counter()
        plan = self.planners.plan(request)
        latency_s = time.perf_counter() - t0
        timings.add_call(plan, latency_s)
        if self.on_call is not None:
            self.on_call(now_ns / NS, plan, latency_s)
        world.answer(self.name, plan, now_ns, latency_s)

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


@dataclass
class Timings:
    """Where an in-process run's wall time went (s): the global planner, the local
    planners, the rest of the planning calls (the segment protocol), the playback guard,
    the exchange of tracks and the meter, and everything else (each avatar's frame:
    flows A, B, C, its tally)."""

    global_planner_s: float = 0.0
    local_planners_s: float = 0.0
    protocol_s: float = 0.0
    guard_s: float = 0.0
    exchange_s: float = 0.0
    frames_s: float = 0.0

    def add_call(self, plan, latency_s: float) -> None:
        local = sum(s.elapsed_s for s in plan.stats.values())
        self.global_planner_s += plan.root_elapsed_s
        self.local_planners_s += local
        self.protocol_s += max(latency_s - local - plan.root_elapsed_s, 0.0)

    def as_dict(self) -> dict:
        return {k: round(v, 4) for k, v in self.__dict__.items()}


def _run_world(world: WorldSession, walkers: dict[str, Walker], dt_ns: int) -> tuple[int, float, Timings]:
    """Drive `world` frame by frame until every avatar's run has ended: each due
    avatar in the scene's order shows its frame and plans what it asks for at once;
    then the tracks are exchanged and the frame measured. Returns the tick at which
    every run had ended, the wall time and where it went."""
    timings = Timings()
    wall0 = time.perf_counter()
    tick = 0
    while True:
        now_ns = tick * dt_ns
        for name, w in walkers.items():
            if not world.avatars[name].done and w.session.over(now_ns):
                world.finish(name)
        if world.all_done:
            break
        for name in world.due(now_ns):
            w = walkers[name]
            t0 = time.perf_counter()
            guard0 = w.session.playback.stats.guard_s
            frame, request = world.tick(name, now_ns, w.cmd)
            if w.keep_frames:
                w.record.frames.append(frame)
            timings.guard_s += w.session.playback.stats.guard_s - guard0
            timings.frames_s += time.perf_counter() - t0 - (w.session.playback.stats.guard_s - guard0)
            if w.session.finished:
                world.finish(name)
                continue
            if request is not None:
                w.plan(world, request, now_ns, timings)
            w.cmd = w.driver.command(now_ns / NS, w.session.progress)
        t0 = time.perf_counter()
        world.frame_done(now_ns)
        timings.exchange_s += time.perf_counter() - t0
        tick += 1
    return tick, time.perf_counter() - wall0, timings


def run_pass_test(scene: str | Scene, queue_size: int, seed: int, planner: str = "ctroadmap", *,
                  params: Params | None = None, keep_frames: bool = False, guard: bool | None = None,
                  skeleton: Skeleton | None = None, max_time_s: float | None = None, driver=None,
                  stop_at_finish: bool = True, on_call=None, planner_options: dict | None = None) -> RunRecord:
    """One run: a world of one avatar. `driver` defaults to the paper's pass-test user;
    a ScriptedDriver plays a timeline instead. `on_call(t_s, plan, latency_s)` sees every
    call. `planner_options`: keyword options of the planner's constructor (e.g.
    ``{"reuse": False}`` for ``ctroadmap``)."""
    world = World.build(scene, params or Params(), skeleton=skeleton)   # refuses a scene with several avatars
    walker = Walker("avatar", world, queue_size, seed, planner, guard=guard, driver=driver,
                    stop_at_finish=stop_at_finish, max_time_s=max_time_s, keep_frames=keep_frames, on_call=on_call,
                    planner_options=planner_options)
    dt_ns = int(round(NS / world.params.frame_rate))
    session = WorldSession({"avatar": walker.session}, ("avatar",), measure=False)
    tick, wall, timings = _run_world(session, {"avatar": walker}, dt_ns)
    # the run's time: the frame at the finish line, or the first one past the time limit
    end_ns = session.avatars["avatar"].prev_ns if walker.session.finished else tick * dt_ns
    record = walker.finish(end_ns / NS, wall)
    record.timings = timings.as_dict()
    return record


@dataclass
class WorldRecord:
    """A run of several avatars: each one's record (by name), the world's summary and
    where its wall time went (:class:`Timings`)."""

    summary: dict
    avatars: dict[str, RunRecord]
    timings: dict = field(default_factory=dict)


def run_avatars(scene: str | Scene, queue_size: int, seed: int, planner: str = "ctroadmap", *,
                params: Params | None = None, keep_frames: bool = False, guard: bool | None = None,
                max_time_s: float | None = None) -> WorldRecord:
    """The pass test of every avatar of a scene with several, in one world, in one
    process (:class:`~ctroad.session.world_session.WorldSession`). Every tick each
    avatar in the scene's order shows its frame and plans what it asks for against the
    others' tracks as they were after the tick before (what the process graph's avatars
    have heard from each other by then); an avatar past its finish line stands there.
    Deterministic, like :func:`run_pass_test`.

    Raises:
        CtroadError: a scene without avatars, or avatars that touch where they start.
    """
    params = params or Params()
    base = scene if isinstance(scene, Scene) else load_scene(scene)
    if not base.avatars:
        raise CtroadError(f"scene {base.name!r} has no avatars (run it with run_pass_test, ctroad run)")
    walkers = {name: Walker(name, world, queue_size, seed, planner, guard=guard, driver=None, stop_at_finish=True,
                            max_time_s=max_time_s, keep_frames=keep_frames)
               for name, world in avatar_worlds(base, params).items()}   # checked to stand apart
    world = WorldSession({n: w.session for n, w in walkers.items()}, base.avatar_names)
    dt_ns = int(round(NS / params.frame_rate))
    tick, wall, timings = _run_world(world, walkers, dt_ns)
    sim = tick * dt_ns / NS
    records = {name: w.finish(sim, wall) for name, w in walkers.items()}
    summary = world.summary({n: r.summary for n, r in records.items()}, scene=base.name, queue_size=queue_size,
                            seed=seed, planner=planner, sim_time_s=sim, wall_time_s=wall)
    return WorldRecord(summary, records, timings.as_dict())
