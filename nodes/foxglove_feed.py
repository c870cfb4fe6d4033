"""What the foxglove node runs (not a node itself): its Foxglove channels, what a late
client must get, and each avatar's topics turned into scene updates
(:mod:`ctroad.render.foxglove_scene`).

:mod:`ctroad.nodes.foxglove` (its docstring lists the topics) loads this module in its
setup, since it needs foxglove-sdk: it hands :class:`AvatarFeed` its subscriptions and
calls :class:`Live` from its one thread; only the SDK's server listener runs in the
SDK's own thread, and it only marks a topic due (:class:`Latest`).
"""
from __future__ import annotations

import dataclasses
import threading
import time
from typing import Callable

import foxglove
import numpy as np
from foxglove import Channel
from foxglove.channels import SceneUpdateChannel
from foxglove.messages import SceneUpdate
from foxglove.websocket import ServerListener

from ctroad import CtroadError
from ctroad.avatar.walk_cycle import leg_angles
from ctroad.messages.avatar import (AVATAR_STATE, GROUP_TOPICS, PLAN_REQUEST, PLAN_ROOT, SCENE, AvatarState,
                                    GroupPlan, ObstaclePoses, PlanRequest, RootPlan, SceneInfo)
from ctroad.messages.topics import Topic
from ctroad.messages.viewer import PLAN_LATENCY, PlanLatency
from ctroad.params import Params
from ctroad.runtime.refusals import MessageRefused
from ctroad.scene.model import Scene, load_scene
from ctroad.session.protocol import SegmentAnswers
from ctroad.session.wire import group_from_message, root_from_message
from ctroad.session.world import avatar_skeleton
from ctroad.units import NS
from ctroad.render.foxglove_scene import AvatarPainter, obstacle_entity, scene_entities

#: Key frames kept per avatar beyond the queue (answers playback did not commit all of).
KEEP_FRAMES = 2048

LATENCY_SCHEMA = {"type": "object", "title": "ctroad.PlanLatency", "properties": {
    "segment": {"type": "integer"}, "success": {"type": "boolean"},
    "latency_ms": {"type": "number"}, "slack_ms": {"type": "number"}, "run_time_s": {"type": "number"}}}
STATE_SCHEMA = {"type": "object", "title": "ctroad.AvatarState", "properties": {
    "run_time_s": {"type": "number"}, "distance_m": {"type": "number"}, "progress_m": {"type": "number"},
    "flow": {"type": "string"}, "queue_length": {"type": "integer"}, "colliding": {"type": "boolean"},
    "collisions_shown": {"type": "integer"}, "starvations": {"type": "integer"}}}


def in_namespace(namespace: str, topic: Topic) -> Topic:
    """`topic` as another avatar's namespace has it on the wire (``/a0/avatar/state``)."""
    return dataclasses.replace(topic, name=f"/{namespace}{topic.name}") if namespace else topic


class Latest:
    """Channels whose last message a client that subscribes later must get (the scene,
    the key frames, the path): kept, and sent again when someone subscribes."""

    def __init__(self) -> None:
        self.last: dict[str, tuple] = {}    # topic -> (channel, message)
        self.due: set[str] = set()
        self.lock = threading.Lock()

    def keep(self, channel, message) -> None:
        self.last[channel.topic()] = (channel, message)

    def subscribed(self, topic: str) -> None:     # from the SDK's thread
        with self.lock:
            self.due.add(topic)

    def take_due(self) -> list[tuple]:
        with self.lock:
            due, self.due = self.due, set()
        return [self.last[t] for t in due if t in self.last]


class _Listener(ServerListener):
    """The SDK's server listener: a subscription marks that topic's last message due
    (the protocol's other callbacks keep the SDK's defaults)."""

    def __init__(self, latest: "Latest") -> None:
        self.latest = latest

    def on_subscribe(self, client, channel) -> None:
        self.latest.subscribed(channel.topic)


