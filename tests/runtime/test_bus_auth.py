"""Who gets on the bus. A tcp bus other machines can reach is refused without an
explicit flag and a shared secret; with them, CURVE keeps every peer without the
secret out, both ways. Every bus, ipc too, admits only the credentials of the graph's
names (the launch file's nodes, the launcher, the tools), derived from its secret."""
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
from ctroad.runtime.bus_auth import TOOL_NAMES, Credentials, ZapHandler, name_pair, name_password
from ctroad.runtime.graphs import find_graph
from ctroad.runtime.introspect import collect_heartbeats, messages
from ctroad.runtime.launch_file import LaunchError, load_launch

from .support import LAUNCH_DIR, ctroad, secured_socket, wait_until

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


def zap(handler: ZapHandler, mechanism: bytes, *credentials: bytes, domain: bytes = b"ctroad") -> tuple:
    reply = handler.answer([b"1.0", b"7", domain, b"", b"", mechanism, *credentials])
    return reply[2], reply[4]   # status, user id


def test_the_zap_handler_admits_the_graphs_names_only_and_names_each_connection():
    token = secrets.token_urlsafe(32).encode()
    ctx = zmq.Context()
    try:
        h = ZapHandler(ctx, token, ["relay", "a0/playback"])
        assert zap(h, b"PLAIN", b"relay", name_password(token, "relay")) == (b"200", b"relay")
        assert zap(h, b"PLAIN", b"a0/playback", name_password(token, "a0/playback")) == (b"200", b"a0/playback")
        assert zap(h, b"PLAIN", b"cli", name_password(token, "cli")) == (b"200", b"cli")   # a tool
        assert zap(h, b"CURVE", zmq.utils.z85.decode(name_pair(token, "relay")[0])) == (b"200", b"relay")
        refused = [
            zap(h, b"PLAIN", b"relay", name_password(token, "sink")),          # another name's password
            zap(h, b"PLAIN", b"sink", name_password(token, "sink")),           # not a name of the graph
            zap(h, b"PLAIN", b"relay", name_password(b"x" * 32, "relay")),     # another graph's secret
            zap(h, b"CURVE", zmq.utils.z85.decode(name_pair(b"x" * 32, "relay")[0])),
            zap(h, b"NULL"),
            zap(h, b"PLAIN", b"relay", name_password(token, "relay"), domain=b"other"),
        ]
        assert all(status == b"400" and user == b"" for status, user in refused)
        assert h.refused == len(refused)
        assert h.answer([b"2.0", b"7"])[2] == b"400"                          # malformed
        assert set(TOOL_NAMES) >= {"launcher", "cli", "guest"}
    finally:
        ctx.destroy(0)   # the handler's socket too (its thread was never started)


def test_credentials_travel_as_text_without_the_secret():
    token = secrets.token_urlsafe(32).encode()
    c = Credentials.derive(token, "relay")
    text = c.to_env()
    assert Credentials.from_env(text) == c and token.decode() not in text
    assert Credentials.derive(token, "sink").password != c.password


def test_an_ipc_bus_lets_in_only_the_graphs_credentials(launch, tmp_path):
    """The ipc bus of a plain launch file is secured too: a client without credentials,
    or with another graph's, gets nothing either way; a tool of the graph gets in."""
    lg = launch(LAUNCH_DIR / "demo_graph.yaml", "rate_hz:=200")
    assert lg.wait_for(READY, 30), lg.output()
    assert "secured, a password per node" in lg.output()
    bus = find_graph().bus
    assert bus.pub.startswith("ipc://") and os.stat(bus.secret_file).st_mode & 0o077 == 0
    other = secret(tmp_path)
    ctx = zmq.Context()
    try:
        socks = []
        for creds in (None, Credentials.from_file(str(other), "cli")):
            spy = ctx.socket(zmq.SUB)
            spy.setsockopt(zmq.SUBSCRIBE, b"")
            forger = ctx.socket(zmq.PUB)
            if creds is not None:
                creds.secure(spy, bus.sub)
                creds.secure(forger, bus.pub)
            spy.connect(bus.sub)
            forger.connect(bus.pub)
            socks += [(spy, forger)]
        tool = secured_socket(ctx, zmq.SUB, bus)          # the graph's own tool credentials
        tool.setsockopt(zmq.SUBSCRIBE, b"/demo/relayed")
        end = time.monotonic() + 2.0
        got = {0: 0, 1: 0}
        while time.monotonic() < end:
            for i, (spy, forger) in enumerate(socks):
                forger.send(make_frame("/demo/data", 1, 0, 0, b"source/1", b"\x93garbage"))
                if spy.poll(20):
                    spy.recv()
                    got[i] += 1
        assert got == {0: 0, 1: 0}
        assert tool.poll(2000) and len(tool.recv_multipart()) == 2        # a frame and its stamp
        assert collect_heartbeats(bus, 1.2)["relay"].decode_errors == 0   # nothing the others sent got in
        for s in (tool, *[s for pair in socks for s in pair]):
            s.close(0)
    finally:
        ctx.term()
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0, lg.output()[-2000:]
