"""`ctroad bench` end to end on a tiny grid, in process."""
from __future__ import annotations

import csv

from ctroad.cli import main


def test_bench_writes_table_csv_and_plots(tmp_path, capsys):
    out = tmp_path / "b"
    rc = main(["bench", "--scenes", "A", "--seeds", "0", "--planners", "canned", "--jobs", "1", "--out", str(out)])
    assert rc == 0
    table = (out / "table.md").read_text()
    assert "| A | 5 | canned | 1 |" in table
    rows = list(csv.DictReader(open(out / "cells.csv")))
    assert rows[0]["planner"] == "canned" and float(rows[0]["paper_pass_rate"]) == 1.0
    assert int(float(rows[0]["collisions_shown"])) > 0
    for name in ("overview.png", "pass_rate.png", "naturalness_rad.png", "plan_call_ms_p99.png"):
        assert (out / name).read_bytes()[:4] == b"\x89PNG"
    assert "[" in capsys.readouterr().err  # the progress bar


def test_bench_refuses_an_unknown_planner(capsys):
    assert main(["bench", "--planners", "nope", "--jobs", "1"]) == 2
    assert "known planners" in capsys.readouterr().err
