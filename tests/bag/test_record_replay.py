"""The recorder in a real graph: kill -9 mid-run, then info, record, recover and play
at rate 2 into a second graph, all through the `ctroad` command and real sockets."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time

import numpy as np
from mcap.reader import make_reader

from ctroad.bag.reader import BagReader
from ctroad.bag.writer import BagWriter
from ctroad.messages import encode
from ctroad.messages.demo import DemoSample
from ctroad.messages.runtime import Heartbeat

from .support import CTROAD, LAUNCH_DIR, ctroad, wait_until


def demo_data(path):
    """(seq, stamp_ns, log_time_ns) of every /demo/data message in file order."""
    with BagReader(path) as bag:
        return [(m.decode().seq, m.decode().stamp_ns, m.log_time_ns)
                for m in bag.messages(topics=["/demo/data"])]


def test_kill9_recorder_then_info_record_recover_and_play_at_rate_2(launch, tmp_path, runtime_env):
    a = tmp_path / "killed.mcap"
    lg = launch(LAUNCH_DIR / "record_demo.yaml", f"bag:={a}", "rate_hz:=500")
    assert lg.wait_for(r"all 4 nodes ready", 30), lg.output()
    assert wait_until(lambda: a.exists() and a.stat().st_size > 30_000, 20), lg.output()
    time.sleep(1.0)
    t_kill = time.time_ns()
    os.kill(lg.node_pid("recorder"), signal.SIGKILL)

    # info reads the unfinished file
    r = ctroad("bag", "info", str(a), "--json", env=runtime_env)
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["tail"]["finished"] is False
    rows = demo_data(a)
    seqs = [s for s, _, _ in rows]
    assert seqs == list(range(1, len(seqs) + 1))             # nothing lost before the cut
    newest = max(stamp for _, stamp, _ in rows)
    age_ms = (t_kill - newest) / 1e6
    print(f"newest surviving /demo/data was published {age_ms:.0f} ms before kill -9")
    assert age_ms < 1000, age_ms                              # all older than 1 s survived
    assert info["topics"]["/demo/data"]["count"] == len(seqs)
    # ... and so does the mcap package's own reader, without a repair step
    with open(a, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary() is None
        assert sum(1 for _ in reader.iter_messages()) == info["messages"]

    # bag record against the same (still running) graph
    c = tmp_path / "cli.mcap"
    r = ctroad("bag", "record", "-o", str(c), "/demo/data", "--duration", "1.5", env=runtime_env)
    assert r.returncode == 0, r.stderr
    rec = demo_data(c)
    assert len(rec) > 200 and [s for s, _, _ in rec] == list(range(rec[0][0], rec[0][0] + len(rec)))
    with BagReader(c) as bag:
        assert bag.finished and bag.metadata()["launch"]["file"].endswith("record_demo.yaml")
    lg.signal(signal.SIGINT)
    lg.proc.wait(30)

    # recover: a complete file the mcap package indexes, with every readable message
    fixed = tmp_path / "fixed.mcap"
    r = ctroad("bag", "recover", str(a), "-o", str(fixed), env=runtime_env)
    assert r.returncode == 0 and "unfinished" in r.stdout, r.stdout + r.stderr
    with open(fixed, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.message_count == info["messages"]
    assert demo_data(fixed) == rows

    # play at rate 2 into a graph that only records
    b = tmp_path / "replayed.mcap"
    lg2 = launch(LAUNCH_DIR / "record_only.yaml", f"bag:={b}")
    assert lg2.wait_for(r"all 1 nodes ready", 30), lg2.output()
    r = ctroad("bag", "play", str(a), "--rate", "2", "--quiet", env=runtime_env)
    assert r.returncode == 0, r.stderr
    m = re.search(r"played (\d+) messages .* in ([\d.]+) s \(log span ([\d.]+) s", r.stdout)
    assert m, r.stdout
    wall, span = float(m.group(2)), float(m.group(3))
    print(r.stdout.strip())
    assert span > 1.0 and 0.35 < wall / span < 0.8, (wall, span)   # about half the time
    time.sleep(0.5)
    lg2.signal(signal.SIGINT)
    assert lg2.proc.wait(30) == 0, lg2.output()
    replayed = demo_data(b)
    assert [s for s, _, _ in replayed] == seqs                 # every message, in order
    gaps_rec = np.diff([t for _, _, t in rows]) / 2
    gaps_play = np.diff([t for _, _, t in replayed])
    err_ms = np.abs(gaps_play - gaps_rec) / 1e6
    print(f"replay gap error p50 {np.percentile(err_ms, 50):.3f} ms, p99 {np.percentile(err_ms, 99):.3f} ms")
    assert np.percentile(err_ms, 50) < 2.0
    with BagReader(b) as bag:
        topics = {m.topic for m in bag.messages()}
    assert {"/demo/config", "/demo/relayed", "/bag/clock"} <= topics
    assert not any(t.startswith("/rt/heartbeat") for t in topics)


def test_play_window_loop_remap_and_default_skips(launch, tmp_path, runtime_env):
    src = tmp_path / "src.mcap"
    with BagWriter(src) as w:
        data = w.channel("/demo/data", DemoSample.TYPE_NAME, 1, DemoSample)
        hb = w.channel("/rt/heartbeat", Heartbeat.TYPE_NAME, 1, Heartbeat)
        for i in range(50):                               # 100 Hz for 0.5 s of log time
            t = 5_000_000_000 + i * 10_000_000
            w.write(data, t, t, encode(DemoSample(i, t, 0.0, np.zeros(4, np.uint8))), i + 1)
            w.write(hb, t, t, encode(Heartbeat("ghost", 1, "running", t)), i + 1)
    out = tmp_path / "out.mcap"
    lg = launch(LAUNCH_DIR / "demo_graph.yaml", "rate_hz:=1")    # any graph; we record it with the CLI
    assert lg.wait_for(r"all 3 nodes ready", 30), lg.output()
    rec = subprocess.Popen([*CTROAD, "bag", "record", "-o", str(out), "/demo/raw", "/rt/heartbeat"],
                           env=runtime_env, start_new_session=True, stdout=subprocess.PIPE,
                           stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(1.5)                                   # the recorder joins the bus
        r = ctroad("bag", "play", str(src), "--start", "0.1", "--duration", "0.2", "--loop", "2",
                   "--remap", "/demo/data:=/demo/raw", env=runtime_env)
        assert r.returncode == 0, r.stderr
        assert "play: 0.2/0.2 s of log time" in r.stderr and "played 40 messages" in r.stdout, r.stdout + r.stderr
        time.sleep(0.5)
        rec.send_signal(signal.SIGINT)
        rec.wait(20)
    finally:
        if rec.poll() is None:
            rec.kill()
            rec.wait()
    with BagReader(out) as bag:
        raw = [m.decode().seq for m in bag.messages(topics=["/demo/raw"])]
        ghosts = [m for m in bag.messages(topics=["/rt/heartbeat"]) if m.decode().node == "ghost"]
        ch = next(c for c in bag.channels.values() if c.topic == "/demo/raw")
    assert raw == list(range(10, 30)) * 2                 # window [0.1, 0.3) s, twice, in order
    assert not ghosts                                     # /rt/... is not replayed by default
    assert ch.type_name == "ctroad/DemoSample"            # typed from the body, not the name
    r = ctroad("bag", "play", str(src), "--rate", "0", env=runtime_env)
    assert r.returncode == 2 and "rate must be > 0" in r.stderr
