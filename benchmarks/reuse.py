"""Carrying the last answer on (``ctroadmap``'s ``reuse``), side by side with the search
alone: the same cells, in one process, the two alternated cell by cell so that the
machine's changing speed falls on both alike.

Per variant: planning calls (all groups, in process) p50 / p90 / p99 and their sum,
collision checks, runs passed and straight, collisions shown, and the naturalness
figures of the summary (the mean deviation from the goal, the RMS from the reference
motion, the upper body's jerk); then the ratios.

    python benchmarks/reuse.py [--scenes ABCD] [--queues 3,5,7] [--seeds 0,1,2]
"""
from __future__ import annotations

import argparse
import statistics

import numpy as np

VARIANTS = {"reuse": {}, "search alone": {"reuse": False}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="ABCD")
    ap.add_argument("--queues", default="3,5,7")
    ap.add_argument("--seeds", default="0,1,2")
    args = ap.parse_args()
    from ctroad.sim.runner import run_pass_test

    cells = [(s, int(q), int(seed)) for s in args.scenes for q in args.queues.split(",")
             for seed in args.seeds.split(",")]
    run_pass_test("C", 3, 1, "ctroadmap")   # the kernels load (or compile) before anything is timed
    got = {name: {"calls": [], "checks": 0, "passed": 0, "straight": 0, "shown": 0, "nat": [], "rms": [], "jerk": []}
           for name in VARIANTS}
    for k, cell in enumerate(cells):
        order = list(VARIANTS) if k % 2 == 0 else list(VARIANTS)[::-1]
        for name in order:
            rec = run_pass_test(*cell, "ctroadmap", planner_options=VARIANTS[name])
            s, g = rec.summary, got[name]
            g["calls"] += [x * 1e3 for x in rec.call_latencies_s]
            g["checks"] += s["collision_checks_total"]
            g["passed"] += s["passed"]
            g["straight"] += s["straight"]
            g["shown"] += s["collisions_shown"]
            g["nat"].append(s["naturalness_rad"])
            g["rms"].append(np.mean([s[f"rms_from_reference_{x}_rad"] for x in ("waist", "hl", "hr")]))
            g["jerk"].append(s["upper_jerk_p98_rad_s3"])
        print(f"\r{k + 1}/{len(cells)} cells", end="", flush=True)
    print()
    print("| variant | calls | call ms p50 / p90 / p99 | call s summed | checks | passed / straight | shown "
          "| naturalness rad (mean) | RMS from reference rad (mean) | jerk p98 rad/s^3 (median) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, g in got.items():
        a = np.array(g["calls"])
        print(f"| {name} | {len(a)} | {np.median(a):.2f} / {np.percentile(a, 90):.1f} / {np.percentile(a, 99):.1f} "
              f"| {a.sum() / 1e3:.2f} | {g['checks']} | {g['passed']} / {g['straight']} of {len(cells)} | {g['shown']} "
              f"| {statistics.mean(g['nat']):.4f} | {statistics.mean(g['rms']):.4f} "
              f"| {statistics.median(g['jerk']):.0f} |")
    on, off = (np.array(got[n]["calls"]) for n in VARIANTS)
    print(f"\nreuse / search alone, same run: call p50 {np.median(on) / np.median(off):.2f}x, "
          f"p99 {np.percentile(on, 99) / np.percentile(off, 99):.2f}x, summed {on.sum() / off.sum():.2f}x, "
          f"checks {got['reuse']['checks'] / got['search alone']['checks']:.2f}x")


if __name__ == "__main__":
    main()
