"""The exact motion check, compiled bisection against the level-by-level one, side by side.

    python benchmarks/motion_check.py [--scenes ABCD] [--queues 3,5,7] [--seeds 0,1]

Runs the pass test (``ctroadmap``) on each cell and keeps every batch of motions the
search asked to bisect (those whose ends alone do not certify them), then times, batch by
batch in alternating order, the compiled path (:func:`ctroad.collision.kernels.certify_motions`,
with its exact fallback) and the level-by-level one (coal at the midpoints), on the same
motions from the same contexts, the ends' units already known to both. Prints motions
per second, per-batch medians and p99, the ratio, and the verdicts side by side. Both are
certificates (a motion either passes is free at every instant: tests/core/test_search.py);
where they differ it is a motion one of them could not certify within the depth limit,
mostly the compiled one, whose midpoint bounds are looser than coal's distances.
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from ctroad.planning import context
from ctroad.sim.runner import run_pass_test


def collect(cells) -> list:
    batches = []
    certify = context.SegmentContext._certify_env

    def keep(self, motions, max_depth):
        batches.append((self, motions, max_depth))
        return certify(self, motions, max_depth)

    context.SegmentContext._certify_env = keep
    try:
        for cell in cells:
            run_pass_test(*cell, "ctroadmap")
    finally:
        context.SegmentContext._certify_env = certify
    return batches


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="ABCD")
    ap.add_argument("--queues", default="3,5,7")
    ap.add_argument("--seeds", default="0,1")
    args = ap.parse_args()
    cells = [(s, int(q), int(seed)) for s in args.scenes for q in args.queues.split(",") for seed in args.seeds.split(",")]
    batches = collect(cells)
    times = {"compiled": [], "exact": []}
    verdicts = {"same": 0, "only the exact one passes": 0, "only the compiled one passes": 0}
    for i, (ctx, motions, depth) in enumerate(batches):
        runs = {"compiled": lambda: ctx._certify_env(motions, depth), "exact": lambda: ctx._bisect_env(motions, depth)}
        out = {name: run() for name, run in runs.items()}   # untimed: both now know the ends' units
        for name in (("compiled", "exact") if i % 2 else ("exact", "compiled")):
            t = time.perf_counter()
            runs[name]()
            times[name].append(time.perf_counter() - t)
        for a, b in zip(out["compiled"], out["exact"]):
            verdicts["same" if a == b else "only the exact one passes" if b else "only the compiled one passes"] += 1
    n = sum(len(m) for _, m, _ in batches)
    print(f"{len(cells)} runs, {len(batches)} batches, {n} motions bisected "
          f"(median {statistics.median(len(m) for _, m, _ in batches):.0f} a batch)")
    print(f"{'path':>9} {'motions/s':>10} {'batch median us':>16} {'batch p99 us':>13}")
    for name, ts in times.items():
        ts = np.array(ts)
        print(f"{name:>9} {n / ts.sum():>10.0f} {np.median(ts) * 1e6:>16.0f} {np.percentile(ts, 99) * 1e6:>13.0f}")
    ratio = np.array(times["exact"]) / np.array(times["compiled"])
    print(f"exact / compiled, batch by batch: median {np.median(ratio):.1f}x, total "
          f"{sum(times['exact']) / sum(times['compiled']):.1f}x")
    print("verdicts: " + ", ".join(f"{k} {v}" for k, v in verdicts.items()))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
