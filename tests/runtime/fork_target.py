"""A program for the fork tests: it writes what it can see of its own process to the
file named by FORK_TRACE, one `key value` line each, and ends with exit code 3."""
from __future__ import annotations

import atexit
import json
import os
import signal
import sys
import threading
import time
from pathlib import Path


def _trace(key: str, value) -> None:
    with open(os.environ["FORK_TRACE"], "a") as f:
        f.write(f"{key} {json.dumps(value)}\n")


def main() -> int:
    _trace("argv", sys.argv)
    _trace("env", sorted(os.environ))
    _trace("pid", os.getpid())
    _trace("ppid", os.getppid())
    _trace("sid", os.getsid(0))
    _trace("cmdline", Path("/proc/self/cmdline").read_bytes().decode().split("\0"))
    _trace("comm", Path("/proc/self/comm").read_text().strip())
    _trace("sigterm_default", signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)
    print("to stdout")
    print("to stderr", file=sys.stderr)
    if os.environ.get("FORK_SLEEP"):
        time.sleep(float(os.environ["FORK_SLEEP"]))
    atexit.register(_trace, "atexit", "ran")

    def late() -> None:
        time.sleep(0.2)
        _trace("thread", "joined")

    threading.Thread(target=late).start()   # not a daemon: the exit waits for it
    return 3
