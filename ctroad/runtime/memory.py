"""Give memory back to the OS after a burst of large messages.

A flood of big frames (refused or not) passes through buffers that glibc's malloc
keeps after they are freed, so a node stayed hundreds of MiB larger after a burst that
it had dropped at once (a 50 MB message left a planner 58 MB larger). ``trim()``
returns the free pages of every malloc arena (``malloc_trim(0)``); nodes call it after
heartbeats that saw refusals, the proxy once a second. ``large_blocks_mapped()`` fixes
the size from which a block is mapped on its own (and unmapped when freed): glibc
raises that threshold after each large block freed, so after one 10 MB frame every
later one came from the heap, where freed pages stayed behind (the proxy kept 20 MB
of three). Elsewhere than glibc both do nothing.
"""
from __future__ import annotations

import ctypes
import ctypes.util

#: Blocks from this size up are mapped on their own, bytes (glibc's M_MMAP_THRESHOLD).
MAPPED_FROM_BYTES = 1 << 20
_M_MMAP_THRESHOLD = -3

try:
    _libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6")
    _trim = _libc.malloc_trim
    _trim.argtypes = [ctypes.c_size_t]
    _mallopt = _libc.mallopt
    _mallopt.argtypes = [ctypes.c_int, ctypes.c_int]
except (OSError, AttributeError):
    _trim = _mallopt = None


def trim() -> bool:
    """Return freed heap memory to the OS; True if some was returned."""
    return bool(_trim(0)) if _trim is not None else False


def large_blocks_mapped(threshold: int = MAPPED_FROM_BYTES) -> bool:
    """From now on, map every block of `threshold` bytes or more on its own, so that
    freeing it gives it back at once; True if set."""
    return bool(_mallopt(_M_MMAP_THRESHOLD, threshold)) if _mallopt is not None else False