class Live:
    """The server's side: the SDK context and server, the world's channel
    (``/scene/entities``), what a late client must get, and what was sent."""

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz      # an avatar's body at most this often
        self.context = foxglove.Context()
        self.latest = Latest()
        self.sent = 0
        self.scene_channel = SceneUpdateChannel("/scene/entities", context=self.context)
        self.scene: Scene | None = None
        self.server = None

    def serve(self, host: str, port: int) -> int:
        """Start serving on host:port (0: a free port); returns the port.

        Raises:
            CtroadError: the SDK could not serve there (a port in use, a bad address).
        """
        try:
            self.server = foxglove.start_server(name="ctroad", host=host, port=port, context=self.context,
                                                server_listener=_Listener(self.latest))
        except Exception as exc:   # the SDK raises its own kinds
            raise CtroadError(f"cannot serve Foxglove's protocol on {host}:{port}: {exc}") from None
        return self.server.port

    def stop(self) -> None:
        if self.server is not None:
            self.server.stop()

    def send(self, channel, message, keep: bool = False) -> None:
        """Log `message` on `channel` (a dict on a JSON channel), if anyone listens;
        `keep`: the channel's last message, for clients that subscribe later."""
        if keep:
            self.latest.keep(channel, message)
        if channel.has_sinks():
            channel.log(message)
            self.sent += 1

    def send_due(self) -> None:
        """What the clients that subscribed since the last call must get."""
        for channel, message in self.latest.take_due():
            channel.log(message)
            self.sent += 1

    def scene_known(self, scene: Scene) -> None:
        """The first avatar's scene is the world's: its obstacles, once (and to every
        client that subscribes later)."""
        if self.scene is None:
            self.scene = scene
            self.send(self.scene_channel, SceneUpdate(entities=scene_entities(scene, 0.0)), keep=True)

    def on_obstacles(self, msg: ObstaclePoses) -> None:
        """The moving obstacles where a frame shows them."""
        if self.scene is None or not self.scene_channel.has_sinks():
            return
        by_name = {ob.name: ob for ob in self.scene.obstacles}
        moved = [obstacle_entity(by_name[p.name], np.asarray(p.pose)) for p in msg.obstacles if p.name in by_name]
        if moved:
            self.send(self.scene_channel, SceneUpdate(entities=moved))


