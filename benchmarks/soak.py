"""Soak: a long scripted back-and-forth walk through a scene launch with the live
renderer and the recorder on. Does any node grow, does planning slow down, is the
log complete?

    python benchmarks/soak.py                     # the full run: 30 minutes
    python benchmarks/soak.py --minutes 3 --sample-s 20 --warmup-min 0.5 --early 0.5,1.5 --late-min 1

It launches ``launch/scene_<S>.yaml input:=script endless:=true video:=false``
with a timeline that walks forward and back (``--leg-s`` each way), samples every
node's RSS (``/proc/<pid>/status``) every ``--sample-s``, and at the end stops the
graph with Ctrl-C and reads the log. Printed, against the aims of the issue:

* each node's RSS growth after the first ``--warmup-min`` minutes (aim: at most 10 MiB);
* planning-call latency p99 (``/plan/latency`` in the log) over the last
  ``--late-min`` minutes against minutes ``--early`` (aim: within 1.2x);
* the log complete: finished, nothing lost or refused by the recorder, /avatar/state
  at the playback rate throughout, no respawn or crash in the launch's output.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from ctroad.bag.reader import BagReader
from ctroad.sim.script import back_and_forth
from procs import rss_kib   # benchmarks/ is on the path when run as a script

REPO = Path(__file__).resolve().parents[1]
STARTED = re.compile(r"\[launch\] (?:started|respawned) (\w+) \(pid (\d+)\)")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="C")
    ap.add_argument("--minutes", type=float, default=30.0)
    ap.add_argument("--sample-s", type=float, default=60.0, help="RSS sampling period")
    ap.add_argument("--warmup-min", type=float, default=5.0, help="growth is measured from here")
    ap.add_argument("--early", default="5,10", help="minutes A,B: the reference latency window")
    ap.add_argument("--late-min", type=float, default=5.0, help="the last N minutes: the compared window")
    ap.add_argument("--leg-s", type=float, default=9.0, help="seconds forward, then as long back")
    ap.add_argument("--live-fps", type=float, default=6.0, help="the live renderer's rate")
    ap.add_argument("--out", default="bench_out/soak")
    a = ap.parse_args()
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    run = out / "run"
    timeline = out / "timeline.yaml"
    timeline.write_text(yaml.safe_dump(back_and_forth(a.minutes * 60 + 60, a.leg_s)))
    argv = [sys.executable, "-m", "ctroad", "launch", str(REPO / "launch" / f"scene_{a.scene.lower()}.yaml"),
            "input:=script", f"script:={timeline}", "endless:=true", "video:=false", f"live_fps:={a.live_fps}",
            f"out:={run}"]
    soaked = soak(argv, out / "launch.log", a.minutes, a.sample_s)
    if soaked is None:
        return 1
    samples, pids, output_at_end, code = soaked
    growth = memory_growth(samples, pids, a.warmup_min)
    worst = max(growth.values(), default=0.0)
    print(f"largest growth after {a.warmup_min:g} min: {worst:+.1f} MiB (aim: at most 10 MiB)")
    figures = log_figures(run / "run.mcap", [float(x) for x in a.early.split(",")], a.late_min, output_at_end, code)
    (out / "soak.json").write_text(json.dumps({"args": vars(a), "samples": samples, "growth_mib": growth,
                                               **figures, "exit_code": code}, indent=1))
    ratio = figures["ratio"]
    return 0 if figures["complete"] and worst <= 10 and (ratio != ratio or ratio <= 1.2) else 1


def soak(argv: list[str], log_path: Path, minutes: float, sample_s: float):
    """Launch the graph, sample every node's RSS each `sample_s` for `minutes`, stop it.
    Returns (samples [(minute, {node: KiB})], {node: pid}, the launch's output, its exit
    code), or None when the graph did not come up."""
    rt = tempfile.mkdtemp(prefix="soakrt")
    log = open(log_path, "w")
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True,
                            env=dict(os.environ, CTROAD_RUNTIME_DIR=rt))
    text = lambda: log_path.read_text(errors="replace")   # noqa: E731
    samples: list[tuple[float, dict[str, int | None]]] = []
    try:
        end = time.monotonic() + 120
        while not re.search(r"all \d+ nodes ready", text()):
            if time.monotonic() > end or proc.poll() is not None:
                print(text()[-3000:], file=sys.stderr)
                return None
            time.sleep(0.2)
        t0 = time.monotonic()
        pids = {n: int(p) for n, p in STARTED.findall(text())}
        print(f"soak: {minutes:g} min, RSS every {sample_s:g} s, {len(pids)} processes", file=sys.stderr)
        while True:
            now = time.monotonic() - t0
            samples.append((now / 60, {n: rss_kib(p) for n, p in pids.items()}))
            if now >= minutes * 60 or proc.poll() is not None:
                break
            time.sleep(min(sample_s, minutes * 60 - now + 0.01))
        output_at_end = text()
        proc.send_signal(signal.SIGINT)
        code = proc.wait(300)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
        log.close()
        shutil.rmtree(rt, ignore_errors=True)
    return samples, pids, output_at_end, code


def memory_growth(samples: list, pids: dict, warmup_min: float) -> dict[str, float]:
    """Each node's RSS growth (MiB) from the warm-up to the end, printed."""
    print(f"\n{'node':<16} {'RSS MiB at warm-up':>18} {'at end':>7} {'growth MiB':>10}")
    growth = {}
    for name in sorted(pids):
        warm = [r[name] for m, r in samples if m >= warmup_min and r.get(name)]
        if not warm:
            continue
        growth[name] = (warm[-1] - warm[0]) / 1024
        print(f"{name:<16} {warm[0] / 1024:>18.1f} {warm[-1] / 1024:>7.1f} {growth[name]:>+10.1f}")
    return growth


