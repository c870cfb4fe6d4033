"""The topic registry: every topic name is spelled once, here or beside its type.

A :class:`Topic` binds a name to the one message type it carries and says whether it
is *latched* (its last message is re-sent to every subscriber that joins later) and
whether it is *shared* (graph-wide: a node in a namespace uses it under its own name;
every other topic is ``/<namespace>/...`` on the wire for such a node).
Code refers to topics by these objects, never by string; launch files may remap the
name a node uses (remapping changes the wire name, not the type).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Generic, TypeVar

from ctroad import CtroadError
from ctroad.messages.codec import Message

M = TypeVar("M", bound=Message)

_NAME_RE = re.compile(r"^(/[A-Za-z0-9_]+)+$")
_TOPICS: dict[str, "Topic"] = {}


class TopicError(CtroadError):
    """A topic name is malformed, unknown, or registered twice."""


def check_name(name: str) -> str:
    """Return `name` if it is a valid topic name (``/a/b_c``), else raise TopicError."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise TopicError(f"bad topic name {name!r}: expected '/'-separated words of "
                         "letters, digits and '_', starting with '/'")
    return name


@dataclass(frozen=True)
class Topic(Generic[M]):
    """A named channel carrying one message type.

    Attributes:
        name: wire name, e.g. ``/demo/data``.
        msg_type: the Message subclass published on it.
        latched: late subscribers get the last message.
        doc: one line for ``ctroad topic list``.
        shared: graph-wide, never namespaced (the runtime's topics, what several
            avatars tell each other).
    """

    name: str
    msg_type: type[M]
    latched: bool = False
    doc: str = ""
    shared: bool = False


def topic(name: str, msg_type: type[M], *, latched: bool = False, doc: str = "", shared: bool = False) -> Topic[M]:
    """Register and return a topic.

    Raises:
        TopicError: bad name, or the name is already registered with another type.
    """
    check_name(name)
    if not (isinstance(msg_type, type) and issubclass(msg_type, Message)):
        raise TopicError(f"topic {name}: msg_type must be a Message subclass, got {msg_type!r}")
    t = Topic(name, msg_type, latched, doc, shared)
    old = _TOPICS.get(name)
    if old is not None and (old.msg_type.TYPE_NAME, old.latched) != (msg_type.TYPE_NAME, latched):
        raise TopicError(f"topic {name} is already registered for {old.msg_type.TYPE_NAME}")
    _TOPICS[name] = t
    return t


def lookup(name: str) -> Topic:
    """The registered topic called `name`, or the one `name` is in a namespace
    (``/a0/avatar/state`` is /avatar/state's in namespace a0).

    Raises:
        TopicError: no such topic.
    """
    found = _TOPICS.get(name)
    parts = name.split("/")[1:]
    for i in range(1, len(parts)):
        if found is not None:
            break
        inner = _TOPICS.get("/" + "/".join(parts[i:]))
        found = inner if inner is not None and not inner.shared else None
    if found is None:
        raise TopicError(f"unknown topic {name!r}; known: {', '.join(sorted(_TOPICS))}")
    return found


def all_topics() -> list[Topic]:
    """Every registered topic, sorted by name."""
    return [_TOPICS[k] for k in sorted(_TOPICS)]
