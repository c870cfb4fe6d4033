"""The proxy's own share of a hop: raw frames (no codec, no Node) through the bus
proxy process, unsecured (libzmq's own proxy) beside secured (the stamping proxy: PLAIN
on ipc, CURVE on tcp), same run, interleaved.

    .venv/bin/python -m benchmarks.bus.bench_proxy [--size 20000] [--count 2000] [--repeat 5]

This process's PUB sends one frame per ms, stamped with CLOCK_MONOTONIC, to the
proxy; a receiver process (spawned) reads every frame (and its stamp frame where the
bus is secured) and keeps the one-way latency. Medians over the repeats of each run's
p50 and p99, in µs.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import shutil
import socket
import subprocess
import sys
import tempfile
import time

import numpy as np
import zmq

from ctroad.runtime.bus_auth import Credentials, read_token, write_run_secret

KINDS = ("ipc unsecured", "ipc secured (PLAIN)", "tcp secured (CURVE)")


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _receiver(endpoint: str, credentials, n: int, results) -> None:
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    if credentials is not None:
        credentials.secure(sub, endpoint)
    sub.connect(endpoint)
    lat: list[int] = []
    while len(lat) < n and sub.poll(10_000):
        frames = sub.recv_multipart()
        now = time.monotonic_ns()
        stamp = int.from_bytes(frames[0][4:12], "little")
        if stamp:
            lat.append(now - stamp)
    results.put(lat)
    ctx.destroy(0)


def one_run(kind: str, size: int, n: int, folder: str, token: bytes, secret: str) -> tuple[float, float]:
    """p50 and p99 (µs) of `n` frames of `size` bytes through a fresh proxy of `kind`."""
    if kind.startswith("tcp"):
        pub, sub = f"tcp://127.0.0.1:{_port()}", f"tcp://127.0.0.1:{_port()}"
    else:
        run = time.monotonic_ns()
        pub, sub = f"ipc://{folder}/{run}-pub", f"ipc://{folder}/{run}-sub"
    secured = "unsecured" not in kind
    proxy = subprocess.Popen([sys.executable, "-m", "ctroad.runtime.proxy", "--pub", pub, "--sub", sub, "--hwm", "0",
                              *(["--secret-file", secret] if secured else [])], stdout=subprocess.PIPE)
    try:
        proxy.stdout.readline()                       # "proxy ready"
        keys = Credentials.derive(token, "cli") if secured else None
        ctx = mp.get_context("spawn")
        results = ctx.Queue()
        rx = ctx.Process(target=_receiver, args=(sub, keys, n, results))
        rx.start()
        zctx = zmq.Context()
        out = zctx.socket(zmq.PUB)
        out.setsockopt(zmq.SNDHWM, 0)
        if keys is not None:
            keys.secure(out, pub)
        out.connect(pub)
        head = b"/x\0\0"
        pad = bytes(max(0, size - len(head) - 8))
        for _ in range(1500):                        # until the receiver hears us (slow joiner)
            out.send(head + bytes(8) + pad)
            time.sleep(0.001)
        t0 = time.perf_counter()
        for i in range(n):
            delay = t0 + i * 0.001 - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            out.send(head + time.monotonic_ns().to_bytes(8, "little") + pad)
        lat = np.array(results.get(timeout=60), float) / 1e3
        rx.join(10)
        zctx.destroy(0)
        return float(np.percentile(lat, 50)), float(np.percentile(lat, 99))
    finally:
        proxy.terminate()
        proxy.wait(5)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--size", type=int, default=20_000, help="frame size, bytes")
    ap.add_argument("--count", type=int, default=2000, help="frames per run (one per ms)")
    ap.add_argument("--repeat", type=int, default=5, help="interleaved repeats, the order turning")
    a = ap.parse_args(argv)
    folder = tempfile.mkdtemp(prefix="ctroad-bench-")
    try:
        secret = write_run_secret(folder)
        token = read_token(secret)
        runs: dict[str, list[tuple[float, float]]] = {k: [] for k in KINDS}
        for rep in range(a.repeat):
            for kind in KINDS[rep % 3:] + KINDS[:rep % 3]:
                runs[kind].append(one_run(kind, a.size, a.count, folder, token, secret))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    base = float(np.median([p50 for p50, _ in runs[KINDS[0]]]))
    print(f"{a.size} B frames, {a.count} per run, medians of {a.repeat} repeats")
    print(f"{'proxy':<22} {'p50 µs':>8} {'p99 µs':>8} {'p50 / unsecured':>16}  p50 per repeat")
    for kind, rs in runs.items():
        p50 = float(np.median([r[0] for r in rs]))
        p99 = float(np.median([r[1] for r in rs]))
        print(f"{kind:<22} {p50:8.0f} {p99:8.0f} {p50 / base:>15.2f}x  {[round(r[0]) for r in rs]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
