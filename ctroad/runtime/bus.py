"""The bus: addresses of the XPUB/XSUB proxy and the client sockets a process uses.

Wire format of one message (three frames)::

    [name + b"\\0" + suffix,  header,  body]

`header` is ``struct "<QqB"`` (sequence number from 1 per publisher and topic, wall
stamp ns, flags) followed by the sender's identity ``name/pid`` in UTF-8. The NUL after
the name makes ZeroMQ's prefix matching exact (``/a`` does not match ``/ab``); the
suffix is only used by the readiness probe. Receivers use (sender, seq) to count
messages lost on the way (gaps) and to drop latched re-sends they already have.

Publishers use an XPUB socket in manual mode. They see every subscription as it
arrives (and re-send their latched messages to late joiners), and on the first one from
the proxy they subscribe the proxy's pipe to *everything*: a publisher then never
filters out a message for a subscriber whose subscription is still travelling (the
slow joiner); the proxy's XPUB does all the filtering. (Measured with libzmq 4.3.5: a
bound XSUB does not replay its subscriptions to publishers that connect later, so
"the proxy subscribes to everything" alone is not enough.) Each node proves its path
with a probe round trip: its probe comes back only once its publisher passes everything
and its own subscriptions, sent before the probe's, are at the proxy.
"""
from __future__ import annotations

import json
import os
import struct
import time
from dataclasses import asdict, dataclass

import zmq

from ctroad import CtroadError

#: Default high-water mark, messages per socket: 10 s of a 1 kHz topic. Beyond it the
#: sender counts refusals (tx_dropped) instead of buffering without bound.
DEFAULT_HWM = 10_000
#: How long close() may block to flush unsent messages, ms.
DEFAULT_LINGER_MS = 500

_HEADER = struct.Struct("<QqB")
FLAG_LATCHED = 1


class BusError(CtroadError):
    """The bus could not be reached or used as asked."""


