"""Fixtures for whole-pipeline tests: real launches, every process killed at teardown."""
from __future__ import annotations

import os

import pytest

from runtime.support import CTROAD, REPO, Launch

LAUNCH = REPO / "launch"


@pytest.fixture
def launch(tmp_path, monkeypatch):
    monkeypatch.setenv("CTROAD_RUNTIME_DIR", str(tmp_path / "rt"))
    env = dict(os.environ)
    started: list[Launch] = []

    def start(name: str, *overrides: str) -> Launch:
        argv = [*CTROAD, "launch", str(LAUNCH / name), *overrides]
        lg = Launch(argv, tmp_path / f"launch{len(started)}.log", env)
        started.append(lg)
        return lg

    yield start
    for lg in started:
        lg.kill_everything()
