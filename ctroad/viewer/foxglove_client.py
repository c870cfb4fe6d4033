"""A client of Foxglove's WebSocket protocol, as the Foxglove app is one: it reads the
channels a server advertises, subscribes to them, and decodes each message by its
channel's encoding (protobuf by the schema the server sent, or JSON).

    with FoxgloveClient("ws://127.0.0.1:8765") as fg:
        fg.subscribe(fg.wait_for_channels(["/avatar/body"]))
        for m in fg.messages(timeout_s=5):
            print(m.topic, m.data)            # a dict, whatever the encoding

It speaks the protocol foxglove-sdk serves (subprotocol ``foxglove.sdk.v1``: JSON text
frames for control, binary frames ``0x01, subscription id (u32), log time (u64 ns),
payload`` for messages). Used by the tests and benchmarks of :mod:`ctroad.nodes.foxglove`;
needs ``websockets`` and ``protobuf`` (the ``dev`` extra), imported when a client opens.
"""
from __future__ import annotations

import base64
import json
import struct
import time
from dataclasses import dataclass
from typing import Iterable, Iterator

from ctroad import CtroadError

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
_HEADER = struct.Struct("<BIQ")


class FoxgloveProtocolError(CtroadError):
    """The server broke the protocol, or did not answer in time."""


@dataclass(frozen=True)
class Channel:
    id: int
    topic: str
    encoding: str
    schema_name: str
    schema: str              # as advertised (base64 for a binary schema)
    schema_encoding: str


@dataclass(frozen=True)
class Received:
    topic: str
    log_time_ns: int
    data: dict | None        # the message, decoded (None: the client does not decode)
    size: int                # its payload's bytes


class FoxgloveClient:
    """One connection to a Foxglove WebSocket server. The constructor does no I/O.
    `decode`: decode each message (False: count it only, as a benchmark does, whose own
    CPU would otherwise be on the machine's account)."""

    def __init__(self, url: str, open_timeout_s: float = 10.0, decode: bool = True) -> None:
        self.url, self.open_timeout_s, self.decode = url, open_timeout_s, decode
        self.channels: dict[int, Channel] = {}
        self.server_info: dict = {}
        self._ws = None
        self._subscribed: dict[int, Channel] = {}     # subscription id -> channel
        self._decoders: dict[int, object] = {}
        self._pending: list[Received] = []
        self.closed = False          # the server closed the connection

    def open(self) -> "FoxgloveClient":
        from websockets.sync.client import connect

        # Entered at once: the connection is this object's to close (websockets warns of
        # a connection that is not).
        self._ws = connect(self.url, subprotocols=[SUBPROTOCOL], open_timeout=self.open_timeout_s,
                           max_size=None).__enter__()
        return self

    def close(self) -> None:
        if self._ws is not None:
            self._ws.close()
            self._ws = None

    def __enter__(self) -> "FoxgloveClient":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    # -- control ---------------------------------------------------------------------------
    def _handle_text(self, text: str) -> None:
        msg = json.loads(text)
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for c in msg["channels"]:
                self.channels[c["id"]] = Channel(c["id"], c["topic"], c["encoding"], c.get("schemaName", ""),
                                                 c.get("schema", ""), c.get("schemaEncoding", ""))
        elif op == "unadvertise":
            for i in msg["channelIds"]:
                self.channels.pop(i, None)

    def _receive(self, timeout_s: float) -> bool:
        """Handle one frame; False when none came within `timeout_s`, or the server
        closed the connection (`closed` then says so)."""
        from websockets.exceptions import ConnectionClosed

        if self._ws is None:
            raise FoxgloveProtocolError("the client is not open")
        if self.closed:
            return False
        try:
            frame = self._ws.recv(timeout=max(timeout_s, 0.0))
        except TimeoutError:
            return False
        except ConnectionClosed:
            self.closed = True
            return False
        if isinstance(frame, str):
            self._handle_text(frame)
            return True
        if len(frame) < _HEADER.size or frame[0] != MESSAGE_DATA:
            raise FoxgloveProtocolError(f"unexpected binary frame (opcode {frame[0] if frame else None})")
        _, sub, log_time = _HEADER.unpack_from(frame)
        channel = self._subscribed.get(sub)
        if channel is not None:
            payload = bytes(frame[_HEADER.size:])
            data = self._decode(sub, channel, payload) if self.decode else None
            self._pending.append(Received(channel.topic, log_time, data, len(payload)))
        return True

    def wait_for_channels(self, topics: Iterable[str], timeout_s: float = 10.0) -> list[Channel]:
        """The advertised channels of `topics`, once all are advertised.

        Raises:
            FoxgloveProtocolError: not all were advertised within `timeout_s`.
        """
        wanted, end = set(topics), time.monotonic() + timeout_s
        while True:
            found = [c for c in self.channels.values() if c.topic in wanted]
            if {c.topic for c in found} == wanted:
                return found
            if time.monotonic() >= end or self.closed:
                raise FoxgloveProtocolError(f"not advertised within {timeout_s} s: "
                                            f"{', '.join(sorted(wanted - {c.topic for c in found}))} (advertised: "
                                            f"{', '.join(sorted(c.topic for c in self.channels.values()))})")
            self._receive(end - time.monotonic())

    def subscribe(self, channels: Iterable[Channel] | None = None) -> None:
        """Subscribe to `channels` (default: every advertised one)."""
        chosen = list(self.channels.values() if channels is None else channels)
        subs = []
        for c in chosen:
            sub = len(self._subscribed) + 1
            self._subscribed[sub] = c
            subs.append({"id": sub, "channelId": c.id})
        self._ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))

    # -- data --------------------------------------------------------------------------------
    def _decode(self, sub: int, channel: Channel, payload: bytes) -> dict:
        if channel.encoding == "json":
            return json.loads(payload)
        if channel.encoding != "protobuf":
            raise FoxgloveProtocolError(f"{channel.topic}: cannot decode encoding {channel.encoding!r}")
        from google.protobuf import json_format

        cls = self._decoders.get(sub)
        if cls is None:
            cls = self._decoders[sub] = protobuf_class(channel.schema_name, base64.b64decode(channel.schema))
        return json_format.MessageToDict(cls.FromString(payload), preserving_proto_field_name=True)

    def messages(self, timeout_s: float) -> Iterator[Received]:
        """The messages of the subscribed channels as they come, until none has come for
        `timeout_s` or the server closed the connection."""
        while True:
            while self._pending:
                yield self._pending.pop(0)
            if not self._receive(timeout_s):
                return


def protobuf_class(schema_name: str, descriptors: bytes):
    """The message class named `schema_name` in a serialized FileDescriptorSet (what a
    protobuf channel advertises, base64-decoded)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    files = descriptor_pb2.FileDescriptorSet.FromString(descriptors)
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))
