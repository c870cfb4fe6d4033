"""Python's cyclic garbage collector kept out of planning calls.

A planning call allocates enough containers to start the collector now and then: a
young generation's pass takes up to ~0.8 ms here, an older one's ~3 ms, and a full pass
over a planner's heap (its activity graph, its caches, the scene) 60-90 ms, three to
four times the 20 ms a call may take (in A-D x |Q| 3..7 x 3 seeds, 30 passes ended
inside calls, 16 ms of them). Inside :data:`collection_deferred` the collector makes no
pass. What the call allocates is counted as ever, so the pass it would have made runs
at the first allocation after it, once the answer is out and the planner waits for its
next request: nothing is left uncollected, and reference counting frees what it frees.
"""
from __future__ import annotations

import gc


class _Deferred:
    """The context manager (one, shared; it nests): entering it allocates nothing of its
    own, since an allocation there could start the very pass it keeps out (a
    generator-based one started a young pass at the entry of one call in seventy)."""

    def __init__(self) -> None:
        self._was_enabled: list[bool] = []

    def __enter__(self) -> None:
        enabled = gc.isenabled()
        gc.disable()
        self._was_enabled.append(enabled)

    def __exit__(self, *exc) -> bool:
        if self._was_enabled.pop():
            gc.enable()
        return False


#: ``with collection_deferred:``: no cyclic garbage collection inside; the collector's
#: state restored after (off stays off).
collection_deferred = _Deferred()
