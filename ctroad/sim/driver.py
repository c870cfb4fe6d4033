"""The paper's pass-test protocol as a scripted user.

Hold forward. The avatar is **stuck** when, while commanded forward, it has made
less than ``stuck_progress_m`` of progress along the scene's heading over the last
``stuck_window_s`` (measured on what playback showed). Then the user backs off:
backward for ``backoff_s``, then forward again. The test ends at the finish line
(passed) or at the scene's time limit (30 s in the paper: failed).
"""
from __future__ import annotations

from collections import deque

from ctroad.params import Params
from ctroad.planning.global_planner import Command


class PassTestDriver:
    def __init__(self, params: Params):
        self.params = params
        self.stuck_times = 0
        self._history: deque[tuple[float, float]] = deque()
        self._backoff_until: float | None = None

    @property
    def backing_off(self) -> bool:
        return self._backoff_until is not None

    def command(self, t_s: float, progress_m: float) -> Command:
        """The command at time t (s), given the shown progress along the heading (m)."""
        p = self.params
        if self._backoff_until is not None:
            if t_s < self._backoff_until:
                return Command(-1.0)
            self._backoff_until = None
            self._history.clear()
        self._history.append((t_s, progress_m))
        # Keep the newest sample at or before the window's start as the oldest one: the
        # progress is measured over at least the whole window whatever the spacing of the
        # samples (a wall clock's frames are not exactly one tick apart).
        h, start = self._history, t_s - p.stuck_window_s + 1e-6
        while len(h) >= 2 and h[1][0] <= start:
            h.popleft()
        t0, x0 = h[0]
        if t_s - t0 >= p.stuck_window_s - 1e-6 and progress_m - x0 < p.stuck_progress_m:
            self.stuck_times += 1
            self._backoff_until = t_s + p.backoff_s
            self._history.clear()
            return Command(-1.0)
        return Command(1.0)
