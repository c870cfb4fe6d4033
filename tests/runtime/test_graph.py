"""The source → relay → sink graph as real processes on real sockets."""
from __future__ import annotations

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import pytest
import zmq

from ctroad.messages import encode
from ctroad.messages.demo import DemoConfig
from ctroad.messages.runtime import Heartbeat
from ctroad.runtime.bus import make_frame
from ctroad.runtime.graphs import find_graph, running_graphs
from ctroad.runtime.introspect import collect_heartbeats, messages
from .support import LAUNCH_DIR, ctroad, ctroad_popen, pid_alive, secured_socket, wait_until

GRAPH = LAUNCH_DIR / "demo_graph.yaml"
READY = r"all 3 nodes ready: starting the graph"


def take(it, n):
    out = []
    for m in it:
        out.append(m)
        if len(out) >= n:
            break
    return out


def assert_all_gone(lg, timeout=10.0):
    pids = lg.all_pids()
    assert len(pids) >= 5, lg.output()        # launcher, bus and three nodes
    assert wait_until(lambda: not any(pid_alive(p) for p in pids), timeout), \
        [p for p in pids if pid_alive(p)]


def test_1khz_for_10s_loses_nothing_and_ctrl_c_leaves_no_process(launch, tmp_path, runtime_env):
    out = tmp_path / "sink.txt"
    lg = launch(GRAPH, "rate_hz:=1000", "count:=10000", f"out:={out}")
    assert lg.wait_for(READY, 30), lg.output()
    # Introspection against the live graph, while the traffic runs: the data flows for
    # 10 s only, so the two commands that need it start at once, side by side, rather
    # than after the others (on a loaded machine those can take most of the 10 s).
    hz_p = ctroad_popen("topic", "hz", "/demo/data", "-n", "1", env=runtime_env)
    echo_p = ctroad_popen("topic", "echo", "/demo/relayed", "-n", "2", "--timeout", "20",
                          env=runtime_env)
    try:
        nodes = ctroad("node", "list", env=runtime_env)
        assert nodes.returncode == 0 and all(
            re.search(rf"^{n}  pid \d+  running", nodes.stdout, re.M)
            for n in ("source", "relay", "sink")), nodes.stdout
        topics = ctroad("topic", "list", env=runtime_env).stdout
        assert "/demo/data [ctroad/DemoSample]  publishers: source  subscribers: relay" in topics
        hz_out = hz_p.communicate(timeout=30)[0]
        rate = float(re.search(r"([\d.]+) Hz", hz_out).group(1))
        assert rate > 100, hz_out             # ~1000; loose: the machine is shared
        echo_out = echo_p.communicate(timeout=30)[0]
        assert echo_out.count("ctroad/DemoSample{seq: ") == 2, echo_out
    finally:
        for p in (hz_p, echo_p):
            p.kill()
            p.wait()
    assert lg.wait_for(r"\[sink\] info: received all 10000 samples", 60), lg.output()[-3000:]
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0, lg.output()[-3000:]
    seqs = [int(line.split()[0]) for line in out.read_text().splitlines()]
    assert sorted(seqs) == list(range(1, 10001))
    assert "shutdown: sending SIGINT to sink, relay, source" in lg.output()
    assert "respawning" not in lg.output()    # relay has respawn on: not once shutdown began
    assert_all_gone(lg)
    assert running_graphs() == []


