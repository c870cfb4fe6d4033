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
    assert "bench: 100%" in capsys.readouterr().err  # the progress bar


def test_bench_refuses_an_unknown_planner(capsys):
    assert main(["bench", "--planners", "nope", "--jobs", "1"]) == 2
    assert "known planners" in capsys.readouterr().err


def test_bench_refuses_an_unknown_scene_with_one_line_and_exit_2():
    """Through the real command and a process pool (the default two jobs): the error was
    a traceback once, because the worker's error could not be pickled back."""
    import subprocess
    import sys
    r = subprocess.run([sys.executable, "-c", "import sys; from ctroad.cli import main; sys.exit(main())",
                        "bench", "--scenes", "Z", "--seeds", "0", "--planners", "canned"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and "ctroad bench: error:" in r.stderr and "Z" in r.stderr


def test_a_data_file_error_survives_a_process_pool():
    import pickle

    from ctroad.datafile import DataFileError
    e = pickle.loads(pickle.dumps(DataFileError("s.yaml", "obstacles[0].size", "expected 3 numbers", 7)))
    assert str(e) == "s.yaml:7: obstacles[0].size: expected 3 numbers" and e.line == 7


def test_bench_over_generated_families_reports_one_cell_per_family(tmp_path):
    out = tmp_path / "b"
    # (What the planners do in the families: test_scene_generate. Here the cells: the
    # canned animation is the cheapest planner to fill them.)
    rc = main(["bench", "--scenes", "", "--families", "hall:2,room:1", "--seeds", "0", "--planners", "canned",
               "--jobs", "1", "--out", str(out), "--no-plots"])
    assert rc == 0
    assert sorted(p.name for p in (out / "scenes").iterdir()) == ["hall_0.yaml", "hall_1.yaml", "room_0.yaml"]
    cells = {r["scene"]: r for r in csv.DictReader(open(out / "cells.csv"))}
    assert set(cells) == {"hall", "room"} and cells["hall"]["runs"] == "2" and cells["room"]["runs"] == "1"
    runs = list(csv.DictReader(open(out / "runs.csv")))
    assert len(runs) == 3 and {r["scene"] for r in runs} == {"hall", "room"}
    assert {r["scene_name"] for r in runs} == {"hall-0", "hall-1", "room-0"}


def test_bench_refuses_a_bad_family_count(capsys):
    assert main(["bench", "--families", "hall:0", "--jobs", "1"]) == 2
    assert "FAMILY:COUNT" in capsys.readouterr().err
    assert main(["bench", "--families", "castle:3", "--jobs", "1"]) == 2
    assert "unknown family 'castle'" in capsys.readouterr().err


def test_bench_writes_each_run_as_it_ends_and_resume_runs_only_the_missing_ones(tmp_path, capsys):
    """A grid stopped half-way (here: its journal cut after one run, the last line torn
    as a kill leaves it) goes on with --resume: only the missing run is run, and the
    tables hold every run, the kept one as it was."""
    import json
    out = tmp_path / "b"
    short = tmp_path / "short.yaml"     # the journal is the point, not the walk: 2 m past one post
    short.write_text("name: short\nstart: {x: 0, z: 0}\nfinish_distance: 2.0\nobstacles:\n"
                     "  - {name: post, type: cylinder, center: [0.35, 1.0, 1.0], radius: 0.05, height: 2.0}\n")
    argv = ["bench", "--scenes", str(short), "--seeds", "0,1", "--planners", "canned", "--jobs", "1",
            "--out", str(out), "--no-plots"]
    assert main(argv) == 0
    journal = (out / "runs.jsonl").read_text().splitlines()
    assert len(journal) == 2 and {tuple(json.loads(line)["job"])[2] for line in journal} == {0, 1}
    first = {r["seed"]: r for r in csv.DictReader(open(out / "runs.csv"))}
    (out / "runs.jsonl").write_text(journal[0] + "\n" + journal[1][: len(journal[1]) // 2])
    (out / "runs.csv").unlink()
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0
    err = capsys.readouterr().err
    assert "1 of 2 runs kept" in err and "1/1" in err   # one run kept, one run made
    again = {r["seed"]: r for r in csv.DictReader(open(out / "runs.csv"))}
    assert set(again) == {"0", "1"}
    for seed in ("0", "1"):
        assert again[seed]["keyframes_sha256"] == first[seed]["keyframes_sha256"]
        assert again[seed]["collisions_shown"] == first[seed]["collisions_shown"]
    # Without --resume a grid starts over: the journal holds this grid's runs only.
    assert main(["bench", "--scenes", str(short), "--seeds", "2", "--planners", "canned", "--jobs", "1",
                 "--out", str(out), "--no-plots"]) == 0
    assert not list(out.glob("*.png"))          # --no-plots: the table and CSVs only
    assert [json.loads(line)["job"][2] for line in (out / "runs.jsonl").read_text().splitlines()] == [2]


def test_bench_refuses_a_bad_parameter_before_running_anything(tmp_path, capsys):
    out = tmp_path / "b"
    assert main(["bench", "--param", "clip_library=mocap", "--jobs", "1", "--out", str(out)]) == 2
    assert "clip_library" in capsys.readouterr().err and not out.exists()
    assert main(["bench", "--param", "walk_speed=-1", "--jobs", "1", "--out", str(out)]) == 2
    assert "walk_speed" in capsys.readouterr().err


def test_ctrl_c_stops_a_grid_with_one_line_no_worker_left_and_the_runs_kept(tmp_path):
    """Ctrl-C in a terminal reaches the whole process group, the pool's workers too."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "b"
    proc = subprocess.Popen([sys.executable, "-c", "import sys; from ctroad.cli import main; sys.exit(main())",
                             "bench", "--scenes", "A", "--seeds", "0,1,2,3,4,5,6,7", "--queues", "3",
                             "--planners", "canned", "--jobs", "2", "--no-plots", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    journal = out / "runs.jsonl"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (journal.exists() and journal.read_text().count("\n") >= 1):
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err[-2000:]
    assert "Traceback" not in err and "ctroad bench: stopped;" in err and "--resume" in err
    kept = journal.read_text().splitlines()
    assert 1 <= len(kept) < 8 and all(line.endswith("}") for line in kept)   # whole lines only
    time.sleep(0.5)
    ps = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True)
    assert ps.stdout.strip() == "", ps.stdout                                  # no worker left


def test_bench_reports_a_cell_per_crowd_size_from_the_world_and_resumes(tmp_path, capsys):
    """Crowd scenes of 1 and 2 avatars: a cell per count, each run's row its world's
    (every avatar through run_avatars); a torn journal goes on with --resume."""
    import json

    from ctroad.sim.runner import run_avatars

    out = tmp_path / "b"
    argv = ["bench", "--scenes", "", "--families", "crowd-corridor:1", "--avatars", "1,2", "--seeds", "0",
            "--queues", "3", "--planners", "ctroadmap", "--jobs", "1", "--out", str(out), "--no-plots"]
    assert main(argv) == 0
    assert "n2 |Q|=3" in capsys.readouterr().err                     # the progress bar names the count
    assert sorted(p.name for p in (out / "scenes").iterdir()) == ["crowd-corridor_0_n1.yaml", "crowd-corridor_0_n2.yaml"]
    cells = {r["avatars"]: r for r in csv.DictReader(open(out / "cells.csv"))}
    assert set(cells) == {"1", "2"} and {c["scene"] for c in cells.values()} == {"crowd-corridor"}
    assert "| crowd-corridor | 2 | 3 | ctroadmap | 1 |" in (out / "table.md").read_text()
    runs = {r["avatars"]: r for r in csv.DictReader(open(out / "runs.csv"))}
    world = run_avatars(out / "scenes" / "crowd-corridor_0_n2.yaml", 3, 0).summary
    two = runs["2"]
    assert two["scene_name"] == "crowd-corridor-0-n2" and two["passed"] == str(world["passed"])
    assert int(two["avatars_passed"]) == sum(a["passed"] for a in world["per_avatar"].values())
    assert int(two["planner_calls_total"]) == sum(a["planner_calls_total"] for a in world["per_avatar"].values())
    assert int(two["avatar_contacts_shown"]) == world["avatar_contacts_shown"]
    assert float(two["closest_avatars_m"]) == world["closest_avatars_m"] > 0
    assert float(two["wall_per_sim"]) > 0 and float(cells["2"]["closest_avatars_m"]) == world["closest_avatars_m"]
    assert runs["1"]["closest_avatars_m"] == "" and runs["1"]["avatars_passed"] in ("0", "1")
    # Torn after the first run: --resume runs the one-avatar scene again, keeps the other.
    journal = (out / "runs.jsonl").read_text().splitlines()
    assert [json.loads(line)["row"]["avatars"] for line in journal] == [1, 2]
    (out / "runs.jsonl").write_text(journal[1] + "\n" + journal[0][: len(journal[0]) // 2])
    capsys.readouterr()
    assert main([*argv, "--resume"]) == 0
    assert "1 of 2 runs kept" in capsys.readouterr().err
    again = {r["avatars"]: r for r in csv.DictReader(open(out / "runs.csv"))}
    assert again["2"] == runs["2"]                      # kept as it was
    timed = {"wall_time_s", "wall_per_sim", "plan_call_ms_p50", "plan_call_ms_p99"}
    assert {k: v for k, v in again["1"].items() if k not in timed} == \
        {k: v for k, v in runs["1"].items() if k not in timed}     # run again, the same run


def test_bench_refuses_a_bad_avatar_count_before_running_anything(tmp_path, capsys):
    out = tmp_path / "b"
    for value in ("0", "65", "two"):
        assert main(["bench", "--families", "crowd:1", "--avatars", value, "--jobs", "1", "--out", str(out)]) == 2
        assert f"expected an integer from 1 to 64, got '{value}'" in capsys.readouterr().err
    assert main(["bench", "--families", "crowd:1", "--avatars", ",", "--jobs", "1", "--out", str(out)]) == 2
    assert "comma-separated integers from 1 to 64" in capsys.readouterr().err
    assert main(["bench", "--families", "hall:1", "--avatars", "4", "--jobs", "1", "--out", str(out)]) == 2
    assert "--families names none" in capsys.readouterr().err
    assert not out.exists()