def log_figures(bag_path: Path, early_window: list[float], late_min: float, output: str, code: int) -> dict:
    """From the recorded log: planning latency early and late, and whether the log is
    complete (finished, no gaps, nothing refused, no respawn or crash), printed."""
    lat: list[tuple[float, float]] = []
    states = []
    with BagReader(bag_path) as bag:
        finished = bag.finished
        for topic, _, msg in bag.decoded(["/plan/latency", "/avatar/state"]):
            if topic == "/plan/latency":
                lat.append((msg.stamp_ns / 60e9, msg.latency_ms))
            else:
                states.append(msg.stamp_ns)
        stats = bag.metadata().get("recorder_stats", {})
    e0, e1 = early_window
    span = (states[-1] - states[0]) / 60e9 if states else 0.0
    early = [ms for m, ms in lat if e0 <= m < e1]
    late = [ms for m, ms in lat if m >= span - late_min]
    p99 = lambda v: float(np.percentile(v, 99)) if v else float("nan")   # noqa: E731
    ratio = p99(late) / p99(early) if early and late else float("nan")
    print(f"\nplanning calls: {len(lat)}; p99 minutes {e0:g}-{e1:g}: {p99(early):.1f} ms ({len(early)} calls), "
          f"last {late_min:g} min: {p99(late):.1f} ms ({len(late)} calls): {ratio:.2f}x (aim: within 1.2x)")
    gaps = np.diff(states) / 1e6 if len(states) > 1 else np.zeros(1)
    respawns = len(re.findall(r"respawning", output))
    crashes = len(re.findall(r"crashed|Traceback", output))
    complete = (finished and stats.get("gaps") == "0" and stats.get("refused") == "0" and respawns == 0
                and crashes == 0 and float(gaps.max()) < 1000)
    print(f"log: {'finished' if finished else 'NOT finished'}, {len(states)} states over {span:.1f} min "
          f"(largest gap {gaps.max():.0f} ms), recorder gaps {stats.get('gaps')}, refused {stats.get('refused')}; "
          f"respawns {respawns}, crashes {crashes}; launch exit code {code}")
    print(f"log complete: {'yes' if complete else 'NO'}")
    return {"latency_p99_early_ms": p99(early), "latency_p99_late_ms": p99(late), "ratio": ratio,
            "complete": complete}


if __name__ == "__main__":
    sys.exit(main())
