"""BagReader: messages of a ctroad log by topic and time, finished file or not.

The reader walks the file's top-level records itself (opcode, length, payload) and
lets the ``mcap`` package parse each complete one, so a file cut short by a killed
writer reads up to its last complete record and says where the cut is (`tail`)
instead of failing. Messages come in file order, which for the recorder's files is
log-time order.

    with BagReader("run.mcap") as bag:
        for m in bag.messages(topics=["/plan/request"], start_ns=t0):
            m.topic, m.log_time_ns, m.decode()      # -> the message dataclass
"""
from __future__ import annotations

import json
import struct
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any, BinaryIO, Iterator

from mcap import records as mr
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.stream_reader import breakup_chunk

from ctroad.bag import MSGPACK, BagError
from ctroad.messages.codec import DecodeError, Message, decode, message_types
from ctroad.runtime.introspect import load_all_message_types

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_HEAD = struct.Struct("<BQ")
#: Records longer than this are treated as damage, not read (a garbage length field
#: must not make the reader allocate gigabytes).
MAX_RECORD_BYTES = 1 << 31

_PARSERS = {Opcode.HEADER: mr.Header, Opcode.FOOTER: mr.Footer, Opcode.SCHEMA: mr.Schema,
            Opcode.CHANNEL: mr.Channel, Opcode.CHUNK: mr.Chunk, Opcode.MESSAGE_INDEX: mr.MessageIndex,
            Opcode.CHUNK_INDEX: mr.ChunkIndex, Opcode.ATTACHMENT: mr.Attachment,
            Opcode.ATTACHMENT_INDEX: mr.AttachmentIndex, Opcode.STATISTICS: mr.Statistics,
            Opcode.METADATA: mr.Metadata, Opcode.METADATA_INDEX: mr.MetadataIndex,
            Opcode.SUMMARY_OFFSET: mr.SummaryOffset, Opcode.DATA_END: mr.DataEnd}


@dataclass
class Tail:
    """How a scan ended. `finished`: the writer's footer (with its summary) and the
    closing magic. `flushed`: the summary-less tail a flush leaves (the writer was
    killed, or is still writing: every flushed message is there). Otherwise
    `good_bytes` were readable and the rest (`file_bytes - good_bytes`) was cut off;
    `cut_opcode` / `cut_length` describe the incomplete record there, if any."""

    file_bytes: int = 0
    good_bytes: int = 0
    finished: bool = False
    flushed: bool = False
    cut_opcode: int | None = None
    cut_length: int | None = None
    cut_time_ns: tuple[int, int] | None = None   # log-time range of a cut-off chunk, if readable

    @property
    def lost_bytes(self) -> int:
        return self.file_bytes - self.good_bytes

    def describe(self) -> str:
        if self.finished:
            return "finished (summary and index present)"
        if self.flushed and not self.lost_bytes:
            return ("unfinished: complete up to the writer's last flush (no summary: its writer was "
                    "killed or is still writing)")
        what = ""
        if self.cut_opcode is not None:
            name = Opcode(self.cut_opcode).name if self.cut_opcode in Opcode._value2member_map_ else \
                f"opcode 0x{self.cut_opcode:02x}"
            what = f": an incomplete {name} record" + (
                f" of {self.cut_length} bytes" if self.cut_length is not None else "")
            if self.cut_time_ns is not None:
                what += f" holding messages logged {self.cut_time_ns[0]} .. {self.cut_time_ns[1]} ns"

        return (f"unfinished: {self.good_bytes} of {self.file_bytes} bytes readable, "
                f"{self.lost_bytes} bytes lost at the end{what}")


@dataclass(frozen=True)
class ChannelInfo:
    """A channel: its topic, encoding and the ctroad type it carries ('' if unknown)."""

    id: int
    topic: str
    message_encoding: str
    type_name: str
    version: int
    latched: bool
    schema_name: str = ""
    metadata: dict = field(default_factory=dict, compare=False)


