"""The avatar pipeline as real processes: lockstep equivalence (one avatar, and one
pipeline per avatar of a scene with two), a wall-clock pass with a video, a planner
killed mid-run, and Ctrl-C."""
from __future__ import annotations

import json
import os
import signal
import time

import imageio.v3 as iio
import numpy as np

from ctroad.sim.runner import run_avatars, run_pass_test
from runtime.support import cmdline, ctroad, pid_alive, recorded_scene_c, wait_until


def summary(folder):
    return json.loads((folder / "summary.json").read_text())


def test_lockstep_launch_commits_exactly_what_ctroad_run_commits(tmp_path_factory):
    # The session's recorded lockstep launch of scene C (|Q| 5, seed 0), also read by
    # the bag tests: one launch serves both.
    graph = summary(recorded_scene_c(tmp_path_factory).parent)
    local = run_pass_test("C", 5, 0, "ctroadmap").summary
    assert graph["clock"] == "lockstep" and graph["keyframes_sha256"] == local["keyframes_sha256"]
    for key in ("passed", "stuck_times", "passed_time_s", "planner_calls_total", "collision_checks_total"):
        assert graph[key] == local[key], key


def test_wall_clock_pass_with_nothing_shown_in_collision_and_a_video(launch, tmp_path):
    out = tmp_path / "run"
    # Small pictures: software rendering takes most of this test's time after the run.
    lg = launch("scene_a.yaml", "width:=192", "height:=144", f"out:={out}")
    assert lg.wait(300) == 0, lg.output()
    s = summary(out)
    assert s["passed"] and s["collisions_shown"] == 0 and s["clock"] == "wall"
    assert "real_time" in s and s["plan_call_ms_p99"] > 0
    frames = np.stack(list(iio.imiter(out / "video.mp4")))
    assert frames.shape[1:] == (144, 192, 3)
    assert abs(len(frames) - s["sim_time_s"] * 30) <= 3  # a steady 30 fps of the run's time
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert np.abs(first - last).mean() > 5  # the picture changes over the run
    # the avatar stands in the middle of a chase-camera frame: the centre differs
    # from the sky-and-floor colours around it
    centre = frames[len(frames) // 2, 48:120, 84:108].astype(int)
    border = frames[len(frames) // 2, 48:120, :18].astype(int)
    assert np.abs(centre.mean(axis=(0, 1)) - border.mean(axis=(0, 1))).max() > 10
    assert (out / "contact_sheet.png").stat().st_size > 5_000


def test_a_planner_and_the_recorder_killed_mid_run_respawn_and_the_launch_exits_0(launch, tmp_path):
    out = tmp_path / "run"
    # Scene A: its obstacles come one at a time, so the run is short; the test is about
    # the respawn, not about how fast a planner plans on a busy 2-core machine.
    lg = launch("scene_a.yaml", "renderer:=false", f"out:={out}")
    assert lg.wait_for(r"all \d+ nodes ready", 60), lg.output()
    time.sleep(1.5)
    victims = [lg.child_pids()["planner_hl"][0], lg.child_pids()["recorder"][0]]
    for pid in victims:
        os.kill(pid, signal.SIGKILL)
    assert lg.wait_for(r"respawned planner_hl", 30) and lg.wait_for(r"respawned recorder", 30), lg.output()
    # The run reached its end: 0, and the respawns are reported (printed and on /rt/log).
    assert lg.wait(240) == 0, lg.output()[-3000:]
    assert "respawned planner_hl 1 time(s) during the run: killed by SIGKILL" in lg.output()
    assert "respawned recorder 1 time(s) during the run: killed by SIGKILL" in lg.output()
    s = summary(out)
    facts = {k: s.get(k) for k in ("passed", "passed_time_s", "sim_time_s", "stuck_times", "starvations",
                                   "latency_starvations", "resets", "planner_calls_total", "planner_success_rate",
                                   "collisions_shown", "plan_call_ms_p99", "wall_time_s")}
    # Whether the avatar also gets past all four obstacles within scene A's 30 s after
    # losing a planner is the wall-clock planner's speed on this machine (measured in
    # benchmarks/pipeline_grid.py, not asserted here). What the respawn must give: the
    # run goes on with nothing shown in collision, and the new planner plans (below).
    assert s["collisions_shown"] == 0 and s["keyframes_committed"] > 0, json.dumps(facts)
    assert not any(pid_alive(p) for p in victims)
    # The killed recorder's file opens with the mcap package's reader as it is; the
    # respawned one wrote run.1.mcap beside it, finished, with the launcher's report.
    from mcap.reader import make_reader

    from ctroad.bag.reader import BagReader
    with open(out / "run.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f).iter_messages()) > 10
    with BagReader(out / "run.1.mcap") as bag:
        assert bag.finished
        logs = [m.text for _, _, m in bag.decoded(["/rt/log"]) if m.node == "launch"]
        # run.1.mcap began after both kills: every left-arm answer in it is the respawned
        # planner's, and its avatar walked on
        hl_ok = sum(m.success for _, _, m in bag.decoded(["/plan/hl"]))
        progress = [m.progress for _, _, m in bag.decoded(["/avatar/state"])]
        # each answer says when its call began (a late answer is followed hop by hop),
        # and the root's how long the global planner took
        hl_started = [(m.started_ns, t) for _, t, m in bag.decoded(["/plan/hl"])]
        root_elapsed = [m.elapsed_s for _, _, m in bag.decoded(["/plan/root"])]
    assert any("respawned planner_hl" in t for t in logs), logs
    assert hl_ok > 0, json.dumps(facts)
    assert hl_started and all(0 < started <= logged for started, logged in hl_started), hl_started[:3]
    assert root_elapsed and all(e > 0 for e in root_elapsed)
    assert max(progress) - progress[0] > 1.0, json.dumps(facts)


def test_ctrl_c_mid_run_leaves_no_process_and_a_readable_folder(launch, tmp_path):
    out = tmp_path / "run"
    lg = launch("scene_d.yaml", "video:=true", "width:=160", "height:=120", f"out:={out}")
    assert lg.wait_for(r"all \d+ nodes ready", 60), lg.output()
    time.sleep(2.0)
    lg.signal(signal.SIGINT)
    lg.wait(120)
    pids = lg.all_pids()
    assert wait_until(lambda: not any(pid_alive(p) for p in pids), 10), lg.output()
    s = summary(out)
    assert s["interrupted"] and s["sim_time_s"] > 0.5
    # what the renderer had received when the graph stopped is in a readable video
    assert len(list(iio.imiter(out / "video.mp4"))) >= 1
    assert not list(out.glob(".video.part-*"))


def test_a_second_ctrl_c_while_the_video_is_written_leaves_no_partial_video(launch, tmp_path):
    out = tmp_path / "run"
    lg = launch("scene_d.yaml", "video:=true", "live_fps:=0", f"out:={out}")
    assert lg.wait_for(r"all \d+ nodes ready", 60), lg.output()
    time.sleep(6.0)                             # ~180 states: a video of several seconds to render
    lg.signal(signal.SIGINT)
    assert wait_until(lambda: list(out.glob(".video.part-*")), 60), lg.output()[-2000:]   # being written
    lg.signal(signal.SIGINT)                    # escalate: SIGTERM to every node
    lg.wait(60)
    assert wait_until(lambda: not any(pid_alive(p) for p in lg.all_pids()), 10), lg.output()
    assert not list(out.glob(".video.part-*")), lg.output()[-2000:]
    assert not (out / "video.mp4").exists(), "a video that appears must be complete; this one was cut"
    assert "video" in lg.output() and "given up" in lg.output()


def test_a_planner_chosen_by_name_in_the_launch_file_runs_end_to_end_and_record_false_writes_no_log(launch,
                                                                                                     tmp_path):
    out = tmp_path / "run"
    lg = launch("scene_b.yaml", "clock:=lockstep", "planner:=canned", "renderer:=false", "record:=false",
                f"out:={out}")
    assert lg.wait(240) == 0, lg.output()
    s = summary(out)
    assert s["planner"] == "canned" and s["guard"] is False
    assert s["passed"] and s["collisions_shown"] > 0  # canned animation goes through the obstacles
    assert s["keyframes_sha256"] == run_pass_test("B", 5, 0, "canned").summary["keyframes_sha256"]
    # record:=false: the run happens, its folder holds no log (the recorder is not started).
    assert not list(out.glob("*.mcap"))
    assert "not started: recorder (if: record is false)" in lg.output()


def test_an_unknown_planner_stops_the_launch_with_the_known_names(launch, tmp_path):
    lg = launch("scene_a.yaml", "planner:=rrt-star", "renderer:=false", f"out:={tmp_path / 'run'}")
    assert lg.wait(120) != 0
    assert "known planners" in lg.output()


def test_kill_9_of_the_launcher_leaves_no_runtime_folder_and_no_partial_video(launch, tmp_path):
    import re
    from pathlib import Path
    out = tmp_path / "run"
    lg = launch("scene_c.yaml", "video:=true", "live_fps:=0", f"out:={out}")
    assert lg.wait_for(r"all \d+ nodes ready", 60), lg.output()
    run_dir = Path(re.search(r"bus ipc://(\S+)/bus-pub", lg.output()).group(1))
    time.sleep(4.0)
    pids = lg.all_pids()
    os.kill(lg.pid, signal.SIGKILL)
    assert wait_until(lambda: not any(pid_alive(p) for p in pids), 20), [cmdline(p) for p in pids if pid_alive(p)]
    assert not run_dir.exists()
    assert not (out / "video.mp4").exists() and not list(out.glob(".video.part-*"))


# Two avatars meeting in a 1.4 m corridor 3.6 m apart: they pass each other half-way.
MEETING = """\
name: avatars-meeting
time_limit_s: 12
avatars:
  - {name: a0, start: {x: 0, z: 0, yaw_deg: 0}, finish_distance: 3.0}
  - {name: a1, start: {x: 0, z: 3.6, yaw_deg: 180}, finish_distance: 3.0}
obstacles:
  - {name: wall_left, type: box, center: [0.8, 1.0, 1.8], size: [0.2, 2.0, 6.0]}
  - {name: wall_right, type: box, center: [-0.8, 1.0, 1.8], size: [0.2, 2.0, 6.0]}
"""


def test_a_pipeline_per_avatar_commits_what_ctroad_run_commits_and_one_log_holds_every_avatar(launch, tmp_path):
    from ctroad.bag.reader import BagReader

    scene = tmp_path / "meeting.yaml"
    scene.write_text(MEETING)
    out = tmp_path / "run"
    lg = launch("avatars.yaml", f"scene:={scene}", "queue_size:=3", "clock:=lockstep", "renderer:=false",
                f"out:={out}")
    assert lg.wait(240) == 0, lg.output()[-3000:]
    assert "started a0/playback" in lg.output() and "started a1/planner_hr" in lg.output()
    world, local = summary(out), run_avatars(scene, 3, 0).summary
    assert world["passed"] and world["avatar_contacts_shown"] == 0 and world["collisions_shown"] == 0
    assert world["closest_avatars_m"] == local["closest_avatars_m"] < 0.3        # they passed close
    for name in ("a0", "a1"):
        mine = summary(out / name)
        assert mine["keyframes_sha256"] == local["per_avatar"][name]["keyframes_sha256"], name
        assert mine["avatar"] == name and world["per_avatar"][name]["keyframes_sha256"] == mine["keyframes_sha256"]
    with BagReader(out / "run.mcap") as bag:
        assert bag.finished
        topics = {m.topic for m in bag.messages()}
        assert {"/a0/avatar/state", "/a1/avatar/state", "/a0/plan/request", "/a1/plan/hl",
                "/avatars/track", "/avatars/summary"} <= topics
        assert "/avatar/state" not in topics and "/plan/request" not in topics
        # each avatar's requests carried the other's committed key frames to its planners
        heard = {t.name for _, _, m in bag.decoded(["/a0/plan/request"]) for t in m.others}
        assert heard == {"a1"}
    # yesterday's run again: one avatar's chase camera, the other drawn where it was
    p = ctroad("render", str(out / "run.mcap"), "--width", "64", "--height", "48", "-q", timeout=120)
    assert p.returncode == 2 and "holds the avatars a0, a1 (pick one: --avatar NAME)" in p.stderr
    p = ctroad("render", str(out / "run.mcap"), "--avatar", "a1", "--width", "64", "--height", "48", "-q",
               "--out", str(tmp_path / "a1"), timeout=120)
    assert p.returncode == 0, p.stderr
    assert len(list(iio.imiter(tmp_path / "a1" / "video.mp4"))) > 30
    # a1's planners fed what they heard (the other's tracks included) answer bit for bit again
    p = ctroad("bag", "rerun", str(out / "run.mcap"), "--avatar", "a1", "-q", "--out", str(tmp_path / "r.md"),
               timeout=120)
    assert p.returncode == 0 and "every re-run answer is identical" in p.stdout, p.stdout + p.stderr
