"""Refused messages: counted per (topic, kind), logged once per (topic, kind), bounded.

Every message a node cannot use is refused the same way, wherever it was found out:
a frame that does not parse, a body the codec refuses (:class:`DecodeError`: its
type, a field's type or value), or a callback that finds a well-typed message
inconsistent with what the node knows (:class:`MessageRefused`). The message is
dropped, the node keeps running, the count goes into the heartbeat, and the first one
of each (topic, kind) is logged with its detail. A flood of garbage therefore costs
one line per kind, never one per message, and the table stays bounded even when the
topic names themselves are garbage (a node that subscribes to everything).
"""
from __future__ import annotations

from typing import Callable

from ctroad import CtroadError
from ctroad.messages.topics import _NAME_RE

#: (topic, kind) pairs kept apart; later new pairs are counted under OVERFLOW.
MAX_KEYS = 512
OVERFLOW = ("(other topics)", "(other kinds)")
#: What a topic that is not a valid topic name is counted under (it is never printed).
BAD_NAME = "(invalid topic name)"


class MessageRefused(CtroadError):
    """Raised by a subscription callback: this message is well typed but does not fit
    (a start vector of the wrong length for this skeleton, key frames of the wrong
    width...). Dispatch counts and logs it like a codec refusal; the node goes on.

    `kind` names the problem without values (it is the counting key: keep it stable);
    `detail` says what was seen. Raise it before changing any state.
    """

    def __init__(self, kind: str, detail: str = "") -> None:
        self.kind = kind
        self.detail = detail
        super().__init__(f"{kind}: {detail}" if detail else kind)


def printable_topic(name: str) -> str:
    """`name` if it is a valid topic name, else a placeholder (garbage is not echoed)."""
    return name if isinstance(name, str) and len(name) <= 256 and _NAME_RE.match(name) else BAD_NAME


class Refusals:
    """The refusal table of one node. `log(text)` is called once per new (topic, kind)."""

    def __init__(self, log: Callable[[str], None], max_keys: int = MAX_KEYS) -> None:
        self._log = log
        self.max_keys = max_keys
        self.counts: dict[tuple[str, str], int] = {}
        self.total = 0

    def add(self, topic: str, kind: str, detail: str = "") -> None:
        topic = printable_topic(topic)
        key = (topic, kind)
        n = self.counts.get(key)
        if n is None and len(self.counts) >= self.max_keys:
            key = OVERFLOW
            n = self.counts.get(key)
            if n is None:
                self._log(f"more than {self.max_keys} kinds of refused messages: further new kinds are "
                          "counted together, not logged")
        self.counts[key] = (n or 0) + 1
        self.total += 1
        if n is None and key != OVERFLOW:
            what = f"{kind}: {detail}" if detail and not detail.startswith(kind) else (detail or kind)
            self._log(f"refused a message on {topic}: {what[:300]} (further ones of this kind on this "
                      "topic are counted, not logged)")

    def by_topic(self) -> dict[str, int]:
        """Refused messages per topic."""
        out: dict[str, int] = {}
        for (t, _), n in self.counts.items():
            out[t] = out.get(t, 0) + n
        return out

    def nested(self) -> dict[str, dict[str, int]]:
        """{topic: {kind: count}} (the heartbeat's form)."""
        out: dict[str, dict[str, int]] = {}
        for (t, k), n in self.counts.items():
            out.setdefault(t, {})[k] = n
        return out
