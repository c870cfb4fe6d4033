"""Bus benchmark: one hop through the ctroad bus beside raw pyzmq PUB→SUB, same run.

For a ~200 B and a ~20 KB message it measures, in separate processes:

* latency: one message per ms, one-way (CLOCK_MONOTONIC is shared by all processes),
  p50 and p99 in µs;
* throughput: messages sent as fast as the sender can, received messages per second;

for **raw** (PUB bind → SUB connect, bytes with a stamp, no codec), **bus** (our
publisher → XSUB/XPUB proxy process → a real ``Node`` subscriber: framing, sequence
tracking, msgpack codec with validation; the unsecured bus, libzmq's own proxy) and
**secured** (the same through the bus every launch now has: CURVE with a key per
node, the proxy stamping each frame with its sender's authenticated name, the
subscriber checking it: :mod:`ctroad.runtime.bus_auth`). It also times the codec
(encode + decode) in process and reports it as a share of the bus's median hop.

    .venv/bin/python -m benchmarks.bus.bench_bus [--latency-count 2000] [--repeat 3] [--json out.json]

Figures are medians over interleaved repeats (the machine is shared: p99s jump);
"recv/sent" is the worst repeat's count of throughput messages received.
"""
from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import shutil
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np
import zmq

from ctroad.messages import decode, encode
from ctroad.messages.demo import DEMO_DATA, DemoSample
from ctroad.runtime.bus import BusAddress, BusClient
from ctroad.runtime.bus_auth import Credentials, read_token, write_run_secret
from ctroad.runtime.config import NodeConfig
from ctroad.runtime.node import Node

SIZES = {"200B": 200, "20KB": 20_000}
_STAMP = struct.Struct("<qq")   # seq, stamp


def _sample(seq: int, payload: np.ndarray) -> DemoSample:
    return DemoSample(seq, time.monotonic_ns(), 0.5, payload)


def payload_for(size: int) -> np.ndarray:
    """A uint8 payload making the encoded DemoSample `size` bytes long."""
    overhead = len(encode(DemoSample(0, time.monotonic_ns(), 0.5, np.zeros(0, np.uint8))))
    return np.zeros(max(0, size - overhead), np.uint8)


# ------------------------------------------------------------------ receivers
def raw_receiver(addr: str, mode: str, n: int, ready, results) -> None:
    ctx = zmq.Context()
    sub = ctx.socket(zmq.SUB)
    sub.setsockopt(zmq.RCVHWM, 0)
    sub.setsockopt(zmq.SUBSCRIBE, b"")
    sub.connect(addr)
    lat, got, first, last = [], 0, 0, 0
    while got < n and sub.poll(10_000):
        data = sub.recv()
        now = time.monotonic_ns()
        seq, stamp = _STAMP.unpack_from(data)
        if seq <= 0:
            ready.set()
            continue
        got += 1
        first = first or now
        last = now
        lat.append(now - stamp)
    results.put({"latency_ns": lat, "received": got, "span_ns": last - first})
    sub.close(0)
    ctx.term()


class _BenchSink(Node):
    def __init__(self, config: NodeConfig, ready) -> None:
        super().__init__(config)
        self.ready = ready

    def setup(self) -> None:
        self.n = self.param("n", 0)
        self.lat: list[int] = []
        self.first = self.last = 0
        self.subscribe(DEMO_DATA, self.on_msg)

    def on_msg(self, msg: DemoSample) -> None:
        now = time.monotonic_ns()
        if msg.seq <= 0:
            self.ready.set()
            return
        self.first = self.first or now
        self.last = now
        self.lat.append(now - msg.stamp_ns)
        if len(self.lat) >= self.n:
            self.stop("done")


def bus_receiver(pub: str, sub: str, mode: str, n: int, ready, results, credentials) -> None:
    node = _BenchSink(NodeConfig("bench_sink", params={"n": n}, bus=BusAddress(pub, sub), hwm=0,
                                 credentials=credentials), ready)
    node.run()
    results.put({"latency_ns": node.lat, "received": len(node.lat), "span_ns": node.last - node.first})


