"""`ctroad bag info`: topics, types, counts, rates, duration and size of a log.

Reads the whole file with :class:`BagReader` (no index needed), so it works the same on a
finished file and on one whose writer was killed; the tail says which it is. A damaged
record or chunk (bad CRC, bad compression) is skipped and listed in `damage`: what the
undamaged ones hold is still reported (``ctroad bag info`` then exits with code 3).
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from mcap import records as mr

from ctroad.bag.reader import BagReader, Tail
from ctroad.units import NS


@dataclass
class TopicStats:
    topic: str
    type_name: str
    encoding: str
    count: int = 0
    bytes: int = 0
    first_ns: int = 0
    last_ns: int = 0

    @property
    def rate_hz(self) -> float:
        """Mean rate over the topic's own span (0 with fewer than two messages)."""
        span = self.last_ns - self.first_ns
        return (self.count - 1) / (span / NS) if self.count > 1 and span > 0 else 0.0


@dataclass
class BagInfo:
    """What `bag_info` found. Times in ns; `duration_ns` spans first to last log time."""

    path: str
    size_bytes: int
    profile: str
    library: str
    tail: Tail
    messages: int = 0
    chunks: int = 0
    start_ns: int = 0
    end_ns: int = 0
    topics: dict[str, TopicStats] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: list[str] = field(default_factory=list)
    damage: list[str] = field(default_factory=list)   # damaged records and chunks, skipped

    @property
    def duration_ns(self) -> int:
        return self.end_ns - self.start_ns if self.messages else 0

    def to_json(self) -> str:
        d = asdict(self)
        d["duration_ns"] = self.duration_ns
        d["tail"]["lost_bytes"] = self.tail.lost_bytes
        for name, t in self.topics.items():
            d["topics"][name]["rate_hz"] = t.rate_hz
        return json.dumps(d, indent=1)

    def format(self) -> str:
        dur = self.duration_ns / NS
        lines = [f"path:        {self.path}",
                 f"size:        {self.size_bytes / 1e6:.3f} MB",
                 f"state:       {self.tail.describe()}",
                 f"written by:  {self.library} (profile {self.profile or '-'})",
                 f"messages:    {self.messages} in {self.chunks} chunks",
                 f"duration:    {dur:.3f} s" + (f" (log time {self.start_ns} .. {self.end_ns} ns)"
                                                if self.messages else ""),
                 "topics:"]
        width = max((len(t) for t in self.topics), default=0)
        for name in sorted(self.topics):
            t = self.topics[name]
            lines.append(f"  {name:<{width}}  {t.count:>8} msgs  {t.rate_hz:>9.1f} Hz  "
                         f"{t.bytes / 1e3:>10.1f} kB  [{t.type_name or '?'}, {t.encoding}]")
        if self.metadata:
            lines.append("metadata:")
            for name in sorted(self.metadata):
                kv = ", ".join(f"{k}={v}" for k, v in sorted(self.metadata[name].items()))
                lines.append(f"  {name}: {kv[:300]}{'...' if len(kv) > 300 else ''}")
        if self.attachments:
            lines.append(f"attachments: {', '.join(self.attachments)}")
        if self.damage:
            lines.append(f"DAMAGED: {len(self.damage)} record(s) skipped; the figures above count the rest")
            lines += [f"  {d}" for d in self.damage]
        return "\n".join(lines)


def bag_info(path: str | Path) -> BagInfo:
    """Scan `path` and summarise it.

    Raises:
        BagError: not an MCAP file (truncation and damage are reported, not raised).
    """
    with BagReader(path) as bag:
        assert bag.header is not None
        info = BagInfo(str(path), Path(path).stat().st_size, bag.header.profile,
                       bag.header.library, bag.tail)
        for r in bag.records(info.damage):
            if isinstance(r, mr.Message):
                ch = bag.channels[r.channel_id]
                t = info.topics.get(ch.topic)
                if t is None:
                    t = info.topics[ch.topic] = TopicStats(ch.topic, ch.type_name, ch.message_encoding,
                                                           first_ns=r.log_time)
                t.count += 1
                t.bytes += len(r.data)
                t.first_ns = min(t.first_ns, r.log_time)
                t.last_ns = max(t.last_ns, r.log_time)
                if not info.messages:
                    info.start_ns = info.end_ns = r.log_time
                info.messages += 1
                info.start_ns = min(info.start_ns, r.log_time)
                info.end_ns = max(info.end_ns, r.log_time)
            elif isinstance(r, mr.Metadata):
                info.metadata[r.name] = dict(r.metadata)
            elif isinstance(r, mr.Attachment):
                info.attachments.append(r.name)
        for ch in bag.channels.values():   # channels that never carried a message
            info.topics.setdefault(ch.topic, TopicStats(ch.topic, ch.type_name, ch.message_encoding))
        info.chunks = bag.chunks
        info.tail = bag.tail
        return info
