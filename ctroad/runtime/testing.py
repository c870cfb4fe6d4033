"""A test double for nodes: the same Node, with an in-memory transport and manual time.

    h = NodeHarness(DemoRelay, params={"crash_after": 0})
    h.feed(DEMO_DATA, DemoSample(1, 0, 2.0, payload))
    assert h.sent(DEMO_RELAYED)[0].value == 2.0
    h.advance(10_000_000)          # fire timers due within 10 ms of simulated time

The harness drives a node only through what every node exposes to its driver
(:class:`ctroad.runtime.node.Node`: ``configure``, ``start``, ``deliver``,
``fire_timers``, and its clock), and reads only its public properties: what it
holds, subscribes to and publishes, and what it counted. Messages go through the real
codec and the node's real delivery path (framing, the sender check of a secured bus,
decode validation, duplicate/gap tracking, refusals); only the sockets are replaced.
Like the secured bus's proxy, the harness stamps every frame with its sender's name
(``user``: the name the frame claims, unless a test forges another).

Several harnesses make a graph without processes (:class:`HarnessGraph`): what one
node publishes reaches every node subscribed to it, as through the bus, and
``graph.tick(ns)`` is one lockstep tick (time advances, then messages flow until none
is left)::

    g = HarnessGraph(playback, global_planner, planner_waist, planner_hl, planner_hr, user)
    while not playback.stopped:
        g.tick(33_333_333)
"""
from __future__ import annotations

from typing import Any

from ctroad.messages import Message, Topic, decode, encode
from ctroad.runtime.bus import Frame, make_frame
from ctroad.runtime.bus_auth import name_of
from ctroad.runtime.clock import LOCKSTEP
from ctroad.runtime.config import NodeConfig
from ctroad.runtime.node import Node


class MemoryTransport:
    """Records what a node sends; has the methods of BusClient that Node uses. It is
    a secured bus: what is delivered comes stamped with its sender's name."""

    is_open = True
    ready = True
    secured = True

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

    def subscribe_all(self) -> None:
        self.subscriptions.append("")

    def handle_probe(self, frame: Frame) -> bool:
        return True


