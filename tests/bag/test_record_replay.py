"""The recorder in a real graph: kill -9 mid-run, then info, record, recover and play
at rate 2 into a second graph, all through the `ctroad` command and real sockets."""
from __future__ import annotations

import json
import os
import re
import signal
import time

import numpy as np
from mcap.reader import make_reader

from ctroad.bag.reader import BagReader

from .support import LAUNCH_DIR, ctroad, wait_until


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
