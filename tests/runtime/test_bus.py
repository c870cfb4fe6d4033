"""Bus sockets: a full send queue is counted, not hidden; latched re-sends; addresses."""
from __future__ import annotations

import time

import pytest
import zmq

from ctroad.runtime.bus import BusAddress, BusClient, BusError, make_address, split
from .support import wait_until


def subscribed(xsub: zmq.Socket, c: BusClient) -> bool:
    """Subscribe `xsub` to everything at `c` once the connection is up, and wait for it."""
    def step() -> bool:
        xsub.send(b"\x01")
        c.handle_subscriptions()
        return c.send("/probe", b"") and bool(xsub.poll(10))
    ok = wait_until(step, 5)
    while xsub.poll(10):
        xsub.recv_multipart()
    return ok


def test_publisher_passes_everything_after_the_first_subscription(tmp_path):
    ctx = zmq.Context()
    front = ctx.socket(zmq.XSUB)
    front.setsockopt(zmq.LINGER, 0)
    front.bind(f"ipc://{tmp_path}/p")
    c = BusClient("t/1", BusAddress(f"ipc://{tmp_path}/p", f"ipc://{tmp_path}/s"), linger_ms=0)
    c.open()
    try:
        assert wait_until(lambda: front.send(b"\x01/only/this\x00") or c.handle_subscriptions() >= 0
                          and c.send("/other/topic", b"x") and bool(front.poll(10)), 5)
        assert split(front.recv_multipart()).name == "/other/topic"   # not filtered by us
    finally:
        c.close()
        front.close()
        ctx.term()


def test_full_send_queue_counts_drops(tmp_path):
    ctx = zmq.Context()
    sink = ctx.socket(zmq.XSUB)            # stands for a proxy that stopped reading
    sink.setsockopt(zmq.RCVHWM, 5)
    sink.setsockopt(zmq.LINGER, 0)
    sink.bind(f"ipc://{tmp_path}/p")
    c = BusClient("t/1", BusAddress(f"ipc://{tmp_path}/p", f"ipc://{tmp_path}/s"), hwm=5, linger_ms=0)
    c.open()
    try:
        assert subscribed(sink, c)
        # The peer never reads: its queue fills and refusals must show up as counted drops.
        body = bytes(100_000)
        tx0 = c.tx
        results = []
        end = time.monotonic() + 10
        while c.tx_dropped < 10 and time.monotonic() < end:
            results.append(c.send("/demo/data", body))
        assert c.tx_dropped >= 10 and c.tx - tx0 + c.tx_dropped == len(results)
        assert results.count(False) == c.tx_dropped
    finally:
        c.close()
        sink.close()
        ctx.term()


def test_latched_message_is_resent_on_subscription(tmp_path):
    ctx = zmq.Context()
    front = ctx.socket(zmq.XSUB)
    front.setsockopt(zmq.LINGER, 0)
    front.bind(f"ipc://{tmp_path}/p")
    c = BusClient("t/1", BusAddress(f"ipc://{tmp_path}/p", f"ipc://{tmp_path}/s"), linger_ms=0)
    c.open()
    try:
        c.send("/demo/config", b"body", latched=True)        # nobody listens yet
        # A late joiner subscribes (re-sent until the connection is up: a bound XSUB
        # does not replay subscriptions to publishers that connect later).
        assert wait_until(lambda: front.send(b"\x01/demo/config\x00") or c.handle_subscriptions() >= 1, 5)
        assert front.poll(5000)
        f = split(front.recv_multipart())
        assert (f.name, f.seq, f.body, f.sender) == ("/demo/config", 1, b"body", "t/1")
    finally:
        c.close()
        front.close()
        ctx.term()


def test_addresses():
    assert make_address("ipc", "/tmp/x").pub == "ipc:///tmp/x/bus-pub"
    assert make_address("tcp", "/tmp/x", "127.0.0.1", 5, 6) == BusAddress("tcp://127.0.0.1:5", "tcp://127.0.0.1:6")
    with pytest.raises(BusError):
        make_address("udp", "/tmp/x")
    with pytest.raises(BusError):
        BusAddress.from_env("{")
    with pytest.raises(BusError, match="was not opened"):
        BusClient("t/1", make_address("ipc", "/tmp/x")).send("/a", b"")
