"""Who drives: one rule for every source of /cmd.

**The newest active source wins; an idle source sends nothing.** A source is *active*
while its user asks for motion (a non-zero speed or turn), and for `release_s` after
that returned to zero, so the stop gets through (repeated, in case one is lost); then
it is silent. Playback applies the newest /cmd it received, whoever sent it. So a
browser viewer with no page open, or with no key held, never overrides `ctroad
teleop` or a script, and whichever user touched a key last is the one driving.

The scripted sources (the input node's pass test and timelines) are always active:
they drive by design, and a launch file starts them only when nobody else should.
"""
from __future__ import annotations


class ActiveSource:
    """Decides, each time a source could publish, whether it should.

    Args:
        release_s: how long a stop is still sent after the last non-zero command.
    """

    def __init__(self, release_s: float = 0.5) -> None:
        self.release_s = release_s
        self._until: float | None = None

    def should_send(self, speed: float, turn: float, now_s: float) -> bool:
        """True while the user asks for motion, and `release_s` after (the stop)."""
        if speed or turn:
            self._until = now_s + self.release_s
            return True
        return self._until is not None and now_s <= self._until

    @property
    def was_active(self) -> bool:
        """Whether this source ever drove (a final stop is owed only then)."""
        return self._until is not None
