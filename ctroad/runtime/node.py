"""The Node base class: publish, subscribe, timers, parameters, one event loop.

Writing a node::

    class Relay(Node):
        def setup(self):                       # read settings once, declare I/O
            self.gain = self.param("gain", 1.0)
            self.out = self.publisher(DEMO_RELAYED)
            self.subscribe(DEMO_DATA, self.on_data)
            self.create_timer(10_000_000, self.tick)   # 100 Hz, ns
        def on_data(self, msg): self.out.publish(msg)
        def on_stop(self): ...                 # flush what you hold

    if __name__ == "__main__":
        run_node(Relay, "relay")

A node declares the parameters it reads (``PARAMETERS``, see
:mod:`ctroad.runtime.parameters`): they are checked at setup, and by the launcher
before any process starts; ``self.param(name)`` then returns the checked value.

Timers start when the graph starts (the launcher's Start, sent once every node's
subscriptions are at the proxy). In lockstep mode they fire on clock ticks, and a node
that waits for answers calls ``hold(key)`` / ``release(key)``: the driver advances time
only when every node has handled the tick and holds nothing.

A node is driven through a few public methods, whoever drives it: :meth:`Node.run`
(its own event loop on the bus) or a test double (:mod:`ctroad.runtime.testing`)
calls :meth:`~Node.configure` once, :meth:`~Node.start`, then :meth:`~Node.deliver`
for each received message and :meth:`~Node.fire_timers` as its clock moves; what the
node holds, subscribes to, publishes and has counted is read from its properties.
"""
from __future__ import annotations

import math
import os
import signal
import socket
import sys
import threading
import time
import traceback
from typing import Any, Callable, ClassVar

import zmq

from ctroad import CtroadError
from ctroad.messages import DecodeError, Message, Topic, decode, encode
from ctroad.messages.topics import check_name
from ctroad.messages.runtime import (CLOCK, CLOCK_ACK, HEARTBEAT, LOG, PARAMS, PROBE_NAME, READY,
                                     START, ClockAck, ClockTick, Heartbeat, LogLine, NodeParams,
                                     Ready, Start)
from ctroad.runtime import abort, memory
from ctroad.runtime.bus import BusClient, Frame, FramingError, SeqTracker, default_ident, split
from ctroad.runtime.bus_auth import GUEST
from ctroad.runtime.clock import LOCKSTEP, LockstepClock, Timer, due_timers, make_clock
from ctroad.runtime.config import NodeConfig
from ctroad.runtime.parameters import ParameterError, Parameters
from ctroad.runtime.refusals import MessageRefused, Refusals, printable_topic

__all__ = ["MessageRefused", "Node", "NodeError", "Publisher", "run_node"]

HEARTBEAT_PERIOD_NS = 500_000_000
PROBE_PERIOD_NS = 20_000_000
#: Heartbeats after a refusal at which the heap is trimmed (memory.trim).
TRIMS_AFTER_REFUSALS = 4
_REQUIRED = object()


class NodeError(CtroadError):
    """A node was used against its rules (bad parameter, publish before open, ...)."""


class Publisher:
    """Publishes one topic; made by :meth:`Node.publisher`."""

    def __init__(self, node: "Node", topic: Topic, wire_name: str) -> None:
        self.node, self.topic, self.wire_name = node, topic, wire_name
        self._type = topic.msg_type

    def publish(self, msg: Message) -> bool:
        """Send `msg`. Returns False if the send queue was full (the drop is counted).

        Raises:
            TypeError: `msg` is not of the topic's type.
        """
        if type(msg) is not self._type:
            raise TypeError(f"topic {self.wire_name} carries {self._type.TYPE_NAME} "
                            f"({self._type.__qualname__}), got {type(msg).__qualname__}")
        return self.node._transport.send(self.wire_name, encode(msg), self.topic.latched)


class _Sub:
    def __init__(self, topic: Topic, wire_name: str) -> None:
        self.topic, self.wire_name, self.callbacks = topic, wire_name, []


