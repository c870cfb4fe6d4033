"""The launcher: start the proxy and the nodes of a validated launch spec, tell the
sources when every subscription is in place, respawn, drive a lockstep clock, and shut
everything down in a way users can trust.

Shutdown: SIGINT to every node, then SIGTERM, then SIGKILL, each after its timeout and
each step logged; a second SIGINT/SIGTERM to the launcher escalates at once; nothing is
respawned once shutdown has begun; the proxy goes last, so nodes can flush through it.
Exit code: 0 when the run reached its end with every node that was still running
stopping as asked, even if nodes died on the way and were respawned (the respawns are
reported); 1 if a node failed (crashed or was killed and not respawned, had to be
killed at shutdown, was never ready, or ended once more after its last respawn: the
graph is then shut down, since it would go on without it). Usage errors are the CLI's 2.

The bus is always CURVE-secured (:mod:`ctroad.runtime.bus_auth`): with the launch
file's secret file, or one written for the run into its runtime folder. The proxy
admits the keys of the launch file's node names (and the tools'); each node is given
its own key pair only.

Cleanup: the runtime folder (ipc sockets, ``ctroad-*`` in the temp directory) and the
graph file are removed on the way out, and by the proxy when the launcher itself was
killed with SIGKILL (the proxy is told to remove them when it stops, and it stops when
its launcher dies); a folder left by a proxy that was itself SIGKILLed is removed by
the next launch (its ``launcher.pid`` names a dead process).
"""
from __future__ import annotations

import os
import shutil
import signal
import socket
import sys
import tempfile
import threading
import time
from dataclasses import replace
from typing import TextIO

import zmq

from ctroad.messages import DecodeError, decode, encode
from ctroad.messages.runtime import (CLOCK, CLOCK_ACK, HEARTBEAT, LOG, PROBE_NAME, READY, RESPAWNS, START,
                                     ClockAck, ClockTick, Heartbeat, LogLine, Ready, Respawns, Start)
from ctroad.runtime.bus import BusAddress, BusClient, Frame, FramingError, make_address, split
from ctroad.runtime.bus_auth import Credentials, read_token, write_run_secret
from ctroad.runtime.config import ENV_LAUNCHER_PID, NodeConfig
from ctroad.runtime.forked import BOOTSTRAP
from ctroad.runtime.graphs import announce, graph_file as graph_file_of
from ctroad.runtime.launch_file import LaunchSpec, NodeSpec
from ctroad.runtime.lockstep import LockstepDriver
from ctroad.runtime.refusals import MessageRefused, Refusals
from ctroad.runtime.supervisor import ManagedProcess, describe_exit, wait_all

PROXY_STOP_S = 2.0
KILL_WAIT_S = 2.0
RECORD_GRACE_S = 0.2
#: In each runtime folder: the launcher's pid, so a later launch can remove the folder
#: of a launcher (and proxy) that were both killed.
PID_FILE = "launcher.pid"


def _remove_stale_run_dirs() -> None:
    root = tempfile.gettempdir()
    try:
        names = [n for n in os.listdir(root) if n.startswith("ctroad-")]
    except OSError:
        return
    for n in names:
        d = os.path.join(root, n)
        try:
            with open(os.path.join(d, PID_FILE)) as f:
                pid = int(f.read().strip())
            if os.stat(d).st_uid != os.getuid():
                continue
        except (OSError, ValueError):
            continue          # not a runtime folder (or not ours): leave it alone
        try:
            os.kill(pid, 0)
            continue          # its launcher runs
        except ProcessLookupError:
            shutil.rmtree(d, ignore_errors=True)
        except PermissionError:
            continue


def _own(f: Frame, msg):
    """`msg` (Ready, Heartbeat, ClockAck), when the node it names is the frame's
    authenticated sender (anyone's on an unsecured bus).

    Raises:
        MessageRefused: it speaks for another node.
    """
    if f.user is not None and msg.node != f.user:
        raise MessageRefused("speaks for another node", f"{f.user!r} sent one for {msg.node[:60]!r}")
    return msg


def _free_port(host: str) -> int:
    with socket.socket() as s:
        s.bind((host, 0))
        return s.getsockname()[1]


