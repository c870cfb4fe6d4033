"""Helpers for bag tests: launch processes, run the CLI, build sample messages."""
from __future__ import annotations

import subprocess
import sys
import time
import typing
import types
from pathlib import Path

import numpy as np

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


def sample_value(tp, depth: int = 0):
    """A non-trivial value of field annotation `tp` (for round-trip tests)."""
    if tp is bool:
        return True
    if tp is int:
        return -(2 ** 40) - 7
    if tp is float:
        return 1.25e-3
    if tp is str:
        return "ünïcode\n"
    if tp is bytes:
        return b"\x00\xffbytes"
    if tp is type(None):
        return None
    if tp is np.ndarray:
        return np.arange(12, dtype=np.float64).reshape(3, 4) / 7
    if tp is typing.Any:
        return 3
    if isinstance(tp, type) and issubclass(tp, Message):
        return sample_message(tp, depth + 1)
    if tp in (list, tuple, dict):
        return {list: [1, "a"], tuple: (1, 2), dict: {"k": 1}}[tp]
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return sample_value(next(a for a in args if a is not type(None)), depth)
    if origin is list:
        return [sample_value(args[0], depth), sample_value(args[0], depth)] if args else [1]
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return (sample_value(args[0], depth),)
        return tuple(sample_value(a, depth) for a in args)
    if origin is dict:
        return {sample_value(args[0], depth): sample_value(args[1], depth)} if args else {"k": 1}
    raise TypeError(f"no sample for {tp!r}")


def sample_message(cls: type[Message], depth: int = 0) -> Message:
    import dataclasses
    hints = typing.get_type_hints(cls)
    return cls(**{f.name: sample_value(hints[f.name], depth)
                  for f in dataclasses.fields(cls) if f.init})
