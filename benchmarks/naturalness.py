"""Naturalness per planner, as character animation measures it, for each clip library.

Every planner runs scenes A-D (|Q| and seeds as given) with the bundled clips and with
the captured ones (``clip_library=deepmimic``); each row averages its runs' upper-body
jerk (mean, p98), each group's RMS deviation from the library's reference, the
foot-skating ratio and ctroad's departure, beside the pass rate and the frames shown
in collision. The reference rows are each library's own animation walked with nothing
in the way (the canned planner on an empty 8 m floor): what the clip itself scores.

    python benchmarks/naturalness.py [--queues 5] [--seeds 0] [--jobs 2] [--planners all]
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor

LIBRARIES = ("bundled", "deepmimic")
COLUMNS = (("pass", "passed"), ("shown", "collisions_shown"), ("departure", "naturalness_rad"),
           ("jerk mean", "upper_jerk_mean_rad_s3"), ("jerk p98", "upper_jerk_p98_rad_s3"),
           ("RMS waist", "rms_from_reference_waist_rad"), ("RMS left arm", "rms_from_reference_hl_rad"),
           ("RMS right arm", "rms_from_reference_hr_rad"), ("skating", "foot_skating_ratio"))


def one(job):
    scene, q, seed, planner, library = job
    import numpy as np

    from ctroad.params import Params
    from ctroad.scene.model import Scene
    from ctroad.sim.runner import run_pass_test

    if scene == "empty":
        scene = Scene("empty", "generated", (), np.zeros(3), 8.0, 30.0)
    s = run_pass_test(scene, q, seed, planner, params=Params(clip_library=library)).summary
    return {**{k: s.get(k) for _, k in COLUMNS}, "planner": planner, "library": library, "scene": s["scene"]}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--queues", default="5")
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--scenes", default="ABCD")
    ap.add_argument("--planners", default="all")
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    from ctroad.planning import registry

    planners = registry.usable() if args.planners == "all" else args.planners.split(",")
    queues = [int(q) for q in args.queues.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(sc, q, seed, pl, lib) for lib in LIBRARIES for pl in planners for sc in args.scenes
            for q in queues for seed in seeds]
    jobs += [("empty", queues[0], 0, "canned", lib) for lib in LIBRARIES]
    t0 = time.perf_counter()
    rows = []
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for i, row in enumerate(pool.map(one, jobs), 1):
            rows.append(row)
            print(f"\r[{i}/{len(jobs)}] {row['library']} {row['planner']} {row['scene']}", end="",
                  file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(f"{len(jobs)} runs in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    head = "| library | planner | runs | " + " | ".join(c for c, _ in COLUMNS) + " |"
    print(head)
    print("|" + "---|" * (3 + len(COLUMNS)))
    for lib in LIBRARIES:
        groups = [(f"{pl}", [r for r in rows if r["library"] == lib and r["planner"] == pl and r["scene"] != "empty"])
                  for pl in planners]
        groups.append(("the clip itself (canned, empty floor)",
                       [r for r in rows if r["library"] == lib and r["scene"] == "empty"]))
        for name, runs in groups:
            cells = []
            for _, key in COLUMNS:
                values = [float(r[key]) for r in runs if r[key] is not None]
                cells.append(f"{statistics.fmean(values):.3g}" if values else "-")
            print(f"| {lib} | {name} | {len(runs)} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