class Launcher:
    """Runs one launch spec. The constructor does no I/O; `run()` does it all."""

    def __init__(self, spec: LaunchSpec, out: TextIO | None = None) -> None:
        self.spec = spec
        self.out = out or sys.stdout
        self.lock = threading.Lock()
        self.nodes: dict[str, ManagedProcess] = {}
        self.failed: dict[str, str] = {}
        self.respawned: dict[str, list[str]] = {}  # node → why each earlier process ended
        self._bus: BusClient | None = None
        self.ready: dict[str, int] = {}          # node → pid that reported ready
        self.started = False
        self.shutting_down = False
        self._signals = 0
        self._handled_signals = 0
        self._step = -1
        self._step_deadline = 0.0
        self.driver: LockstepDriver | None = None
        self.follow_ns = 0  # the outside clock's latest time (clock.follow), ns
        # Bad runtime messages are counted, and logged once per topic and kind.
        self.refusals = Refusals(self.log)
        # Nodes whose readiness (and lockstep acks) the graph waits for.
        self.members = [n.name for n in spec.nodes if n.joins_bus]
        # What every node is told the graph was launched with (the recorder writes it).
        self.launch_info = {"file": spec.file, "args": spec.args,
                            "seeds": {n.name: n.params["seed"] for n in spec.nodes if "seed" in n.params},
                            "stamp": time.strftime("%Y%m%d-%H%M%S"),   # the graph's run folder
                            "checked": spec.checked}   # every node's parameters passed their checks

    def log(self, text: str, publish: bool = False, level: str = "info") -> None:
        """Print a line; `publish`: on /rt/log too, so the recorder keeps it in the log."""
        with self.lock:
            self.out.write(f"[launch] {text}\n")
            self.out.flush()
        bus = self._bus
        if publish and bus is not None and bus.is_open:
            bus.send(LOG.name, encode(LogLine("launch", level, time.time_ns(), text[:100_000])))

    # ------------------------------------------------------------------ setup
    def _node_argv(self, n: NodeSpec) -> list[str]:
        target = ["--module", n.module] if n.module else ["--entry", n.entry_point]
        return [*BOOTSTRAP, *target, "--", *n.argv]

    def _node_env(self, n: NodeSpec, bus: BusAddress, token: bytes) -> dict[str, str]:
        env = dict(os.environ)
        env.update(n.env)
        # Its own keys, not the secret file: a node cannot derive another's.
        cfg = NodeConfig(name=n.name, params=n.params, remap=n.remap, bus=replace(bus, secret_file=""),
                         clock_mode=self.spec.clock_mode, wait_for_start=True, hwm=self.spec.hwm,
                         launch=self.launch_info, namespace=n.namespace,
                         credentials=Credentials.derive(token, n.name))
        env.update(cfg.to_env())
        env[ENV_LAUNCHER_PID] = str(os.getpid())
        env["PYTHONUNBUFFERED"] = "1"   # line-buffered output, so prefixes interleave cleanly
        return env

    def _on_signal(self, signum: int, _frame: object) -> None:
        self._signals += 1  # acted upon in the main loop

    # ------------------------------------------------------------------ run
    def run(self) -> int:
        """Run the graph until it ends or is stopped. Returns the exit code."""
        spec = self.spec
        _remove_stale_run_dirs()
        run_dir = tempfile.mkdtemp(prefix="ctroad-")   # short path: ipc names are ≤ 107 bytes
        with open(os.path.join(run_dir, PID_FILE), "w") as f:
            f.write(str(os.getpid()))
        secret_file = spec.secret_file or write_run_secret(run_dir)
        token = read_token(secret_file)
        if spec.transport == "tcp":
            pub_port = spec.pub_port or _free_port(spec.host)
            sub_port = spec.sub_port or _free_port(spec.host)
            address = make_address("tcp", run_dir, spec.host, pub_port, sub_port, secret_file)
            # The proxy binds the host as given (0.0.0.0: every interface); clients
            # here connect through loopback (make_address).
            binds = (f"tcp://{spec.host}:{pub_port}", f"tcp://{spec.host}:{sub_port}")
        else:
            address = make_address("ipc", run_dir, secret_file=secret_file)
            binds = (address.pub, address.sub)
        old = {s: signal.signal(s, self._on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
        admit = [a for n in spec.nodes for a in ("--admit", n.name)]
        proxy = ManagedProcess("bus", [*BOOTSTRAP, "--module", "ctroad.runtime.proxy", "--", "--pub", binds[0],
                                       "--sub", binds[1], "--hwm", str(spec.hwm), "--secret-file", secret_file,
                                       *admit, "--remove", run_dir, "--remove", str(graph_file_of(os.getpid()))],
                               {**os.environ, ENV_LAUNCHER_PID: str(os.getpid())}, self.out, self.lock)
        bus = self._bus = BusClient(f"launcher/{os.getpid()}", address, hwm=spec.hwm)
        graph_file = None
        try:
            secured = "CURVE-secured, a key per node" if spec.transport == "tcp" else "secured, a password per node"
            self.log(f"{spec.file}: {len(spec.nodes)} nodes, bus {binds[0]} | {binds[1]}, "
                     f"clock {spec.clock_mode}, {secured}")
            for why in spec.skipped:
                self.log(f"not started: {why}")
            proxy.start()
            self.log(f"started bus (pid {proxy.pid})")
            bus.open()
            for t in (READY, HEARTBEAT, CLOCK_ACK):
                bus.subscribe(t.name)
            if spec.clock_mode == "lockstep" and spec.follow:
                bus.subscribe(spec.follow)
            bus.subscribe(PROBE_NAME, bus.ident)
            if not self._wait_bus(bus, proxy):
                return 1
            graph_file = announce(spec.file, address)
            for n in spec.nodes:
                mp = ManagedProcess(n.name, self._node_argv(n), self._node_env(n, address, token),
                                    self.out, self.lock, n.respawn, n.required, forkable=not n.env)
                self.nodes[n.name] = mp
                mp.start()
                self.log(f"started {n.name} (pid {mp.pid})")
            self._loop(bus, proxy)
        finally:
            self._stop_all_now()
            bus.close()
            proxy.signal(signal.SIGTERM)
            if not wait_all([proxy], PROXY_STOP_S):
                proxy.signal(signal.SIGKILL)
                wait_all([proxy], KILL_WAIT_S)
            proxy.drain()
            for mp in self.nodes.values():
                mp.drain()
            if graph_file is not None:
                graph_file.unlink(missing_ok=True)
            shutil.rmtree(run_dir, ignore_errors=True)
            for s, h in old.items():
                signal.signal(s, h)
        if self.failed:
            self.log("failed: " + "; ".join(f"{k} {v}" for k, v in sorted(self.failed.items())))
            return 1
        self.log("run complete" + (" (with respawns, above)" if self.respawned else ": all nodes ended cleanly"))
        return 0

    def _report_respawns(self) -> None:
        """One line per node that was respawned, printed and on /rt/log (so in the log)."""
        for name, why in sorted(self.respawned.items()):
            self.log(f"respawned {name} {len(why)} time(s) during the run: {'; '.join(why)}", True, "warning")

    def _wait_bus(self, bus: BusClient, proxy: ManagedProcess) -> bool:
        """Probe until our own message comes back through the proxy."""
        end = time.monotonic() + 10.0
        while time.monotonic() < end and not self._signals:
            if not proxy.alive():
                self.log(f"bus proxy {describe_exit(proxy.proc.returncode)}")
                self.failed["bus"] = "did not start"
                return False
            bus.send_probe()
            bus.handle_subscriptions()
            if bus.sub.poll(20):
                try:
                    bus.handle_probe(split(bus.sub.recv_multipart(), bus.secured))
                except FramingError:
                    continue
                if bus.ready:
                    return True
        self.failed.setdefault("bus", "not reachable within 10 s")
        return False

    def _stop_all_now(self) -> None:
        """Last resort on the way out (e.g. an exception): no child may outlive us."""
        live = [mp for mp in self.nodes.values() if mp.alive()]
        for mp in live:
            mp.signal(signal.SIGKILL)
            self.failed.setdefault(mp.name, "killed on launcher exit")
        wait_all(live, KILL_WAIT_S)
        for mp in live:
            mp.poll_exit()

    # ------------------------------------------------------------------ main loop
    def _loop(self, bus: BusClient, proxy: ManagedProcess) -> None:
        spec = self.spec
        ready_deadline = time.monotonic() + spec.ready_timeout_s
        poller = zmq.Poller()
        poller.register(bus.sub, zmq.POLLIN)
        poller.register(bus.pub, zmq.POLLIN)
        while True:
            now = time.monotonic()
            if self._signals > self._handled_signals:
                self._handled_signals = self._signals
                if self.shutting_down:
                    self.log("second signal: escalating now")
                    self._next_step()
                else:
                    self._begin_shutdown("signal received")
            self._reap(now)
            if not proxy.alive() and not self.shutting_down:
                self.failed["bus"] = describe_exit(proxy.proc.returncode)
                self._begin_shutdown("bus proxy ended")
            if self.shutting_down:
                if not any(mp.alive() for mp in self.nodes.values()):
                    return
                if now >= self._step_deadline:
                    still = [n for n, mp in self.nodes.items() if mp.alive()]
                    self.log(f"shutdown: still running after {self._step_timeout():g} s: {', '.join(still)}")
                    self._next_step()
            elif not any(mp.alive() or mp.respawn_at is not None for mp in self.nodes.values()):
                self.log("every node has ended")
                return
            if not self.started and not self.shutting_down:
                missing = [n for n in self.members if self.ready.get(n) != self.nodes[n].pid]
                gone = [n for n in missing if not self.nodes[n].alive()
                        and self.nodes[n].respawn_at is None]
                if gone:  # it will never be ready: do not wait for the timeout
                    for n in gone:
                        self.failed.setdefault(n, "ended before the graph was ready")
                    self._begin_shutdown(f"ended before the graph was ready: {', '.join(gone)}")
                elif not missing:
                    self._start_graph(bus)
                elif now > ready_deadline:
                    for n in missing:
                        self.failed[n] = f"not ready within {spec.ready_timeout_s:g} s"
                    self._begin_shutdown(f"not ready within {spec.ready_timeout_s:g} s: {', '.join(missing)}")
            events = dict(poller.poll(20))
            if bus.sub in events:
                self._drain(bus)
            bus.handle_subscriptions()   # late joiners get the latched Start (every turn: see Node)
            if self.driver is not None and not self.shutting_down:
                self._drive(bus)

    def _start_graph(self, bus: BusClient) -> None:
        self.started = True
        self.log(f"all {len(self.members)} nodes ready: starting the graph")
        bus.send(START.name, encode(Start(str(os.getpid()), self.spec.clock_mode, time.time_ns())),
                 latched=True)
        if self.spec.clock_mode == "lockstep":
            self.driver = LockstepDriver(self.members, self.spec.tick_ns, self.spec.ticks)

    def _drive(self, bus: BusClient) -> None:
        if self.driver.done:
            self.driver = None
            self._begin_shutdown(f"lockstep run of {self.spec.ticks} ticks complete")
            return
        # Following an outside clock (`ctroad bag play`), lockstep time waits for it.
        limit = self.follow_ns if self.spec.follow else None
        tick = self.driver.next_tick(limit)
        if tick is not None:
            bus.send(CLOCK.name, encode(tick))

    def _drain(self, bus: BusClient) -> None:
        for _ in range(1000):
            try:
                frames = bus.sub.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            try:
                f = split(frames, bus.secured)
                if f.name == READY.name:
                    msg = _own(f, decode(f.body, f.name, Ready))
                    self._mark_ready(bus, msg.node, msg.pid)
                elif f.name == HEARTBEAT.name:
                    hb = _own(f, decode(f.body, f.name, Heartbeat))
                    if hb.state in ("ready", "running"):
                        self._mark_ready(bus, hb.node, hb.pid)
                elif f.name == CLOCK_ACK.name and self.driver is not None:
                    self.driver.on_ack(_own(f, decode(f.body, f.name, ClockAck)))
                elif self.spec.follow and f.name == self.spec.follow:
                    self.follow_ns = max(self.follow_ns, decode(f.body, f.name, ClockTick).now_ns)
            except FramingError as exc:
                self.refusals.add(exc.name or "?", f"bad frame: {exc.reason}", exc.detail)
            except DecodeError as exc:
                self.refusals.add(exc.topic, exc.kind, exc.reason)
            except MessageRefused as exc:
                self.refusals.add(f.name, exc.kind, exc.detail)

    def _mark_ready(self, bus: BusClient, name: str, pid: int) -> None:
        mp = self.nodes.get(name)
        if mp is None or mp.pid != pid or self.ready.get(name) == pid:
            return
        self.ready[name] = pid
        if self.started:
            self.log(f"{name} (pid {pid}) is ready again")
            if self.driver is not None and self.driver.seq:
                bus.send(CLOCK.name, encode(self.driver.current()))  # let it ack the current tick

    def _reap(self, now: float) -> None:
        for name, mp in self.nodes.items():
            code = mp.poll_exit()
            if code is not None:
                asked = self.shutting_down and (code == 0 or -code in (signal.SIGINT, signal.SIGTERM))
                self.log(f"{name} (pid {mp.pid}) {describe_exit(code)}")
                if self.shutting_down and -code == signal.SIGKILL:
                    self.failed[name] = "had to be killed"
                elif self.shutting_down and not asked:
                    self.failed[name] = describe_exit(code)
                if self.shutting_down:
                    continue
                r = mp.respawn
                if r.enabled and mp.starts - 1 < r.max:
                    # Not a failure: a respawned node that goes on and stops as asked
                    # leaves the run intact. It is reported at the end.
                    mp.respawn_at = now + r.delay_s
                    self.respawned.setdefault(name, []).append(describe_exit(code))
                    if self._bus is not None and self._bus.is_open:   # latched: summaries can say so
                        self._bus.send(RESPAWNS.name, encode(Respawns(time.time_ns(), {
                            n: w[-100:] for n, w in self.respawned.items()})), latched=True)
                    self.log(f"{name} {describe_exit(code)}: respawning it in {r.delay_s:g} s "
                             f"({mp.starts}/{r.max} respawns)", True, "warning")
                elif r.enabled:
                    # The graph would go on without it for good (a planner: the avatar
                    # would stand): end the launch, as a failure.
                    self.failed[name] = f"{describe_exit(code)} after its last respawn ({r.max})"
                    self.log(f"{name} {describe_exit(code)}: not respawning it, its {r.max} respawns are "
                             "used up", True, "error")
                    self._begin_shutdown(f"{name} ended after its {r.max} respawns")
                    continue
                elif code != 0:
                    self.failed[name] = describe_exit(code)
                if mp.respawn_at is None and mp.required:
                    self._begin_shutdown(f"required node {name} ended")
            elif mp.respawn_at is not None and now >= mp.respawn_at and not self.shutting_down:
                mp.start()
                self.log(f"respawned {name} (pid {mp.pid})")

    # ------------------------------------------------------------------ shutdown
    _STEPS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)

    def _step_timeout(self) -> float:
        return (self.spec.sigint_timeout_s, self.spec.sigterm_timeout_s, KILL_WAIT_S)[self._step]

    def _begin_shutdown(self, reason: str) -> None:
        self.shutting_down = True
        for mp in self.nodes.values():
            mp.respawn_at = None          # no respawn once shutdown has begun
        self.log(f"shutdown: {reason}")
        if self.respawned:
            # While the recorder still runs, so the log holds the report too; a moment
            # for it to arrive before the recorder is told to stop.
            self._report_respawns()
            time.sleep(RECORD_GRACE_S)
        self._next_step()

    def _next_step(self) -> None:
        if self._step >= len(self._STEPS) - 1:
            return
        self._step += 1
        sig = self._STEPS[self._step]
        live = [n for n, mp in self.nodes.items() if mp.alive()]
        if live:
            self.log(f"shutdown: sending {sig.name} to {', '.join(live)} "
                     f"(waiting up to {self._step_timeout():g} s)")
        for n in live:
            self.nodes[n].signal(sig)
        self._step_deadline = time.monotonic() + self._step_timeout()
