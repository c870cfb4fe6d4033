"""Lockstep time that follows an outside clock (what `ctroad bag play` publishes on /bag/clock)."""
from __future__ import annotations

import os
import signal
import time

from ctroad.bag.play import BAG_CLOCK, join_bus
from ctroad.messages.codec import encode
from ctroad.messages.runtime import ClockTick
from ctroad.runtime.graphs import running_graphs

from .support import LAUNCH_DIR


def test_lockstep_time_never_runs_ahead_of_the_followed_clock(launch, tmp_path):
    out = tmp_path / "sink.txt"
    lg = launch(LAUNCH_DIR / "demo_follow.yaml", f"out:={out}")
    assert lg.wait_for(r"all 3 nodes ready", 60), lg.output()
    time.sleep(1.0)  # nothing published on /bag/clock yet: time must stand still
    graph = next(g for g in running_graphs() if g.pid == lg.pid)
    bus = join_bus(graph.bus, f"bag_play/{os.getpid()}")
    try:
        bus.send(BAG_CLOCK.name, encode(ClockTick(1, 50_000_000)))  # the log is at 50 ms
        time.sleep(2.0)
    finally:
        bus.close()
    lg.signal(signal.SIGINT)
    lg.wait(30)
    stamps = [int(line.split()[2]) for line in out.read_text().splitlines()]
    assert stamps, lg.output()
    assert max(stamps) <= 50_000_000          # never ahead of the outside clock
    assert len(stamps) >= 20                  # and it did follow it there (500 Hz source)