def test_kill_9_of_a_respawning_node_brings_it_back(launch, runtime_env):
    lg = launch(GRAPH, "rate_hz:=200")
    assert lg.wait_for(READY, 30), lg.output()
    bus = find_graph().bus
    # A latched topic reaches a subscriber that joins long after it was published.
    assert take(messages(bus, "/demo/config", timeout_s=5), 1) == [DemoConfig(1.0, "source")]
    old = lg.child_pids()["relay"][0]
    os.kill(old, signal.SIGKILL)
    assert lg.wait_for(rf"relay \(pid {old}\) killed by SIGKILL", 10)
    assert lg.wait_for(r"respawned relay \(pid \d+\)", 10), lg.output()
    new = lg.child_pids()["relay"][-1]
    assert new != old and lg.wait_for(rf"relay \(pid {new}\) is ready again", 15), lg.output()
    assert lg.wait_for(r"\[relay\] info: gain 1.0", 10, count=2)   # latched config again

    def sink_count():
        counts = re.findall(r"\[sink\] info: received (\d+) samples", lg.output())
        return int(counts[-1]) if counts else 0
    resumed_from = sink_count()
    # The sink, subscribed long before the new relay existed, gets its traffic again
    # (checked before anything else subscribes to /demo/relayed: a fresh subscription
    # would reach the new relay and hide a publisher that filters on stale knowledge).
    assert wait_until(lambda: sink_count() > resumed_from + 200, 10), lg.output()[-2000:]
    assert len(take(messages(bus, "/demo/relayed", timeout_s=5), 5)) == 5
    (account,) = take(messages(bus, "/rt/respawns", timeout_s=5), 1)        # latched, for summaries
    assert account.nodes == {"relay": ["killed by SIGKILL"]}
    lg.signal(signal.SIGTERM)
    # The run went on and ended as asked: 0, with the respawn reported (and on /rt/log).
    assert lg.wait(30) == 0, lg.output()[-2000:]
    assert "respawned relay 1 time(s) during the run: killed by SIGKILL" in lg.output()
    assert "failed" not in lg.output()
    assert_all_gone(lg)


