"""The bus: addresses of the XPUB/XSUB proxy and the client sockets a process uses.

Wire format of one message, as a publisher sends it: a single ZeroMQ frame::

    name  \0  suffix  \0  header  sender  body

`header` is ``struct "<QqBB"``: sequence number (from 1 per publisher and topic), wall
stamp ns, flags, length of `sender` (the publisher's identity ``name/pid``, UTF-8).
The two NULs make ZeroMQ's prefix matching exact (``/a`` does not match ``/ab``); the
suffix is empty except for the readiness probe. One frame rather than three: the
proxy forwards frame by frame, so this measured ~20-30 µs less per hop. On a secured
bus (every launched graph: :mod:`ctroad.runtime.bus_auth`) the proxy forwards it with
a second frame, the sender's authenticated name, and :func:`split` refuses a frame
whose claimed sender is another name. Receivers use (sender, seq) to count messages
lost on the way (gaps) and to drop latched re-sends they already have.

Publishers use an XPUB socket in manual mode. They see every subscription as it
arrives (and re-send their latched messages to late joiners), and on the first one from
the proxy they subscribe the proxy's pipe to *everything*: a publisher then never
filters out a message for a subscriber whose subscription is still travelling (the
slow joiner); the proxy's XPUB does all the filtering. (Measured with libzmq 4.3.5: a
bound XSUB does not replay its subscriptions to publishers that connect later, so
"the proxy subscribes to everything" alone is not enough.) Each node proves its path
with a probe round trip: its probe comes back only once its publisher passes everything
and its own subscriptions, sent before the probe's, are at the proxy.

Every receiving socket sets ``ZMQ_MAXMSGSIZE``: a frame larger than the largest body
the codec takes (:data:`MAX_WIRE_BYTES`), or a subscription larger than
:data:`MAX_CONTROL_BYTES`, makes libzmq drop the connection it came on before the
frame is read whole.
"""
from __future__ import annotations

import json
import os
import struct
import time
from dataclasses import asdict, dataclass

import zmq

from ctroad import CtroadError
from ctroad.messages.codec import MAX_FRAME_BYTES
from ctroad.messages.runtime import PROBE_NAME
from ctroad.runtime.bus_auth import Credentials, SecretError, name_of

#: Default high-water mark, messages per socket: 10 s of a 1 kHz topic. Beyond it the
#: sender counts refusals (tx_dropped) instead of buffering without bound.
DEFAULT_HWM = 10_000
#: How long close() may block to flush unsent messages, ms.
DEFAULT_LINGER_MS = 500

_HEADER = struct.Struct("<QqBB")
FLAG_LATCHED = 1
#: The largest frame a receiving socket takes: the codec's largest body, with room for
#: a topic name, the header and a sender.
MAX_WIRE_BYTES = MAX_FRAME_BYTES + 64 * 1024
#: The largest subscription (a topic prefix) an XPUB takes.
MAX_CONTROL_BYTES = 64 * 1024
#: The kinds of refusal of a frame a secured bus's proxy did not stamp as its sender's.
NOT_STAMPED = "not stamped with an authenticated sender"
IMPERSONATED = "sender is not the authenticated one"


class BusError(CtroadError):
    """The bus could not be reached or used as asked."""


@dataclass(frozen=True)
class BusAddress:
    """Where to connect: `pub` is the proxy's XSUB (publishers), `sub` its XPUB.
    `secret_file`: the shared secret of a CURVE-secured bus ('' for none; see
    :mod:`ctroad.runtime.bus_auth`); the path travels, never the secret."""

    pub: str
    sub: str
    secret_file: str = ""

    def to_env(self) -> str:
        return json.dumps(asdict(self))

    @classmethod
    def from_env(cls, text: str) -> "BusAddress":
        """Parse `to_env` output. Raises BusError on malformed text."""
        try:
            d = json.loads(text)
            return cls(pub=str(d["pub"]), sub=str(d["sub"]), secret_file=str(d.get("secret_file", "")))
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise BusError(f"malformed bus address {text!r}: {exc}") from None


def make_address(transport: str, run_dir: str, host: str = "127.0.0.1",
                 pub_port: int = 0, sub_port: int = 0, secret_file: str = "") -> BusAddress:
    """Addresses the proxy binds: ipc files under `run_dir`, or tcp on `host`.

    Raises:
        BusError: unknown transport, or tcp without both ports.
    """
    if transport == "ipc":
        return BusAddress(pub=f"ipc://{run_dir}/bus-pub", sub=f"ipc://{run_dir}/bus-sub",
                          secret_file=secret_file)
    if transport == "tcp":
        if not (pub_port and sub_port):
            raise BusError("tcp bus needs pub_port and sub_port")
        # Clients connect to a wildcard bind through loopback.
        at = "127.0.0.1" if host in ("0.0.0.0", "*") else "::1" if host == "::" else host
        return BusAddress(pub=f"tcp://{at}:{pub_port}", sub=f"tcp://{at}:{sub_port}", secret_file=secret_file)
    raise BusError(f"unknown bus transport {transport!r}: expected ipc or tcp")


