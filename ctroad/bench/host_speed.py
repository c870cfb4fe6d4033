"""How fast the host runs a fixed piece of work, now: beside a latency figure, it tells a
slow spell of the machine from a slow call.

On a shared virtual machine the same planning call, the same work bit for bit, can take
twice as long for seconds at a time: its CPU time grows with its wall time (no preemption,
no page faults to see), so nothing inside the process shows why. :func:`reference_s`
times a fixed workload of the kind a planning call is made of (Python loops over dicts
and tuples, and small numpy operations), ~0.15 ms (the median of three); timed right after a
call, its ratio to the fastest seen says how fast the host ran then. It is a sign, not a
measure of the call: over A-D x |Q| 3,5,7 x 3 seeds, run three times (the same calls, the
same work), calls of 3 ms or more followed by a reference 1.5 times its fastest or more ran
a median 1.36 times slower than the same call's fastest run (p90 1.54); below 1.2 times,
1.04 (p90 1.15); correlation 0.56.
"""
from __future__ import annotations

import time

import numpy as np

_ROWS = np.linspace(-1.0, 1.0, 48).reshape(6, 8)
_KEYS = [(i % 7, i.to_bytes(2, "little")) for i in range(64)]


def _workload() -> float:
    """The fixed work (the same every time): a dict built and read, tuples made and
    compared, and small numpy arithmetic and reductions."""
    table: dict = {}
    acc = 0.0
    for rep in range(12):
        for k in _KEYS:
            table[k] = table.get(k, 0) + rep
        acc += sum(v for v in table.values() if v > rep)
        rows = _ROWS * (1.0 + rep * 1e-3)
        for r in rows:
            acc += float(r.dot(r))
        acc += float(np.minimum(rows, 0.5).sum()) + float(np.abs(rows).max(axis=1).sum())
    return acc


def reference_s(repeats: int = 3) -> float:
    """Seconds the fixed workload takes now (wall clock): the median of `repeats` runs,
    so that an interrupt in one of them does not count as a slow host (a spell lasts
    far longer than the three)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        _workload()
        times.append(time.perf_counter() - t0)
    return sorted(times)[len(times) // 2]


def slowness(samples: list[float], fastest: float | None = None) -> list[float]:
    """Each sample over the fastest (given, or the least of them): 1.0 is the host at its
    fastest, 2.0 half as fast."""
    if not samples:
        return []
    low = min(samples) if fastest is None else fastest
    return [s / low for s in samples]
