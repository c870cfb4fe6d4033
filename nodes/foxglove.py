"""foxglove: the running graph, live in Foxglove (its WebSocket protocol, foxglove-sdk).

Open Foxglove (app.foxglove.dev or the desktop app), "Open connection", Foxglove
WebSocket, ``ws://127.0.0.1:<port>`` (the node logs the address). It serves, for each
avatar (topics under ``/<avatar>`` in a scene with several):

* ``/scene/entities`` (SceneUpdate): every obstacle (moving ones where they are at each
  frame) and the finish line;
* ``/avatar/body`` (SceneUpdate): the body posed at every frame, its collision shapes and
  legs; where the playback guard found the frame colliding, the shapes in contact red;
* ``/avatar/keyframes`` (SceneUpdate): the committed key frames ahead, as ghost poses;
* ``/avatar/path`` (SceneUpdate): the root's planned path (the latest root plan);
* ``/plan/latency`` (JSON): each planning call's latency against its slack (ms), for a
  Plot panel; ``/avatar/state`` (JSON): the clock, the flow, the queue's length, ...

Entities are in frame ``world``, z up (ctroad's y-up scene turned: the start heading is
+x). The key frames ahead are the answered plans' key frames (the segment protocol,
:class:`~ctroad.session.protocol.SegmentAnswers`, as playback gathers them) after the
shown frame, as many as playback says its queue holds.

Nothing is built for a topic no client subscribes to; a client that subscribes later
gets the scene, the key frames and the path at once. Like the bus, it serves loopback
unless told otherwise: another host needs ``allow_remote`` (Foxglove's protocol has no
authentication: whoever reaches the port sees the run).

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

import importlib.util
import os
import time

from ctroad import CtroadError
from ctroad.messages.avatar import OBSTACLE_POSES
from ctroad.runtime.launch_file import is_loopback
from ctroad.runtime.node import Node, NodeError, run_node
from ctroad.runtime.parameters import Param, ParameterError, Parameters
from ctroad.units import NS

INSTALL_HINT = "pip install -e '.[foxglove]'  (or: pip install foxglove-sdk)"


def _names(text: str) -> list[str]:
    return str(text).replace(",", " ").split()


def _serves_where_allowed(values: dict) -> None:
    """A rule: a non-loopback address only when asked for; the SDK installed."""
    if not is_loopback(values["host"]) and not values["allow_remote"]:
        raise ParameterError("host", values["host"], f"{values['host']!r} is not a loopback address: Foxglove's "
                                                     "protocol has no authentication, so whoever reaches the port "
                                                     "sees the run; give allow_remote: true to serve it anyway")
    if importlib.util.find_spec("foxglove") is None:
        raise ParameterError("host", values["host"], f"the Foxglove viewer needs the foxglove-sdk package: "
                                                     f"{INSTALL_HINT}")


class FoxgloveNode(Node):
    PARAMETERS = Parameters(
        Param("host", "127.0.0.1", doc="the address to serve on (a non-loopback one needs allow_remote)"),
        Param("port", 8765, ge=0, le=65535, doc="the WebSocket port (0 picks a free one; the log names it)"),
        Param("allow_remote", False, doc="serve on a non-loopback address (the protocol has no authentication)"),
        Param("avatars", "", doc="a scene with several avatars: their names, each one's topics in its namespace "
                                 "(launch/avatars.yaml gives them); empty: the avatar of this node's namespace"),
        Param("rate_hz", 30.0, gt=0, le=240, doc="an avatar's body is sent at most this often (and at every "
                                                 "colliding frame)"),
        Param("nice", 10, ge=0, le=19, doc="yield the CPU to the planners on a small machine (as the renderer)"),
        rules=(_serves_where_allowed,),
    )

    def setup(self) -> None:
        # foxglove-sdk is optional (the foxglove extra), and the launcher imports this
        # module to check its parameters: what needs it loads here.
        try:
            from ctroad.nodes.foxglove_feed import AvatarFeed, Live, in_namespace
        except ImportError as exc:
            raise NodeError(f"the Foxglove viewer needs the foxglove-sdk package ({exc}): {INSTALL_HINT}") from None
        if self.param("nice"):
            os.nice(self.param("nice"))
        self.live = Live(self.param("rate_hz"))
        names = _names(self.param("avatars")) or [""]
        self.feeds = [AvatarFeed(self.live, self.subscribe, name, "shirt" if i == 0 else "other_shirt")
                      for i, name in enumerate(names)]
        # Every avatar's playback publishes where the moving obstacles are; the first's will do.
        self.subscribe(in_namespace(names[0], OBSTACLE_POSES), self.live.on_obstacles)
        host = self.param("host")
        try:
            port = self.live.serve(host, self.param("port"))
        except CtroadError as exc:
            raise NodeError(str(exc)) from None
        self.url = f"ws://{host}:{port}"
        self.started_at = time.monotonic()
        self.create_timer(int(0.1 * NS), self.live.send_due)

    def on_start(self) -> None:
        # The line a user needs; tests read the port from it too.
        self.log(f"Foxglove: open connection, Foxglove WebSocket, {self.url}")

    def on_stop(self) -> None:
        span = time.monotonic() - self.started_at
        self.live.stop()
        rate = self.live.sent / span if span > 0 else 0.0
        self.log(f"Foxglove: sent {self.live.sent} messages in {span:.1f} s ({rate:.1f}/s)")


def main() -> None:
    run_node(FoxgloveNode, "foxglove")


if __name__ == "__main__":
    main()
