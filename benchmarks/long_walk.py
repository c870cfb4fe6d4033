"""A long scripted walk: do the activity graphs, memory and planning time stay bounded?

The paper's Enhance grows the activity graphs for ever. ctroad keeps at most
``max_added`` run-time vertices per graph (the oldest is forgotten) and bounds its
caches. This walks back and forth through each scene (forward 9 s, back 9 s, ...)
for a total of ``--minutes`` of simulated time and prints, per minute: the graphs'
sizes, the process's peak RSS, and the planning-call latency median / p99.

    python benchmarks/long_walk.py [--minutes 10]
"""
from __future__ import annotations

import argparse
import resource
import sys

import numpy as np

from ctroad.avatar import load_skeleton
from ctroad.sim.runner import run_pass_test
from ctroad.sim.script import ScriptedDriver, back_and_forth


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--queue-size", type=int, default=5)
    ap.add_argument("--planner", default="ctroadmap")
    args = ap.parse_args()
    skeleton = load_skeleton()
    per_scene = args.minutes * 60 / 4
    rows = []
    offset = 0.0
    for scene in "ABCD":
        calls = []

        def on_call(t, plan, latency, calls=calls):
            calls.append((t, latency))

        rec = run_pass_test(scene, args.queue_size, 0, args.planner, skeleton=skeleton, max_time_s=per_scene,
                            driver=ScriptedDriver(back_and_forth(per_scene)), stop_at_finish=False, on_call=on_call)
        s = rec.summary
        for minute in range(int(np.ceil(per_scene / 60))):
            lat = [l for t, l in calls if minute * 60 <= t < (minute + 1) * 60]
            if lat:
                rows.append((scene, offset / 60 + minute, np.median(lat) * 1e3, np.percentile(lat, 99) * 1e3))
        offset += per_scene
        peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"scene {scene}: {per_scene:.0f} s simulated, {s['planner_calls_total']} calls, success "
              f"{s['planner_success_rate']}, collisions shown {s['collisions_shown']}, graph vertices {s['graph_vertices']} "
              f"(added over the run {s['vertices_added']}), peak RSS {peak:.0f} MiB", flush=True)
    print("\nminute  scene  call ms p50  p99")
    for scene, minute, p50, p99 in rows:
        print(f"{minute:6.1f}  {scene:>5}  {p50:11.1f}  {p99:5.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
