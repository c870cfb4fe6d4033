"""Who drives /cmd: the newest active source wins; an idle viewer sends nothing."""
from __future__ import annotations

import time

from ctroad.messages.avatar import CMD
from ctroad.nodes.viewer import ViewerNode
from ctroad.runtime.testing import NodeHarness
from ctroad.viewer.arbitration import ActiveSource

PERIOD_NS = 33_333_334


def test_a_source_sends_while_asked_then_a_stop_for_release_s_then_nothing():
    s = ActiveSource(release_s=0.5)
    assert not s.should_send(0.0, 0.0, 0.0) and not s.was_active        # idle from the start
    assert s.should_send(1.0, 0.0, 1.0) and s.should_send(0.0, 0.3, 1.2)
    assert s.should_send(0.0, 0.0, 1.5) and s.should_send(0.0, 0.0, 1.7)  # the stop gets through
    assert not s.should_send(0.0, 0.0, 1.71) and s.was_active


def test_a_viewer_with_no_browser_publishes_nothing():
    h = NodeHarness(ViewerNode, "viewer", params={"port": 0, "hold_s": 0.2, "release_s": 0.1})
    try:
        for _ in range(30):                        # a second of its 30 Hz timer
            h.advance(PERIOD_NS)
        assert h.sent(CMD) == []
        h.node.hub.command.set(1.0, 0.0)           # a key held in the page
        h.advance(PERIOD_NS)
        h.advance(PERIOD_NS)
        assert [(c.speed, c.source) for c in h.sent(CMD)] == [(1.0, "viewer")] * 2
        time.sleep(0.3)                            # the page stops re-sending: the key is released
        for _ in range(30):
            h.advance(PERIOD_NS)
        stops = [c for c in h.sent(CMD)[2:]]
        assert stops and all(c.speed == 0.0 and c.turn == 0.0 for c in stops)
        assert len(stops) <= 4                     # 0.1 s of stops at 30 Hz, then silence
    finally:
        h.stop()
