"""Node logic through the test double: same Node class, in-memory transport."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.messages import encode
from ctroad.messages.demo import DEMO_ACK, DEMO_CONFIG, DEMO_DATA, DEMO_RELAYED, DemoAck, DemoConfig, DemoSample
from ctroad.messages.runtime import CLOCK_ACK, Heartbeat
from ctroad.nodes.demo_relay import DemoRelay
from ctroad.nodes.demo_sink import DemoSink
from ctroad.nodes.demo_source import DemoSource
from ctroad.runtime.node import NodeError
from ctroad.runtime.testing import NodeHarness

PAYLOAD = np.zeros(4, np.uint8)


def test_relay_applies_latched_gain_and_remapping():
    h = NodeHarness(DemoRelay, remap={"/demo/relayed": "/demo/other"})
    h.feed(DEMO_DATA, DemoSample(1, 0, 2.0, PAYLOAD))
    h.feed(DEMO_CONFIG, DemoConfig(3.0, "t"))
    h.feed(DEMO_DATA, DemoSample(2, 0, 2.0, PAYLOAD))
    assert [m.value for m in h.sent(DEMO_RELAYED)] == [2.0, 6.0]
    assert {n for n, _, _ in h.transport.sent} >= {"/demo/other"}
    assert "/demo/relayed" not in {n for n, _, _ in h.transport.sent}


def test_bad_frames_are_counted_per_kind_logged_once_per_kind_and_dropped(capsys):
    h = NodeHarness(DemoRelay)
    for _ in range(3):
        h.feed_body("/demo/data", b"\x00garbage")
        h.feed_body("/demo/data", encode(Heartbeat("x", 1, "running", 0)))
        h.feed_frames([b"/demo/data\x00\x00", b"x", b"y"])     # wrong number of frames
        h.feed_frames([b"/demo/data\x00\x00abc"])               # too short for a header
    h.feed(DEMO_DATA, DemoSample(1, 0, 1.0, PAYLOAD))      # still served
    assert h.node.decode_errors == {"/demo/data": 12}
    assert h.bad_messages == {"/demo/data": 12}
    assert sorted(h.refusals.values()) == [3, 3, 3, 3]
    assert len(h.sent(DEMO_RELAYED)) == 1
    err = capsys.readouterr().err
    assert err.count("refused a message on /demo/data") == 4       # one line per kind, not per message


def test_duplicates_are_dropped_by_sequence_number():
    h = NodeHarness(DemoRelay)
    frames_body = encode(DemoSample(1, 0, 1.0, PAYLOAD))
    h.feed_body("/demo/data", frames_body, seq=1)
    h.feed_body("/demo/data", frames_body, seq=1)          # the same seq again: a latched re-send
    h.feed_body("/demo/data", frames_body, seq=2)
    assert len(h.sent(DEMO_RELAYED)) == 2 and h.duplicates == 1


def test_publishing_the_wrong_type_is_a_type_error():
    h = NodeHarness(DemoRelay)
    with pytest.raises(TypeError, match="carries ctroad/DemoSample.*got DemoConfig"):
        h.node.out.publish(DemoConfig(1.0, "x"))


def test_source_holds_lockstep_time_until_answered():
    h = NodeHarness(DemoSource, params={"rate_hz": 1000.0, "hold_for_ack": True, "count": 2})
    h.advance(1_000_000)
    sent = h.sent(DEMO_DATA)
    assert [m.seq for m in sent] == [1] and sent[0].stamp_ns == 1_000_000
    assert h.holding == {1}
    h.feed(DEMO_ACK, DemoAck(1))
    acks = [a for a in h.sent(CLOCK_ACK)]
    assert acks[-1].holds == 0
    h.advance(2_000_000)
    assert [m.seq for m in h.sent(DEMO_DATA)] == [1, 2]   # count reached: no third


def test_parameters_are_checked_for_type(tmp_path):
    with pytest.raises(NodeError, match="parameter 'rate_hz' must be float"):
        NodeHarness(DemoSource, params={"rate_hz": "fast"})
    h = NodeHarness(DemoSink, params={"out": str(tmp_path / "o.txt"), "ack": True})
    h.feed(DEMO_RELAYED, DemoSample(5, 0, 1.5, PAYLOAD))
    assert [a.seq for a in h.sent(DEMO_ACK)] == [5]
    h.stop()
    assert (tmp_path / "o.txt").read_text().split()[:2] == ["5", "1.5"]


def test_unread_parameters_are_reported(capsys):
    NodeHarness(DemoRelay, params={"typo_param": 1})
    assert "never read: typo_param" in capsys.readouterr().err


def test_gaps_are_counted_per_sender():
    h = NodeHarness(DemoRelay)
    body = encode(DemoSample(1, 0, 1.0, PAYLOAD))
    h.feed_body("/demo/data", body, sender="a/1")        # seq 1
    h.feed_body("/demo/data", body, sender="a/1", seq=5)  # seqs 2, 3, 4 lost on the way
    h.feed_body("/demo/data", body, sender="b/2")        # another sender: its first message
    assert h.gaps == 3 and len(h.sent(DEMO_RELAYED)) == 3
