"""Rewrite a log into a new, finished MCAP file: `recover` and `export_json`.

Both read the source with :class:`BagReader` (so an unfinished source is fine: they
take what is readable) and write schemas, channels, messages, metadata and attachments
in the source's order, then the summary and index.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from mcap import records as mr
from mcap.writer import CompressionType, Writer

from ctroad.bag import PROFILE, BagError
from ctroad.bag.reader import BagMessage, BagReader, Tail
from ctroad.bag.schema import schema_bytes, to_jsonable
from ctroad.messages.codec import Message, message_types
from ctroad.runtime.introspect import load_all_message_types


@dataclass
class RewriteReport:
    """What a rewrite kept and lost. `damage`: damaged records or chunks that were
    skipped; `skipped`: messages not converted, by topic (export)."""

    src: str
    dst: str
    tail: Tail
    messages: int = 0
    by_topic: dict[str, int] = field(default_factory=dict)
    last_log_ns: int = 0
    damage: list[str] = field(default_factory=list)
    skipped: dict[str, int] = field(default_factory=dict)

    def format(self) -> str:
        lines = [f"{self.src} → {self.dst}: {self.messages} messages on {len(self.by_topic)} topics",
                 f"source: {self.tail.describe()}"]
        for d in self.damage:
            lines.append(f"skipped: {d}")
        if not self.tail.finished:
            lines.append("lost: the incomplete record above, and whatever the writer still held "
                         "in memory when it died (not in the file, so it cannot be counted)")
            if self.messages:
                lines.append(f"last message kept: log time {self.last_log_ns} ns")
        for t, n in sorted(self.skipped.items()):
            lines.append(f"skipped {n} messages on {t} (undecodable, or their channel was lost)")
        return "\n".join(lines)


#: convert(message) -> its new body, or None to skip it.
Convert = Callable[[BagMessage], "bytes | None"]


def _rewrite(src: str | Path, dst: str | Path, encoding: str | None, convert: Convert | None,
             schema_for: Callable[[mr.Schema], tuple[str, bytes]] | None = None,
             note: dict[str, str] | None = None) -> RewriteReport:
    if Path(src).resolve() == Path(dst).resolve():
        raise BagError(f"refusing to rewrite {src} onto itself: name another output file")
    tmp = Path(f"{dst}.part")
    with BagReader(src) as bag, open(tmp, "wb") as out:
        rep = RewriteReport(str(src), str(dst), bag.tail)
        w = Writer(out, compression=CompressionType.ZSTD)
        assert bag.header is not None
        w.start(profile=bag.header.profile or PROFILE, library=bag.header.library)
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for r in bag.records(rep.damage):
            if isinstance(r, mr.Schema) and r.id not in schemas:
                name, data = (r.encoding, r.data) if schema_for is None else schema_for(r)
                schemas[r.id] = w.register_schema(r.name, name, data)
            elif isinstance(r, mr.Channel) and r.id not in channels:
                channels[r.id] = w.register_channel(r.topic, encoding or r.message_encoding,
                                                    schemas.get(r.schema_id, 0), dict(r.metadata))
            elif isinstance(r, mr.Message):
                ch = bag.channels.get(r.channel_id)
                if ch is None or r.channel_id not in channels:   # its channel was in a damaged chunk
                    key = f"channel {r.channel_id}"
                    rep.skipped[key] = rep.skipped.get(key, 0) + 1
                    continue
                data = r.data
                if convert is not None:
                    data = convert(BagMessage(ch, r.log_time, r.publish_time, r.sequence, r.data))
                    if data is None:
                        rep.skipped[ch.topic] = rep.skipped.get(ch.topic, 0) + 1
                        continue
                w.add_message(channels[r.channel_id], r.log_time, data, r.publish_time, r.sequence)
                rep.messages += 1
                rep.by_topic[ch.topic] = rep.by_topic.get(ch.topic, 0) + 1
                rep.last_log_ns = max(rep.last_log_ns, r.log_time)
            elif isinstance(r, mr.Metadata):
                w.add_metadata(r.name, dict(r.metadata))
            elif isinstance(r, mr.Attachment):
                w.add_attachment(r.create_time, r.log_time, r.name, r.media_type, r.data)
        rep.tail = bag.tail
        if note:
            w.add_metadata("rewrite", note)
        w.finish()
    os.replace(tmp, dst)   # the output appears only once complete
    return rep


def recover(src: str | Path, dst: str | Path) -> RewriteReport:
    """Rewrite `src` (finished or not) into a complete file `dst`, reporting the loss.

    Raises:
        BagError: `src` is not an MCAP file, or `dst` is `src`.
    """
    return _rewrite(src, dst, None, None, note={"recovered_from": str(src)})


def _json_body(m: BagMessage) -> bytes | None:
    try:
        value = m.decode()
    except BagError:
        return None
    if isinstance(value, Message):
        value = to_jsonable(value)
    return json.dumps(value, separators=(",", ":"), allow_nan=False).encode()


def _json_schema(s: mr.Schema) -> tuple[str, bytes]:
    cls: type[Message] | None = message_types().get(s.name)
    if cls is not None:
        return "jsonschema", schema_bytes(cls, "json")
    return s.encoding, s.data


def export_json(src: str | Path, dst: str | Path) -> RewriteReport:
    """Write `dst`: `src`'s messages with ``json`` message encoding and JSON Schemas
    (arrays as nested lists, bytes base64, NaN/inf as null), which Foxglove displays.
    Messages that cannot be decoded are skipped and counted in the report.

    Raises:
        BagError: `src` is not an MCAP file, or `dst` is `src`.
    """
    load_all_message_types()
    return _rewrite(src, dst, "json", _json_body, _json_schema, note={"exported_from": str(src)})
