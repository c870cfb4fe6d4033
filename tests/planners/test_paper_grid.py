"""`benchmarks/paper_grid.py`, the README's grid command, end to end on one cell: what it
writes, and the host's speed read beside the timed calls."""
from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

from ctroad.bench.host_speed import _workload, reference_s, slowness

ROOT = Path(__file__).resolve().parents[2]


def test_the_paper_grid_on_one_cell_writes_both_variants_and_the_host_speed(tmp_path):
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "paper_grid.py"), "--scenes", "C", "--queues", "3",
                        "--seeds", "0", "--jobs", "1", "--out", str(tmp_path)],
                       capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    (row,) = list(csv.DictReader(open(tmp_path / "paper_grid.csv")))
    assert (row["scene"], row["queue_size"]) == ("C", "3")
    assert float(row["improved_pass"]) == 1.0 and float(row["improved_straight"]) == 1.0
    assert int(row["improved_collisions_shown"]) == 0
    assert float(row["improved_call_ms_p50"]) <= float(row["improved_call_ms_p99"])
    # the host's speed just after the slowest call, over the fastest seen: 1 or more
    assert float(row["improved_host_slowness_at_max"]) >= 1.0
    table = (tmp_path / "paper_grid.md").read_text()
    assert "host slowness at the slowest call" in table.splitlines()[0] and "| C,3 |" in table
    assert "host slowness after each timed call" in r.stdout and "timed calls over 20 ms:" in r.stdout


def test_the_reference_workload_is_the_same_work_every_time():
    assert len({_workload() for _ in range(5)}) == 1
    assert reference_s() > 0 and reference_s(repeats=1) > 0


def test_slowness_is_each_sample_over_the_fastest():
    assert slowness([2.0, 4.0, 3.0]) == [1.0, 2.0, 1.5]
    assert slowness([2.0, 4.0], fastest=1.0) == [2.0, 4.0]
    assert slowness([]) == []
