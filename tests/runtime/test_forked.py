"""Nodes forked from the launcher run as they would in a fresh interpreter."""
from __future__ import annotations

import atexit
import io
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import threading

import pytest

from ctroad.runtime.supervisor import ManagedProcess
from .support import wait_until

ROOT = str(Path(__file__).resolve().parents[2])
ARGV = [sys.executable, "-u", "-m", "ctroad.runtime.bootstrap", "--entry",
        "tests.runtime.fork_target:main", "--", "one", "two"]


def _drive(spec: str) -> None:
    """In a process of its own (the test process may have loaded OpenGL, where nothing is
    forked): start the probe as the launcher would, print what the supervisor saw."""
    a = json.loads(spec)
    if a["parent_only_env"]:
        os.environ["ONLY_IN_THE_LAUNCHER"] = "1"
    if a["no_fork"]:
        os.environ["CTROAD_FORK"] = "0"
    trace = Path(a["trace"])
    atexit.register(lambda: trace.open("a").write(f"parent-atexit {os.getpid()}\n"))
    signal.signal(signal.SIGTERM, lambda *_: None)   # ours; the child's must be the default
    out = io.StringIO()
    mp = ManagedProcess("probe", ARGV, {"FORK_TRACE": str(trace), "PYTHONPATH": ROOT, **a["env"]}, out,
                        threading.Lock(), forkable=a["forkable"])
    mp.start()
    if a["signal"]:
        wait_until(lambda: trace.exists() and "sigterm_default" in trace.read_text(), 20)
        mp.signal(signal.SIGTERM)
    wait_until(lambda: not mp.alive(), 30)
    code = mp.poll_exit()
    mp.drain()
    print(json.dumps({"forked": mp.forked, "code": code, "out": out.getvalue().splitlines(),
                      "parent": os.getpid()}))


def run(tmp_path, forkable=True, signal_it=False, parent_only_env=False, no_fork=False, **env):
    trace = tmp_path / "trace"
    spec = json.dumps({"trace": str(trace), "forkable": forkable, "signal": signal_it,
                       "parent_only_env": parent_only_env, "no_fork": no_fork, "env": env})
    drv = subprocess.run([sys.executable, "-c", "import sys; from tests.runtime.test_forked import _drive; "
                          "_drive(sys.argv[1])", spec], capture_output=True, text=True, timeout=60,
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": ROOT})
    assert drv.returncode == 0, drv.stderr
    return json.loads(drv.stdout.splitlines()[-1]), trace


def read(trace: Path) -> dict:
    out = {}
    for line in trace.read_text().splitlines():
        key, value = line.split(" ", 1)
        out[key] = json.loads(value)
    return out


def test_a_forked_node_sees_only_its_own_argv_environment_session_and_exit(tmp_path):
    got, trace = run(tmp_path, parent_only_env=True)
    assert got["forked"] and got["code"] == 3              # its sys.exit code
    seen = read(trace)
    assert "ctroad.runtime.bootstrap" not in seen["cmdline"]   # a fork of the driver, not an exec
    assert seen["argv"] == ["tests.runtime.fork_target:main", "one", "two"]
    assert "ONLY_IN_THE_LAUNCHER" not in seen["env"] and "FORK_TRACE" in seen["env"]
    assert "CTROAD_START" in seen["env"]                    # the supervisor's start count
    assert seen["ppid"] == got["parent"] and seen["sid"] == seen["pid"]   # own session
    assert seen["comm"] == "ctroad:probe"
    assert seen["sigterm_default"]
    # Its exit: non-daemon threads joined, then its exit handlers, not the launcher's.
    lines = trace.read_text().splitlines()
    assert lines[-3:] == ['thread "joined"', 'atexit "ran"', f"parent-atexit {got['parent']}"]
    assert sum(line.startswith("parent-atexit") for line in lines) == 1
    assert sorted(got["out"]) == ["[probe] to stderr", "[probe] to stdout"]


def test_a_forked_node_ends_by_the_signal_it_is_sent(tmp_path):
    got, _ = run(tmp_path, signal_it=True, FORK_SLEEP="30")
    assert got["forked"] and got["code"] == -signal.SIGTERM


@pytest.mark.parametrize("how", ["CTROAD_FORK=0", "not forkable"])
def test_otherwise_the_node_is_a_fresh_interpreter(tmp_path, how):
    got, trace = run(tmp_path, forkable=how != "not forkable", no_fork=how == "CTROAD_FORK=0")
    assert not got["forked"] and got["code"] == 3
    seen = read(trace)
    assert "ctroad.runtime.bootstrap" in seen["cmdline"] and seen["sid"] == seen["pid"]
    assert trace.read_text().splitlines()[-3:-1] == ['thread "joined"', 'atexit "ran"']


def test_no_fork_once_opengl_is_loaded(tmp_path):
    drv = subprocess.run([sys.executable, "-c", "import OpenGL, sys; from ctroad.runtime.forked import can_fork; "
                          "sys.exit(0 if not can_fork() else 1)"], timeout=60)
    assert drv.returncode == 0