class Node:
    """Base of every node. Override `setup`, and optionally `on_start`, `on_stop`.

    The constructor does no I/O; :meth:`run` opens the bus, runs the loop and closes.
    """

    #: The parameters this node reads (None: undeclared, read with defaults in code).
    PARAMETERS: ClassVar[Parameters | None] = None

    def __init__(self, config: NodeConfig, transport: Any = None) -> None:
        self.config = config
        self.name = config.name
        self.clock = make_clock(config.clock_mode)
        # A node the launcher started speaks under its own keys, so its own name; one
        # started by hand on a secured graph joins as a guest (bus_auth.GUEST).
        joins_as = config.credentials.name if config.credentials is not None else (
            GUEST if config.bus is not None and config.bus.secret_file else self.name)
        self._ident = default_ident(joins_as)
        self._transport = transport if transport is not None else (
            BusClient(self._ident, config.bus, hwm=config.hwm, credentials=config.credentials)
            if config.bus else None)
        self._subs: dict[str, _Sub] = {}
        self._pubs: dict[str, Publisher] = {}
        self._timers: list[Timer] = []
        self._holds: set = set()
        self._params_read: set[str] = set()
        self._values: dict[str, Any] = {}
        self._seq = SeqTracker()
        self._started = False
        #: When the launcher started the graph (wall clock ns, its Start message): one
        #: instant every node of the graph shares. None outside a launcher.
        self.graph_started_ns: int | None = None
        self._setup_done = False
        self._stopping = False
        self.stop_reason = ""
        self.rx = 0
        self.refusals = Refusals(lambda text: self.log(text, "warning"))
        self._jumps_logged: set[str] = set()
        self._trimmed_at = 0
        self._trims_left = 0

    # ------------------------------------------------------------------ for subclasses
    def setup(self) -> None:
        """Read parameters, create publishers, subscriptions and timers."""

    def on_start(self) -> None:
        """Called once when the graph starts (timers begin at the same time)."""

    def on_stop(self) -> None:
        """Called once on the way out: flush files, publish final messages."""

    def param(self, name: str, default: Any = _REQUIRED) -> Any:
        """The value of parameter `name`: for a declared parameter, its checked value
        (`default` is not used); otherwise the given value, or `default`.

        Raises:
            NodeError: not declared (when the node declares its parameters), or
                required and missing, or of another type than `default`.
        """
        self._params_read.add(name)
        if self.PARAMETERS is not None:
            if name not in self.PARAMETERS:
                raise NodeError(f"node {self.name}: parameter {name!r} is not declared in PARAMETERS")
            return self._values[name]
        if name not in self.config.params:
            if default is _REQUIRED:
                raise NodeError(f"node {self.name}: parameter {name!r} is required")
            return default
        value = self.config.params[name]
        if default is not _REQUIRED and default is not None:
            if isinstance(default, float) and type(value) is int:
                value = float(value)
            elif type(value) is not type(default):
                raise NodeError(f"node {self.name}: parameter {name!r} must be "
                                f"{type(default).__name__}, got {value!r}")
        return value

    @property
    def namespace(self) -> str:
        """The namespace the launcher put this node in ("" for none)."""
        return self.config.namespace

    def wire_name(self, topic: Topic) -> str:
        """The name `topic` has on the wire for this node: remapped, then in the node's
        namespace unless the topic is graph-wide (``shared``)."""
        name = self.config.remap.get(topic.name, topic.name)
        if self.config.namespace and not topic.shared:
            name = f"/{self.config.namespace}{name}"
        return check_name(name)

    def publisher(self, topic: Topic) -> Publisher:
        """A publisher for `topic` (one per topic per node)."""
        wire = self.wire_name(topic)
        if wire not in self._pubs:
            self._pubs[wire] = Publisher(self, topic, wire)
        return self._pubs[wire]

    def subscribe(self, topic: Topic, callback: Callable[[Message], None]) -> None:
        """Call `callback(msg)` for every valid message on `topic`.

        Subscriptions made in `setup` are covered by readiness; later ones are not.
        """
        wire = self.wire_name(topic)
        sub = self._subs.get(wire)
        if sub is None:
            sub = self._subs[wire] = _Sub(topic, wire)
            if self._transport is not None and self._transport.is_open:
                self._transport.subscribe(wire)
        sub.callbacks.append(callback)

    def listen(self, wire_names: list[str] | None = None) -> None:
        """Receive the messages of these wire names (None: of every topic) whatever
        they carry, in :meth:`deliver`, which a node that takes frames as they come
        (the recorder) overrides; no callback is called for them."""
        if wire_names is None:
            self._transport.subscribe_all()
        else:
            for wire in wire_names:
                self._transport.subscribe(wire)

    def subscribed(self, wire_name: str) -> bool:
        """Whether a callback of this node takes messages on `wire_name`."""
        return wire_name in self._subs

    def create_timer(self, period_ns: int, callback: Callable[[], None]) -> Timer:
        """Call `callback()` every `period_ns` of clock time, from the graph's start."""
        t = Timer(period_ns, callback, order=len(self._timers))
        self._timers.append(t)
        if self._started:
            t.start(self.clock.timer_ns())
        return t

    def hold(self, key: Any) -> None:
        """Lockstep: do not let time advance until `release(key)` (an answer is awaited)."""
        self._holds.add(key)

    def release(self, key: Any) -> bool:
        """Lockstep: the answer for `key` arrived. Returns False if `key` was not held."""
        if key not in self._holds:
            return False
        self._holds.discard(key)
        if not self._holds:
            self._ack()
        return True

    def log(self, text: str, level: str = "info") -> None:
        """Print a line (the launcher prefixes it with the node name) and publish it."""
        try:
            print(f"{level}: {text}", file=sys.stderr, flush=True)
        except OSError:
            pass  # the launcher is gone with our pipe; the bus copy may still get out
        if self._transport is not None and self._transport.is_open:
            self._transport.send(LOG.name, encode(LogLine(self.name, level, self.clock.now_ns(), text)))

    def _on_signal(self, signum: int) -> None:
        name = signal.Signals(signum).name
        if self._stopping:
            # Already on the way out (on_stop may be writing a video): a second signal
            # means "now". Long loops give up at their next check and leave no
            # half-written file (ctroad.runtime.abort).
            abort.request(f"second signal ({name}) while stopping")
        else:
            self.stop(f"signal {name}")

    def stop(self, reason: str = "stop requested") -> None:
        """Leave the event loop after the current callback."""
        if not self._stopping:
            self._stopping = True
            self.stop_reason = reason

    @property
    def started(self) -> bool:
        return self._started

    @property
    def stopping(self) -> bool:
        """The node asked to leave its loop (:meth:`stop`); see `stop_reason`."""
        return self._stopping

    @property
    def holding(self) -> frozenset:
        """What the node waits for before lockstep time may advance (:meth:`hold`)."""
        return frozenset(self._holds)

    @property
    def subscriptions(self) -> dict[str, Topic]:
        """Wire name → topic, of every subscription (the runtime's own included)."""
        return {w: s.topic for w, s in self._subs.items()}

    @property
    def publications(self) -> dict[str, Topic]:
        """Wire name → topic, of every publisher made."""
        return {w: p.topic for w, p in self._pubs.items()}

    @property
    def timers(self) -> tuple[Timer, ...]:
        """The node's timers, in creation order."""
        return tuple(self._timers)

    @property
    def gaps(self) -> int:
        """Messages lost on the way, seen as gaps in senders' sequence numbers."""
        return self._seq.gaps

    @property
    def duplicates(self) -> int:
        """Messages dropped as already seen (latched re-sends)."""
        return self._seq.duplicates

    @property
    def seq_jumps(self) -> int:
        """Sequence numbers that jumped beyond the window (taken as a sender's restart)."""
        return self._seq.jumps

    # ------------------------------------------------------------------ driving
    def configure(self) -> None:
        """Check the parameters, run `setup`, subscribe to the runtime's topics and
        publish the parameters: once, before anything is delivered.

        Raises:
            NodeError: a parameter is missing, unknown or bad.
        """
        if self.PARAMETERS is not None:
            try:
                # Under a launcher the checks ran there (building a scene's worlds, a
                # second or more a node); types, ranges and rules are checked again here.
                self._values = self.PARAMETERS.resolve(self.config.params,
                                                       checks=not self.config.launch.get("checked", False))
            except ParameterError as exc:
                raise NodeError(f"node {self.name}: {exc}") from None
        self.subscribe(START, self._on_start_msg)
        if self.clock.mode == LOCKSTEP:
            self.subscribe(CLOCK, self._on_tick)
        self.setup()
        self._setup_done = True
        unused = sorted(set(self.config.params) - self._params_read)
        if unused and self.PARAMETERS is None:
            self.log(f"parameters given but never read: {', '.join(unused)}", "warning")
        self._transport.send(PARAMS.name, encode(NodeParams(self.name, dict(self.config.params))),
                             latched=True)

    def start(self) -> None:
        """Start the timers (from the clock's now) and call `on_start`, once: when the
        graph starts (the launcher's Start), or at once for a node that does not wait."""
        if self._started:
            return
        self._started = True
        now = self.clock.timer_ns()
        for t in self._timers:
            t.start(now)
        self.on_start()

    def _on_start_msg(self, msg: Start) -> None:
        if self.config.wait_for_start:
            if self.graph_started_ns is None:
                self.graph_started_ns = msg.stamp_ns
            self.start()

    def _on_tick(self, tick: ClockTick) -> None:
        assert isinstance(self.clock, LockstepClock)
        current = self.clock.tick_seq
        # The driver sends one tick at a time (seq + 1) and re-sends the current one to a
        # node that joins late, which may start anywhere. Anything else is not the
        # driver's: a forged far-ahead tick would stall this node for good.
        if current and tick.seq not in (current, current + 1):
            raise MessageRefused("clock tick out of order", f"tick {tick.seq} after tick {current}")
        if tick.seq > current:
            if tick.now_ns < self.clock.now_ns():
                raise MessageRefused("clock tick goes back in time",
                                     f"tick {tick.seq} at {tick.now_ns} ns, now {self.clock.now_ns()} ns")
            self.clock.advance_to(tick.now_ns, tick.seq)
            self.fire_timers()
        # A repeated tick (the driver re-sends it when a node joins late) is only re-acked.
        self._ack()

    def _ack(self) -> None:
        if self.clock.mode == LOCKSTEP and self.clock.tick_seq:
            self._transport.send(CLOCK_ACK.name, encode(
                ClockAck(self.name, self.clock.tick_seq, len(self._holds))))

    def fire_timers(self) -> None:
        """Call every timer due by the clock's now, in due order (nothing before `start`)."""
        if not self._started:
            return
        for t in due_timers(self._timers, self.clock.timer_ns()):
            if self._stopping:
                return
            t.fired += 1
            t.callback()

    @property
    def decode_errors(self) -> dict[str, int]:
        """Refused messages per topic (every kind: see `refusals`)."""
        return self.refusals.by_topic()

    def _refuse(self, topic: str, kind: str, detail: str = "") -> None:
        self.refusals.add(topic, kind, detail)

    def _sequenced(self, f: Frame) -> bool:
        """The sequence check, on a validated frame: False for a duplicate. A jump
        is accepted as the sender's restart and reported once per topic."""
        jumps = self._seq.jumps
        if not self._seq.accept(f):
            return False
        if self._seq.jumps != jumps:
            topic = printable_topic(f.name)
            if topic not in self._jumps_logged and len(self._jumps_logged) < 256:
                self._jumps_logged.add(topic)
                _, _, old, new = self._seq.last_jump
                self.log(f"sequence numbers on {topic} from one sender jumped from {old} to {new}: taken as "
                         "a restart of its numbering (further jumps on this topic are counted, not logged)",
                         "warning")
        return True

    def deliver(self, frames: list[bytes]) -> None:
        """Hand the node one received message, its frames as they came off the bus:
        split (on a secured bus, its sender checked), decoded, checked against the
        sequence numbering, then given to every callback of its topic; anything
        refused on the way is counted and logged once per (topic, kind)."""
        try:
            f = self.read_frame(frames)
        except FramingError as exc:
            self._refuse(exc.name or "?", f"bad frame: {exc.reason}", exc.detail)
            return
        if f.name == PROBE_NAME:
            self._transport.handle_probe(f)
            return
        sub = self._subs.get(f.name)
        if sub is None:
            return
        # Validate first: only a message that decodes may move the sequence numbering.
        try:
            msg = decode(f.body, f.name, sub.topic.msg_type)
        except DecodeError as exc:
            self._refuse(f.name, exc.kind, exc.reason)
            return
        if not self._sequenced(f):
            return
        self.rx += 1
        for cb in sub.callbacks:
            try:
                cb(msg)
            except MessageRefused as exc:
                self._refuse(f.name, exc.kind, exc.detail)

    def read_frame(self, frames: list[bytes]) -> Frame:
        """`frames` as a Frame (:func:`ctroad.runtime.bus.split`), stamped by the proxy
        as its claimed sender's where the bus is secured.

        Raises:
            FramingError: not a frame of the runtime, or not its claimed sender's.
        """
        return split(frames, self._transport.secured)

    def _heartbeat(self) -> None:
        if self.refusals.total != self._trimmed_at:
            self._trimmed_at = self.refusals.total
            self._trims_left = TRIMS_AFTER_REFUSALS
        if self._trims_left:
            # Refused frames may have been large: give their buffers back to the OS, at
            # a few heartbeats, as the frames still queued behind them are freed too.
            self._trims_left -= 1
            memory.trim()
        state = "stopping" if self._stopping else "running" if self._started else (
            "ready" if self._transport.ready else "starting")
        t = self._transport
        self._transport.send(HEARTBEAT.name, encode(Heartbeat(
            node=self.name, pid=os.getpid(), state=state, stamp_ns=self.clock.now_ns(),
            publishes={w: p.topic.msg_type.TYPE_NAME for w, p in self._pubs.items()},
            subscribes={w: s.topic.msg_type.TYPE_NAME for w, s in self._subs.items()},
            rx=self.rx, tx=t.tx, tx_dropped=t.tx_dropped, rx_gaps=self._seq.gaps,
            decode_errors=self.refusals.total, refused=self.refusals.nested(),
            seq_jumps=self._seq.jumps, duplicates=self._seq.duplicates)))

    def run(self) -> int:
        """Open the bus, run the event loop until stopped, flush, close. Returns an exit code."""
        bus = self._transport
        if not isinstance(bus, BusClient):
            raise NodeError(f"node {self.name}: run() needs a bus (config.bus is None)")
        wake_r, wake_w = socket.socketpair()
        wake_r.setblocking(False)
        wake_w.setblocking(False)
        # Signals can only be handled in the main thread; a node run in another thread
        # (a test, an in-process runner) is stopped with stop() instead.
        in_main = threading.current_thread() is threading.main_thread()
        if in_main:
            signal.set_wakeup_fd(wake_w.fileno(), warn_on_full_buffer=False)
            for s in (signal.SIGINT, signal.SIGTERM):
                signal.signal(s, lambda signum, _f: self._on_signal(signum))
        code = 0
        memory.large_blocks_mapped()
        bus.open()
        try:
            for wire in self._subs:  # made before run(), e.g. by a test
                bus.subscribe(wire)
            self.configure()
            # The probe subscription goes last: when the probe comes back, every
            # subscription before it on the same pipe is at the proxy too.
            bus.subscribe(PROBE_NAME, bus.ident)
            code = self._loop(bus, wake_r)
        except abort.Aborted as exc:
            self.log(str(exc), "warning")
            code = 1
        except CtroadError as exc:  # a usage error (bad parameter...): no traceback
            self.log(str(exc), "error")
            code = 2
        except Exception:
            self.log(f"crashed:\n{traceback.format_exc()}", "error")
            code = 1
        finally:
            try:
                if self._setup_done:  # on_stop may rely on what setup made
                    self.on_stop()
            except abort.Aborted as exc:   # a second signal while flushing: given up cleanly
                self.log(f"stop cut short: {exc}", "warning")
                code = 1
            except Exception:
                self.log(f"on_stop failed:\n{traceback.format_exc()}", "error")
                code = 1
            self._stopping = True
            try:
                self._heartbeat()
            finally:
                bus.close()
                if in_main:
                    signal.set_wakeup_fd(-1)
                wake_r.close()
                wake_w.close()
        return code

    def _loop(self, bus: BusClient, wake_r: socket.socket) -> int:
        poller = zmq.Poller()
        poller.register(bus.sub, zmq.POLLIN)
        poller.register(bus.pub, zmq.POLLIN)
        poller.register(wake_r, zmq.POLLIN)
        wall = self.clock.mode != LOCKSTEP
        ready_sent = False
        next_probe = next_hb = time.monotonic_ns()
        while not self._stopping:
            now = time.monotonic_ns()
            if not bus.ready and now >= next_probe:
                bus.send_probe()
                next_probe = now + PROBE_PERIOD_NS
            if bus.ready and not ready_sent:
                ready_sent = True
                bus.send(READY.name, encode(Ready(self.name, os.getpid())))
                if not self.config.wait_for_start:
                    self.start()
                next_hb = now
            if now >= next_hb:
                self._heartbeat()
                next_hb = now + HEARTBEAT_PERIOD_NS
            if wall:
                self.fire_timers()
            deadline = next_hb if bus.ready else min(next_hb, next_probe)
            if wall and self._started:
                pending = [t.next_ns for t in self._timers if not t.cancelled and t.next_ns is not None]
                if pending:
                    deadline = min(deadline, min(pending))  # monotonic, same base
            timeout = max(0, math.ceil((deadline - time.monotonic_ns()) / 1e6))
            events = dict(poller.poll(timeout))
            if bus.sub in events:
                for _ in range(1000):  # bounded, so timers and heartbeats still run
                    try:
                        frames = bus.sub.recv_multipart(zmq.NOBLOCK)
                    except zmq.Again:
                        break
                    self.deliver(frames)
                    if self._stopping:
                        break
                frames = None   # not kept until the next burst: it may be a large one
            # Every turn, not only on POLLIN: an XPUB may hold subscriptions replayed on
            # attach without signalling them until it is next used.
            bus.handle_subscriptions()
            if wake_r.fileno() in events:
                try:
                    wake_r.recv(4096)
                except BlockingIOError:
                    pass
        return 0


def run_node(cls: type[Node], default_name: str) -> None:
    """Entry point of a node module: build from the launcher's settings, run, exit."""
    try:
        node = cls(NodeConfig.from_env(default_name))
    except CtroadError as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        sys.exit(2)
    sys.exit(node.run())
