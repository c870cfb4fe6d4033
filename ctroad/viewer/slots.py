"""Thread-safe hand-over between the viewer node's thread and the HTTP threads.

The node's thread must never wait for a browser: it only ever *replaces* a value under
a short lock. Each HTTP client keeps the sequence number of what it sent last and
waits for a newer one, so a slow client skips values (counted as drops) instead of
queueing them — there is no queue to grow, whatever the number of clients.
"""
from __future__ import annotations

import collections
import threading
import time
from typing import Any


class LatestSlot:
    """The newest value, with a sequence number; readers wait for a newer one."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._value: Any = None
        self._seq = 0
        self._closed = False

    def put(self, value: Any) -> None:
        """Replace the value (never blocks on readers) and wake every waiting reader."""
        with self._cond:
            self._value = value
            self._seq += 1
            self._cond.notify_all()

    def latest(self) -> tuple[int, Any]:
        with self._cond:
            return self._seq, self._value

    def wait_newer(self, seq: int, timeout: float) -> tuple[int, Any] | None:
        """The value if its sequence is above `seq`, waiting up to `timeout` s.

        Returns None on timeout or once the slot is closed (the server is stopping).
        """
        with self._cond:
            if not self._cond.wait_for(lambda: self._seq > seq or self._closed, timeout):
                return None
            if self._closed:
                return None
            return self._seq, self._value

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed


class CommandSlot:
    """The browser's latest command; it lapses to a stop after `hold_s` without a refresh.

    The page re-sends a held key's command several times a second, so a page closed or
    frozen while a key is down stops the avatar instead of walking it away forever.
    """

    def __init__(self, hold_s: float = 0.6) -> None:
        self.hold_s = hold_s
        self._lock = threading.Lock()
        self._speed = 0.0
        self._turn = 0.0
        self._at = 0.0
        self.received = 0

    def set(self, speed: float, turn: float) -> None:
        with self._lock:
            self._speed, self._turn, self._at = speed, turn, time.monotonic()
            self.received += 1

    def get(self) -> tuple[float, float]:
        """(speed, turn) now: the latest command, or (0, 0) once it is stale."""
        with self._lock:
            if time.monotonic() - self._at > self.hold_s:
                return 0.0, 0.0
            return self._speed, self._turn


class Ring:
    """The last `n` items (planning calls for the plot); copied out under a lock."""

    def __init__(self, n: int) -> None:
        self._lock = threading.Lock()
        self._items: collections.deque = collections.deque(maxlen=n)
        self.total = 0

    def append(self, item: Any) -> None:
        with self._lock:
            self._items.append(item)
            self.total += 1

    def items(self) -> list:
        with self._lock:
            return list(self._items)


class Counter:
    """A thread-safe counter of named events (clients, frames sent, frames dropped)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._n: dict[str, int] = collections.defaultdict(int)

    def add(self, key: str, n: int = 1) -> None:
        with self._lock:
            self._n[key] += n

    def snapshot(self) -> dict[str, int]:
        with self._lock:
            return dict(self._n)
