"""One supervised child process: start, prefix its output, signal it, respawn it.

Children are started in a session of their own, so a Ctrl-C on the terminal reaches
only the launcher, which then decides how to stop them (and a second Ctrl-C can
escalate); signals go to the child's whole process group, so grandchildren end too.
Start children from the launcher's main thread only: the parent-death signal armed
in the child fires when the *thread* that forked it exits.

A Python node run through :mod:`ctroad.runtime.bootstrap` is forked from the launcher
where it can be (:mod:`ctroad.runtime.forked`: it starts without importing anything
again); any other program, and such a node where a fork would differ, is started in
a fresh interpreter.
"""
from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from typing import Callable, TextIO

from ctroad.runtime.config import ENV_START
from ctroad.runtime.forked import BOOTSTRAP, ForkedNode, can_fork
from ctroad.runtime.launch_file import RespawnSpec


class ManagedProcess:
    """A child program. The constructor starts nothing; `start()` does."""

    def __init__(self, name: str, argv: list[str], env: dict[str, str], out: TextIO,
                 out_lock: threading.Lock, respawn: RespawnSpec | None = None,
                 required: bool = False, forkable: bool = False) -> None:
        """forkable: `argv` runs :data:`BOOTSTRAP` with nothing in its environment that
        must be there before its imports, so it may be forked from this process (when
        :func:`can_fork` says so)."""
        self.name, self.argv, self.env = name, argv, env
        self.forkable = forkable and tuple(argv[:len(BOOTSTRAP)]) == BOOTSTRAP
        self.out, self.out_lock = out, out_lock
        self.respawn = respawn or RespawnSpec()
        self.required = required
        self.proc: subprocess.Popen | ForkedNode | None = None
        self.starts = 0
        self.respawn_at: float | None = None   # monotonic s; set while waiting to respawn
        self.exit_codes: list[int] = []
        self._reader: threading.Thread | None = None
        self._reported_pid: int | None = None

    @property
    def pid(self) -> int | None:
        return self.proc.pid if self.proc else None

    @property
    def forked(self) -> bool:
        """Whether the current process is a fork of this one."""
        return isinstance(self.proc, ForkedNode)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def start(self) -> None:
        """Start the program: forked from this process where it may be, else in a
        fresh interpreter."""
        env = {**self.env, ENV_START: str(self.starts + 1)}   # a respawned node can tell (the recorder)
        if self.forkable and can_fork():
            self.proc = ForkedNode(self.name, self.argv[len(BOOTSTRAP):], env)
        else:
            self.proc = subprocess.Popen(self.argv, env=env, stdout=subprocess.PIPE,
                                         stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                         start_new_session=True)
        self.starts += 1
        self.respawn_at = None
        self._reader = threading.Thread(target=self._pump, args=(self.proc.stdout,),
                                        name=f"out-{self.name}", daemon=True)
        self._reader.start()

    def _pump(self, stream) -> None:
        prefix = f"[{self.name}] "
        for raw in iter(stream.readline, b""):
            line = raw.decode("utf-8", "replace").rstrip("\n")
            with self.out_lock:
                try:
                    self.out.write(prefix + line + "\n")
                    self.out.flush()
                except (OSError, ValueError):
                    pass  # our own stdout is gone; keep draining so the child never blocks
        stream.close()

    def poll_exit(self) -> int | None:
        """The exit code, once, when the current process has ended (negative: signal)."""
        if self.proc is None or self._reported_pid == self.proc.pid:
            return None
        code = self.proc.poll()
        if code is None:
            return None
        self._reported_pid = self.proc.pid
        self.exit_codes.append(code)
        return code

    def signal(self, sig: int) -> None:
        """Send `sig` to the child's process group (no-op if it has ended)."""
        if self.alive():
            try:
                os.killpg(self.proc.pid, sig)
            except ProcessLookupError:
                pass

    def drain(self, timeout: float = 1.0) -> None:
        """Wait for the output pump to print the last lines."""
        if self._reader is not None:
            self._reader.join(timeout)


def describe_exit(code: int) -> str:
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exited with code {code}"


def wait_all(procs: list[ManagedProcess], timeout: float, tick: Callable[[], None] | None = None) -> bool:
    """Wait until none of `procs` is alive; True if they all ended within `timeout` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if not any(p.alive() for p in procs):
            return True
        if tick:
            tick()
        time.sleep(0.02)
    return not any(p.alive() for p in procs)
