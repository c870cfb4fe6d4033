"""A tcp bus other machines can reach: refused without an explicit flag and a shared
secret; with them, CURVE keeps every peer without the secret out, both ways."""
from __future__ import annotations

import os
import secrets
import signal
import time

import numpy as np
import pytest
import zmq

from ctroad.messages import encode
from ctroad.messages.demo import DemoSample
from ctroad.runtime.bus import make_frame
from ctroad.runtime.graphs import find_graph
from ctroad.runtime.introspect import collect_heartbeats, messages
from ctroad.runtime.launch_file import LaunchError, load_launch

from .support import LAUNCH_DIR, ctroad, wait_until

READY = r"all 3 nodes ready: starting the graph"


def top(tmp_path, bus: str, name: str = "remote.yaml"):
    p = tmp_path / name
    p.write_text(f"bus: {bus}\ninclude: [{{file: {LAUNCH_DIR / 'demo_graph.yaml'}, forward: true}}]\n")
    return p


def secret(tmp_path, mode=0o600, n=43):
    p = tmp_path / "bus.key"
    p.write_text(secrets.token_urlsafe(n)[:n] + "\n")
    p.chmod(mode)
    return p


@pytest.mark.parametrize("bus, what", [
    ("{transport: tcp, host: 0.0.0.0}", "not a loopback address: a bus other machines can reach needs allow_remote"),
    ("{transport: tcp, host: 10.1.2.3, allow_remote: true}", "needs a secret_file"),
    ("{transport: tcp, host: bus.example.org}", "not a loopback address"),
])
def test_a_remote_tcp_bus_without_flag_and_secret_is_refused(tmp_path, bus, what):
    with pytest.raises(LaunchError, match=what):
        load_launch(top(tmp_path, bus))
    r = ctroad("launch", "--check", str(top(tmp_path, bus)))
    assert r.returncode == 2 and what.split(":")[0] in r.stderr and "Traceback" not in r.stderr


def test_a_loopback_tcp_bus_needs_nothing(tmp_path):
    assert load_launch(top(tmp_path, "{transport: tcp, host: 127.0.0.1}")).secret_file == ""


@pytest.mark.parametrize("mode, n, what", [(0o644, 43, "readable by others"), (0o600, 10, "at least 32")])
def test_a_weak_secret_file_is_refused(tmp_path, mode, n, what):
    key = secret(tmp_path, mode, n)
    with pytest.raises(LaunchError, match=what):
        load_launch(top(tmp_path, f"{{transport: tcp, host: 0.0.0.0, allow_remote: true, secret_file: {key}}}"))


def test_curve_lets_the_graph_through_and_keeps_a_peer_without_the_secret_out(launch, tmp_path):
    key = secret(tmp_path)
    lg = launch(top(tmp_path, f"{{transport: tcp, host: 0.0.0.0, allow_remote: true, secret_file: {key.name}}}"),
                "rate_hz:=200")
    assert lg.wait_for(READY, 30), lg.output()
    assert "CURVE-secured" in lg.output()
    bus = find_graph().bus
    assert bus.secret_file == str(key)
    # Tools that find the graph hold the path of the secret, so they get in.
    assert len(list(zip(range(5), messages(bus, "/demo/relayed", timeout_s=10)))) == 5
    ctx = zmq.Context()
    try:
        spy = ctx.socket(zmq.SUB)
        spy.setsockopt(zmq.SUBSCRIBE, b"")
        spy.connect(bus.sub)                  # no keys: the handshake never completes
        forger = ctx.socket(zmq.PUB)
        forger.connect(bus.pub)
        body = encode(DemoSample(1, 0, 1.0, np.zeros(1)))
        end = time.monotonic() + 2.0
        got = 0
        while time.monotonic() < end:
            forger.send(make_frame("/demo/data", 1, 0, 0, b"forger/1", b"\x93garbage"))
            forger.send(make_frame("/demo/data", 2, 0, 0, b"forger/1", body))
            if spy.poll(50):
                spy.recv()
                got += 1
        assert got == 0
        relay = collect_heartbeats(bus, 1.2)["relay"]
        assert relay.decode_errors == 0        # nothing the forger sent reached a node
        for s in (spy, forger):
            s.close(0)
    finally:
        ctx.term()
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0, lg.output()[-2000:]
