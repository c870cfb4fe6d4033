"""Two avatars in one world, with the right of way and without it, side by side: both
two-avatar scenes (the 1.4 m corridor, the right-angle crossing) at |Q| 3..7 and two
seeds, in process (``ctroad run``'s world), the two variants alternated run by run.

Per variant: runs passed and straight, frames the guard refused (``collisions_shown``:
a planned key frame that touched the other avatar, not shown), frames where the two
touched as drawn, the closest they came, failed planning calls, times a queue ran
dry, answers cut short for the right of way, the mean time to the finish line, and
the planning calls' p50 / p99 (all groups, ms).

    python benchmarks/avatars.py [--queues 3,4,5,6,7] [--seeds 0,1]
"""
from __future__ import annotations

import argparse
import statistics
from pathlib import Path

import numpy as np

SCENES = ("avatars_corridor.yaml", "avatars_crossing.yaml")
VARIANTS = {"right of way": {}, "without": {"right_of_way_m": 0.0}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queues", default="3,4,5,6,7")
    ap.add_argument("--seeds", default="0,1")
    args = ap.parse_args()
    from ctroad.params import Params
    from ctroad.scene.model import scenes_dir
    from ctroad.sim.runner import run_avatars

    runs = [(scenes_dir() / s, int(q), int(seed)) for s in SCENES for q in args.queues.split(",")
            for seed in args.seeds.split(",")]
    keys = ("passed", "straight", "refused", "touched", "failed", "dry", "yields")
    got = {name: {**{k: 0 for k in keys}, "closest": [], "time": [], "calls": []} for name in VARIANTS}
    for k, (scene, q, seed) in enumerate(runs):
        order = list(VARIANTS) if k % 2 == 0 else list(VARIANTS)[::-1]
        for name in order:
            rec = run_avatars(scene, q, seed, params=Params().with_overrides(VARIANTS[name]))
            s, g = rec.summary, got[name]
            avatars = list(s["per_avatar"].values())
            g["passed"] += s["passed"]
            g["straight"] += s["straight"]
            g["refused"] += s["collisions_shown"]
            g["touched"] += s["avatar_contacts_shown"]
            g["closest"].append(s["closest_avatars_m"])
            g["failed"] += sum(round(a["planner_failed_rate"] * a["planner_calls_total"]) for a in avatars)
            g["dry"] += sum(a["starvations"] for a in avatars)
            g["yields"] += sum(a["right_of_way_yields"] for a in avatars)
            g["time"] += [a["passed_time_s"] for a in avatars if a["passed_time_s"] is not None]
            g["calls"] += [x * 1e3 for r in rec.avatars.values() for x in r.call_latencies_s]
        print(f"\r{k + 1}/{len(runs)} runs", end="", flush=True)
    print()
    print("| variant | passed / straight | frames refused | frames touching | closest m (min / median) "
          "| failed calls | queues run dry | answers yielded | time to finish s (mean) | call ms p50 / p99 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, g in got.items():
        calls = np.array(g["calls"])
        print(f"| {name} | {g['passed']} / {g['straight']} of {len(runs)} | {g['refused']} | {g['touched']} "
              f"| {min(g['closest']):.3f} / {statistics.median(g['closest']):.3f} | {g['failed']} | {g['dry']} "
              f"| {g['yields']} | {statistics.mean(g['time']):.2f} "
              f"| {np.median(calls):.1f} / {np.percentile(calls, 99):.1f} |")
    print(f"\n{len(runs)} runs per variant: {', '.join(Path(s).stem for s in SCENES)} x |Q| {args.queues} x seeds "
          f"{args.seeds}")


if __name__ == "__main__":
    main()
