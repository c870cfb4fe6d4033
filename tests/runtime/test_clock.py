"""Timers and the lockstep driver, without processes."""
from __future__ import annotations

import pytest

from ctroad.messages.runtime import ClockAck
from ctroad.runtime.clock import LockstepClock, Timer, due_timers, make_clock
from ctroad.runtime.lockstep import LockstepDriver


def test_timers_fire_in_due_order_at_a_fixed_rate():
    calls = []
    a = Timer(3, lambda: calls.append("a"), order=0)
    b = Timer(2, lambda: calls.append("b"), order=1)
    a.start(0), b.start(0)
    for t in due_timers([a, b], 6):
        t.callback()
    # due at 2, 3, 4, then 6 twice: a first, as it was created first
    assert calls == ["b", "a", "b", "a", "b"]
    assert a.next_ns == 9 and b.next_ns == 8
    assert due_timers([a, b], 7) == []


def test_timer_skips_after_a_long_stall_instead_of_bursting():
    t = Timer(10, lambda: None, order=0, max_catch_up=5)
    t.start(0)
    fired = due_timers([t], 1000)
    assert len(fired) <= 6 and t.skipped >= 90 and t.next_ns > 1000


def test_timer_validation_and_cancel():
    with pytest.raises(ValueError):
        Timer(0, lambda: None, 0)
    t = Timer(5, lambda: None, 0)
    t.start(0)
    t.cancel()
    assert due_timers([t], 100) == []


def test_lockstep_clock_never_goes_back():
    c = LockstepClock()
    c.advance_to(5, 1)
    with pytest.raises(ValueError, match="cannot go back"):
        c.advance_to(4)
    assert make_clock("wall").now_ns() > 1_600_000_000 * 10**9
    with pytest.raises(ValueError, match="unknown clock mode"):
        make_clock("sundial")


def test_driver_waits_for_every_ack_and_every_held_answer():
    d = LockstepDriver(["a", "b"], tick_ns=1000, ticks=3)
    t1 = d.next_tick()
    assert (t1.seq, t1.now_ns) == (1, 1000)
    assert d.next_tick() is None
    d.on_ack(ClockAck("a", 1, 0))
    d.on_ack(ClockAck("b", 1, 1))          # b still waits for an answer
    assert d.next_tick() is None and d.waiting_for() == ["b"]
    d.on_ack(ClockAck("b", 0, 0))          # stale tick number: ignored
    d.on_ack(ClockAck("stranger", 1, 0))   # not in the graph: ignored
    assert d.next_tick() is None
    d.on_ack(ClockAck("b", 1, 0))          # answered
    assert d.next_tick().seq == 2
    for seq in (2, 3):
        d.on_ack(ClockAck("a", seq, 0))
        d.on_ack(ClockAck("b", seq, 0))
        nxt = d.next_tick()
        assert (nxt is None) == (seq == 3)
    assert d.done
