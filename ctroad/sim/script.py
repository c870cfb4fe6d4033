"""A scripted user: a timeline of commands, as data.

A timeline is a list of ``{t: seconds, speed: -1..1, turn: rad/s}`` entries, each
holding until the next (YAML or a Python list). Used for long walks and for the
input node's scripted mode.
"""
from __future__ import annotations

import bisect
from pathlib import Path

from ctroad.datafile import Document
from ctroad.planning.global_planner import Command


class ScriptedDriver:
    def __init__(self, timeline: list[dict]):
        entries = sorted(((float(e["t"]), Command(float(e.get("speed", 0.0)), float(e.get("turn", 0.0))))
                          for e in timeline), key=lambda x: x[0])
        if not entries:
            raise ValueError("a timeline needs at least one entry")
        self._times = [t for t, _ in entries]
        self._cmds = [c for _, c in entries]
        self.stuck_times = 0

    @classmethod
    def load(cls, path: str | Path) -> "ScriptedDriver":
        """Raises DataFileError naming the entry and field that is wrong."""
        doc = Document.load(path)
        rows = doc.sequence((), min_length=1)
        for i in range(len(rows)):
            doc.mapping((i,), ["t", "speed", "turn"], required=["t"])
            doc.number((i, "t"), minimum=0)
            if "speed" in rows[i]:
                doc.number((i, "speed"), minimum=-1, maximum=1)
            if "turn" in rows[i]:
                doc.number((i, "turn"), minimum=-3, maximum=3)
        return cls(rows)

    def command(self, t_s: float, progress_m: float) -> Command:
        i = bisect.bisect_right(self._times, t_s + 1e-9) - 1
        return self._cmds[i] if i >= 0 else Command()


def back_and_forth(duration_s: float, leg_s: float = 9.0) -> list[dict]:
    """Walk forward for `leg_s`, back for `leg_s`, and so on, for `duration_s`."""
    out, t, sign = [], 0.0, 1.0
    while t < duration_s:
        out.append({"t": t, "speed": sign})
        t += leg_s
        sign = -sign
    return out
