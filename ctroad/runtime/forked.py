"""Start a Python node as a fork of the launcher, which has already imported and warmed
what every node needs.

A node started as ``python -m ctroad.runtime.bootstrap ...`` spends about two seconds
of CPU before it runs anything of its own: importing numpy, coal and numba (1 s) and
loading numba's registries on the first compiled kernel (1 s). A launch of seven such
nodes on two cores waited ~5 s for them. The launcher has done all of that already
(checking the launch file builds the scene's world), so a node forked from it starts
at once, and only what the node itself builds costs time.

The child is the node exactly as :mod:`ctroad.runtime.bootstrap` would run it in a
fresh interpreter: in a session of its own, stdin from /dev/null, stdout and stderr
into the launcher's pipe, its own environment, argv, signal handlers at their
defaults, exit handlers of its own (none of the launcher's), non-daemon threads
joined and exit handlers run before it ends. What it inherits from the launcher and
does not use stays untouched: objects are frozen out of the child's garbage
collector, so nothing of the launcher's (its bus sockets, its pipes) is finalized in
the child.

A fresh interpreter (:class:`subprocess.Popen`) is still used where a fork would not
be the same program: a node with an ``env`` of its own (a variable read at import
time, as ``NUMBA_*``, would not take effect), a program that is not Python, a
launcher that has loaded OpenGL (a GL context does not survive a fork), and
``CTROAD_FORK=0``.
"""
from __future__ import annotations

import atexit
import gc
import io
import os
import signal
import sys
import threading
import traceback

from ctroad.runtime import bootstrap

#: ``CTROAD_FORK=0`` starts every node in a fresh interpreter.
ENV_FORK = "CTROAD_FORK"
#: How the launcher starts a Python program (its arguments follow): what a fork runs
#: in-process instead.
BOOTSTRAP = (sys.executable, "-u", "-m", "ctroad.runtime.bootstrap")
PR_SET_NAME = 15


def can_fork() -> bool:
    """Whether nodes may be forked from this process now (see the module's notes)."""
    if os.environ.get(ENV_FORK, "1") == "0" or not hasattr(os, "fork"):
        return False
    return "OpenGL" not in sys.modules and "pyrender" not in sys.modules


class ForkedNode:
    """The parts of :class:`subprocess.Popen` the supervisor uses, for a forked child."""

    def __init__(self, name: str, bootstrap_args: list[str], env: dict[str, str]) -> None:
        r, w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:   # the child: never returns
            os.close(r)
            _run_child(name, w, bootstrap_args, env)
        os.close(w)
        self.pid = pid
        self.stdout = os.fdopen(r, "rb")
        self.returncode: int | None = None

    def poll(self) -> int | None:
        if self.returncode is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:
                return self.returncode
            if pid == self.pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode


def _run_child(name: str, out_fd: int, bootstrap_args: list[str], env: dict[str, str]) -> None:
    code = 1
    try:
        gc.freeze()        # the launcher's objects: never collected (nor finalized) here
        os.setsid()
        _set_process_name(name)
        for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGPIPE, signal.SIGCHLD):
            signal.signal(s, signal.SIG_IGN if s == signal.SIGPIPE else signal.SIG_DFL)
        signal.set_wakeup_fd(-1)
        devnull = os.open(os.devnull, os.O_RDONLY)
        os.dup2(devnull, 0)
        os.dup2(out_fd, 1)
        os.dup2(out_fd, 2)
        os.close(devnull)
        os.close(out_fd)
        # New stream objects: a launcher thread may have held the old ones' locks at
        # the fork. Unbuffered, as `python -u`.
        sys.stdin = io.TextIOWrapper(io.FileIO(0, "r", closefd=False))
        sys.stdout = io.TextIOWrapper(io.FileIO(1, "w", closefd=False), write_through=True,
                                      line_buffering=True)
        sys.stderr = io.TextIOWrapper(io.FileIO(2, "w", closefd=False), write_through=True,
                                      line_buffering=True, errors="backslashreplace")
        os.environ.clear()
        os.environ.update(env)
        atexit._clear()    # the launcher's exit handlers are not this program's
        # The program runs as __main__, as `python -m` runs it: the launcher's own copy
        # of its module (imported to read its parameters) is not it.
        if bootstrap_args[:1] == ["--module"] and len(bootstrap_args) > 1:
            sys.modules.pop(bootstrap_args[1], None)
        sys.argv = ["ctroad.runtime.bootstrap", *bootstrap_args]
        try:
            bootstrap.main()
            code = 0
        except SystemExit as exc:
            code = _exit_code(exc.code)
        except BaseException:
            traceback.print_exc()
            code = 1
        # What the interpreter does on its way out: join non-daemon threads, run the
        # exit handlers (each one's failure printed, as Python prints it).
        threading._shutdown()
        atexit._run_exitfuncs()
    except BaseException:
        try:
            traceback.print_exc()
        except BaseException:
            pass
    finally:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except BaseException:
                pass
        os._exit(code)


def _set_process_name(name: str) -> None:
    """The name `top` and `ps -o comm` show (its command line is the launcher's)."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(PR_SET_NAME, f"ctroad:{name}".encode()[:15], 0, 0, 0)
    except (OSError, AttributeError):
        pass


def _exit_code(value: object) -> int:
    """sys.exit's argument as the process's exit code (as the interpreter maps it)."""
    if value is None:
        return 0
    if isinstance(value, int):
        return value & 0xFF
    try:
        print(value, file=sys.stderr)
    except BaseException:
        pass
    return 1
