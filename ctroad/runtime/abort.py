"""A stop that must not wait: the second Ctrl-C, or a launcher that died.

A node that is already stopping (flushing what it holds, e.g. rendering its video)
and gets another signal should give up *cleanly* instead of being killed mid-write.
Long loops on the way out call :func:`check`, which raises :class:`Aborted` once an
abort was requested, and files written under a temporary name are registered with
:func:`temporary` so that they are removed whatever the exit: an exception, the
interpreter's exit, or the bootstrap's hard exit when the launcher is gone. Only a
SIGKILL of the process itself can leave one (under its temporary name, never the
final one).
"""
from __future__ import annotations

import atexit
import os
import threading
from pathlib import Path

from ctroad import CtroadError

_requested = threading.Event()
_reason = ""
_lock = threading.Lock()
_temporary: set[str] = set()


class Aborted(CtroadError):
    """An abort was requested while this work was under way (see `check`)."""


def request(reason: str) -> None:
    """Ask every long stop-time loop of this process to give up (thread- and signal-safe)."""
    global _reason
    _reason = _reason or reason
    _requested.set()


def requested() -> bool:
    return _requested.is_set()


def check(what: str) -> None:
    """Raise Aborted if an abort was requested; `what` names the work given up."""
    if _requested.is_set():
        raise Aborted(f"{what} given up: {_reason}")


def temporary(path: str | os.PathLike) -> None:
    """Remove `path` at exit unless `finished(path)` is called first."""
    with _lock:
        _temporary.add(os.fspath(path))


def finished(path: str | os.PathLike) -> None:
    """`path` is complete (renamed into place) or already removed: forget it."""
    with _lock:
        _temporary.discard(os.fspath(path))


def remove_temporary() -> None:
    """Remove every registered file that was never finished."""
    with _lock:
        left = list(_temporary)
        _temporary.clear()
    for p in left:
        try:
            os.unlink(p)
        except OSError:
            pass


atexit.register(remove_temporary)
