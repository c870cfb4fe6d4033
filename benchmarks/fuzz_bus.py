"""Fuzz a running scene launch from a plain-pyzmq client of its own: random frames,
well-typed messages with refused values, frames forged in real senders' names on
every topic some node subscribes to, and the cases that once broke a node
(``benchmarks/bus/fuzz_cases.py``). Then drive the avatar to the finish line.

    python benchmarks/fuzz_bus.py                      # the full run: 100 000 / 100 000 / 10 000 per topic
    python benchmarks/fuzz_bus.py --random 10000 --extreme 10000 --forged 1000   # a short one

It launches ``launch/scene_<S>.yaml input:=none await_cmd:=false endless:=true``
(wall clock, the recorder on, live rendering off unless ``--live-fps``), and plays
the user itself, publishing /cmd at 30 Hz: standing still while it fuzzes. The bus
is secured (a password per node): the client holds the graph's tool credentials
(``cli``), what any process of its user could get; a client without any is tried
too, and gets nothing through either way. The phases, paced at ``--rate`` frames
per second:

1. **random** frames: a subscribed topic's prefix and random header and body bytes
   (one in ten: random bytes from the first byte, which only the recorder sees);
2. **extreme**: a valid message of the topic's type with one field given a value its
   constraints refuse (NaN/inf, out of range, wrong dtype or shape, 100 000 rows...),
   drawn from the types (``ctroad.messages.samples``);
3. **forged**: per topic, frames naming a real sender seen on it, with sequence
   numbers 2**63 and other random 64-bit ones; the body is a copy of a real one on
   the cheap topics (/cmd, /avatar/state, /scene, /plan/latency: delivering it again
   costs nothing) and a refused one elsewhere (a valid copy of /plan/request would
   make every planner plan again: that is load, not a stall test). The proxy stamps
   them with the client's own name: every one is refused as impersonated.
4. **cases**: a client without credentials; frames beyond the largest a socket takes
   (70 MB: the proxy drops the connection unread) and of 50 MB; requests to the end
   of time (x7, past any respawn cap) and with 64 tracks of 1,101 rows; a real
   /plan/root in the global planner's name inside the sequence window; 3,000 waist
   answers for segments nobody asked for; /avatar/state 1000 s ahead and 3 values
   wide. Then, apart from the graph: every bad scene file (alias bomb, FIFO,
   /dev/zero, 5 MiB, 50 MB, 5,000 obstacles) through the loader and `launch --check`,
   and a graph whose node crashes past its respawn cap.

Afterwards it checks and prints: every node still runs (no crash, no respawn), each
node's and the proxy's RSS against its start (sampled each second until every one is
back within 10 %, at most ``--settle-s``: the queues a flood fills drain at their
readers' pace, and the buffers go back to the OS as they empty; the samples and the
time it took are printed), that each node logged one line per (topic, kind) of
refusal (its heartbeat lists the kinds), that the avatar walked on after every case
and then walks to the finish line within the scene's time limit with nothing shown in
collision, the launch's exit code, that every message of the log validates against
its channel's JSON Schema (with the ``jsonschema`` package, after plain msgpack
decoding), each bad scene file's refusal (under a second, the file and the limit
named; ``launch --check`` exit 2), and the respawn cap's end of the launch. It exits 0
only when all of these hold.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import zmq

import bus.fuzz_cases as cases   # benchmarks/ is on the path when run as a script
from ctroad.messages import DecodeError, decode, encode, message_types
from ctroad.messages.avatar import AvatarState, Cmd, RootPlan
from ctroad.messages.runtime import Heartbeat
from ctroad.messages.samples import bad_values, valid_message
from ctroad.runtime.bus_auth import Credentials
from ctroad.runtime.introspect import load_all_message_types
from ctroad.scene.model import load_scene
from ctroad.session.world import World
from procs import rss_kib

REPO = Path(__file__).resolve().parents[1]
HEADER = struct.Struct("<QqBB")
CHEAP = {"/cmd", "/avatar/state", "/scene", "/plan/latency"}
STARTED = re.compile(r"\[launch\] (?:started|respawned) (\w+) \(pid (\d+)\)")


def frame(name: str, seq: int, sender: bytes, body: bytes, flags: int = 0) -> bytes:
    return name.encode() + b"\0\0" + HEADER.pack(seq, time.time_ns(), flags, len(sender)) + sender + body


def parse(data: bytes) -> tuple[str, bytes, int, bytes] | None:
    """(topic, sender, seq, body) of a frame, or None."""
    a = data.find(b"\0")
    b = data.find(b"\0", a + 1)
    if a < 0 or b < 0 or len(data) < b + 1 + HEADER.size:
        return None
    seq, _, _, n = HEADER.unpack_from(data, b + 1)
    start = b + 1 + HEADER.size
    return data[:a].decode(errors="replace"), data[start:start + n], seq, data[start + n:]


class Graph:
    """The launch, its nodes' pids and its bus, seen from outside."""

    def __init__(self, argv: list[str], out: Path) -> None:
        self.rt = Path(tempfile.mkdtemp(prefix="fuzzrt"))
        self.log_path = out / "launch.log"
        self._log = open(self.log_path, "w")
        env = dict(os.environ, CTROAD_RUNTIME_DIR=str(self.rt))
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT, env=env,
                                     start_new_session=True)

    def output(self) -> str:
        return self.log_path.read_text(errors="replace")

    def wait_for(self, pattern: str, timeout: float) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if re.search(pattern, self.output()):
                return True
            if self.proc.poll() is not None:
                return False
            time.sleep(0.1)
        return False

    def pids(self) -> dict[str, int]:
        return {n: int(p) for n, p in STARTED.findall(self.output())}

    def bus(self) -> dict:
        files = list((self.rt / "graphs").glob("*.json"))
        return json.loads(files[0].read_text())

    def stop(self, timeout: float = 120) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
        try:
            return self.proc.wait(timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            return self.proc.wait(10)

    def kill(self) -> None:
        for pid in self.pids().values():
            try:
                if b"ctroad.runtime.bootstrap" in Path(f"/proc/{pid}/cmdline").read_bytes():
                    os.kill(pid, signal.SIGKILL)
            except OSError:
                pass
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


class Client:
    """The fuzzer's own plain-pyzmq sockets, under the graph's tool credentials (cli):
    an XPUB into the proxy, a SUB on everything."""

    def __init__(self, bus: dict) -> None:
        keys = Credentials.from_file(bus["secret_file"], "cli")
        self.ctx = zmq.Context()
        self.pub = self.ctx.socket(zmq.XPUB)
        self.pub.setsockopt(zmq.SNDHWM, 100_000)
        keys.secure(self.pub, bus["pub"])
        self.pub.connect(bus["pub"])
        if not self.pub.poll(10_000):
            raise RuntimeError("the proxy never subscribed")
        self.pub.recv()
        self.sub = self.ctx.socket(zmq.SUB)
        self.sub.setsockopt(zmq.RCVHWM, 100_000)
        self.sub.setsockopt(zmq.SUBSCRIBE, b"")
        keys.secure(self.sub, bus["sub"])
        self.sub.connect(bus["sub"])
        self.me = f"cli/{os.getpid()}".encode()
        self.other = b"cli/1"                         # the sender of its refused values
        self.seq = 0
        self.speed = 0.0
        self.next_cmd = 0.0
        self.sent = 0
        self.full = 0
        self.last: dict[str, tuple[bytes, bytes]] = {}     # topic -> (sender, body) of a real frame
        self.last_seq: dict[str, int] = {}                 # topic -> its sequence number
        self.senders: dict[str, set[bytes]] = {}
        self.beats: dict[str, object] = {}
        self.state = None
        self.planned = 0                              # successful /plan/root answers seen

    def send(self, data: bytes) -> None:
        try:
            self.pub.send(data, zmq.NOBLOCK)
            self.sent += 1
        except zmq.Again:
            self.full += 1

    def pump(self, budget: int = 2000) -> None:
        """Drive (the /cmd at 30 Hz) and read what the graph publishes."""
        now = time.monotonic()
        if now >= self.next_cmd:
            self.seq += 1
            self.pub.send(frame("/cmd", self.seq, self.me, encode(Cmd(time.time_ns(), self.speed, 0.0, "fuzz"))))
            self.next_cmd = now + 1 / 30
        for _ in range(budget):
            try:
                data = self.sub.recv_multipart(zmq.NOBLOCK)[0]   # the frame (its stamp follows)
            except zmq.Again:
                return
            f = parse(data)
            if f is None:
                continue
            topic, sender, seq, body = f
            if sender.startswith(b"cli/"):
                continue
            self.last[topic] = (sender, body)
            self.last_seq[topic] = seq
            self.senders.setdefault(topic, set()).add(sender)
            try:
                if topic == "/rt/heartbeat":
                    hb = decode(body, topic, Heartbeat)
                    self.beats[hb.node] = hb
                elif topic == "/avatar/state":
                    self.state = decode(body, topic, AvatarState)
                elif topic == "/plan/root":
                    self.planned += decode(body, topic, RootPlan).success   # playback's segments, planned
            except DecodeError:
                pass

    def wait(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.pump()
            time.sleep(0.005)

    def close(self) -> None:
        self.pub.close(0)
        self.sub.close(0)
        self.ctx.term()


def paced(client: Client, n: int, rate: float, make) -> float:
    """Send `n` frames from make(i) at `rate` per second; returns the wall time."""
    t0 = time.monotonic()
    for i in range(n):
        client.send(make(i))
        if i % 200 == 0:
            client.pump()
            ahead = t0 + (i + 1) / rate - time.monotonic()
            if ahead > 0:
                time.sleep(ahead)
    return time.monotonic() - t0


def _arguments() -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="C")
    ap.add_argument("--random", type=int, default=100_000, help="random frames")
    ap.add_argument("--extreme", type=int, default=100_000, help="well-typed messages with refused values")
    ap.add_argument("--forged", type=int, default=10_000, help="forged-sender frames per subscribed topic")
    ap.add_argument("--rate", type=float, default=5000.0, help="frames per second")
    ap.add_argument("--live-fps", type=float, default=0.0, help="the renderer's live rate (0: off)")
    ap.add_argument("--settle-s", type=float, default=60.0,
                    help="after the fuzz, sample RSS each second for at most this long, until every node is "
                         "back within 10 %% of its start")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="bench_out/fuzz")
    return ap.parse_args()


