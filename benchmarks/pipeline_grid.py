"""The paper's grid through the process graph, wall clock: is every cell real-time?

Launches ``launch/scene_X.yaml`` for each scene x |Q| x seed (wall clock, the
renderer drawing live at 640x480, no video file) and reports per cell: passed,
straight, times stuck, the median time to pass, real_time
(no starvation caused by planning latency), planning-call latency p50/p99 beside
the slack the queue had when the call was made, answers that came after the
deadline they were given, anytime prefixes committed, collisions shown, and the
renderer's live frame rate while the pipeline ran.

    python benchmarks/pipeline_grid.py [--scenes ABCD] [--queues 3,5,7] [--seeds 0,1,2] [--out bench_out]
    python benchmarks/pipeline_grid.py --cells A3,D7 --foxglove both    # the Foxglove node's cost

``--foxglove on`` adds the Foxglove node (``viewer:=foxglove``) with a client of its
protocol subscribed to everything it advertises, as the Foxglove app would be, and
reports the messages and bytes a second the client received and the node's own CPU;
``both`` runs every launch without it and with it, one after the other, so the planners'
call latencies are compared under the same load of the host.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


URL_RE = re.compile(r"\[foxglove\] info: Foxglove: open connection, Foxglove WebSocket, (ws://\S+)")
PID_RE = re.compile(r"\[launch\] started foxglove \(pid (\d+)\)")


def _cpu_s(pid: int) -> float | None:
    """CPU time (user + system, s) of a running process, None once it has gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _watch_foxglove(lines: list[str], done: threading.Event, facts: dict) -> None:
    """While the launch runs: connect to its Foxglove node as the app would (subscribe to
    every channel), count what comes, and sample the node's CPU time (from the first
    message on: its start-up, the scene's checker built, is not what serving costs)."""
    from ctroad.viewer.foxglove_client import FoxgloveClient

    url = pid = None
    while not done.is_set() and (url is None or pid is None):
        text = "".join(lines)
        url = url or (m.group(1) if (m := URL_RE.search(text)) else None)
        pid = pid or (int(m.group(1)) if (m := PID_RE.search(text)) else None)
        time.sleep(0.05)
    if url is None:
        return

    def sample_cpu() -> None:
        while (cpu := _cpu_s(pid)) is not None:
            facts["node_cpu_s"] = cpu
            time.sleep(0.25)

    threading.Thread(target=sample_cpu, daemon=True).start()
    with FoxgloveClient(url, decode=False) as fg:   # counted, not decoded: its CPU is not the node's
        fg.wait_for_channels(["/avatar/body", "/scene/entities"])
        fg.subscribe()    # every advertised channel
        t0 = time.monotonic()
        for m in fg.messages(timeout_s=30):
            facts.setdefault("node_cpu0_s", facts.get("node_cpu_s", 0.0))   # its start-up is not its cost
            facts["messages"] = facts.get("messages", 0) + 1
            facts["bytes"] = facts.get("bytes", 0) + m.size
            facts["span_s"] = time.monotonic() - t0


def launch(scene: str, q: int, seed: int, out: Path, live_fps: float = 15.0,
           foxglove: bool = False) -> tuple[dict, dict, dict]:
    """One launch -> its summary, render.json and (with `foxglove`) what its Foxglove
    client received: messages, bytes, span_s and the node's node_cpu_s."""
    cmd = [sys.executable, "-m", "ctroad", "launch", str(REPO / "launch" / f"scene_{scene.lower()}.yaml"),
           f"queue_size:={q}", f"seed:={seed}", "video:=false", f"live_fps:={live_fps}", f"out:={out}"]
    if foxglove:
        cmd += ["viewer:=foxglove", "port:=0"]
    env = dict(os.environ, CTROAD_RUNTIME_DIR=str(out / "rt"))
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True)
    reader.start()
    facts: dict = {}
    done = threading.Event()
    watcher = threading.Thread(target=_watch_foxglove, args=(lines, done, facts), daemon=True) if foxglove else None
    if watcher:
        watcher.start()
    try:
        code = proc.wait(600)
    finally:
        done.set()
        if proc.poll() is None:
            proc.kill()
    reader.join(10)
    if watcher:
        watcher.join(40)
    if code not in (0, 1) or not (out / "summary.json").exists():
        raise RuntimeError(f"launch failed ({code}):\n{''.join(lines)[-3000:]}")
    render = json.loads((out / "render.json").read_text()) if (out / "render.json").exists() else {}
    return json.loads((out / "summary.json").read_text()), render, facts


