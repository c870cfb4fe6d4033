"""viewer: the running avatar, live in a browser, driven with the keyboard.

Serves one page on loopback (``http://127.0.0.1:<port>/``, see
:mod:`ctroad.viewer.server`): the renderer's /render/frame pictures as MJPEG, a panel
with the clock, the flow, the queue's fill and a plot of each planning call's latency
against its slack (/plan/latency), and the arrow keys / WASD, which it publishes on
/cmd (source ``"viewer"``) at ``rate_hz`` like the terminal teleop.

Threads: the HTTP server runs in its own threads; only this node's thread touches the
bus. Incoming messages are put into latest-value slots (never a queue, never a wait
on a browser), and a timer reads the browser's latest command and publishes it while
a key is held, and a stop for ``release_s`` after, then nothing
(:mod:`ctroad.viewer.arbitration`: the newest active source wins, an idle one is
silent, so an open viewer never overrides ``ctroad teleop``). So a slow or vanished
browser costs the graph nothing, and closing the page stops nothing.

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

from ctroad.messages.avatar import (AVATAR_STATE, CMD, RENDER_FRAME, SCENE, AvatarState, Cmd, RenderedFrame,
                                    SceneInfo)
from ctroad.messages.viewer import PLAN_LATENCY, PlanLatency
from ctroad.runtime.node import Node, NodeError, run_node
from ctroad.runtime.parameters import Param, Parameters
from ctroad.units import NS
from ctroad.viewer.arbitration import ActiveSource
from ctroad.viewer.server import Hub, ViewerServer
from ctroad.viewer.slots import CommandSlot


def state_dict(s: AvatarState) -> dict:
    """The JSON the page shows (the configuration vector stays on the bus, but the root)."""
    return {"stamp_ns": s.stamp_ns, "distance": s.distance, "progress": s.progress, "flow": s.flow,
            "queue_length": s.queue_length, "colliding": s.colliding, "collisions_shown": s.collisions_shown,
            "starvations": s.starvations, "root": [float(v) for v in s.q[:3]]}


class ViewerNode(Node):
    PARAMETERS = Parameters(
        Param("port", 8765, ge=0, le=65535, doc="HTTP port on 127.0.0.1 (0 picks a free one)"),
        Param("rate_hz", 30.0, gt=0, le=1000, doc="how often the browser's command is published"),
        Param("hold_s", 0.6, gt=0, le=60, doc="a held key not re-sent for this long counts as released"),
        Param("release_s", 0.5, ge=0, le=60, doc="a stop is sent this long after the last key, then nothing"),
    )

    def setup(self) -> None:
        port = self.param("port")
        rate_hz = self.param("rate_hz")
        self.hub = Hub(command=CommandSlot(self.param("hold_s")))
        self.source = ActiveSource(self.param("release_s"))
        try:
            self.server = ViewerServer(self.hub, port).start()
        except OSError as exc:
            raise NodeError(f"cannot serve on 127.0.0.1:{port}: {exc.strerror or exc}") from None
        self.cmd_out = self.publisher(CMD)
        self.subscribe(SCENE, self.on_scene)
        self.subscribe(AVATAR_STATE, self.on_state)
        self.subscribe(RENDER_FRAME, self.on_frame)
        self.subscribe(PLAN_LATENCY, self.on_latency)
        self.create_timer(int(NS / rate_hz), self.publish_cmd)

    def on_start(self) -> None:
        # The one line a user needs; tests read the port from it too.
        self.log(f"open {self.server.url} in a browser (arrows/WASD drive, space stops)")

    def on_scene(self, msg: SceneInfo) -> None:
        self.hub.info = {"scene": msg.name, "queue_size": msg.queue_size, "planner": msg.planner}

    def on_state(self, s: AvatarState) -> None:
        self.hub.states.put(state_dict(s))

    def on_frame(self, f: RenderedFrame) -> None:
        self.hub.frames.put((f.stamp_ns, bytes(f.jpeg)))

    def on_latency(self, m: PlanLatency) -> None:
        self.hub.latency.append({"segment": m.segment, "success": m.success, "stamp_ns": m.stamp_ns,
                                 "latency_ms": m.latency_ms, "slack_ms": m.slack_ms})

    def publish_cmd(self) -> None:
        speed, turn = self.hub.command.get()
        now = self.clock.now_ns()
        if self.source.should_send(speed, turn, now / NS):   # idle: silent (arbitration)
            self.cmd_out.publish(Cmd(now, speed, turn, "viewer"))

    def on_stop(self) -> None:
        self.server.stop()


def main() -> None:
    run_node(ViewerNode, "viewer")


if __name__ == "__main__":
    main()