def wire_prefix(name: str, suffix: str = "") -> bytes:
    """The start of every frame on topic `name` (and its subscription prefix)."""
    return name.encode() + b"\0" + suffix.encode() + b"\0"


def make_frame(name: str, seq: int, stamp_ns: int, flags: int, sender: bytes, body: bytes,
               suffix: str = "") -> bytes:
    """One wire frame (see the module docstring). `sender` is at most 255 bytes."""
    return b"".join((wire_prefix(name, suffix), _HEADER.pack(seq, stamp_ns, flags, len(sender)),
                     sender, body))


@dataclass
class Frame:
    """One received message, split but not decoded (`body` is a view on the frame).
    `user`: the sender's name as the proxy authenticated it (None: an unsecured bus)."""

    name: str
    suffix: str
    sender: str
    seq: int
    stamp_ns: int
    flags: int
    body: memoryview
    user: str | None = None


class FramingError(Exception):
    """A message does not have the runtime's frame layout, or (on a secured bus) was
    not stamped as its claimed sender's. `reason` names the problem without values
    (refusals are counted by it); `detail` says what was seen."""

    def __init__(self, name: str, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.name = name
        self.reason = reason
        self.detail = detail


def split(frames: list[bytes], secured: bool = False) -> Frame:
    """Parse a received message: one frame, or on a `secured` bus the frame and the
    name the proxy authenticated its sender as, which must be the name the frame
    claims (``name/pid``).

    Raises:
        FramingError: naming the topic if it can.
    """
    data = frames[0] if frames else b""
    end_name = data.find(b"\0")
    name = data[:max(end_name, 0)].decode("utf-8", "replace")
    if end_name < 0:
        raise FramingError(name, "no topic name terminator")
    parts = 2 if secured else 1
    if len(frames) != parts:
        if secured and len(frames) == 1:
            raise FramingError(name, NOT_STAMPED)
        raise FramingError(name, f"expected {parts} frame(s)", f"got {len(frames)}")
    end_suffix = data.find(b"\0", end_name + 1)
    if end_suffix < 0 or len(data) < end_suffix + 1 + _HEADER.size:
        raise FramingError(name, "frame too short for its header")
    seq, stamp, flags, n = _HEADER.unpack_from(data, end_suffix + 1)
    start = end_suffix + 1 + _HEADER.size
    if len(data) < start + n:
        raise FramingError(name, "frame too short for its sender")
    try:
        sender = data[start:start + n].decode()
        suffix = data[end_name + 1:end_suffix].decode()
        user = frames[1].decode() if secured else None
    except UnicodeDecodeError:
        raise FramingError(name, "header is not UTF-8") from None
    if secured and name_of(sender) != user:
        raise FramingError(name, IMPERSONATED, f"a frame claiming {sender[:60]!r} came from {user[:60]!r}")
    return Frame(name, suffix, sender, seq, stamp, flags, memoryview(data)[start + n:], user)


class BusClient:
    """One process's two sockets on the bus. The constructor does no I/O.

    Args:
        ident: this sender's identity, unique per process (``name/pid``).
        address: the proxy's addresses.
        hwm: send and receive high-water marks, messages.
        linger_ms: bound on close().
        credentials: this sender's keys on a secured bus (its name is `ident`'s); None:
            derived from the address's secret file when it names one (a tool), else an
            unsecured bus.
    """

    def __init__(self, ident: str, address: BusAddress, hwm: int = DEFAULT_HWM,
                 linger_ms: int = DEFAULT_LINGER_MS, credentials: Credentials | None = None) -> None:
        self.ident = ident
        self.address = address
        self.hwm = hwm
        self.linger_ms = linger_ms
        if credentials is not None and credentials.name != name_of(ident):
            raise BusError(f"credentials of {credentials.name!r} for sender {ident!r}")
        self.credentials = credentials
        self.ctx: zmq.Context | None = None
        self.pub: zmq.Socket | None = None
        self.sub: zmq.Socket | None = None
        self._seq: dict[str, int] = {}
        self._latched: dict[str, bytes] = {}
        self.tx = 0
        self.tx_dropped = 0
        self.ready = False
        self._ident_b = ident.encode()
        if len(self._ident_b) > 255:
            raise BusError(f"sender identity longer than 255 bytes: {ident[:40]}...")

    def open(self) -> None:
        """Create and connect the sockets (non-blocking: zmq connects in the background)."""
        if self.ctx is not None:
            raise BusError("bus client is already open")
        if self.credentials is None and self.address.secret_file:
            try:
                self.credentials = Credentials.from_file(self.address.secret_file, name_of(self.ident))
            except SecretError as exc:
                raise BusError(str(exc)) from None
        self.ctx = zmq.Context()
        pub = self.ctx.socket(zmq.XPUB)
        pub.setsockopt(zmq.LINGER, self.linger_ms)
        pub.setsockopt(zmq.SNDHWM, self.hwm)
        pub.setsockopt(zmq.RCVHWM, self.hwm)
        pub.setsockopt(zmq.XPUB_VERBOSE, 1)   # every late joiner's subscribe reaches us
        pub.setsockopt(zmq.XPUB_MANUAL, 1)    # we decide the filter: pass all (see top)
        pub.setsockopt(zmq.XPUB_NODROP, 1)    # full queue → EAGAIN, so drops are counted
        pub.setsockopt(zmq.MAXMSGSIZE, MAX_CONTROL_BYTES)
        sub = self.ctx.socket(zmq.SUB)
        sub.setsockopt(zmq.LINGER, 0)
        sub.setsockopt(zmq.RCVHWM, self.hwm)
        sub.setsockopt(zmq.MAXMSGSIZE, MAX_WIRE_BYTES)
        if self.credentials is not None:
            try:
                self.credentials.secure(pub, self.address.pub)
                self.credentials.secure(sub, self.address.sub)
            except SecretError as exc:
                pub.close(0)
                sub.close(0)
                self.ctx.term()
                self.ctx = None
                raise BusError(str(exc)) from None
        pub.connect(self.address.pub)
        sub.connect(self.address.sub)
        self.pub, self.sub = pub, sub

    @property
    def is_open(self) -> bool:
        return self.ctx is not None

    @property
    def secured(self) -> bool:
        """Whether this client speaks on a secured bus (its frames come stamped)."""
        return self.credentials is not None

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
        frame = make_frame(name, seq, time.time_ns() if stamp_ns is None else stamp_ns,
                           FLAG_LATCHED if latched else 0, self._ident_b, body, suffix)
        if latched:
            self._latched[name] = frame
        try:
            self.pub.send(frame, flags=zmq.NOBLOCK, copy=len(frame) < 65536)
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
        self.sub.setsockopt(zmq.SUBSCRIBE, wire_prefix(PROBE_NAME, self.ident))
        self.send(PROBE_NAME, b"", suffix=self.ident)

    def handle_probe(self, frame: Frame) -> bool:
        """True if `frame` is our own probe: our subscriptions are then all at the proxy
        (they travel in order on one pipe, the probe's last) and our publisher is
        connected (the probe came through it)."""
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
            for frame in self._latched.values():
                if frame.startswith(prefix):
                    try:
                        self.pub.send(frame, flags=zmq.NOBLOCK)
                        resent += 1
                    except zmq.Again:
                        self.tx_dropped += 1

    def close(self) -> None:
        """Close the sockets; blocks at most `linger_ms` to flush what is queued."""
        if self.ctx is None:
            return
        for sock in (self.pub, self.sub):
            if sock is not None:      # None: open() failed half-way
                sock.close()
        self.ctx.term()
        self.ctx = self.pub = self.sub = None


#: How far a sender's sequence number may move from the last one seen and still be
#: that sender's numbering: beyond it, in either direction, it is taken as a restart.
#: Far above what a full queue can lose between two messages (the HWM is 10 000).
SEQ_WINDOW = 1 << 16
#: (topic, sender) pairs remembered; the least recently seen is forgotten first, so
#: forged sender names cannot grow the table.
SEQ_MAX_SENDERS = 4096


class SeqTracker:
    """Counts gaps and drops duplicates per (topic, sender) by sequence number.

    Call `accept` only with frames whose body was validated: a garbage frame must not
    move the numbering. A number within `window` above the last one is the next
    message (what is skipped counts as gaps); within `window` at or below it, a
    duplicate (a latched re-send); anything further away, either way, is accepted as
    a restart of that sender's numbering and counted in `jumps`, never a stall: one
    forged frame with sequence 2**63 cannot make the real sender's next message look
    old, and fuzzed numbers do not inflate the gaps.
    """

    def __init__(self, window: int = SEQ_WINDOW, max_senders: int = SEQ_MAX_SENDERS) -> None:
        self.window = window
        self.max_senders = max_senders
        self._last: dict[tuple[str, str], int] = {}
        self.gaps = 0
        self.duplicates = 0
        self.jumps = 0
        self.last_jump: tuple[str, str, int, int] | None = None   # topic, sender, from, to

    def __len__(self) -> int:
        """(topic, sender) pairs remembered."""
        return len(self._last)

    def accept(self, frame: Frame) -> bool:
        """False if `frame` is a duplicate (a latched re-send already seen)."""
        key = (frame.name, frame.sender)
        last = self._last.pop(key, None)   # re-inserted below: the dict stays in LRU order
        seq = frame.seq
        if last is not None:
            if last < seq <= last + self.window:
                self.gaps += seq - last - 1
            elif last - self.window < seq <= last:
                self._last[key] = last
                self.duplicates += 1
                return False
            else:
                self.jumps += 1
                self.last_jump = (frame.name, frame.sender, last, seq)
        elif len(self._last) >= self.max_senders:
            del self._last[next(iter(self._last))]
        self._last[key] = seq
        return True


def default_ident(name: str) -> str:
    """``name/pid``: unique per process incarnation, so a respawned node restarts at seq 1."""
    return f"{name}/{os.getpid()}"