# ------------------------------------------------------------------ senders
def _pace(i: int, t0: float, period_s: float) -> None:
    delay = t0 + i * period_s - time.perf_counter()
    if delay > 0:
        time.sleep(delay)


def run_raw(size: int, mode: str, n: int, run_dir: str) -> dict:
    addr = f"ipc://{run_dir}/raw-{mode}-{size}"
    ctx = zmq.Context()
    pub = ctx.socket(zmq.PUB)
    pub.setsockopt(zmq.SNDHWM, 0)
    pub.bind(addr)
    pad = bytes(size - _STAMP.size)
    ready, results = mp.get_context("spawn").Event(), mp.get_context("spawn").Queue()
    p = mp.get_context("spawn").Process(target=raw_receiver, args=(addr, mode, n, ready, results))
    p.start()
    while not ready.is_set():            # warm-up until the subscriber hears us (slow joiner)
        pub.send(_STAMP.pack(0, time.monotonic_ns()) + pad)
        time.sleep(0.001)
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        if mode == "latency":
            _pace(i, t0, 0.001)
        pub.send(_STAMP.pack(i, time.monotonic_ns()) + pad)
    res = results.get(timeout=120)
    p.join(10)
    pub.close(1000)
    ctx.term()
    return res


def run_bus(size: int, mode: str, n: int, address: BusAddress, token: bytes | None = None) -> dict:
    """One run through the proxy at `address`; with `token`, as the secured bus's
    source and sink (each its own keys)."""
    payload = payload_for(size)
    keys = (lambda name: Credentials.derive(token, name)) if token else (lambda name: None)
    client = BusClient(f"bench_source/{os.getpid()}", address, hwm=0, credentials=keys("bench_source"))
    client.open()
    ctx = mp.get_context("spawn")
    ready, results = ctx.Event(), ctx.Queue()
    p = ctx.Process(target=bus_receiver, args=(address.pub, address.sub, mode, n, ready, results,
                                               keys("bench_sink")))
    p.start()
    name = DEMO_DATA.name
    while not ready.is_set():
        client.send(name, encode(_sample(0, payload)))
        client.handle_subscriptions()
        time.sleep(0.001)
    t0 = time.perf_counter()
    for i in range(1, n + 1):
        if mode == "latency":
            _pace(i, t0, 0.001)
        # what Publisher.publish does: type check, encode, send
        msg = _sample(i, payload)
        assert type(msg) is DemoSample
        client.send(name, encode(msg))
    res = results.get(timeout=120)
    p.join(10)
    client.close()
    return res


def codec_us(size: int, reps: int = 3000) -> float:
    """Median µs of encode + validating decode of one message of `size` bytes."""
    payload = payload_for(size)
    msg = _sample(1, payload)
    times = []
    for _ in range(reps):
        t = time.perf_counter_ns()
        decode(encode(msg), "/demo/data", DemoSample)
        times.append(time.perf_counter_ns() - t)
    return float(np.median(times)) / 1e3


def summarise(res: dict, mode: str) -> dict:
    lat = np.array(res["latency_ns"], dtype=np.float64) / 1e3
    out = {"received": res["received"]}
    if mode == "latency":
        out.update(p50_us=float(np.percentile(lat, 50)), p99_us=float(np.percentile(lat, 99)))
    else:
        out["msg_per_s"] = res["received"] / (res["span_ns"] / 1e9) if res["span_ns"] else 0.0
    return out


def start_proxy(address: BusAddress, *extra: str) -> subprocess.Popen:
    proxy = subprocess.Popen([sys.executable, "-m", "ctroad.runtime.proxy", "--pub", address.pub,
                              "--sub", address.sub, "--hwm", "0", *extra], stdout=subprocess.PIPE)
    proxy.stdout.readline()   # "proxy ready"
    return proxy


