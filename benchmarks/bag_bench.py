"""Bag benchmark: recorder throughput with nothing dropped, kill -9 survival, replay timing.

1. **Throughput.** A recorder graph (``launch/record_only.yaml``) records /demo/data while
   this process publishes DemoSample messages onto its bus at stepped rates (2 s each)
   for a small (~200 B) and a large (~20 KB) body. For each step: messages/s and MB/s
   recorded, and messages lost (sequence numbers missing from the file). The figure to
   quote is the highest step with nothing lost.
2. **kill -9.** ``launch/record_demo.yaml`` at 500 Hz, recorder killed with SIGKILL at a
   random moment, `trials` times: age of the newest /demo/data message that survived
   (ms before the kill) and whether every older one is in the file.
3. **Replay timing.** The first killed file played at rate 1 (and 2) into a recording
   graph: p50 / p99 of |replayed gap − recorded gap / rate| between consecutive
   /demo/data messages, in ms (log times of the two recorders).

    .venv/bin/python -m benchmarks.bag_bench [--trials 3] [--json out.json]
"""
from __future__ import annotations

import argparse
import json
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ctroad.bag.play import PlayOptions, Player, join_bus
from ctroad.bag.reader import BagReader
from ctroad.messages import encode
from ctroad.messages.demo import DEMO_DATA, DemoSample
from ctroad.runtime.graphs import find_graph

REPO = Path(__file__).resolve().parents[1]
CTROAD = [sys.executable, "-c", "import sys; from ctroad.cli import main; sys.exit(main())"]
STEPS = {"200B": (200, [5_000, 10_000, 20_000, 40_000]), "20KB": (20_000, [1_000, 2_000, 4_000, 8_000])}
STEP_S = 2.0


class Graph:
    """A `ctroad launch` in its own session, killed by pid on exit."""

    def __init__(self, file: str, *args: str, log: Path) -> None:
        self.log = log
        self._out = open(log, "w")
        self.proc = subprocess.Popen([*CTROAD, "launch", str(REPO / "launch" / file), *args],
                                     stdout=self._out, stderr=subprocess.STDOUT, start_new_session=True)

    def wait_for(self, pattern: str, timeout: float = 30.0) -> re.Match:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = re.search(pattern, self.log.read_text())
            if m:
                return m
            time.sleep(0.05)
        raise RuntimeError(f"{self.log}: no {pattern!r} within {timeout} s:\n{self.log.read_text()[-2000:]}")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()
        self._out.close()


def demo_rows(path: Path, topic: str = "/demo/data") -> list[tuple[int, int, int]]:
    """(sequence, log_time_ns, body bytes) of each message on `topic`."""
    with BagReader(path) as bag:
        return [(m.sequence, m.log_time_ns, len(m.data)) for m in bag.messages(topics=[topic])]


def throughput(tmp: Path) -> list[dict]:
    out = []
    for label, (size, rates) in STEPS.items():
        bag = tmp / f"tp_{label}.mcap"
        g = Graph("record_only.yaml", f"bag:={bag}", log=tmp / f"tp_{label}.log")
        try:
            g.wait_for(r"all 1 nodes ready")
            c = join_bus(find_graph().bus, f"bench/{os.getpid()}")
            # random bytes: zeros would flatter the zstd chunk compression
            payload = np.random.default_rng(0).integers(0, 256, max(0, size - 60), dtype=np.uint8)
            seq, bounds = 0, []
            for rate in rates:
                first = seq + 1
                n = int(rate * STEP_S)
                t0 = time.monotonic_ns()
                period = 1e9 / rate
                for k in range(n):
                    due = t0 + int(k * period)
                    while time.monotonic_ns() < due:
                        pass                    # the publisher paces itself; it is not measured
                    seq += 1
                    c.send(DEMO_DATA.name, encode(DemoSample(seq, time.time_ns(), 0.0, payload)))
                bounds.append((rate, first, seq, c.tx_dropped))
                time.sleep(1.0)                 # let the recorder drain before the next step
            c.close()
        finally:
            g.stop()
        rows = demo_rows(bag)
        by_seq = {s: (t, b) for s, t, b in rows}
        for rate, first, last, tx_dropped in bounds:
            got = [by_seq[s] for s in range(first, last + 1) if s in by_seq]
            span = (got[-1][0] - got[0][0]) / 1e9 if len(got) > 1 else float("nan")
            out.append({"size": label, "offered_msg_s": rate, "sent": last - first + 1,
                        "recorded": len(got), "lost": last - first + 1 - len(got),
                        "msg_s": len(got) / span, "MB_s": sum(b for _, b in got) / span / 1e6,
                        "sender_refused": tx_dropped})
    return out


