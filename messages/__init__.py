"""Message types of ctroad, their msgpack codec and the topic registry.

Mapped into the ctroad package (see pyproject.toml): import as ``ctroad.messages``.
Adding a type: a new module here with a ``@dataclass`` subclass of :class:`Message`
(``type_name=``, ``version=``) and its :func:`topic`. ``ctroad topic echo`` imports
every module of this package, so nothing needs listing; the runtime's own and the test
graph's types are imported below because the runtime always needs them.
"""
from __future__ import annotations

from ctroad.messages.codec import (MAX_FRAME_BYTES, DecodeError, Message, decode, encode,
                                   message_types)
from ctroad.messages.topics import Topic, TopicError, all_topics, lookup, topic
from ctroad.messages import demo, runtime  # noqa: F401  (registers their types and topics)

__all__ = ["MAX_FRAME_BYTES", "DecodeError", "Message", "Topic", "TopicError", "all_topics",
           "decode", "encode", "lookup", "message_types", "topic"]