@dataclass
class BagMessage:
    """One logged message. `data` is the body as written (msgpack for recorded logs)."""

    channel: ChannelInfo
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes

    @property
    def topic(self) -> str:
        return self.channel.topic

    def decode(self) -> Any:
        """The message: a Message dataclass (msgpack channels) or a dict (json).

        Raises:
            BagError: the body does not decode (bad bytes, unknown type or version).
        """
        enc = self.channel.message_encoding
        try:
            if enc == MSGPACK:
                cls = message_types().get(self.channel.type_name)
                if cls is None:  # not imported yet: load every messages module once
                    load_all_message_types()
                    cls = message_types().get(self.channel.type_name)
                return decode(self.data, self.topic, cls)
            if enc == "json":
                return json.loads(self.data)
        except (DecodeError, ValueError) as exc:
            raise BagError(f"message on {self.topic} at log time {self.log_time_ns} ns: {exc}") from None
        raise BagError(f"channel {self.topic}: cannot decode message encoding {enc!r}")


def _channel_info(ch: mr.Channel, schemas: dict[int, mr.Schema]) -> ChannelInfo:
    meta = dict(ch.metadata)
    schema = schemas.get(ch.schema_id)
    try:
        version = int(meta.get("version", "0"))
    except ValueError:
        version = 0
    return ChannelInfo(ch.id, ch.topic, ch.message_encoding,
                       meta.get("type") or (schema.name if schema else ""), version,
                       meta.get("latched") == "true", schema.name if schema else "", meta)


def scan_records(f: BinaryIO, tail: Tail, damage: list[str] | None = None) -> Iterator[tuple[int, Any]]:
    """(offset, record) for each complete top-level record of an open file; chunks are
    yielded whole. Fills `tail` as it goes.

    Raises:
        BagError: a complete record that cannot be parsed (damage, not truncation),
            unless `damage` is a list: the record is then skipped and described there.
    """
    f.seek(0, 2)
    tail.file_bytes = size = f.tell()
    pos = len(MAGIC)
    f.seek(pos)
    tail.good_bytes = pos
    while True:
        head = f.read(_HEAD.size)
        if len(head) < _HEAD.size:
            if head:
                tail.cut_opcode = head[0]
            return
        opcode, length = _HEAD.unpack(head)
        if length > MAX_RECORD_BYTES or pos + _HEAD.size + length > size:
            tail.cut_opcode, tail.cut_length = opcode, length
            if opcode == Opcode.CHUNK:   # its first fields say which messages were lost
                times = f.read(16)
                if len(times) == 16:
                    tail.cut_time_ns = struct.unpack("<QQ", times)
            return
        payload = f.read(length)
        parser = _PARSERS.get(opcode)
        if parser is not None:
            try:
                stream = ReadDataStream(BytesIO(payload))
                rec = parser.read(stream, length) if opcode == Opcode.MESSAGE else parser.read(stream)
            except Exception as exc:
                what = f"damaged {Opcode(opcode).name} record at byte {pos}: {type(exc).__name__}: {exc}"
                if damage is None:
                    raise BagError(what) from None
                damage.append(what)
                rec = None
            if rec is not None:
                yield pos, rec
        pos += _HEAD.size + length
        tail.good_bytes = pos
        if opcode == Opcode.FOOTER:
            if f.read(len(MAGIC)) != MAGIC:
                return
            tail.good_bytes = pos = pos + len(MAGIC)
            summary_start = struct.unpack_from("<Q", payload)[0] if len(payload) >= 8 else 0
            if summary_start or pos >= size:
                tail.finished = bool(summary_start)
                tail.flushed = not summary_start
                return
            # A summary-less tail with more after it: the writer was killed between
            # writing its next flush and retiring this tail (ctroad.bag.tailguard).
            tail.flushed = False


