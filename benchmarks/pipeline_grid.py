"""The paper's grid through the process graph, wall clock: is every cell real-time?

Launches ``launch/scene_X.yaml`` for each scene x |Q| x seed (wall clock, the
renderer drawing live at 640x480, no video file) and reports per cell: passed,
straight, times stuck, the median time to pass, real_time
(no starvation caused by planning latency), planning-call latency p50/p99 beside
the slack the queue had when the call was made, answers that came after the
deadline they were given, anytime prefixes committed, collisions shown, and the
renderer's live frame rate while the pipeline ran.

    python benchmarks/pipeline_grid.py [--scenes ABCD] [--queues 3,5,7] [--seeds 0,1,2] [--out bench_out]
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def launch(scene: str, q: int, seed: int, out: Path, live_fps: float = 15.0) -> tuple[dict, dict]:
    cmd = [sys.executable, "-m", "ctroad", "launch", str(REPO / "launch" / f"scene_{scene.lower()}.yaml"),
           f"queue_size:={q}", f"seed:={seed}", "video:=false", f"live_fps:={live_fps}", f"out:={out}"]
    env = dict(os.environ, CTROAD_RUNTIME_DIR=str(out / "rt"))
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=env)
    if proc.returncode not in (0, 1) or not (out / "summary.json").exists():
        raise RuntimeError(f"launch failed ({proc.returncode}):\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    render = json.loads((out / "render.json").read_text()) if (out / "render.json").exists() else {}
    return json.loads((out / "summary.json").read_text()), render


def _median_passed_time(cell) -> str:
    times = [s["passed_time_s"] for s, _ in cell if s["passed"]]
    return f"{statistics.median(times):.1f}" if times else "-"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="ABCD")
    ap.add_argument("--queues", default="3,5,7")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--out", default="bench_out")
    ap.add_argument("--live-fps", type=float, default=15.0, help="the renderer's live rate (0: off)")
    args = ap.parse_args()
    queues = [int(q) for q in args.queues.split(",")]
    seeds = [int(s) for s in args.seeds.split(",")]
    jobs = [(sc, q, s) for sc in args.scenes for q in queues for s in seeds]
    rows, t0 = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i, (sc, q, seed) in enumerate(jobs, 1):
            s, r = launch(sc, q, seed, Path(tmp) / f"{sc}{q}{seed}", args.live_fps)
            rows.append((sc, q, seed, s, r))
            print(f"\r[{i}/{len(jobs)}] scene {sc} |Q|={q} seed={seed}", end="", file=sys.stderr, flush=True)
    print(f"\n{len(jobs)} launches in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    lines = ["| cell | passed | straight | times stuck | passed time s | real time | starvations from latency "
             "| call ms p50 / p99 | slack ms p50 / min | late answers / calls | prefixes | collisions shown "
             "| live render fps |", "|" + "---|" * 13]
    fps_all = []
    for sc in args.scenes:
        for q in queues:
            cell = [(s, r) for (a, b, _, s, r) in rows if a == sc and b == q]
            fps = [r.get("live_fps_achieved") for _, r in cell if r.get("live_fps_achieved")]
            fps_all += fps
            fps_text = f"{statistics.median(fps):.1f}" if fps else "off"
            lines.append(
                f"| {sc},{q} | {sum(s['passed'] for s, _ in cell)}/{len(cell)} "
                f"| {sum(s['straight'] for s, _ in cell)}/{len(cell)} | {sum(s['stuck_times'] for s, _ in cell)} "
                f"| {_median_passed_time(cell)} "
                f"| {'Y' if all(s['real_time'] for s, _ in cell) else 'N'} "
                f"| {sum(s['latency_starvations'] for s, _ in cell)} "
                f"| {statistics.median(s['plan_call_ms_p50'] for s, _ in cell):.1f} / "
                f"{max(s['plan_call_ms_p99'] for s, _ in cell):.1f} "
                f"| {statistics.median(s['plan_slack_ms_p50'] for s, _ in cell):.0f} / "
                f"{min(s['plan_slack_ms_min'] for s, _ in cell):.0f} "
                f"| {sum(s['late_answers'] or 0 for s, _ in cell)} / {sum(s['planner_calls_total'] for s, _ in cell)} "
                f"| {sum(s['prefix_answers'] for s, _ in cell)} "
                f"| {sum(s['collisions_shown'] for s, _ in cell)} | {fps_text} |")
    table = "\n".join(lines)
    print(table)
    detail = [d for (*_, s, _r) in rows for d in s.get("late_answer_detail", [])]
    if detail:
        # A late answer whose local planners alone took longer than its deadline gave
        # it was the planners' overrun; otherwise the graph took the time (the root
        # planner, the messages, processes waiting for a CPU).
        planners = [d for d in detail if d["waist_ms"] + d["arms_ms"] > d["budget_ms"]]
        print(f"\nlate answers split ({len(detail)}): the local planners alone over the deadline in "
              f"{len(planners)}, the rest of the graph's time in {len(detail) - len(planners)}; graph ms median "
              f"{statistics.median(d['graph_ms'] for d in detail):.0f}, over by median "
              f"{statistics.median(d['latency_ms'] - d['budget_ms'] for d in detail):.0f} ms")
        hopped = [d for d in detail if "to_waist_ms" in d]
        if hopped:
            def med(key):
                return statistics.median(d[key] for d in hopped)
            print(f"  hop by hop ({len(hopped)} with one attempt), medians: request to the waist's start "
                  f"{med('to_waist_ms'):.0f} ms (the root planner's own {med('root_ms'):.0f}), waist "
                  f"{med('waist_ms'):.0f}, the waist's end to the last arm's start {med('waist_to_arm_ms'):.0f}, "
                  f"arm {med('arms_ms'):.0f}, its end to playback {med('arm_to_answer_ms'):.0f}")
    if fps_all:
        print(f"\nlive renderer, 640x480, while the pipeline ran: median {statistics.median(fps_all):.1f} fps "
              f"(min {min(fps_all):.1f})")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / f"pipeline_grid_q{'-'.join(map(str, queues))}_live{args.live_fps:g}.md").write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