class NodeHarness:
    """Builds `node_cls`, configures and starts it, and lets a test drive it.

    Args:
        node_cls: the Node subclass under test.
        name, params, remap, namespace: as a launch file would give them.
    """

    def __init__(self, node_cls: type[Node], name: str = "node_under_test",
                 params: dict | None = None, remap: dict | None = None, namespace: str = "") -> None:
        self.transport = MemoryTransport()
        cfg = NodeConfig(name=name, params=dict(params or {}), remap=dict(remap or {}),
                         clock_mode=LOCKSTEP, namespace=namespace)
        self.node = node_cls(cfg, transport=self.transport)
        self._next_seq: dict[tuple[str, str], int] = {}
        self.node.configure()
        self.node.start()

    def feed_frames(self, frames: list[bytes]) -> None:
        """Deliver raw frames as if they came off the bus (a secured bus's frames are
        the publisher's frame and its authenticated name)."""
        self.node.deliver(frames)

    def feed_body(self, wire_name: str, body: bytes, sender: str = "test/0", seq: int | None = None,
                  user: str | None = None) -> None:
        """Deliver one body on `wire_name`, correctly framed, from `sender` (``name/pid``)
        with the sender's next sequence number on that topic, or `seq` (e.g. a forged
        one, or one already sent: the sender's own numbering goes on unmoved). `user`: the name the proxy authenticated the sender
        as (default: the one it claims; another: a frame in someone else's name)."""
        if seq is None:   # a given one (forged, repeated) leaves the sender's own numbering alone
            key = (wire_name, sender)
            seq = self._next_seq[key] = self._next_seq.get(key, 0) + 1
        frame = make_frame(wire_name, seq, self.node.clock.now_ns(), 0, sender.encode(), body)
        self.feed_frames([frame, (name_of(sender) if user is None else user).encode()])

    def feed(self, topic: Topic, msg: Message, sender: str = "test/0") -> None:
        """Deliver `msg` on `topic` (after the node's remapping)."""
        self.feed_body(self.node.wire_name(topic), encode(msg), sender)

    def advance(self, ns: int) -> None:
        """Move simulated time forward by `ns` and fire the timers that fall due."""
        clock = self.node.clock
        clock.advance_to(clock.now_ns() + int(ns), clock.tick_seq + 1)
        self.node.fire_timers()

    def sent(self, topic: Topic) -> list[Any]:
        """Messages the node published on `topic` (its wire name after remapping), in order."""
        wire = self.node.wire_name(topic)
        return [decode(b, wire, topic.msg_type) for n, b, _ in self.transport.sent if n == wire]

    def subscribes(self, wire_name: str) -> bool:
        """Whether the node listens on `wire_name` (as the bus would route it)."""
        subs = self.transport.subscriptions
        return wire_name in subs or "" in subs

    @property
    def subscriptions(self) -> dict[str, type[Message]]:
        """Wire name → message type of each of the node's subscriptions."""
        return {w: t.msg_type for w, t in self.node.subscriptions.items()}

    @property
    def now_ns(self) -> int:
        """The node's (simulated) time."""
        return self.node.clock.now_ns()

    @property
    def holding(self) -> frozenset:
        """What the node waits for before lockstep time may advance (``Node.hold``)."""
        return self.node.holding

    @property
    def stopped(self) -> bool:
        """The node asked to leave its loop (``Node.stop``); see `stop_reason`."""
        return self.node.stopping

    @property
    def stop_reason(self) -> str:
        return self.node.stop_reason

    @property
    def bad_messages(self) -> dict[str, int]:
        """Refused messages counted per topic (bad frames, bad values, callback refusals)."""
        return self.node.refusals.by_topic()

    @property
    def refusals(self) -> dict[tuple[str, str], int]:
        """Refused messages counted per (topic, kind), e.g. ``("/cmd", "field speed: out of range")``."""
        return dict(self.node.refusals.counts)

    @property
    def gaps(self) -> int:
        """Messages lost on the way (gaps in a sender's sequence numbers)."""
        return self.node.gaps

    @property
    def duplicates(self) -> int:
        """Messages dropped as already seen (latched re-sends)."""
        return self.node.duplicates

    @property
    def seq_jumps(self) -> int:
        """Sequence numbers that jumped beyond the window (taken as a sender's restart)."""
        return self.node.seq_jumps

    def stop(self) -> None:
        """Run the node's stop path (on_stop)."""
        self.node.stop("test finished")
        self.node.on_stop()


class HarnessGraph:
    """Harnesses wired together as the bus wires nodes: every message a node publishes
    is delivered, in order, to each harness subscribed to its wire name (its sender
    included), with its own sender identity, its name stamped, and sequence numbers."""

    def __init__(self, *harnesses: NodeHarness) -> None:
        self.harnesses = list(harnesses)
        self._cursor = [0] * len(self.harnesses)
        self._seq: dict[tuple[str, str], int] = {}
        self.delivered = 0

    def pump(self, limit: int = 1_000_000) -> int:
        """Deliver what was published until nothing new is; returns how many deliveries."""
        done = 0
        moved = True
        while moved:
            moved = False
            for i, src in enumerate(self.harnesses):
                sent = src.transport.sent
                while self._cursor[i] < len(sent):
                    name, body, _latched = sent[self._cursor[i]]
                    self._cursor[i] += 1
                    moved = True
                    key = (name, src.node.name)
                    self._seq[key] = self._seq.get(key, 0) + 1
                    frames = [make_frame(name, self._seq[key], src.now_ns, 0, f"{src.node.name}/0".encode(), body),
                              src.node.name.encode()]
                    for dst in self.harnesses:
                        if dst.subscribes(name) and not dst.stopped:
                            dst.feed_frames(frames)
                            done += 1
                            if done >= limit:
                                raise RuntimeError(f"more than {limit} deliveries: a message loop?")
        self.delivered += done
        return done

    def tick(self, ns: int) -> None:
        """One lockstep tick: advance every harness by `ns`, then deliver until quiet."""
        self.pump()
        for h in self.harnesses:
            if not h.stopped:
                h.advance(ns)
        self.pump()
