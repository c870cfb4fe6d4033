"""The one progress bar: redrawn in place on a terminal, lines in a log."""
from __future__ import annotations

import io

from ctroad.progress import bar


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_log_gets_lines_not_carriage_returns():
    log = io.StringIO()
    with bar(3, "render", unit="frame", stream=log, log_every_s=0) as b:
        for _ in range(3):
            b.update()
    text = log.getvalue()
    assert "\r" not in text
    lines = text.splitlines()
    assert lines[-1].startswith("render: 100%") and "3/3" in lines[-1]
    assert all(line == line.rstrip() for line in lines)


def test_a_terminal_redraws_in_place():
    tty = _Terminal()
    with bar(2, "bench", unit="run", stream=tty) as b:
        b.update(2)
    assert "\r" in tty.getvalue() and "bench: 100%" in tty.getvalue()


def test_disabled_writes_nothing():
    log = io.StringIO()
    with bar(2, "rerun", stream=log, disable=True) as b:
        b.update(2)
    assert log.getvalue() == ""
