"""A file for the MCAP writer that is a valid MCAP file after every flush.

A writer killed with ``kill -9`` never writes its summary and footer, and the
``mcap`` package's own reader (``make_reader`` -> ``SeekingReader``) looks for the
footer at the end of the file first, so it could not open such a file at all. This
file object keeps a *summary-less tail* after what was flushed: a Data End record, a
Footer whose summary offset is 0, and the closing magic. For that form the mcap
reader falls back to reading the file front to back (``NonSeekingReader``), which
every reader call then does: ``iter_messages``, ``iter_decoded_messages``,
``iter_metadata``, ``iter_attachments``, ``get_header``; ``get_summary`` returns None.

Each flush moves the tail without a moment at which the file is unreadable:

1. the new tail is written at its new place, past the end (the gap reads as zeros);
2. the new data fills the gap (a partial write here is harmless: a linear reader
   still stops at the old tail, which is intact);
3. the old tail becomes a padding record (a private opcode, which MCAP readers
   skip); it is placed so that it never straddles a 4 KiB page, so this small write
   is not split by a kill.

At `close` the writer's own summary and footer go the same way, the summary-less
footer first and the real one last, over it, in place. A kill therefore loses at most
what was written since the last flush. Offsets the writer asks for (`tell`) are those
in the file, padding included, so its chunk and summary indexes stay right.
"""
from __future__ import annotations

import os
import struct

from mcap.opcode import Opcode

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
#: Private MCAP opcode (0x80-0xFF are for applications) of the padding records.
PAD_OPCODE = 0xC7
PAGE = 4096

_DATA_END = struct.pack("<BQI", Opcode.DATA_END, 4, 0)                 # 13 bytes, crc 0
_FOOTER_NO_SUMMARY = struct.pack("<BQQQI", Opcode.FOOTER, 20, 0, 0, 0)  # 29 bytes
TAIL = _DATA_END + _FOOTER_NO_SUMMARY + MAGIC                           # 50 bytes
FOOTER_AND_MAGIC = len(_FOOTER_NO_SUMMARY) + len(MAGIC)                 # 37 bytes


def pad_record(size: int) -> bytes:
    """A record of exactly `size` bytes (>= 9) that readers skip."""
    return struct.pack("<BQ", PAD_OPCODE, size - 9) + bytes(size - 9)


class TailGuardFile:
    """Write-only file for ``mcap.writer.Writer``: buffers what it is given and puts
    it into the file at `flush` (see the module docstring). Not thread-safe: the
    BagWriter's lock covers it."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._buf = bytearray()
        self._end = 0            # where the buffered bytes go (after the current tail)
        self._tail_at: int | None = None
        self._tail_len = 0
        self.finished = False

    # -- what the mcap writer uses ------------------------------------------------------
    def write(self, data: bytes) -> int:
        self._buf += data
        return len(data)

    def tell(self) -> int:
        return self._end + len(self._buf)

    def seekable(self) -> bool:
        return False

    def flush(self) -> None:
        """Put everything written so far into the file, followed by a summary-less tail."""
        if not self._buf or self._fd < 0:
            return
        data = bytes(self._buf)
        self._buf.clear()
        at = self._end + len(data)
        # The next tail must not straddle a page: pad before it when it would.
        if (at % PAGE) + len(TAIL) > PAGE:
            pad = PAGE - at % PAGE
            data += pad_record(pad) if pad >= 9 else b""
            if pad < 9:   # too small for a record: pad into the next page instead
                data += pad_record(pad + PAGE)
            at = self._end + len(data)
        os.pwrite(self._fd, TAIL, at)          # 1. the new tail, past the end
        os.pwrite(self._fd, data, self._end)   # 2. the data in between
        self._retire_tail()                    # 3. the old tail becomes padding
        self._tail_at, self._tail_len = at, len(TAIL)
        self._end = at + len(TAIL)

    def close(self) -> None:
        """Write the writer's last bytes (its summary and footer, if it finished) and
        close. A file whose writer finished ends exactly as the writer wrote it."""
        if self._fd < 0:
            return
        try:
            data = bytes(self._buf)
            if data.endswith(MAGIC) and len(data) >= FOOTER_AND_MAGIC and \
                    data[-FOOTER_AND_MAGIC] == Opcode.FOOTER:
                self._buf.clear()
                body, final = data[:-FOOTER_AND_MAGIC], data[-FOOTER_AND_MAGIC:]
                at = self._end + len(body)
                os.pwrite(self._fd, _FOOTER_NO_SUMMARY + MAGIC, at)   # readable meanwhile
                os.pwrite(self._fd, body, self._end)
                self._retire_tail()
                os.pwrite(self._fd, final, at)                           # the real footer, in place
                self._tail_at = None
                self._end = at + len(final)
                self.finished = True
            else:
                self.flush()
        finally:
            os.close(self._fd)
            self._fd = -1

    @property
    def pending(self) -> int:
        """Bytes written by the writer but not yet in the file."""
        return len(self._buf)

    @property
    def closed(self) -> bool:
        return self._fd < 0

    def _retire_tail(self) -> None:
        if self._tail_at is not None:
            os.pwrite(self._fd, pad_record(self._tail_len), self._tail_at)
