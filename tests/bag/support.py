"""Helpers for bag tests: launch processes, run the CLI, build sample messages."""
from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

from ctroad.messages.codec import Message

# Launching graphs is the runtime tests' job: one Launch class, one careful teardown.
from runtime import support as _runtime  # noqa: E402
from runtime.support import CTROAD, LAUNCH_DIR, REPO, wait_until  # noqa: E402,F401


class Launch(_runtime.Launch):
    def node_pid(self, name: str) -> int:
        """The pid of node `name` (its latest start)."""
        return self.child_pids()[name][-1]


def ctroad(*args: str, env: dict | None = None, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the `ctroad` CLI to completion, capturing its output (killed on timeout)."""
    return subprocess.run([*CTROAD, *args], capture_output=True, text=True, env=env, timeout=timeout)


def sample_message(cls: type[Message], seed: int = 7) -> Message:
    """A non-trivial valid message of `cls` (every field within its constraints)."""
    import random

    from ctroad.messages.samples import valid_message
    return valid_message(cls, random.Random(f"{cls.TYPE_NAME}/{seed}"))