def kill_trials(tmp: Path, trials: int) -> tuple[list[dict], Path]:
    res, first_file = [], None
    for i in range(trials):
        bag = tmp / f"kill{i}.mcap"
        g = Graph("record_demo.yaml", f"bag:={bag}", "rate_hz:=500", log=tmp / f"kill{i}.log")
        try:
            pid = int(g.wait_for(r"started recorder \(pid (\d+)\)").group(1))
            g.wait_for(r"all 4 nodes ready")
            time.sleep(2.0 + random.random())
            t_kill = time.time_ns()
            os.kill(pid, signal.SIGKILL)
            time.sleep(0.2)
        finally:
            g.stop()
        with BagReader(bag) as b:
            samples = [m.decode() for m in b.messages(topics=["/demo/data"])]
        seqs = [s.seq for s in samples]
        res.append({"trial": i, "messages": len(seqs), "contiguous_from_1": seqs == list(range(1, len(seqs) + 1)),
                    "newest_age_ms": (t_kill - max(s.stamp_ns for s in samples)) / 1e6})
        first_file = first_file or bag
    return res, first_file


def replay_timing(tmp: Path, src: Path) -> list[dict]:
    rec = demo_rows(src)
    out = []
    for rate in (1.0, 2.0):
        bag = tmp / f"replay_{rate}.mcap"
        g = Graph("record_only.yaml", f"bag:={bag}", log=tmp / f"replay_{rate}.log")
        try:
            g.wait_for(r"all 1 nodes ready")
            rep = Player(src, find_graph().bus, PlayOptions(rate=rate, topics=["/demo/data"])).run()
            time.sleep(0.5)
        finally:
            g.stop()
        play = demo_rows(bag)
        gap_rec = np.diff([t for _, t, _ in rec]) / rate
        gap_play = np.diff([t for _, t, _ in play])
        n = min(len(gap_rec), len(gap_play))
        err = np.abs(gap_play[:n] - gap_rec[:n]) / 1e6
        out.append({"rate": rate, "messages": len(play), "recorded": len(rec),
                    "same_sequence": [s for s, _, _ in play] == [s for s, _, _ in rec],
                    "gap_err_ms_p50": float(np.percentile(err, 50)),
                    "gap_err_ms_p99": float(np.percentile(err, 99)),
                    "wall_over_span": rep.wall_s / max(1e-9, (rec[-1][1] - rec[0][1]) / 1e9),
                    "send_late_us_p50": rep.late_us_p50, "send_late_us_p99": rep.late_us_p99})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=3, help="kill -9 trials")
    ap.add_argument("--json", help="write the figures to this file")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bagbench-") as d:
        tmp = Path(d)
        os.environ["CTROAD_RUNTIME_DIR"] = str(tmp / "rt")   # our graphs only
        figures = {"throughput": throughput(tmp)}
        for r in figures["throughput"]:
            print(f"throughput {r['size']:>5} offered {r['offered_msg_s']:>6}/s: recorded {r['msg_s']:>8.0f} msg/s "
                  f"{r['MB_s']:>7.2f} MB/s, lost {r['lost']} of {r['sent']}", flush=True)
        figures["kill9"], src = kill_trials(tmp, args.trials)
        for r in figures["kill9"]:
            print(f"kill -9 trial {r['trial']}: {r['messages']} kept, contiguous {r['contiguous_from_1']}, "
                  f"newest survivor {r['newest_age_ms']:.0f} ms before the kill", flush=True)
        figures["replay"] = replay_timing(tmp, src)
        for r in figures["replay"]:
            print(f"replay rate {r['rate']}: {r['messages']}/{r['recorded']} messages, same order {r['same_sequence']}, "
                  f"gap error p50 {r['gap_err_ms_p50']:.3f} ms p99 {r['gap_err_ms_p99']:.3f} ms, "
                  f"wall/span {r['wall_over_span']:.3f}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