class BagReader:
    """Reads a ctroad (or any MCAP) log. The constructor does no I/O.

    Raises (from `open` and the iterators):
        BagError: no such file, not an MCAP file, or a damaged record.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self._f: BinaryIO | None = None
        self.header: mr.Header | None = None
        self.tail = Tail()
        self.schemas: dict[int, mr.Schema] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self.chunks = 0
        self.finished = False   # set by open(): the file ends with a footer and the magic

    def open(self) -> "BagReader":
        if self._f is not None:
            raise BagError(f"{self.path}: bag reader is already open")
        try:
            self._f = open(self.path, "rb")
        except OSError as exc:
            raise BagError(f"cannot open {self.path}: {exc.strerror or exc}") from None
        magic = self._f.read(len(MAGIC))
        if magic != MAGIC:
            self.close()
            raise BagError(f"{self.path} is not an MCAP file (no MCAP magic at its start"
                           f"{'; it is empty' if not magic else ''})")
        for _, rec in scan_records(self._f, Tail()):
            if isinstance(rec, mr.Header):
                self.header = rec
            break
        if self.header is None:
            self.close()
            raise BagError(f"{self.path}: MCAP file without a header record (cut short at the start?)")
        # Finished files end with a footer record (opcode, length 20, 20 bytes) that
        # points at a summary, and the magic; a flushed but unfinished one's footer
        # points nowhere (summary_start 0: ctroad.bag.tailguard).
        self._f.seek(0, 2)
        size = self._f.tell()
        self._f.seek(max(0, size - 37))
        end = self._f.read(37)
        self.finished = (len(end) == 37 and end[0] == Opcode.FOOTER and end[-8:] == MAGIC
                         and struct.unpack_from("<Q", end, 9)[0] != 0)
        return self

    def __enter__(self) -> "BagReader":
        return self.open() if self._f is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None

    def _need(self) -> BinaryIO:
        if self._f is None:
            raise BagError(f"{self.path}: bag reader was not opened")
        return self._f

    def records(self, damage: list[str] | None = None) -> Iterator[Any]:
        """Every record in file order, chunks opened (schemas, channels, messages,
        metadata, attachments, ...). Updates `schemas`, `channels` and `tail`.

        Raises:
            BagError: a damaged record or chunk (bad CRC, bad compression...), unless
                `damage` is a list: it is then skipped and described there.
        """
        f = self._need()
        self.tail = Tail()
        self.chunks = 0
        for pos, rec in scan_records(f, self.tail, damage):
            if isinstance(rec, mr.Chunk):
                self.chunks += 1
                try:
                    inner = breakup_chunk(rec, validate_crc=True)
                except Exception as exc:
                    what = (f"{self.path}: damaged chunk at byte {pos} (log time "
                            f"{rec.message_start_time} .. {rec.message_end_time} ns): "
                            f"{type(exc).__name__}: {exc}")
                    if damage is None:
                        raise BagError(what) from None
                    damage.append(what)
                    continue
            else:
                inner = [rec]
            for r in inner:
                if isinstance(r, mr.Schema):
                    self.schemas[r.id] = r
                elif isinstance(r, mr.Channel) and r.id not in self.channels:
                    self.channels[r.id] = _channel_info(r, self.schemas)
                yield r

    def messages(self, topics: list[str] | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages whose topic is in `topics` (None: all) and whose log time is in
        [start_ns, end_ns) (None: unbounded), in file order."""
        want = set(topics) if topics is not None else None
        for r in self.records():
            if not isinstance(r, mr.Message):
                continue
            ch = self.channels.get(r.channel_id)
            if ch is None:
                raise BagError(f"{self.path}: message on unknown channel {r.channel_id}")
            if want is not None and ch.topic not in want:
                continue
            if (start_ns is not None and r.log_time < start_ns) or (end_ns is not None and r.log_time >= end_ns):
                continue
            yield BagMessage(ch, r.log_time, r.publish_time, r.sequence, r.data)

    def decoded(self, topics: list[str] | None = None, start_ns: int | None = None,
                end_ns: int | None = None) -> Iterator[tuple[str, int, Message]]:
        """(topic, log_time_ns, message) for each message, decoded (see `messages`)."""
        for m in self.messages(topics, start_ns, end_ns):
            yield m.topic, m.log_time_ns, m.decode()

    def metadata(self) -> dict[str, dict[str, str]]:
        """Every metadata record by name (a later record of the same name wins)."""
        return {r.name: dict(r.metadata) for r in self.records() if isinstance(r, mr.Metadata)}

    def attachments(self) -> dict[str, bytes]:
        """Every attachment's data by name."""
        return {r.name: r.data for r in self.records() if isinstance(r, mr.Attachment)}
