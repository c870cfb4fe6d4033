"""Dispatch order and sequence numbers: validate first, then the numbering, in a window.

A forged or fuzzed frame must never make a node drop a real sender's later messages,
and refusals (codec or callback) are counted per topic and kind, logged once each.
"""
from __future__ import annotations

import random

import numpy as np

from ctroad.messages import encode
from ctroad.messages.demo import DEMO_DATA, DEMO_RELAYED, DemoSample
from ctroad.runtime.bus import SEQ_MAX_SENDERS, SEQ_WINDOW, Frame, SeqTracker
from ctroad.runtime.node import MessageRefused, Node
from ctroad.runtime.testing import NodeHarness
from ctroad.nodes.demo_relay import DemoRelay

BODY = encode(DemoSample(1, 0, 1.0, np.zeros(4, np.uint8)))


def relayed(h: NodeHarness) -> int:
    return len(h.sent(DEMO_RELAYED))


def test_a_forged_frame_with_sequence_2_63_changes_nothing():
    h = NodeHarness(DemoRelay)
    for seq in (1, 2, 3):
        h.feed_body("/demo/data", BODY, sender="source/7", seq=seq)
    h.feed_body("/demo/data", b"\x93forged", sender="source/7", seq=2**63)   # garbage: refused first
    for seq in (4, 5):
        h.feed_body("/demo/data", BODY, sender="source/7", seq=seq)
    assert relayed(h) == 5
    assert h.gaps == 0 and h.duplicates == 0 and h.seq_jumps == 0
    assert h.bad_messages == {"/demo/data": 1}


def test_a_forged_valid_frame_is_a_reported_jump_never_a_stall(capsys):
    h = NodeHarness(DemoRelay)
    h.feed_body("/demo/data", BODY, sender="source/7", seq=1)
    h.feed_body("/demo/data", BODY, sender="source/7", seq=2**63)   # well formed: delivered, a jump
    for seq in (2, 3, 4):                                            # the real sender goes on
        h.feed_body("/demo/data", BODY, sender="source/7", seq=seq)
    assert relayed(h) == 5
    assert h.seq_jumps == 2 and h.gaps == 0
    err = capsys.readouterr().err
    assert err.count("jumped from") == 1 and "taken as a restart" in err


def test_fuzzed_sequence_numbers_do_not_inflate_the_gaps():
    h = NodeHarness(DemoRelay)
    rng = random.Random(1)
    for i in range(200):
        h.feed_body("/demo/data", BODY, sender="source/7", seq=rng.getrandbits(64))
    assert h.gaps < SEQ_WINDOW            # at most one window's worth, not 2**64
    assert relayed(h) >= 195                         # a random number is almost never a duplicate


def test_duplicates_within_the_window_are_dropped_and_gaps_counted():
    t = SeqTracker()
    f = lambda seq, sender="a/1": Frame("/t", "", sender, seq, 0, 0, memoryview(b""))
    assert t.accept(f(10)) and t.accept(f(11))
    assert not t.accept(f(11)) and not t.accept(f(3))     # a latched re-send, an old one
    assert t.accept(f(15)) and t.gaps == 3
    assert t.accept(f(15 + SEQ_WINDOW + 1)) and t.jumps == 1 and t.gaps == 3
    assert t.accept(f(16)) and t.jumps == 2               # the real numbering again: a restart


def test_forged_sender_names_cannot_grow_the_table():
    t = SeqTracker()
    for i in range(SEQ_MAX_SENDERS * 2):
        t.accept(Frame("/t", "", f"forged/{i}", 1, 0, 0, memoryview(b"")))
    assert len(t) == SEQ_MAX_SENDERS


class Picky(Node):
    """Refuses samples whose payload is not 4 bytes: a check the codec cannot make."""

    def setup(self) -> None:
        self.out = self.publisher(DEMO_RELAYED)
        self.subscribe(DEMO_DATA, self.on_data)

    def on_data(self, msg: DemoSample) -> None:
        if msg.payload.size != 4:
            raise MessageRefused("payload of the wrong size", f"{msg.payload.size} bytes, expected 4")
        self.out.publish(msg)


def test_a_callback_refusal_is_counted_and_logged_like_a_codec_refusal(capsys):
    h = NodeHarness(Picky)
    for n in (3, 5, 4, 6):
        h.feed(DEMO_DATA, DemoSample(1, 0, 1.0, np.zeros(n, np.uint8)))
    assert relayed(h) == 1
    assert h.refusals == {("/demo/data", "payload of the wrong size"): 3}
    err = capsys.readouterr().err
    assert err.count("refused a message on /demo/data: payload of the wrong size: 3 bytes") == 1


def test_forged_clock_ticks_are_refused_not_a_crash_or_a_stall():
    from ctroad.messages.runtime import CLOCK, ClockTick
    from ctroad.nodes.demo_source import DemoSource
    h = NodeHarness(DemoSource, params={"rate_hz": 1000.0, "count": 0})
    h.feed(CLOCK, ClockTick(1, 1_000_000))
    h.feed(CLOCK, ClockTick(2**62, 2_000_000))          # far ahead: would stall every later tick
    h.feed(CLOCK, ClockTick(2, 500_000))                # back in time: would crash advance_to
    h.feed(CLOCK, ClockTick(2, 2_000_000))              # the driver's next tick still works
    h.feed(CLOCK, ClockTick(2, 2_000_000))              # a re-send: re-acked
    assert h.node.clock.tick_seq == 2 and h.now_ns == 2_000_000
    assert h.refusals == {("/rt/clock", "clock tick out of order"): 1,
                          ("/rt/clock", "clock tick goes back in time"): 1}