def _median_passed_time(cell) -> str:
    times = [s["passed_time_s"] for s, _ in cell if s["passed"]]
    return f"{statistics.median(times):.1f}" if times else "-"


def _cells(args) -> list[tuple[str, int]]:
    if args.cells:
        return [(c[0].upper(), int(c[1:])) for c in args.cells.split(",") if c.strip()]
    return [(sc, int(q)) for sc in args.scenes for q in args.queues.split(",")]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", default="ABCD")
    ap.add_argument("--queues", default="3,5,7")
    ap.add_argument("--cells", default="", help="cells instead of scenes x queues, e.g. A3,D7")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--out", default="bench_out")
    ap.add_argument("--live-fps", type=float, default=15.0, help="the renderer's live rate (0: off)")
    ap.add_argument("--foxglove", choices=("off", "on", "both"), default="off",
                    help="the Foxglove node with a client subscribed to everything (both: each launch without, "
                         "then with it)")
    args = ap.parse_args()
    cells = _cells(args)
    seeds = [int(s) for s in args.seeds.split(",")]
    modes = {"off": [False], "on": [True], "both": [False, True]}[args.foxglove]
    jobs = [(sc, q, s, fox) for sc, q in cells for s in seeds for fox in modes]
    rows, t0 = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        for i, (sc, q, seed, fox) in enumerate(jobs, 1):
            s, r, f = launch(sc, q, seed, Path(tmp) / f"{sc}{q}{seed}{'f' * fox}", args.live_fps, fox)
            rows.append((sc, q, seed, fox, s, r, f))
            print(f"\r[{i}/{len(jobs)}] scene {sc} |Q|={q} seed={seed}" + " foxglove" * fox, end="",
                  file=sys.stderr, flush=True)
    print(f"\n{len(jobs)} launches in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    foxglove = args.foxglove != "off"
    lines = ["| cell | passed | straight | times stuck | passed time s | real time | starvations from latency "
             "| call ms p50 / p99 | slack ms p50 / min | late answers / calls | prefixes | collisions shown "
             "| live render fps |" + (" Foxglove msgs/s | KB/s | node CPU % |" if foxglove else ""),
             "|" + "---|" * (16 if foxglove else 13)]
    fps_all = []
    for sc, q in cells:
        for fox in modes:
            run = [(s, r, f) for (a, b, _, x, s, r, f) in rows if a == sc and b == q and x == fox]
            cell = [(s, r) for s, r, _ in run]
            fps = [r.get("live_fps_achieved") for _, r in cell if r.get("live_fps_achieved")]
            fps_all += fps
            fps_text = f"{statistics.median(fps):.1f}" if fps else "off"
            extra = ""
            if foxglove:
                got = [f for _, _, f in run if f.get("span_s")]
                cpu = [100 * (f["node_cpu_s"] - f["node_cpu0_s"]) / f["span_s"] for f in got]
                extra = (f" {statistics.median(f['messages'] / f['span_s'] for f in got):.0f} "
                         f"| {statistics.median(f['bytes'] / f['span_s'] / 1e3 for f in got):.0f} "
                         f"| {statistics.median(cpu):.1f} |" if got else " - | - | - |")
            label = f"{sc},{q}" + (" + Foxglove" if fox else "")
            lines.append(
                f"| {label} | {sum(s['passed'] for s, _ in cell)}/{len(cell)} "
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
                f"| {sum(s['collisions_shown'] for s, _ in cell)} | {fps_text} |" + extra)
    table = "\n".join(lines)
    print(table)
    detail = [d for (*_, s, _r, _f) in rows for d in s.get("late_answer_detail", [])]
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
    name = "-".join(f"{sc}{q}" for sc, q in cells)
    (out / f"pipeline_grid_{name}_live{args.live_fps:g}{'_foxglove-' + args.foxglove if foxglove else ''}.md"
     ).write_text(table + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
