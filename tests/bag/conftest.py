"""Fixtures for bag tests that start real processes.

Every process a test starts is killed by pid in a finalizer, even when the test fails:
each launcher (by its process group) and every pid it reported starting.
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from .support import CTROAD, Launch


@pytest.fixture
def runtime_env(tmp_path, monkeypatch) -> dict:
    """Environment with a private graph registry, so parallel runs never see each other."""
    monkeypatch.setenv("CTROAD_RUNTIME_DIR", str(tmp_path / "rt"))
    return dict(os.environ)


@pytest.fixture
def launch(tmp_path, runtime_env):
    """launch(file, *overrides) → a running Launch; all its processes die at teardown."""
    started: list[Launch] = []

    def start(file: str | Path, *overrides: str) -> Launch:
        lg = Launch([*CTROAD, "launch", str(file), *overrides],
                    tmp_path / f"launch{len(started)}.log", runtime_env)
        started.append(lg)
        return lg

    yield start
    for lg in started:
        lg.kill_everything()
