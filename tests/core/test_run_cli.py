"""`ctroad run`, as a user runs it: a real process, its output and exit codes."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

KEYS = {"passed", "straight", "stuck_times", "passed_time_s", "planner_calls_total", "planner_success_rate",
        "collision_checks_total", "keyframes_sha256", "collisions_shown"}


def ctroad(*args, check=True):
    proc = subprocess.run([sys.executable, "-m", "ctroad.cli", *args], capture_output=True, text=True, timeout=300)
    if check and proc.returncode != 0:
        raise AssertionError(f"exit {proc.returncode}: {proc.stderr}")
    return proc


@pytest.mark.parametrize("scene", ["A", "B", "C", "D"])
def test_improved_planner_passes_straight_with_nothing_shown_in_collision(scene):
    s = json.loads(ctroad("run", scene, "--queue-size", "5", "--seed", "0", "--json").stdout)
    assert KEYS <= set(s)
    assert s["passed"] and s["straight"] and s["collisions_shown"] == 0
    assert len(s["keyframes_sha256"]) == 64


def test_canned_baseline_shows_collisions_and_the_runs_are_deterministic():
    a = json.loads(ctroad("run", "C", "-n", "4", "--planner", "canned", "--json").stdout)
    b = json.loads(ctroad("run", "C", "-n", "4", "--planner", "canned", "--json").stdout)
    assert a["collisions_shown"] > 0 and a["collision_checks_total"] == 0
    assert a["keyframes_sha256"] == b["keyframes_sha256"]


def test_table_output_and_summary_file(tmp_path):
    out = ctroad("run", "A", "-n", "3", "--out", str(tmp_path)).stdout
    assert "passed within the time limit" in out and "committed key frames (sha256)" in out
    assert json.loads((tmp_path / "summary.json").read_text())["scene"] == "A"


def test_bad_inputs_exit_2_with_a_clear_message(tmp_path):
    bad = tmp_path / "s.yaml"
    bad.write_text("name: X\nstart: {x: 0, z: 0}\nfinish_distance: 3\nobstacles:\n  - {name: b, type: box}\n")
    p = ctroad("run", str(bad), check=False)
    assert p.returncode == 2 and str(bad) in p.stderr and "obstacles[0]" in p.stderr
    p = ctroad("run", "A", "--planner", "rrt", check=False)
    assert p.returncode == 2 and "known planners" in p.stderr
    p = ctroad("run", "A", "--param", "walk_speed=fast", check=False)
    assert p.returncode == 2 and "walk_speed" in p.stderr
    p = ctroad("run", "A", "--param", "arm_clips=arm_swing,wave", check=False)
    assert p.returncode == 2 and "arm_clips" in p.stderr and "'wave'" in p.stderr and "Traceback" not in p.stderr
    p = ctroad("run", "A", "--search", "lookahed=3", check=False)
    assert p.returncode == 2 and "unknown search option 'lookahed'" in p.stderr


def test_search_options_change_the_run_and_are_in_its_summary():
    s = json.loads(ctroad("run", "C", "-n", "3", "--search", "lookahead_frames=2", "--json").stdout)
    assert s["search_options"]["lookahead_frames"] == 2 and s["search_options"]["reuse"] is True
    plain = json.loads(ctroad("run", "C", "-n", "3", "--json").stdout)
    assert "search_options" not in plain and plain["keyframes_sha256"] != s["keyframes_sha256"]


def test_a_start_pose_inside_an_obstacle_is_refused_before_anything_runs(tmp_path):
    """The first frame would show the avatar inside the box, and nothing could leave it."""
    bad = tmp_path / "s.yaml"
    bad.write_text("name: X\nstart: {x: 0, z: 0}\nfinish_distance: 3\nobstacles:\n"
                   "  - {name: post, type: box, center: [0.2, 1.0, 0.0], size: [0.1, 2.0, 0.1]}\n")
    p = ctroad("run", str(bad), check=False)
    assert p.returncode == 2 and str(bad) in p.stderr and "start" in p.stderr and "post" in p.stderr
    launch = Path(__file__).resolve().parents[2] / "launch" / "scene.yaml"
    p = ctroad("launch", str(launch), f"scene:={bad}", "--check", check=False)
    assert p.returncode == 2 and str(bad) in p.stderr and "start" in p.stderr
