"""Message types and topics of the node runtime itself (graph bookkeeping, clock, logs)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated

from ctroad.messages.codec import Message
from ctroad.messages.constraints import INT64_MAX, MaxLen, OneOf, Range
from ctroad.messages.topics import topic

Count = Annotated[int, Range(0, INT64_MAX)]
Stamp = Annotated[int, Range(0, INT64_MAX)]
Pid = Annotated[int, Range(0, 2**31 - 1)]
Name = Annotated[str, MaxLen(4096)]
#: Topics and kinds of refusal a heartbeat lists (a node caps what it keeps: Refusals).
MAX_LISTED = 1024


@dataclass
class Heartbeat(Message, type_name="ctroad/Heartbeat", version=2):
    """A node is alive; sent every ~0.5 s of wall time. Counters count since start."""

    node: Name
    pid: Pid
    state: Annotated[str, OneOf("starting", "ready", "running", "stopping")]
    stamp_ns: Stamp                 # wall clock
    publishes: Annotated[dict[Name, Name], MaxLen(MAX_LISTED)] = field(default_factory=dict)  # wire name → type
    subscribes: Annotated[dict[Name, Name], MaxLen(MAX_LISTED)] = field(default_factory=dict)
    rx: Count = 0                   # messages delivered to callbacks
    tx: Count = 0                   # messages handed to the bus
    tx_dropped: Count = 0           # refused by a full send queue (SNDHWM)
    rx_gaps: Count = 0              # lost on the way, seen as sequence gaps
    decode_errors: Count = 0        # refused messages (bad frames, bad values, refused by a callback)
    #: refused messages by topic and kind (``{"/cmd": {"field speed: out of range": 3}}``)
    refused: Annotated[dict[Name, Annotated[dict[Name, Count], MaxLen(MAX_LISTED)]],
                       MaxLen(MAX_LISTED)] = field(default_factory=dict)
    seq_jumps: Count = 0            # a sender's numbering jumped beyond the window: taken as a restart
    duplicates: Count = 0           # dropped as already seen (latched re-sends)


@dataclass
class Ready(Message, type_name="ctroad/Ready", version=1):
    """A node's subscriptions are in place at the proxy (its own probe came back)."""

    node: Name
    pid: Pid


@dataclass
class Start(Message, type_name="ctroad/Start", version=1):
    """The launcher saw every node ready: sources may start. Latched."""

    launch_id: Name
    clock_mode: Annotated[str, OneOf("wall", "lockstep")]
    stamp_ns: Stamp


@dataclass
class ClockTick(Message, type_name="ctroad/ClockTick", version=1):
    """Lockstep: simulated time is now `now_ns`; tick number `seq` (from 1)."""

    seq: Count
    now_ns: Stamp


@dataclass
class ClockAck(Message, type_name="ctroad/ClockAck", version=1):
    """Lockstep: `node` handled tick `seq`; `holds` answers it still waits for (0: done)."""

    node: Name
    seq: Count
    holds: Count


@dataclass
class NodeParams(Message, type_name="ctroad/NodeParams", version=1):
    """The parameters a node runs with (latched, for introspection)."""

    node: Name
    params: Annotated[dict, MaxLen(MAX_LISTED)]


@dataclass
class LogLine(Message, type_name="ctroad/LogLine", version=1):
    """One log line of a node."""

    node: Name
    level: Annotated[str, OneOf("debug", "info", "warning", "error")]
    stamp_ns: Stamp
    text: Annotated[str, MaxLen(1024 * 1024)]


@dataclass
class Respawns(Message, type_name="ctroad/Respawns", version=1):
    """The launcher's account of the nodes that ended during the run and were respawned:
    node → why each earlier process ended (``"killed by SIGKILL"``). Latched, so a node
    that writes a summary (playback's summary.json) can include it."""

    stamp_ns: Stamp
    nodes: Annotated[dict[Name, Annotated[list[Name], MaxLen(MAX_LISTED)]], MaxLen(MAX_LISTED)]


HEARTBEAT = topic("/rt/heartbeat", Heartbeat, doc="node liveness and counters", shared=True)
RESPAWNS = topic("/rt/respawns", Respawns, latched=True, doc="nodes respawned during the run (latched)", shared=True)
READY = topic("/rt/ready", Ready, doc="a node's subscriptions reached the proxy", shared=True)
START = topic("/rt/start", Start, latched=True, doc="graph is ready: sources start", shared=True)
CLOCK = topic("/rt/clock", ClockTick, doc="lockstep clock ticks", shared=True)
CLOCK_ACK = topic("/rt/clock_ack", ClockAck, doc="lockstep tick acknowledgements", shared=True)
PARAMS = topic("/rt/params", NodeParams, latched=True, doc="each node's parameters", shared=True)
LOG = topic("/rt/log", LogLine, doc="log lines of every node", shared=True)

#: Wire name of the readiness probe; each node subscribes to its own suffix of it.
PROBE_NAME = "/rt/probe"
