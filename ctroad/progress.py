"""Progress bars: one library (tqdm), one look, on stderr.

    with bar(len(frames), "render", unit="frame") as b:
        for frame in frames:
            ...
            b.update()

On a terminal a bar redraws in place, about ten times a second. Into a pipe or a file
(a node's output under the launcher, a CI log) every redraw would be a carriage return
in one endless line, so there each redraw is a line of its own, at most every
`log_every_s`: a log then reads as lines.
"""
from __future__ import annotations

import sys
from typing import TextIO

from tqdm import tqdm


class _Lines:
    """What a bar writes, as lines: tqdm redraws with a carriage return and pads the
    rest of the old line with spaces."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream

    def write(self, text: str) -> None:
        for part in text.split("\r"):
            part = part.rstrip()
            if part:
                self.stream.write(part + "\n")

    def flush(self) -> None:
        self.stream.flush()


def is_terminal(stream: TextIO) -> bool:
    """Whether `stream` is a terminal (a bar may redraw in place there)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):   # no isatty, or closed
        return False


def bar(total: float | None, desc: str, *, unit: str = "it", stream: TextIO | None = None,
        log_every_s: float = 2.0, **options) -> tqdm:
    """A progress bar for `total` steps (None: a counter without an end) on `stream`
    (default stderr). `options` go to tqdm (``postfix``, ``bar_format``, ...)."""
    stream = stream if stream is not None else sys.stderr
    tty = is_terminal(stream)
    return tqdm(total=total, desc=desc, unit=unit, file=stream if tty else _Lines(stream),
                mininterval=0.1 if tty else log_every_s, dynamic_ncols=tty, ncols=None if tty else 80,
                **options)
