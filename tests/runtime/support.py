"""Helpers for runtime tests that start real processes (used by conftest and tests)."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import zmq

from ctroad.runtime.bus_auth import Credentials

REPO = Path(__file__).resolve().parents[2]
LAUNCH_DIR = REPO / "launch"
#: `ctroad` without relying on the console script being on PATH.
CTROAD = [sys.executable, "-c", "import sys; from ctroad.cli import main; sys.exit(main())"]
_STARTED_RE = re.compile(r"\[launch\] (?:started|respawned) (\w+) \(pid (\d+)\)")


def cmdline(pid: int) -> str:
    """A process's command line with its state, for a failure message ("" once it ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        return f"{pid} [{state}] " + Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:200]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return ""


def pid_alive(pid: int) -> bool:
    """True if `pid` runs (a zombie, dead but not reaped, counts as ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False
    return state not in ("Z", "X")


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def wait_until(pred, timeout: float, step: float = 0.05) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return bool(pred())


class Launch:
    """A `ctroad launch` process with its output captured to a file."""

    def __init__(self, argv: list[str], log_path: Path, env: dict) -> None:
        self.log_path = log_path
        self._log = open(log_path, "w")
        # A node forked from the launcher has the launcher's command line.
        self._cmdline = b"".join(a.encode() + b"\0" for a in argv)
        self.proc = subprocess.Popen(argv, stdout=self._log, stderr=subprocess.STDOUT,
                                     env=env, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.proc.pid

    def output(self) -> str:
        return self.log_path.read_text()

    def wait_for(self, pattern: str, timeout: float = 30.0, count: int = 1) -> bool:
        rx = re.compile(pattern)
        return wait_until(lambda: len(rx.findall(self.output())) >= count, timeout)

    def child_pids(self) -> dict[str, list[int]]:
        out: dict[str, list[int]] = {}
        for name, pid in _STARTED_RE.findall(self.output()):
            out.setdefault(name, []).append(int(pid))
        return out

    def child_pids_flat(self) -> list[int]:
        return [p for ps in self.child_pids().values() for p in ps]

    def all_pids(self) -> list[int]:
        return [self.pid] + [p for ps in self.child_pids().values() for p in ps]

    def signal(self, sig: int) -> None:
        os.kill(self.pid, sig)

    def wait(self, timeout: float = 30.0) -> int:
        return self.proc.wait(timeout)

    def kill_everything(self) -> None:
        for pid in self.child_pids_flat():
            # Only our own children: a pid that ended long ago may belong to someone else now.
            cmd = _cmdline(pid)
            if pid_alive(pid) and (b"ctroad.runtime.bootstrap" in cmd or cmd == self._cmdline):
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
        try:
            os.killpg(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        try:
            self.proc.wait(5)
        except subprocess.TimeoutExpired:
            pass
        self._log.close()


def ctroad(*args: str, env: dict | None = None, timeout: float = 30.0) -> subprocess.CompletedProcess:
    """Run the `ctroad` CLI to completion, capturing its output."""
    return subprocess.run([*CTROAD, *args], capture_output=True,
                          text=True, env=env, timeout=timeout)


def ctroad_popen(*args: str, env: dict | None = None) -> subprocess.Popen:
    """Start the `ctroad` CLI without waiting (stdout and stderr together, as text)."""
    return subprocess.Popen([*CTROAD, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, env=env)


_RECORDED: dict[str, Path] = {}


def recorded_scene_c(tmp_path_factory) -> Path:
    """<tmp>/run/run.mcap of one lockstep launch of launch/scene_c.yaml (|Q| 5, seed 0),
    made once per test session and shared by the tests that need a real recorded run
    (bag rerun, re-rendering a log, the lockstep launch's equality with `ctroad run`);
    its summary.json lies beside it. Every process it started is killed afterwards, by
    pid, whatever happened."""
    import pytest

    if "path" not in _RECORDED:
        folder = tmp_path_factory.mktemp("scene_c")
        env = dict(os.environ, CTROAD_RUNTIME_DIR=str(folder / "rt"))
        out = folder / "run"
        lg = Launch([*CTROAD, "launch", str(LAUNCH_DIR / "scene_c.yaml"), "clock:=lockstep", "renderer:=false",
                     f"out:={out}"], folder / "launch.log", env)
        try:
            rc = lg.wait(120)
        except subprocess.TimeoutExpired:
            pytest.fail(f"scene C launch did not end in 120 s:\n{lg.output()[-3000:]}")
        finally:
            lg.kill_everything()
        assert rc == 0, lg.output()[-3000:]
        _RECORDED["path"] = out / "run.mcap"
    return _RECORDED["path"]



def secured_socket(ctx: zmq.Context, kind: int, bus, name: str = "cli") -> zmq.Socket:
    """A plain pyzmq socket of `kind` connected to the graph's proxy (its XSUB for a
    publishing socket, else its XPUB) under the keys of `name` (a tool's: admitted),
    as any client holding the graph's secret can make it."""
    sock = ctx.socket(kind)
    endpoint = bus.pub if kind in (zmq.PUB, zmq.XPUB) else bus.sub
    Credentials.from_file(bus.secret_file, name).secure(sock, endpoint)
    sock.connect(endpoint)
    return sock
