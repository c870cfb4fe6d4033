"""The lockstep clock driver: advance simulated time only when the graph is quiet.

Pure bookkeeping (no sockets), used by the launcher. Tick ``k`` says time is
``k * tick_ns``; every node acknowledges a tick after its timers for it ran, with the
number of answers it still holds for (``Node.hold``). The next tick goes out only when
every expected node acknowledged the current one holding nothing.
"""
from __future__ import annotations

from ctroad.messages.runtime import ClockAck, ClockTick


class LockstepDriver:
    """Args: tick_ns: length of a tick; ticks: stop after this many (0: never)."""

    def __init__(self, nodes: list[str], tick_ns: int, ticks: int = 0) -> None:
        if tick_ns <= 0:
            raise ValueError(f"tick_ns must be > 0, got {tick_ns}")
        self.nodes = set(nodes)
        self.tick_ns = int(tick_ns)
        self.ticks = int(ticks)
        self.seq = 0
        self._acks: dict[str, tuple[int, int]] = {}

    def on_ack(self, ack: ClockAck) -> None:
        if ack.node in self.nodes and ack.seq == self.seq:
            self._acks[ack.node] = (ack.seq, ack.holds)

    def waiting_for(self) -> list[str]:
        """Nodes that have not yet acknowledged the current tick with nothing held."""
        return sorted(n for n in self.nodes if self._acks.get(n) != (self.seq, 0))

    @property
    def done(self) -> bool:
        """All `ticks` were sent and answered."""
        return bool(self.ticks) and self.seq >= self.ticks and not self.waiting_for()

    def current(self) -> ClockTick:
        return ClockTick(self.seq, self.seq * self.tick_ns)

    def next_tick(self, limit_ns: int | None = None) -> ClockTick | None:
        """The next tick if the current one is finished (the first one at once), else None.
        With `limit_ns`, no tick later than that time (time follows an outside clock)."""
        if self.seq and self.waiting_for():
            return None
        if self.ticks and self.seq >= self.ticks:
            return None
        if limit_ns is not None and (self.seq + 1) * self.tick_ns > limit_ns:
            return None
        self.seq += 1
        return self.current()
