"""Give memory back to the OS after a burst of large messages.

A flood of big frames (refused or not) passes through buffers that glibc's malloc
keeps after they are freed, so a node stayed hundreds of MiB larger after a burst that
it had dropped at once (a 50 MB message left a planner 58 MB larger). ``trim()``
returns the free pages of every malloc arena (``malloc_trim(0)``); nodes call it after
heartbeats that saw refusals, the proxy once a second. Elsewhere than glibc it does
nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util

try:
    _trim = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6").malloc_trim
    _trim.argtypes = [ctypes.c_size_t]
except (OSError, AttributeError):
    _trim = None


def trim() -> bool:
    """Return freed heap memory to the OS; True if some was returned."""
    return bool(_trim(0)) if _trim is not None else False