def test_a_publisher_joining_late_loses_nothing(launch, tmp_path, runtime_env):
    """The slow joiner on the publisher side: a source started long after the sink and
    relay subscribed sends from its very first message, and nothing is lost."""
    out = tmp_path / "sink.txt"
    top = tmp_path / "no_source.yaml"
    top.write_text(f"""\
nodes:
  - name: sink
    module: ctroad.nodes.demo_sink
    params: {{out: {out}, expect: 300}}
  - name: relay
    module: ctroad.nodes.demo_relay
""")
    lg = launch(top)
    assert lg.wait_for(r"all 2 nodes ready", 30), lg.output()
    env = {**runtime_env, "CTROAD_NODE_NAME": "late_source",
           "CTROAD_PARAMS": '{"count": 300, "rate_hz": 1000.0}'}
    src = subprocess.Popen([sys.executable, "-m", "ctroad.nodes.demo_source"], env=env,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert lg.wait_for(r"\[sink\] info: received all 300 samples", 20), lg.output()[-2000:]
    finally:
        src.kill()
        src.wait(10)
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0
    assert sorted(int(x.split()[0]) for x in out.read_text().splitlines()) == list(range(1, 301))


@pytest.mark.parametrize("attempt", range(3))   # a race here once left the proxy behind 1 in 4
def test_kill_9_of_the_launcher_leaves_no_node_behind(launch, attempt):
    lg = launch(GRAPH, "rate_hz:=100")
    assert lg.wait_for(READY, 30), lg.output()
    pids = lg.all_pids()
    run_dir = Path(re.search(r"bus ipc://(\S+)/bus-pub", lg.output()).group(1))
    assert run_dir.is_dir() and run_dir.name.startswith("ctroad-")
    os.kill(lg.pid, signal.SIGKILL)
    lg.wait(5)
    assert wait_until(lambda: not any(pid_alive(p) for p in pids), 10), \
        [p for p in pids if pid_alive(p)]
    assert wait_until(lambda: not run_dir.exists(), 5), list(run_dir.iterdir())   # the proxy removed it
    assert running_graphs() == []


def test_garbage_and_wrong_types_are_counted_dropped_and_logged_once(launch):
    lg = launch(GRAPH, "rate_hz:=200")
    assert lg.wait_for(READY, 30), lg.output()
    bus = find_graph().bus
    ctx = zmq.Context()
    pub = secured_socket(ctx, zmq.XPUB, bus)
    pub.setsockopt(zmq.LINGER, 1000)
    try:
        assert pub.poll(5000), "the proxy never subscribed"   # wait out the slow joiner
        pub.recv()
        wrong = encode(Heartbeat("evil", 1, "running", 0))
        for i in range(10):
            pub.send_multipart([b"/demo/data\x00\x00", os.urandom(30)])            # several frames
            pub.send(b"/demo/data\x00\x00" + os.urandom(10))                        # short header
            pub.send(make_frame("/demo/data", 1 + i, 0, 0, b"cli/1", os.urandom(50)))  # bad body
            pub.send(make_frame("/demo/data", 1 + i, 0, 0, b"cli/2", wrong))           # wrong type
    finally:
        pub.close()
        ctx.term()

    beat = {}

    def relay_errors():
        hb = collect_heartbeats(bus, 0.7).get("relay")
        beat["hb"] = hb
        return hb.decode_errors if hb else 0
    assert wait_until(lambda: relay_errors() >= 30, 10), relay_errors()
    kinds = beat["hb"].refused["/demo/data"]
    assert sum(kinds.values()) == 30 and len(kinds) <= 8, kinds     # a few kinds, not 30 of them
    # One line per (topic, kind), whatever the bytes were.
    assert lg.output().count("[relay] warning: refused a message on /demo/data") == len(kinds)
    # A message of several frames goes no further than the proxy (one line for it).
    assert lg.output().count("[bus] warning: dropped a message of several frames from 'cli'") == 1
    assert len(take(messages(bus, "/demo/relayed", timeout_s=5), 5)) == 5   # still serving
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0, lg.output()[-2000:]
    assert_all_gone(lg)


def test_lockstep_runs_give_identical_outputs(launch, tmp_path):
    outs = []
    for i in range(2):
        out = tmp_path / f"run{i}.txt"
        lg = launch(LAUNCH_DIR / "demo_lockstep.yaml", f"out:={out}")
        assert lg.wait(60) == 0, lg.output()[-3000:]
        assert "lockstep run of 400 ticks complete" in lg.output()
        assert_all_gone(lg)
        outs.append(out.read_text())
    lines = outs[0].splitlines()
    assert len(lines) == 200 and lines[-1].split()[2] == "400000000"   # 500 Hz over 0.4 s simulated
    assert outs[0] == outs[1]


def test_tcp_bus_entry_point_remap_and_env(launch, tmp_path):
    out = tmp_path / "sink.txt"
    top = tmp_path / "tcp.yaml"
    top.write_text(f"""\
bus: {{transport: tcp}}
nodes:
  - name: source
    module: ctroad.nodes.demo_source
    params: {{count: 50, rate_hz: 200}}
    remap: {{/demo/data: /demo/raw}}
  - name: relay
    entry_point: ctroad.nodes.demo_relay:main
    remap: {{/demo/data: /demo/raw}}
    env: {{CTROAD_TEST_MARK: relay-env-ok}}
  - name: sink
    entry_point: ctroad.nodes.demo_sink:main
    params: {{out: {out}, expect: 50}}
""")
    lg = launch(top)
    assert lg.wait_for(r"received all 50 samples", 30), lg.output()
    assert re.search(r"bus tcp://127\.0\.0\.1:\d+ \| tcp://127\.0\.0\.1:\d+", lg.output())
    relay_pid = lg.child_pids()["relay"][0]
    environ = open(f"/proc/{relay_pid}/environ", "rb").read().split(b"\0")
    assert b"CTROAD_TEST_MARK=relay-env-ok" in environ
    topics = ctroad("topic", "list", env=dict(os.environ)).stdout
    assert "/demo/raw [ctroad/DemoSample]  publishers: source  subscribers: relay" in topics
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0, lg.output()
    assert len(out.read_text().splitlines()) == 50


@pytest.mark.parametrize("how", ["second_signal", "timeout"])
def test_shutdown_escalates(launch, how):
    timeout = 30 if how == "second_signal" else 1
    lg = launch(LAUNCH_DIR / "demo_stubborn.yaml", f"sigint_timeout_s:={timeout}")
    assert lg.wait_for(r"all 1 nodes ready", 30), lg.output()
    t0 = time.monotonic()
    lg.signal(signal.SIGTERM)                  # SIGTERM to the launcher acts like Ctrl-C
    assert lg.wait_for(r"sending SIGINT to stubborn, sink", 10)
    if how == "second_signal":
        assert lg.wait_for(r"sink \(pid \d+\) exited with code 0", 10)
        lg.signal(signal.SIGINT)               # a second Ctrl-C: do not wait 30 s
        assert lg.wait_for(r"second signal: escalating now", 10)
    else:
        assert lg.wait_for(r"shutdown: still running after 1 s: stubborn", 10)
    assert lg.wait_for(r"sending SIGTERM to stubborn", 10)
    assert lg.wait(15) == 0, lg.output()
    assert time.monotonic() - t0 < 15
    assert re.search(r"stubborn \(pid \d+\) killed by SIGTERM", lg.output())
    pids = lg.all_pids()
    assert len(pids) == 4 and wait_until(lambda: not any(pid_alive(p) for p in pids), 10)


def test_a_node_past_its_respawn_cap_ends_the_graph_with_a_failure(launch):
    lg = launch(LAUNCH_DIR / "demo_respawn_cap.yaml")
    assert lg.wait(30) == 1, lg.output()
    out = lg.output()
    assert "relay exited with code 1: respawning it in 0.1 s (1/2 respawns)" in out
    assert "relay exited with code 1: respawning it in 0.1 s (2/2 respawns)" in out
    assert "relay exited with code 1: not respawning it, its 2 respawns are used up" in out
    assert "shutdown: relay ended after its 2 respawns" in out
    assert "[relay] error: crashed:" in out and "crash_after reached" in out
    assert re.search(r"failed: relay exited with code 1 after its last respawn", out)
    assert_all_gone(lg)


def test_a_required_node_ending_ends_the_graph_with_a_failure(launch, tmp_path):
    top = tmp_path / "required.yaml"
    top.write_text("""\
nodes:
  - name: sink
    module: ctroad.nodes.demo_sink
  - name: relay
    module: ctroad.nodes.demo_relay
    params: {crash_after: 30}
    required: true
  - name: source
    module: ctroad.nodes.demo_source
    params: {rate_hz: 300.0}
""")
    lg = launch(top)
    assert lg.wait(30) == 1, lg.output()
    assert "shutdown: required node relay ended" in lg.output()
    assert re.search(r"failed: relay exited with code 1", lg.output())
    assert_all_gone(lg)


def test_a_node_never_ready_fails_the_launch(launch, tmp_path):
    top = tmp_path / "never.yaml"
    top.write_text("""\
ready_timeout_s: 1
shutdown: {sigint_timeout_s: 0.5, sigterm_timeout_s: 2}
nodes:
  - name: mute
    module: ctroad.nodes.demo_stubborn
  - name: sink
    module: ctroad.nodes.demo_sink
""")
    lg = launch(top)
    assert lg.wait(30) == 1, lg.output()
    out = lg.output()
    assert "shutdown: not ready within 1 s: mute" in out and "all 2 nodes ready" not in out
    assert "failed: mute not ready within 1 s" in out
    pids = lg.all_pids()
    assert len(pids) == 4 and wait_until(lambda: not any(pid_alive(p) for p in pids), 10)


def test_a_node_runs_in_a_thread_and_a_bad_parameter_is_a_clean_error(launch, tmp_path):
    """Node.run() outside the main thread (no signal handlers); setup errors exit 2."""
    import threading

    from ctroad.nodes.demo_sink import DemoSink
    from ctroad.runtime.config import NodeConfig
    lg = launch(GRAPH, "rate_hz:=200")
    assert lg.wait_for(READY, 30), lg.output()
    bus = find_graph().bus
    good = DemoSink(NodeConfig("thread_sink", bus=bus))
    bad = DemoSink(NodeConfig("bad_sink", params={"expect": "many"}, bus=bus))
    codes = {}
    threads = [threading.Thread(target=lambda n=n: codes.__setitem__(n.name, n.run())) for n in (good, bad)]
    for t in threads:
        t.start()
    try:
        # `seqs` appears when setup() has run in the node's thread
        assert wait_until(lambda: len(getattr(good, "seqs", ())) > 50, 20), \
            (codes, good.rx, good.started, lg.output()[-1500:])
    finally:
        good.stop()
        for t in threads:
            t.join(10)
    assert codes == {"thread_sink": 0, "bad_sink": 2}, (codes, [t.is_alive() for t in threads])
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0


def test_a_node_failing_at_start_stops_the_launch_at_once(launch, tmp_path):
    top = tmp_path / "badparam.yaml"
    top.write_text("nodes:\n  - name: sink\n    module: ctroad.nodes.demo_sink\n"
                   "    params: {expect: many}\n  - name: relay\n    module: ctroad.nodes.demo_relay\n")
    t0 = time.monotonic()
    lg = launch(top)
    assert lg.wait(20) == 1, lg.output()
    assert time.monotonic() - t0 < 15           # not the 30 s ready timeout
    out = lg.output()
    assert "[sink] error: node sink: parameter 'expect' must be int, got 'many'" in out
    assert "Traceback" not in out
    assert "shutdown: ended before the graph was ready: sink" in out
    assert "failed: sink exited with code 2" in out


def test_a_frame_in_a_real_senders_name_is_refused_whatever_its_sequence_number(launch):
    """Over real sockets: a client holding the graph's secret sends frames claiming the
    source's identity (sequence 2**63, then one inside the window, valid bodies): the
    proxy stamps them with the client's own name, the relay refuses both and counts
    them, and its numbering of the real source is untouched."""
    import numpy as np

    from ctroad.messages.demo import DemoSample
    lg = launch(GRAPH, "rate_hz:=200")
    assert lg.wait_for(READY, 30), lg.output()
    bus = find_graph().bus
    source = collect_heartbeats(bus, 1.2)["source"]
    ctx = zmq.Context()
    pub = secured_socket(ctx, zmq.XPUB, bus)
    try:
        assert pub.poll(5000)
        pub.recv()
        me = f"source/{source.pid}".encode()
        body = encode(DemoSample(1, 0, 1.0, np.zeros(4, np.uint8)))
        pub.send(make_frame("/demo/data", 2**63, 0, 0, me, body))
        pub.send(make_frame("/demo/data", 60_000, 0, 0, me, body))
        time.sleep(0.3)
    finally:
        pub.close(0)
        ctx.term()
    assert len(take(messages(bus, "/demo/relayed", timeout_s=5), 50)) == 50   # still flowing
    relay = collect_heartbeats(bus, 1.2)["relay"]
    assert relay.refused == {"/demo/data": {"bad frame: sender is not the authenticated one": 2}}
    assert relay.seq_jumps == 0 and relay.rx_gaps == 0
    assert lg.output().count("[relay] warning: refused a message on /demo/data") == 1
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0, lg.output()[-2000:]


def test_a_frame_larger_than_any_message_is_dropped_at_the_proxy_unread(launch):
    """ZMQ_MAXMSGSIZE: the proxy drops the connection such a frame comes on before it
    is read whole; nothing reaches a node, and the sender's next connection works."""
    from ctroad.runtime.bus import MAX_WIRE_BYTES
    from ctroad.runtime.introspect import collect_heartbeats as beats
    lg = launch(GRAPH, "rate_hz:=200")
    assert lg.wait_for(READY, 30), lg.output()
    bus = find_graph().bus
    ctx = zmq.Context()
    pub = secured_socket(ctx, zmq.XPUB, bus)
    try:
        assert pub.poll(5000)
        pub.recv()
        pub.send(make_frame("/demo/data", 1, 0, 0, b"cli/1", bytes(MAX_WIRE_BYTES + 1)))
        assert pub.poll(5000), "no subscription from the proxy again: the connection did not come back"
        pub.send(make_frame("/demo/data", 2, 0, 0, b"cli/1", b"\x93small garbage"))
        assert wait_until(lambda: beats(bus, 0.7)["relay"].decode_errors == 1, 10)
    finally:
        pub.close(0)
        ctx.term()
    assert beats(bus, 0.7)["relay"].refused == {"/demo/data": {"not msgpack": 1}}   # the small one only
    lg.signal(signal.SIGINT)
    assert lg.wait(30) == 0, lg.output()[-2000:]
