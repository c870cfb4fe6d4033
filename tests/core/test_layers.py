"""The package's floors (pyproject.toml's import-linter contracts): no module imports one
on a floor above it, and no modules import each other round in a circle."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_no_import_climbs_a_floor_or_closes_a_circle():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "layers.py"), "--check"], capture_output=True,
                       text=True, timeout=120)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "ctroad's floors KEPT" in r.stdout and "no import circles KEPT" in r.stdout, r.stdout
