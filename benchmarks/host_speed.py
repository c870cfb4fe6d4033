"""How steady this machine's speed is: a fixed workload timed back to back.

    python benchmarks/host_speed.py [--seconds 30]

Times :func:`ctroad.bench.host_speed.reference_s` (a fixed ~0.15 ms of the Python and
small numpy work a planning call is made of, the median of three runs) for as long as
asked, and prints its median, p90, p99 and max over the fastest, each second's median
over the fastest, and the slow spells (seconds whose median is 1.3 times the fastest or
more). On a shared virtual machine the same work can take twice as long for seconds
at a time: a planning call's p99 over a grid is in effect its slowest few calls, so read it
beside this (``benchmarks/paper_grid.py`` prints the host's speed after each timed call).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from ctroad.bench.host_speed import reference_s, slowness

SPELL = 1.3


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args()
    samples, seconds = [], []
    t_end = time.perf_counter() + args.seconds
    while time.perf_counter() < t_end:
        t0 = time.perf_counter()
        this = []
        while time.perf_counter() - t0 < 1.0:
            this.append(reference_s())
        samples += this
        seconds.append(this)
    fastest = min(samples)
    slow = np.array(slowness(samples, fastest))
    per_second = [float(np.median(slowness(s, fastest))) for s in seconds]
    print(f"{len(samples)} samples of a fixed {fastest * 1e3:.3f} ms workload in {len(seconds)} s")
    print(f"over the fastest: p50 {np.percentile(slow, 50):.2f}, p90 {np.percentile(slow, 90):.2f}, "
          f"p99 {np.percentile(slow, 99):.2f}, max {slow.max():.2f}")
    print("each second's median over the fastest:", " ".join(f"{x:.2f}" for x in per_second))
    spells = [i for i, x in enumerate(per_second) if x >= SPELL]
    print(f"slow seconds (median >= {SPELL}x the fastest): {len(spells)} of {len(per_second)}"
          + (f", at {', '.join(str(i) for i in spells)} s" if spells else ""))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
