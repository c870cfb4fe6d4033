"""Viewer benchmark: key-press-to-motion latency and the live stream's frame rate.

Starts ``launch/interactive.yaml`` (scene C with a long time limit, so playback never
restarts mid-run), then, like a browser, reads ``/events`` and ``/stream.mjpg`` and
sends ``POST /cmd``. Each trial starts from standstill: a "key press" (speed ±1,
alternating so the avatar walks back and forth) is sent at t0; *to state* is when the
first /avatar/state with a moved distance arrives over /events, *to picture* when the
first MJPEG picture showing a state at least that new arrives. The key is held 1 s,
released, and the avatar left to stop. The frame rate is the pictures one reading
client received over the whole run (while walking and planning), beside the
renderer's own rate.

    .venv/bin/python -m benchmarks.viewer_bench [--trials 12] [--json FILE]
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
CTROAD = [sys.executable, "-c", "import sys; from ctroad.cli import main; sys.exit(main())"]


class Reader(threading.Thread):
    """Reads one streaming endpoint, recording (arrival time, value) pairs."""

    def __init__(self, url: str, kind: str) -> None:
        super().__init__(daemon=True)
        self.url, self.kind, self.items, self.stop = url, kind, [], False

    def run(self) -> None:
        with urllib.request.urlopen(self.url, timeout=30) as r:
            buf = b""
            while not self.stop:
                chunk = r.read1(65536)
                if not chunk:
                    return
                buf += chunk
                now = time.perf_counter()
                if self.kind == "events":
                    while b"\n\n" in buf:
                        ev, buf = buf.split(b"\n\n", 1)
                        if ev.startswith(b"event: state\ndata: "):
                            s = json.loads(ev[19:])
                            self.items.append((now, s["stamp_ns"], s["distance"]))
                else:
                    while (i := buf.find(b"X-Stamp-Ns: ")) >= 0 and (j := buf.find(b"\r\n", i)) >= 0:
                        self.items.append((now, int(buf[i + 12:j])))
                        buf = buf[j:]


def post(url: str, speed: float) -> None:
    req = urllib.request.Request(url + "cmd", data=json.dumps({"speed": speed}).encode(), method="POST",
                                 headers={"Content-Type": "application/json"})
    urllib.request.urlopen(req, timeout=10).read()


def wait_still(states: Reader, timeout: float = 8.0) -> None:
    end = time.perf_counter() + timeout
    while time.perf_counter() < end:
        time.sleep(0.5)
        recent = [d for t, _s, d in states.items if t > time.perf_counter() - 0.8]
        if len(recent) > 5 and max(recent) - min(recent) < 1e-3:
            return


def trial(url: str, states: Reader, frames: Reader, speed: float) -> tuple[float | None, float | None]:
    wait_still(states)
    d0 = states.items[-1][2]
    t0 = time.perf_counter()
    post(url, speed)
    end = t0 + 1.0
    while time.perf_counter() < end:  # hold the key: the page re-sends every 150 ms
        time.sleep(0.15)
        post(url, speed)
    post(url, 0.0)
    time.sleep(1.5)
    moved = next(((t, s) for t, s, d in states.items if t > t0 and abs(d - d0) > 1e-3), None)
    if moved is None:
        return None, None
    shown = next((t for t, s in frames.items if t > t0 and s >= moved[1]), None)
    return (moved[0] - t0) * 1e3, (shown - t0) * 1e3 if shown else None


def pct(xs: list[float]) -> dict:
    return {"p50": float(np.percentile(xs, 50)), "p99": float(np.percentile(xs, 99)), "n": len(xs)} if xs else {}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=12)
    ap.add_argument("--live-fps", type=float, default=6.0)
    ap.add_argument("--json", help="write the figures here")
    a = ap.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # so `finally` stops the graph
    tmp = Path(tempfile.mkdtemp(prefix="viewer_bench_"))
    scene = tmp / "scene_c_long.yaml"
    scene.write_text(re.sub(r"(?m)^time_limit_s:.*$", "time_limit_s: 900", (REPO / "scenes/scene_c.yaml").read_text()))
    log = open(tmp / "launch.log", "w+")
    env = dict(os.environ, CTROAD_RUNTIME_DIR=str(tmp / "rt"))
    proc = subprocess.Popen([*CTROAD, "launch", str(REPO / "launch/interactive.yaml"), "port:=0", f"scene:={scene}",
                             f"out:={tmp / 'out'}", f"live_fps:={a.live_fps}"], stdout=log, stderr=subprocess.STDOUT,
                            env=env, start_new_session=True)
    try:
        url, end = None, time.monotonic() + 120
        while url is None and time.monotonic() < end:
            time.sleep(0.5)
            m = re.search(r"open (http://127\.0\.0\.1:\d+/)", (tmp / "launch.log").read_text())
            url = m.group(1) if m else None
        if url is None:
            print((tmp / "launch.log").read_text()[-2000:], file=sys.stderr)
            return 1
        states, frames = Reader(url + "events", "events"), Reader(url + "stream.mjpg", "mjpeg")
        states.start()
        frames.start()
        end = time.monotonic() + 90
        while len(frames.items) < 3 or not states.items:
            if time.monotonic() > end or not frames.is_alive():
                raise RuntimeError(f"no pictures from the viewer; see {tmp / 'launch.log'}")
            time.sleep(0.5)
        status0, f0, t0 = json.loads(urllib.request.urlopen(url + "status").read()), len(frames.items), time.perf_counter()
        to_state, to_picture, missed = [], [], 0
        for i in range(a.trials):
            s, p = trial(url, states, frames, 1.0 if i % 2 == 0 else -1.0)
            missed += s is None
            to_state += [s] if s is not None else []
            to_picture += [p] if p is not None else []
        status1, f1, t1 = json.loads(urllib.request.urlopen(url + "status").read()), len(frames.items), time.perf_counter()
        fig = {"key_to_state_ms": pct(to_state), "key_to_picture_ms": pct(to_picture), "trials_without_motion": missed,
               "stream_fps": (f1 - f0) / (t1 - t0), "renderer_fps": (status1["frames_seq"] - status0["frames_seq"]) / (t1 - t0),
               "live_fps_target": a.live_fps, "bench_s": t1 - t0, "cpus": os.cpu_count(),
               "load_avg_1m": os.getloadavg()[0]}
        print(json.dumps(fig, indent=2))
        if a.json:
            Path(a.json).write_text(json.dumps(fig, indent=2) + "\n")
        states.stop = frames.stop = True
        return 0
    finally:
        try:
            os.killpg(proc.pid, signal.SIGINT)  # Ctrl-C, as a user would
            proc.wait(20)
        except (ProcessLookupError, subprocess.TimeoutExpired):
            os.killpg(proc.pid, signal.SIGKILL)
        log.close()


if __name__ == "__main__":
    sys.exit(main())
