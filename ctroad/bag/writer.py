"""BagWriter: one MCAP file, one channel per topic, one JSON Schema per message type.

Thread-safe (one lock): the recorder adds messages from its event loop while a
flusher thread closes the open chunk on a wall-clock period, so that what was received
more than one period ago is in the file even if the process is killed with SIGKILL.
(Flushed means handed to the OS: it survives the process, not a power cut; see
docs/bag.md.) After every flush the file is a valid, summary-less MCAP file that the
``mcap`` package's own ``make_reader`` opens without a repair step
(:mod:`ctroad.bag.tailguard`).
"""
from __future__ import annotations

import threading
import time
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer

import ctroad
from ctroad.bag import MSGPACK, PROFILE, BagError
from ctroad.bag.schema import schema_bytes
from ctroad.bag.tailguard import TailGuardFile
from ctroad.messages.codec import Message

_COMPRESSION = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4,
                "zstd": CompressionType.ZSTD}


class BagWriter:
    """Writes a ctroad log. The constructor does no I/O; `open()` creates the file.

    Args:
        path: file to create (an existing file is replaced).
        compression: "none", "lz4" or "zstd" (per chunk).
        chunk_size: a chunk is closed once its uncompressed size passes this, bytes.
        message_encoding: encoding name written on every channel.
    """

    def __init__(self, path: str | Path, compression: str = "zstd", chunk_size: int = 1 << 20,
                 message_encoding: str = MSGPACK) -> None:
        if compression not in _COMPRESSION:
            raise BagError(f"unknown compression {compression!r}: expected one of "
                           f"{', '.join(_COMPRESSION)}")
        self.path = Path(path)
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self.message_encoding = message_encoding
        self.lock = threading.Lock()
        self._file: Any = None
        self._mcap: Writer | None = None
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.messages = 0
        self.bytes = 0
        self._dirty = False
        self.last_flush_ns = 0

    # ------------------------------------------------------------------ lifecycle
    def open(self) -> "BagWriter":
        """Create the file and write the MCAP header.

        Raises:
            BagError: already open, or the file cannot be created.
        """
        if self._mcap is not None:
            raise BagError(f"{self.path}: bag writer is already open")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file = TailGuardFile(self.path)
        except OSError as exc:
            raise BagError(f"cannot create {self.path}: {exc}") from None
        self._mcap = Writer(self._file, chunk_size=self.chunk_size,
                            compression=_COMPRESSION[self.compression])
        self._mcap.start(profile=PROFILE, library=f"ctroad/{ctroad.__version__}")
        self._file.flush()   # from here on the file is a readable MCAP file
        self.last_flush_ns = time.monotonic_ns()
        return self

    def __enter__(self) -> "BagWriter":
        return self.open() if self._mcap is None else self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _need(self) -> Writer:
        if self._mcap is None:
            raise BagError(f"{self.path}: bag writer was not opened (or is closed)")
        return self._mcap

    @property
    def is_open(self) -> bool:
        return self._mcap is not None

    def close(self) -> None:
        """Write the summary and index (`finish`) and close the file; idempotent."""
        with self.lock:
            if self._mcap is None:
                return
            try:
                self._mcap.finish()
            finally:
                self._file.close()
                self._mcap = self._file = None

    # ------------------------------------------------------------------ contents
    def schema_id(self, type_name: str, version: int, cls: type[Message] | None) -> int:
        """Id of the schema of `type_name` (registered on first use); 0 when `cls` is
        None (a type this build does not know: the channel is written without schema)."""
        if cls is None:
            return 0
        key = f"{type_name}#{version}"
        sid = self._schemas.get(key)
        if sid is None:
            with self.lock:
                sid = self._schemas[key] = self._need().register_schema(
                    type_name, "jsonschema", schema_bytes(cls))
        return sid

    def channel(self, topic: str, type_name: str, version: int, cls: type[Message] | None,
                latched: bool = False, extra: dict[str, str] | None = None) -> int:
        """Id of `topic`'s channel, registered on first use with its type in metadata."""
        cid = self._channels.get(topic)
        if cid is None:
            sid = self.schema_id(type_name, version, cls)
            meta = {"type": type_name, "version": str(version), "latched": str(bool(latched)).lower(),
                    **(extra or {})}
            with self.lock:
                cid = self._channels[topic] = self._need().register_channel(
                    topic, self.message_encoding, sid, meta)
        return cid

    def write(self, channel_id: int, log_ns: int, publish_ns: int, data: bytes, sequence: int = 0) -> None:
        """Append one message (times in integer ns; `sequence` is kept modulo 2**32)."""
        with self.lock:
            self._need().add_message(channel_id, log_time=int(log_ns), data=data,
                                     publish_time=int(publish_ns), sequence=sequence & 0xFFFFFFFF)
            self.messages += 1
            self.bytes += len(data)
            self._dirty = True

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A named string→string record (launch file, arguments, versions, seeds...)."""
        with self.lock:
            self._need().add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def add_attachment(self, name: str, media_type: str, data: bytes, log_ns: int | None = None) -> None:
        """A named blob (for example the launch file's text)."""
        now = time.time_ns() if log_ns is None else int(log_ns)
        with self.lock:
            self._need().add_attachment(now, now, name, media_type, data)

    def flush(self) -> bool:
        """Close the open chunk and hand everything to the OS (metadata and
        attachments too). Returns False if there was nothing new to flush."""
        with self.lock:
            self.last_flush_ns = time.monotonic_ns()
            if self._mcap is None or not (self._dirty or self._file.pending):
                return False
            self._mcap.flush()
            self._dirty = False
            return True