KINDS = ("raw", "bus", "secured")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--latency-count", type=int, default=2000, help="messages per latency run (1 per ms)")
    ap.add_argument("--throughput-count", type=int, default=20000, help="messages per throughput run (200 B; 20 KB: a quarter)")
    ap.add_argument("--repeat", type=int, default=3, help="interleaved repeats; medians are reported")
    ap.add_argument("--json", help="also write the figures to this file")
    a = ap.parse_args(argv)
    run_dir = tempfile.mkdtemp(prefix="ctroad-bench-")
    plain = BusAddress(f"ipc://{run_dir}/bus-pub", f"ipc://{run_dir}/bus-sub")
    secured = BusAddress(f"ipc://{run_dir}/sec-pub", f"ipc://{run_dir}/sec-sub")
    secret = write_run_secret(run_dir)
    token = read_token(secret)
    proxies = [start_proxy(plain),
               start_proxy(secured, "--secret-file", secret, "--admit", "bench_source", "--admit", "bench_sink")]
    figures: dict = {}
    try:
        for label, size in SIZES.items():
            tn = a.throughput_count if size < 1000 else max(1000, a.throughput_count // 4)
            row = {}
            runs: dict[str, list[dict]] = {k: [] for k in KINDS}
            # Interleaved repeats, the order turning: the machine is shared and noisy,
            # so every kind sees the same load; each figure is the median over the repeats.
            for rep in range(a.repeat):
                for kind in KINDS[rep % 3:] + KINDS[:rep % 3]:   # each kind first in turn
                    def one(mode: str, n: int) -> dict:
                        if kind == "raw":
                            return run_raw(size, mode, n, run_dir)
                        return run_bus(size, mode, n, secured, token) if kind == "secured" else \
                            run_bus(size, mode, n, plain)
                    lat, thr = one("latency", a.latency_count), one("throughput", tn)
                    runs[kind].append({**summarise(lat, "latency"), **summarise(thr, "throughput")})
            for kind, rs in runs.items():
                row[kind] = {k: float(np.median([r[k] for r in rs])) for k in ("p50_us", "p99_us", "msg_per_s")}
                row[kind]["received"] = int(min(r["received"] for r in rs))
                row[kind]["sent"] = tn
                row[kind]["p50_us_each"] = [round(r["p50_us"]) for r in rs]
                row[kind]["p99_us_each"] = [round(r["p99_us"]) for r in rs]
            row["codec_us"] = codec_us(size)
            row["ratio_p50"] = row["bus"]["p50_us"] / row["raw"]["p50_us"]
            row["ratio_p99"] = row["bus"]["p99_us"] / row["raw"]["p99_us"]
            row["ratio_throughput"] = row["bus"]["msg_per_s"] / row["raw"]["msg_per_s"]
            row["codec_share_of_hop"] = row["codec_us"] / row["bus"]["p50_us"]
            row["secured_over_bus_p50"] = row["secured"]["p50_us"] / row["bus"]["p50_us"]
            row["secured_over_bus_p99"] = row["secured"]["p99_us"] / row["bus"]["p99_us"]
            row["secured_over_bus_throughput"] = row["secured"]["msg_per_s"] / row["bus"]["msg_per_s"]
            figures[label] = row
    finally:
        for proxy in proxies:
            proxy.terminate()
            proxy.wait(5)
        shutil.rmtree(run_dir, ignore_errors=True)
    print(f"{'size':6} {'':7} {'p50 µs':>8} {'p99 µs':>8} {'msg/s':>9} {'recv/sent':>11}")
    for label, row in figures.items():
        for kind in KINDS:
            r = row[kind]
            print(f"{label:6} {kind:7} {r['p50_us']:8.0f} {r['p99_us']:8.0f} {r['msg_per_s']:9.0f} "
                  f"{r['received']:>5}/{r['sent']:<5}  p50 per repeat: {r['p50_us_each']}  "
                  f"p99: {r['p99_us_each']}")
        print(f"{label:6} bus/raw: p50 ×{row['ratio_p50']:.2f}  p99 ×{row['ratio_p99']:.2f}  "
              f"throughput ×{row['ratio_throughput']:.2f}  codec {row['codec_us']:.1f} µs = "
              f"{100 * row['codec_share_of_hop']:.1f}% of a bus hop (p50)")
        print(f"{label:6} secured/bus: p50 ×{row['secured_over_bus_p50']:.2f}  "
              f"p99 ×{row['secured_over_bus_p99']:.2f}  throughput ×{row['secured_over_bus_throughput']:.2f}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(figures, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
