"""Start a node program so that it dies with its launcher, whatever the program is.

``python -m ctroad.runtime.bootstrap --module pkg.mod`` (or ``--entry pkg.mod:func``)
arms two guards, then runs the module as ``__main__`` (or calls the function):

1. ``prctl(PR_SET_PDEATHSIG, SIGTERM)``: the kernel sends SIGTERM when the launcher
   thread that started us dies, even by SIGKILL (Linux only; done via ctypes).
2. A watchdog thread: if our parent pid changes (re-parented: the launcher is gone),
   SIGTERM ourselves, and if still alive after a grace period, exit hard. This covers
   the race where the launcher died before step 1, and non-Linux systems (and, should
   even that thread be blocked, an alarm ends the process a little later). Nobody
   waits for this node any more, so an abort is requested at once (a video being
   written on the way out is given up) and files written under a temporary name are
   removed before the hard exit (:mod:`ctroad.runtime.abort`).
"""
from __future__ import annotations

import argparse
import ctypes
import importlib
import os
import runpy
import signal
import sys
import threading
import time

from ctroad.runtime import abort
from ctroad.runtime.config import ENV_LAUNCHER_PID

PR_SET_PDEATHSIG = 1
WATCH_PERIOD_S = 0.25
GRACE_S = 3.0


def arm_parent_death(expected_ppid: int) -> None:
    """Arm both guards against outliving process `expected_ppid`."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    except (OSError, AttributeError):
        pass  # not Linux: the watchdog alone guards

    def watch() -> None:
        while os.getppid() == expected_ppid:
            time.sleep(WATCH_PERIOD_S)
        # The backstop that needs neither the GIL nor any lock: SIGALRM's default action
        # ends the process, even one blocked where this thread cannot reach its own hard
        # exit (under load, rarely, a node outlived its killed launcher so).
        signal.alarm(int(GRACE_S) + 3)
        abort.request("the launcher is gone")
        os.kill(os.getpid(), signal.SIGTERM)
        try:
            print("launcher is gone: stopping", file=sys.stderr, flush=True)
        except (OSError, ValueError):
            pass  # our output pipe died with the launcher: nothing must stop the exit below
        time.sleep(GRACE_S)
        abort.remove_temporary()   # os._exit skips atexit
        os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


def main() -> None:
    ap = argparse.ArgumentParser(prog="ctroad.runtime.bootstrap", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--module", help="module to run as __main__")
    g.add_argument("--entry", help="module:function to call; its return value is the exit code")
    ap.add_argument("args", nargs=argparse.REMAINDER, help="arguments for the program")
    a = ap.parse_args()
    ppid = os.environ.get(ENV_LAUNCHER_PID)
    if ppid:
        arm_parent_death(int(ppid))
    rest = a.args[1:] if a.args[:1] == ["--"] else a.args
    try:
        if a.module:
            sys.argv = [a.module, *rest]
            runpy.run_module(a.module, run_name="__main__", alter_sys=True)
            return
        mod_name, _, func = a.entry.partition(":")
        sys.argv = [a.entry, *rest]
        sys.exit(getattr(importlib.import_module(mod_name), func)())
    except KeyboardInterrupt:
        # Ctrl-C before the program installed its own handler (e.g. while importing):
        # end by SIGINT, quietly, so the launcher sees "stopped as asked", not a crash.
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)


if __name__ == "__main__":
    main()
