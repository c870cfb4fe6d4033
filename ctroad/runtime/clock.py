"""Clocks. Every time is integer nanoseconds.

* :class:`WallClock` (default): ``now_ns`` is the wall clock (stamps), timers run on the
  monotonic clock.
* :class:`LockstepClock`: time is whatever the driver's last tick said; timers fire
  only when a tick moves time past them, so a run depends only on its inputs.
"""
from __future__ import annotations

import time

WALL = "wall"
LOCKSTEP = "lockstep"
MODES = (WALL, LOCKSTEP)


class Clock:
    """Interface of both clocks."""

    mode: str = ""

    def now_ns(self) -> int:
        """Time for stamps, ns (wall: since the epoch; lockstep: simulated)."""
        raise NotImplementedError

    def timer_ns(self) -> int:
        """Time timers are scheduled on, ns (wall: monotonic; lockstep: simulated)."""
        raise NotImplementedError


class WallClock(Clock):
    mode = WALL

    def now_ns(self) -> int:
        return time.time_ns()

    def timer_ns(self) -> int:
        return time.monotonic_ns()


class LockstepClock(Clock):
    """Simulated time, set by ticks. Starts at `start_ns`."""

    mode = LOCKSTEP

    def __init__(self, start_ns: int = 0) -> None:
        self._now = int(start_ns)
        self.tick_seq = 0

    def now_ns(self) -> int:
        return self._now

    timer_ns = now_ns

    def advance_to(self, now_ns: int, seq: int | None = None) -> None:
        """Move time to `now_ns`.

        Raises:
            ValueError: `now_ns` is earlier than the current time.
        """
        if now_ns < self._now:
            raise ValueError(f"lockstep time cannot go back: {now_ns} < {self._now} ns")
        self._now = int(now_ns)
        if seq is not None:
            self.tick_seq = seq


def make_clock(mode: str) -> Clock:
    """A clock of `mode` ("wall" or "lockstep"). Raises ValueError on another mode."""
    if mode == WALL:
        return WallClock()
    if mode == LOCKSTEP:
        return LockstepClock()
    raise ValueError(f"unknown clock mode {mode!r}: expected one of {', '.join(MODES)}")


class Timer:
    """A periodic callback, fixed rate: due times are start + k·period, never drifting.

    After a stall longer than `max_catch_up` periods the missed ticks are skipped
    (counted in `skipped`) instead of firing in a burst.
    """

    def __init__(self, period_ns: int, callback, order: int, max_catch_up: int = 1000) -> None:
        if period_ns <= 0:
            raise ValueError(f"timer period must be > 0 ns, got {period_ns}")
        self.period_ns = int(period_ns)
        self.callback = callback
        self.order = order
        self.max_catch_up = max_catch_up
        self.next_ns: int | None = None   # None until the graph starts
        self.fired = 0
        self.skipped = 0
        self.cancelled = False

    def start(self, now_ns: int) -> None:
        self.next_ns = now_ns + self.period_ns

    def cancel(self) -> None:
        self.cancelled = True


def due_timers(timers: list[Timer], now_ns: int) -> list[Timer]:
    """Pop every due firing up to `now_ns`, in (due time, creation order) order.

    Returns the timers to call, one entry per firing, and advances their schedules.
    """
    out: list[tuple[int, int, Timer]] = []
    for t in timers:
        if t.cancelled or t.next_ns is None:
            continue
        late = (now_ns - t.next_ns) // t.period_ns
        if late > t.max_catch_up:
            t.skipped += late
            t.next_ns += late * t.period_ns
        while t.next_ns <= now_ns:
            out.append((t.next_ns, t.order, t))
            t.next_ns += t.period_ns
    out.sort(key=lambda x: (x[0], x[1]))
    return [t for _, _, t in out]