def main() -> int:
    a = _arguments()
    load_all_message_types()
    rng = random.Random(a.seed)
    out = Path(a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    run = out / "run"
    scene = load_scene(a.scene)
    argv = [sys.executable, "-m", "ctroad", "launch", str(REPO / "launch" / f"scene_{a.scene.lower()}.yaml"),
            "input:=none", "await_cmd:=false", "endless:=true", "video:=false", f"live_fps:={a.live_fps}",
            f"out:={run}"]
    g = Graph(argv, out)
    report: dict = {"args": vars(a)}
    try:
        if not g.wait_for(r"all \d+ nodes ready", 120):
            print(g.output()[-3000:], file=sys.stderr)
            return 1
        c = Client(g.bus())
        c.wait(3.0)                                  # heartbeats, real senders, a settled graph
        pids = g.pids()
        rss0 = {n: rss_kib(p) for n, p in pids.items()}
        subscribed, forge_topics, phases = _phases(c, rng, a)
        print(f"{len(pids)} processes, {len(subscribed)} subscribed topics: {', '.join(subscribed)}")
        for name, n, make in phases:
            sent0 = c.sent
            wall = paced(c, n, a.rate, make)
            report[name] = {"frames": n, "sent": c.sent - sent0, "wall_s": round(wall, 2)}
            print(f"{name:>8}: {n} frames in {wall:.1f} s ({n / max(wall, 1e-9):.0f}/s)"
                  + (f" on {len(forge_topics)} topics, in the names of real senders" if name == "forged" else ""))
        print(f"send queue full (frames not sent): {c.full}")
        report["cases"] = attack(c, g.bus(), dof=len(World.build(scene).skeleton.dof_names))
        rss1, back_s, trace = settle(c, pids, rss0, a.settle_s)
        report["rss_trace_mib"] = trace
        print("RSS after the fuzz, MiB (each second): "
              + "; ".join(f"{n} {' '.join(f'{v:.0f}' for v in vs)}" for n, vs in trace.items()
                          if max(vs) > 1.1 * (rss0[n] or 1) / 1024))
        print(f"every node back within 10 % of its start RSS: "
              + (f"{back_s:.0f} s after the fuzz" if back_s is not None else f"NOT within {a.settle_s:g} s"))
        report["rss_back_s"] = back_s
        beats = dict(c.beats)
        passed, t_pass, shown = _walk_to_the_finish(c, scene)
        log_before_stop = g.output()
        code = g.stop()
        log = g.output()

        print(f"\navatar after the fuzz: {'passed' if passed else 'DID NOT PASS'} in {t_pass:.1f} s "
              f"(limit {scene.time_limit_s:g} s), collisions shown {shown}")
        crashes = len(re.findall(r"crashed|Traceback", log_before_stop))
        respawns = len(re.findall(r"respawning", log_before_stop))
        print(f"crashes {crashes}, respawns {respawns}, launch exit code {code}")
        rows, ok_lines = _node_table(pids, beats, log, rss0, rss1)
        report.update(nodes=rows, passed=passed, t_pass_s=round(t_pass, 2), collisions_shown=shown,
                      crashes=crashes, respawns=respawns, exit_code=code, one_line_per_kind=ok_lines)
        report["log_validates"] = validate_log(run / "run.mcap")
        apart_ok = _apart(report)
        (out / "fuzz_bus.json").write_text(json.dumps(report, indent=1, default=str))
        good = (passed and crashes == 0 and respawns == 0 and ok_lines and code == 0 and report["log_validates"]
                and back_s is not None and report["cases"]["ok"] and apart_ok)
        return 0 if good else 1
    finally:
        g.kill()
        shutil.rmtree(g.rt, ignore_errors=True)


def _phases(c: Client, rng: random.Random, a: argparse.Namespace) -> tuple[list, list, list]:
    """The topics the graph subscribes, those with real senders to forge, and the three
    floods as (name, frames, make(i) -> frame): random frames, well-typed messages with
    refused values, and frames in the names of the topics' real senders."""
    subscribed = sorted({t for hb in c.beats.values() for t in hb.subscribes if t != "/rt/probe"})
    types = {t: message_types()[hb.subscribes[t]] for hb in c.beats.values() for t in hb.subscribes
             if t in subscribed}

    def random_frame(i: int) -> bytes:
        if rng.random() < 0.1:
            return rng.randbytes(rng.randint(1, 300))
        return (rng.choice(subscribed).encode() + b"\0\0" + rng.randbytes(HEADER.size) + rng.randbytes(8)
                + rng.randbytes(rng.randint(0, 300)))

    pool: list[tuple[str, bytes]] = []
    for t in subscribed:
        bads = bad_values(types[t])
        for _ in range(max(1, 4000 // len(subscribed))):
            if bads:
                bad = rng.choice(bads)
                pool.append((t, encode(bad.apply(valid_message(types[t], rng), rng))))

    def extreme_frame(i: int) -> bytes:
        t, body = pool[i % len(pool)]
        return frame(t, i + 1, c.other, body)

    # The real senders of each topic: the nodes whose heartbeat says they publish
    # it (identity name/pid), and this client for /cmd (it is the user).
    real = {t: sorted({f"{hb.node}/{hb.pid}".encode() for hb in c.beats.values() if t in hb.publishes})
            for t in subscribed}
    real["/cmd"] = [c.me]
    c.last.setdefault("/cmd", (c.me, encode(Cmd(time.time_ns(), 0.0, 0.0, "fuzz"))))
    forge_topics = [t for t in subscribed if real.get(t)]
    refused_body = {t: next((b for tt, b in pool if tt == t), b"\x93bad") for t in subscribed}

    def forged_frame(i: int) -> bytes:
        t = forge_topics[i % len(forge_topics)]
        sender = rng.choice(real[t])
        seq = 2**63 if rng.random() < 0.3 else rng.getrandbits(64)
        copy = c.last.get(t, (None, None))[1]
        return frame(t, seq, sender, copy if t in CHEAP and copy is not None else refused_body[t])

    return subscribed, forge_topics, [("random", a.random, random_frame), ("extreme", a.extreme, extreme_frame),
                                      ("forged", a.forged * len(forge_topics), forged_frame)]


def _walk_to_the_finish(c: Client, scene) -> tuple[bool, float, int | None]:
    """The avatar must still pass: walk to the finish line within the time limit.
    Returns whether it did, in how long (s), and the collisions it showed."""
    c.speed = 1.0
    t0 = time.monotonic()
    passed = False
    while time.monotonic() - t0 < scene.time_limit_s:
        c.wait(0.2)
        if c.state is not None and c.state.progress >= scene.finish_distance:
            passed = True
            break
    t_pass = time.monotonic() - t0
    shown = c.state.collisions_shown if c.state is not None else None
    c.speed = 0.0
    c.wait(0.5)
    c.close()
    return passed, t_pass, shown


def _node_table(pids: dict, beats: dict, log: str, rss0: dict, rss1: dict) -> tuple[dict, bool]:
    """Each node's refusals, log lines and RSS change, printed; and whether every node
    logged one line per (topic, kind) it refused."""
    print(f"\n{'node':<16} {'refused':>8} {'kinds':>6} {'log lines':>9} {'seq jumps':>9} "
          f"{'RSS MiB start':>13} {'after':>6} {'change':>7}")
    ok_lines = True
    rows = {}
    for name in sorted(pids):
        hb = beats.get(name)
        kinds = sum(len(k) for k in hb.refused.values()) if hb else 0
        lines = len(re.findall(rf"^\[{name}\] warning: refused a message on ", log, re.M))
        ok_lines &= lines == kinds
        r0, r1 = rss0.get(name), rss1.get(name)
        change = (r1 - r0) / r0 * 100 if r0 and r1 else float("nan")
        rows[name] = {"refused": hb.decode_errors if hb else None, "kinds": kinds, "log_lines": lines,
                      "seq_jumps": hb.seq_jumps if hb else None, "rss_start_kib": r0, "rss_after_kib": r1,
                      "rss_change_pct": round(change, 1)}
        print(f"{name:<16} {hb.decode_errors if hb else '-':>8} {kinds:>6} {lines:>9} "
              f"{hb.seq_jumps if hb else '-':>9} {(r0 or 0) / 1024:>13.1f} {(r1 or 0) / 1024:>6.1f} "
              f"{change:>+6.1f}%")
    launch_lines = len(re.findall(r"^\[launch\] refused a message", log, re.M))
    print(f"[launch] refused-message lines: {launch_lines}; total output lines {log.count(chr(10))}")
    print(f"one log line per (topic, kind) in every node: {'yes' if ok_lines else 'NO'}")
    worst = max((abs(r["rss_change_pct"]) for r in rows.values() if r["rss_change_pct"] == r["rss_change_pct"]),
                default=0.0)
    print(f"largest RSS change: {worst:.1f} % (aim: within 10 %)")
    return rows, ok_lines


def attack(c: Client, bus: dict, dof: int) -> dict:
    """The cases of fuzz_cases, each followed by a check that the avatar walks on: two
    more successful /plan/root answers must come after it once the user walks."""
    out: dict = {}
    sent, got = cases.unauthenticated(bus)
    out["unauthenticated"] = {"sent": sent, "received": got}
    print(f"   cases: a client without credentials sent {sent} frames and received {got}")
    for what, data in cases.oversized(c.me):
        c.send(data)
        c.wait(1.0)                        # the proxy drops a too large frame's connection: let it come back
    print("   cases: a 70 MB frame and two of 50 MB sent")
    def in_window() -> list[bytes]:   # after the first round: a real root to copy has come by then
        (sender, body), seq = c.last["/plan/root"], c.last_seq["/plan/root"]
        return [cases.in_window_root(sender, seq, body)]
    rounds = [("requests to the end of time and with a crowd of long tracks", lambda: cases.costly_requests(dof, c.me)),
              ("a /plan/root in the global planner's name at last + 60,000", in_window),
              ("3,000 waist answers for segments nobody asked for", lambda: cases.unknown_answers(3000, c.me)),
              ("states 1000 s ahead and 3 values wide", lambda: cases.renderer_states(dof, c.me))]
    ok = got == 0
    for what, make in rounds:
        frames = make()
        for data in frames:
            c.send(data)
            c.pump()
        before = c.planned
        c.speed = 1.0                     # a user standing still asks for no plans: walk a little
        planning = _wait(c, lambda: c.planned >= before + 2, 30.0)
        c.speed = 0.0
        ok &= planning
        out[what] = {"frames": len(frames), "planning_after": planning}
        print(f"   cases: {what}: {len(frames)} frames; the graph {'plans on' if planning else 'DOES NOT PLAN'}")
    out["ok"] = ok
    return out


def _wait(c: Client, pred, timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        c.wait(0.1)
        if pred():
            return True
    return False


def _apart(report: dict) -> bool:
    """Apart from the graph: every bad scene file through the loader and `launch
    --check`, and a graph whose node crashes past its respawn cap. Printed, kept in
    `report`; whether all held."""
    report["files"] = files = cases.files(REPO / "launch" / "scene.yaml")
    print(f"\n{'bad scene file':<28} {'refused in':>10} {'named':>6} {'launch --check':>15}")
    for r in files:
        print(f"{r['file']:<28} {r['refused_s']:>9.3f}s {'yes' if r['named'] else 'NO':>6} "
              f"{'exit ' + str(r['launch_exit']):>9} {r['launch_s']:>4.1f}s  {r['message'][-90:]}")
    files_ok = all(r["named"] and r["refused_s"] < 1.0 and r["launch_exit"] == 2 and r["launch_named"]
                   for r in files)
    report["respawn_cap"] = cap = cases.respawn_cap()
    print(f"\na node past its respawn cap: the launch ended by itself in {cap['s']} s, exit {cap['exit']}, "
          f"after {cap['respawns']} respawns, {'saying so' if cap['said'] else 'WITHOUT SAYING SO'}")
    return files_ok and cap["exit"] == 1 and cap["said"] and cap["respawns"] == 2


def settle(c: Client, pids: dict, rss0: dict, limit_s: float) -> tuple[dict, float | None, dict]:
    """Keep driving and sample every node's RSS each second until all are within 10 %
    of their start (the queues a flood filled drain at the readers' pace, and the
    freed buffers go back to the OS then), or `limit_s` has passed.

    Returns the last sample, the seconds it took (None: not within the limit), and
    each node's samples in MiB."""
    t0 = time.monotonic()
    trace: dict[str, list[float]] = {n: [] for n in pids}
    while True:
        c.wait(1.0)
        now = {n: rss_kib(p) for n, p in pids.items()}
        for n, v in now.items():
            trace[n].append(round((v or 0) / 1024, 1))
        back = all(v is not None and r0 and v <= 1.1 * r0 for (n, v), r0 in zip(now.items(), map(rss0.get, now)))
        waited = time.monotonic() - t0
        if back or waited >= limit_s:
            return now, (waited if back else None), trace


def validate_log(path: Path) -> bool:
    """Every message of the log against its channel's schema, as a generic tool would."""
    try:
        import jsonschema
    except ImportError:
        print("log: jsonschema not installed, not validated")
        return True
    import msgpack
    from mcap.reader import make_reader
    bad = n = 0
    validators: dict = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            v = validators.get(schema.id)
            if v is None:
                v = validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            n += 1
            bad += not v.is_valid(msgpack.unpackb(message.data))
    print(f"log: {n} messages, {bad} fail their channel's JSON Schema")
    return bad == 0


if __name__ == "__main__":
    sys.exit(main())
