"""A test double for nodes: the same Node, with an in-memory transport and manual time.

    h = NodeHarness(DemoRelay, params={"crash_after": 0})
    h.feed(DEMO_DATA, DemoSample(1, 0, 2.0, payload))
    assert h.sent(DEMO_RELAYED)[0].value == 2.0
    h.advance(10_000_000)          # fire timers due within 10 ms of simulated time

Messages go through the real codec and the node's real dispatch path (framing,
duplicate/gap tracking, decode validation), only the sockets are replaced.
"""
from __future__ import annotations

from typing import Any

from ctroad.messages import Message, Topic, decode, encode
from ctroad.runtime.bus import Frame, make_frame
from ctroad.runtime.clock import LOCKSTEP
from ctroad.runtime.config import NodeConfig
from ctroad.runtime.node import Node



class MemoryTransport:
    """Records what a node sends; has the methods of BusClient that Node uses."""

    is_open = True
    ready = True

    def __init__(self) -> None:
        self.sent: list[tuple[str, bytes, bool]] = []
        self.subscriptions: list[str] = []
        self.tx = 0
        self.tx_dropped = 0

    def send(self, name: str, body: bytes, latched: bool = False, suffix: str = "",
             stamp_ns: int | None = None) -> bool:
        self.sent.append((name, body, latched))
        self.tx += 1
        return True

    def subscribe(self, name: str, suffix: str = "") -> None:
        self.subscriptions.append(name)

    def handle_probe(self, frame: Frame) -> bool:
        return True


class NodeHarness:
    """Builds `node_cls`, runs its setup and start, and lets a test drive it.

    Args:
        node_cls: the Node subclass under test.
        name, params, remap: as a launch file would give them.
    """

    def __init__(self, node_cls: type[Node], name: str = "node_under_test",
                 params: dict | None = None, remap: dict | None = None) -> None:
        self.transport = MemoryTransport()
        cfg = NodeConfig(name=name, params=dict(params or {}), remap=dict(remap or {}),
                         clock_mode=LOCKSTEP)
        self.node = node_cls(cfg, transport=self.transport)
        self._seq = 0
        self.node._setup_all()
        self.node._begin()

    def feed_frames(self, frames: list[bytes]) -> None:
        """Deliver raw frames as if they came off the bus."""
        self.node._dispatch(frames)

    def feed_body(self, wire_name: str, body: bytes, sender: str = "test/0") -> None:
        """Deliver one body on `wire_name`, correctly framed."""
        self._seq += 1
        self.feed_frames([make_frame(wire_name, self._seq, self.node.clock.now_ns(), 0,
                                     sender.encode(), body)])

    def feed(self, topic: Topic, msg: Message) -> None:
        """Deliver `msg` on `topic` (after the node's remapping)."""
        self.feed_body(self.node.wire_name(topic), encode(msg))

    def advance(self, ns: int) -> None:
        """Move simulated time forward by `ns` and fire the timers that fall due."""
        self.node.clock.advance_to(self.node.clock.now_ns() + int(ns), self.node.clock.tick_seq + 1)
        self.node._fire_timers()

    def sent(self, topic: Topic) -> list[Any]:
        """Messages the node published on `topic` (its wire name after remapping), in order."""
        wire = self.node.wire_name(topic)
        return [decode(b, wire, topic.msg_type) for n, b, _ in self.transport.sent if n == wire]

    def stop(self) -> None:
        """Run the node's stop path (on_stop)."""
        self.node.stop("test finished")
        self.node.on_stop()
