"""Message types and topics of the node runtime itself (graph bookkeeping, clock, logs)."""
from __future__ import annotations

from dataclasses import dataclass, field

from ctroad.messages.codec import Message
from ctroad.messages.topics import topic


@dataclass
class Heartbeat(Message, type_name="ctroad/Heartbeat", version=1):
    """A node is alive; sent every ~0.5 s of wall time. Counters count since start."""

    node: str
    pid: int
    state: str                      # "starting" | "ready" | "running" | "stopping"
    stamp_ns: int                   # wall clock
    publishes: dict[str, str] = field(default_factory=dict)   # wire name → type name
    subscribes: dict[str, str] = field(default_factory=dict)
    rx: int = 0                     # messages delivered to callbacks
    tx: int = 0                     # messages handed to the bus
    tx_dropped: int = 0             # refused by a full send queue (SNDHWM)
    rx_gaps: int = 0                # lost on the way, seen as sequence gaps
    decode_errors: int = 0          # bad frames counted and dropped


@dataclass
class Ready(Message, type_name="ctroad/Ready", version=1):
    """A node's subscriptions are in place at the proxy (its own probe came back)."""

    node: str
    pid: int


@dataclass
class Start(Message, type_name="ctroad/Start", version=1):
    """The launcher saw every node ready: sources may start. Latched."""

    launch_id: str
    clock_mode: str                 # "wall" | "lockstep"
    stamp_ns: int


@dataclass
class ClockTick(Message, type_name="ctroad/ClockTick", version=1):
    """Lockstep: simulated time is now `now_ns`; tick number `seq` (from 1)."""

    seq: int
    now_ns: int


@dataclass
class ClockAck(Message, type_name="ctroad/ClockAck", version=1):
    """Lockstep: `node` handled tick `seq`; `holds` answers it still waits for (0: done)."""

    node: str
    seq: int
    holds: int


@dataclass
class NodeParams(Message, type_name="ctroad/NodeParams", version=1):
    """The parameters a node runs with (latched, for introspection)."""

    node: str
    params: dict


@dataclass
class LogLine(Message, type_name="ctroad/LogLine", version=1):
    """One log line of a node."""

    node: str
    level: str
    stamp_ns: int
    text: str


HEARTBEAT = topic("/rt/heartbeat", Heartbeat, doc="node liveness and counters")
READY = topic("/rt/ready", Ready, doc="a node's subscriptions reached the proxy")
START = topic("/rt/start", Start, latched=True, doc="graph is ready: sources start")
CLOCK = topic("/rt/clock", ClockTick, doc="lockstep clock ticks")
CLOCK_ACK = topic("/rt/clock_ack", ClockAck, doc="lockstep tick acknowledgements")
PARAMS = topic("/rt/params", NodeParams, latched=True, doc="each node's parameters")
LOG = topic("/rt/log", LogLine, doc="log lines of every node")

#: Wire name of the readiness probe; each node subscribes to its own suffix of it.
PROBE_NAME = "/rt/probe"
