from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from ctroad.avatar import load_skeleton
from ctroad.avatar.skeleton import default_skeleton_path


@pytest.fixture(scope="session")
def skeleton():
    return load_skeleton()


@pytest.fixture()
def skeleton_data():
    """The bundled skeleton file as plain data, to mutate into bad files."""
    return yaml.safe_load(default_skeleton_path().read_text())


def write_yaml(tmp_path: Path, name: str, data) -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path