@dataclass(frozen=True)
class BusAddress:
    """Where to connect: `pub` is the proxy's XSUB (publishers), `sub` its XPUB."""

    pub: str
    sub: str

    def to_env(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_env(cls, text: str) -> "BusAddress":
        """Parse `to_env` output. Raises BusError on malformed text."""
        try:
            d = json.loads(text)
            return cls(pub=str(d["pub"]), sub=str(d["sub"]))
        except (ValueError, KeyError, TypeError) as exc:
            raise BusError(f"malformed bus address {text!r}: {exc}") from None


def make_address(transport: str, run_dir: str, host: str = "127.0.0.1",
                 pub_port: int = 0, sub_port: int = 0) -> BusAddress:
    """Addresses the proxy binds: ipc files under `run_dir`, or tcp on `host`.

    Raises:
        BusError: unknown transport, or tcp without both ports.
    """
    if transport == "ipc":
        return BusAddress(pub=f"ipc://{run_dir}/bus-pub", sub=f"ipc://{run_dir}/bus-sub")
    if transport == "tcp":
        if not (pub_port and sub_port):
            raise BusError("tcp bus needs pub_port and sub_port")
        return BusAddress(pub=f"tcp://{host}:{pub_port}", sub=f"tcp://{host}:{sub_port}")
    raise BusError(f"unknown bus transport {transport!r}: expected ipc or tcp")


def wire_prefix(name: str, suffix: str = "") -> bytes:
    """The first frame (and subscription prefix) for topic `name`."""
    return name.encode() + b"\0" + suffix.encode()


@dataclass
class Frame:
    """One received message, split but not decoded."""

    name: str
    suffix: str
    sender: str
    seq: int
    stamp_ns: int
    flags: int
    body: bytes


class FramingError(Exception):
    """A multipart message does not have the runtime's three-frame layout."""

    def __init__(self, name: str, reason: str) -> None:
        super().__init__(reason)
        self.name = name
        self.reason = reason


def split(frames: list[bytes]) -> Frame:
    """Parse three raw frames. Raises FramingError, naming the topic if it can."""
    head = frames[0] if frames else b""
    name_b, nul, suffix_b = head.partition(b"\0")
    name = name_b.decode("utf-8", "replace")
    if not nul or len(frames) != 3:
        raise FramingError(name, f"expected 3 frames [topic, header, body], got {len(frames)}")
    header = frames[1]
    if len(header) < _HEADER.size:
        raise FramingError(name, "header frame too short")
    seq, stamp, flags = _HEADER.unpack_from(header)
    try:
        sender = header[_HEADER.size:].decode()
        suffix = suffix_b.decode()
    except UnicodeDecodeError:
        raise FramingError(name, "header is not UTF-8") from None
    return Frame(name, suffix, sender, seq, stamp, flags, frames[2])


class BusClient:
    """One process's two sockets on the bus. The constructor does no I/O.

    Args:
        ident: this sender's identity, unique per process (``name/pid``).
        address: the proxy's addresses.
        hwm: send and receive high-water marks, messages.
        linger_ms: bound on close().
    """

    def __init__(self, ident: str, address: BusAddress, hwm: int = DEFAULT_HWM,
                 linger_ms: int = DEFAULT_LINGER_MS) -> None:
        self.ident = ident
        self.address = address
        self.hwm = hwm
        self.linger_ms = linger_ms
        self.ctx: zmq.Context | None = None
        self.pub: zmq.Socket | None = None
        self.sub: zmq.Socket | None = None
        self._seq: dict[str, int] = {}
        self._latched: dict[str, list[bytes]] = {}
        self.tx = 0
        self.tx_dropped = 0
        self.ready = False
        self._ident_b = ident.encode()

    def open(self) -> None:
        """Create and connect the sockets (non-blocking: zmq connects in the background)."""
        if self.ctx is not None:
            raise BusError("bus client is already open")
        self.ctx = zmq.Context()
        pub = self.ctx.socket(zmq.XPUB)
        pub.setsockopt(zmq.LINGER, self.linger_ms)
        pub.setsockopt(zmq.SNDHWM, self.hwm)
        pub.setsockopt(zmq.RCVHWM, self.hwm)
        pub.setsockopt(zmq.XPUB_VERBOSE, 1)   # every late joiner's subscribe reaches us
        pub.setsockopt(zmq.XPUB_MANUAL, 1)    # we decide the filter: pass all (see top)
        pub.setsockopt(zmq.XPUB_NODROP, 1)    # full queue → EAGAIN, so drops are counted
        pub.connect(self.address.pub)
        sub = self.ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.setsockopt(zmq.RCVHWM, self.hwm)
        sub.connect(self.address.sub)
        self.pub, self.sub = pub, sub

    @property
    def is_open(self) -> bool:
        return self.ctx is not None

    def _need(self) -> None:
        if self.ctx is None:
            raise BusError("bus client was not opened")

    def subscribe(self, name: str, suffix: str = "") -> None:
        """Receive topic `name` (exactly; or the readiness probe with `suffix`)."""
        self._need()
        self.sub.setsockopt(zmq.SUBSCRIBE, wire_prefix(name, suffix))

    def subscribe_all(self) -> None:
        """Receive every topic (introspection tools)."""
        self._need()
        self.sub.setsockopt(zmq.SUBSCRIBE, b"")

    def send(self, name: str, body: bytes, latched: bool = False, suffix: str = "",
             stamp_ns: int | None = None) -> bool:
        """Publish one body on `name`. Returns False (and counts a drop) if the queue is full."""
        self._need()
        seq = self._seq.get(name, 0) + 1
        self._seq[name] = seq
        header = _HEADER.pack(seq, time.time_ns() if stamp_ns is None else stamp_ns,
                              FLAG_LATCHED if latched else 0) + self._ident_b
        frames = [wire_prefix(name, suffix), header, body]
        if latched:
            self._latched[name] = frames
        try:
            self.pub.send_multipart(frames, flags=zmq.NOBLOCK, copy=len(body) < 65536)
        except zmq.Again:
            self.tx_dropped += 1
            return False
        self.tx += 1
        return True

    def send_probe(self) -> None:
        """Send the readiness probe to ourselves (see `handle_probe`).

        Each attempt also re-sends the probe subscription (SUB sockets do not dedupe):
        the proxy forwards it to every publisher connected by then, ours included, so
        our publisher gets a first subscription (and opens its filter) however late
        its connection came up.
        """
        from ctroad.messages.runtime import PROBE_NAME
        self.sub.setsockopt(zmq.SUBSCRIBE, wire_prefix(PROBE_NAME, self.ident))
        self.send(PROBE_NAME, b"", suffix=self.ident)

    def handle_probe(self, frame: Frame) -> bool:
        """True if `frame` is our own probe: our subscriptions are then all at the proxy
        (they travel in order on one pipe, the probe's last) and our publisher is
        connected (the probe came through it)."""
        from ctroad.messages.runtime import PROBE_NAME
        if frame.name == PROBE_NAME:
            if frame.suffix == self.ident:
                self.ready = True
            return True
        return False

    def handle_subscriptions(self) -> int:
        """Read subscription frames from the XPUB; re-send latched messages they ask for.

        Call it often (every loop turn): until the first subscription is read, this
        publisher sends nothing.

        Returns the number of latched messages re-sent.
        """
        self._need()
        resent = 0
        while True:
            try:
                sub = self.pub.recv(zmq.NOBLOCK)
            except zmq.Again:
                return resent
            # Whatever it says, open the pipe it came on (the proxy) to every topic.
            self.pub.setsockopt(zmq.SUBSCRIBE, b"")
            if not sub or sub[0] != 1:
                continue  # unsubscribe
            prefix = sub[1:]
            for name, frames in self._latched.items():
                if frames[0].startswith(prefix):
                    try:
                        self.pub.send_multipart(frames, flags=zmq.NOBLOCK)
                        resent += 1
                    except zmq.Again:
                        self.tx_dropped += 1

    def close(self) -> None:
        """Close the sockets; blocks at most `linger_ms` to flush what is queued."""
        if self.ctx is None:
            return
        self.pub.close()
        self.sub.close()
        self.ctx.term()
        self.ctx = self.pub = self.sub = None


class SeqTracker:
    """Counts gaps and drops duplicates per (topic, sender) by sequence number."""

    def __init__(self) -> None:
        self._last: dict[tuple[str, str], int] = {}
        self.gaps = 0
        self.duplicates = 0

    def accept(self, frame: Frame) -> bool:
        """False if `frame` is a duplicate (a latched re-send already seen)."""
        key = (frame.name, frame.sender)
        last = self._last.get(key)
        if last is not None:
            if frame.seq <= last:
                self.duplicates += 1
                return False
            self.gaps += frame.seq - last - 1
        self._last[key] = frame.seq
        return True


def default_ident(name: str) -> str:
    """``name/pid``: unique per process incarnation, so a respawned node restarts at seq 1."""
    return f"{name}/{os.getpid()}"
