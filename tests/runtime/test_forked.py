"""Nodes forked from the launcher run as they would in a fresh interpreter."""
from __future__ import annotations

import atexit
import io
import json
import os
from pathlib import Path
import signal
import sys
import threading

import pytest

from ctroad.runtime.supervisor import ManagedProcess
from .support import wait_until

ROOT = str(Path(__file__).resolve().parents[2])
ARGV = [sys.executable, "-u", "-m", "ctroad.runtime.bootstrap", "--entry",
        "tests.runtime.fork_target:main", "--", "one", "two"]


def run(tmp_path, forkable=True, **env):
    trace = tmp_path / "trace"
    out = io.StringIO()
    mp = ManagedProcess("probe", ARGV, {"FORK_TRACE": str(trace), "PYTHONPATH": ROOT, **env}, out,
                        threading.Lock(), forkable=forkable)
    mp.start()
    return mp, out, trace


def ended(mp, timeout=30.0):
    assert wait_until(lambda: not mp.alive(), timeout)
    code = mp.poll_exit()
    mp.drain()
    return code


def read(trace: Path) -> dict:
    out = {}
    for line in trace.read_text().splitlines():
        key, value = line.split(" ", 1)
        out[key] = json.loads(value)
    return out


def test_a_forked_node_sees_only_its_own_argv_environment_session_and_exit(tmp_path, monkeypatch):
    monkeypatch.setenv("ONLY_IN_THE_LAUNCHER", "1")
    parent_hook = lambda: (tmp_path / "trace").open("a").write("parent-atexit \"ran\"\n")  # noqa: E731
    atexit.register(parent_hook)
    try:
        mp, out, trace = run(tmp_path)
        assert mp.forked
        assert ended(mp) == 3                                # its sys.exit code
    finally:
        atexit.unregister(parent_hook)
    seen = read(trace)
    assert seen["cmdline"][:len(sys.orig_argv)] == sys.orig_argv   # a fork of this process, not an exec
    assert seen["argv"] == ["tests.runtime.fork_target:main", "one", "two"]
    assert "ONLY_IN_THE_LAUNCHER" not in seen["env"] and "FORK_TRACE" in seen["env"]
    assert "CTROAD_START" in seen["env"]                    # the supervisor's start count
    assert seen["ppid"] == os.getpid() and seen["sid"] == seen["pid"]   # own session
    assert seen["comm"] == "ctroad:probe"
    assert seen["sigterm_default"]
    # Its exit: non-daemon threads joined, then its exit handlers, not the launcher's.
    lines = trace.read_text().splitlines()
    assert lines[-2:] == ['thread "joined"', 'atexit "ran"']
    assert "parent-atexit" not in trace.read_text()
    assert sorted(out.getvalue().splitlines()) == ["[probe] to stderr", "[probe] to stdout"]


def test_a_forked_node_ends_by_the_signal_it_is_sent(tmp_path):
    old = signal.signal(signal.SIGTERM, lambda *_: None)    # ours; the child's is the default
    try:
        mp, _, trace = run(tmp_path, FORK_SLEEP="30")
        assert mp.forked
        assert wait_until(lambda: trace.exists() and "sigterm_default" in trace.read_text(), 20)
        mp.signal(signal.SIGTERM)
        assert ended(mp, 10) == -signal.SIGTERM
    finally:
        signal.signal(signal.SIGTERM, old)


@pytest.mark.parametrize("how", ["CTROAD_FORK=0", "not forkable"])
def test_otherwise_the_node_is_a_fresh_interpreter(tmp_path, monkeypatch, how):
    if how == "CTROAD_FORK=0":
        monkeypatch.setenv("CTROAD_FORK", "0")
    mp, out, trace = run(tmp_path, forkable=how != "not forkable")
    assert not mp.forked
    assert ended(mp) == 3
    seen = read(trace)
    assert "ctroad.runtime.bootstrap" in seen["cmdline"] and seen["sid"] == seen["pid"]
    assert trace.read_text().splitlines()[-2:] == ['thread "joined"', 'atexit "ran"']
