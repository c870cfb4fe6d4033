"""Message logs on MCAP: write, read, inspect, replay, repair and export them.

A ctroad log is an MCAP file with one channel per topic, message encoding ``msgpack``
(the bodies exactly as they travelled on the bus), one JSON Schema per message type,
log and publish times in integer nanoseconds. Entry points:

- :class:`BagWriter` (``ctroad.bag.writer``): what the recorder node writes with.
- :class:`BagReader` (``ctroad.bag.reader``): messages by topic and time, decoded to the
  message dataclasses; works on files that were never finished (a killed recorder).
- :func:`bag_info`, :func:`recover`, :func:`export_json`, :class:`Player`.

Every error raised on purpose is a :class:`BagError`.
"""
from __future__ import annotations

from ctroad import CtroadError


class BagError(CtroadError):
    """A log file is missing, not MCAP, damaged, or was used against its rules."""


#: Message encoding of the channels the recorder writes (registered in the MCAP spec).
MSGPACK = "msgpack"
#: Profile string written in the MCAP header of ctroad logs.
PROFILE = "ctroad"

__all__ = ["BagError", "MSGPACK", "PROFILE"]