class AvatarFeed:
    """One avatar's topics in (`subscribe(topic, callback)`: the node's), its Foxglove
    channels out. `name`: the avatar's namespace ("" for the only one); `shirt`: its
    colour."""

    def __init__(self, live: Live, subscribe: Callable, name: str, shirt: str):
        ctx, ns = live.context, f"/{name}" if name else ""
        self.live, self.name, self.shirt = live, name, shirt
        self.body = SceneUpdateChannel(f"{ns}/avatar/body", context=ctx)
        self.keyframes = SceneUpdateChannel(f"{ns}/avatar/keyframes", context=ctx)
        self.path = SceneUpdateChannel(f"{ns}/avatar/path", context=ctx)
        self.latency = Channel(f"{ns}/plan/latency", schema=LATENCY_SCHEMA, message_encoding="json", context=ctx)
        self.state = Channel(f"{ns}/avatar/state", schema=STATE_SCHEMA, message_encoding="json", context=ctx)
        self.painter: AvatarPainter | None = None
        self.answers = SegmentAnswers()
        self.requests: dict[int, PlanRequest] = {}
        self.frames: dict[int, np.ndarray] = {}      # key frame time (ns) -> full configuration (D,)
        self.shown: tuple = ()                        # the key frames ahead last sent
        self.next_body = 0.0
        subscribe(in_namespace(name, SCENE), self.on_scene)
        subscribe(in_namespace(name, AVATAR_STATE), self.on_state)
        subscribe(in_namespace(name, PLAN_REQUEST), self.on_request)
        subscribe(in_namespace(name, PLAN_ROOT), self.on_root)
        for topic in GROUP_TOPICS.values():
            subscribe(in_namespace(name, topic), self.on_group)
        subscribe(in_namespace(name, PLAN_LATENCY), self.on_latency)

    # -- the run's settings ---------------------------------------------------------------
    def on_scene(self, msg: SceneInfo) -> None:
        if self.painter is not None:
            return
        try:
            scene = load_scene(msg.path)
            if self.name:
                scene = scene.for_avatar(self.name)
            skeleton = avatar_skeleton(Params().with_overrides(msg.params_json or None))
        except (CtroadError, KeyError, ValueError) as exc:   # keep waiting for a /scene we can draw
            raise MessageRefused("scene not readable", str(exc)) from None
        self.painter = AvatarPainter(skeleton, scene, name=self.name, shirt=self.shirt)
        self.painter.checker.warm_up()   # the contacts' kernels load now, not at the first red frame
        self.live.scene_known(scene)

    def _configuration(self, q: np.ndarray, what: str) -> np.ndarray:
        """A received configuration, refused when it is not the avatar's length."""
        d = len(self.painter.skeleton.dof_index)
        if len(q) != d:
            raise MessageRefused(f"{what} of the wrong length", f"{len(q)} values, the skeleton has {d} DOFs")
        return np.asarray(q, float)

    # -- every frame ----------------------------------------------------------------------
    def on_state(self, s: AvatarState) -> None:
        if self.painter is None:
            return
        q = self._configuration(s.q, "a shown configuration")
        t = s.stamp_ns / NS
        if self.state.has_sinks():
            self.live.send(self.state, {"run_time_s": t, "distance_m": s.distance, "progress_m": s.progress,
                                        "flow": s.flow, "queue_length": s.queue_length, "colliding": s.colliding,
                                        "collisions_shown": s.collisions_shown, "starvations": s.starvations})
        now, period = time.monotonic(), self.live.period_s
        # A quarter period early still counts: states come at the frame rate, with jitter.
        if self.body.has_sinks() and (now >= self.next_body - period / 4 or s.colliding):
            self.next_body = max(self.next_body + period, now - period / 4)
            self.live.send(self.body, self._update(self.painter.body(q, t, s.colliding)))
        if s.flow == "reset":    # the queue was flushed: what was ahead is gone
            self.frames = {k: q for k, q in self.frames.items() if k <= s.stamp_ns}
        ahead = sorted(k for k in self.frames if k > s.stamp_ns)[:s.queue_length]
        if tuple(ahead) != self.shown:
            self.shown = tuple(ahead)
            entity = self.painter.ghosts([self.frames[k] for k in ahead])
            self.live.send(self.keyframes, self._update(entity), keep=True)

    # -- the plans ------------------------------------------------------------------------
    def on_request(self, msg: PlanRequest) -> None:
        if self.painter is not None:
            self._configuration(msg.start, "a request's start")
        self.answers.expect(msg.segment)
        self.requests[msg.segment] = msg
        for old in sorted(self.requests)[:-8]:
            self.requests.pop(old)

    def on_root(self, msg: RootPlan) -> None:
        if self.painter is None:
            return
        if msg.success and len(msg.poses):
            self.live.send(self.path, self._update(self.painter.path(msg.poses)), keep=True)
        self._decided(msg.segment, self.answers.add_root(msg.segment,
                                                         root_from_message(msg, self.painter.skeleton).plan))

    def on_group(self, msg: GroupPlan) -> None:
        if self.painter is None:
            return
        self._decided(msg.segment, self.answers.add_group(msg.segment, msg.group, msg.attempt,
                                                          group_from_message(msg, self.painter.skeleton)))

    def _decided(self, segment: int, plan) -> None:
        """A segment the protocol decided: its key frames, full configurations, by time."""
        if plan is None:
            return
        req = self.requests.pop(segment, None)
        if req is None or not plan.success or len(req.start) != len(self.painter.skeleton.dof_index):
            return    # (a request that came before the scene was not checked)
        sk = self.painter.skeleton
        k = len(plan.distances) - 1
        qs = np.repeat(np.asarray(req.start, float)[None, :], k, axis=0)
        for group, frames in plan.frames.items():
            qs[:, sk.group_slice(group)] = frames
        qs[:, sk.group_slice("legs")] = leg_angles(sk, np.asarray(plan.distances[1:], float))
        for t_ns, q in zip(req.times_ns[1:k + 1].tolist(), qs):
            self.frames[int(t_ns)] = q
        for old in sorted(self.frames)[:-KEEP_FRAMES]:
            del self.frames[old]

    def on_latency(self, m: PlanLatency) -> None:
        if self.latency.has_sinks():
            self.live.send(self.latency, {"segment": m.segment, "success": m.success, "latency_ms": m.latency_ms,
                                          "slack_ms": m.slack_ms, "run_time_s": m.stamp_ns / NS})

    @staticmethod
    def _update(entity) -> SceneUpdate:
        return SceneUpdate(entities=[entity])


