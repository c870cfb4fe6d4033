"""Captures as they come: a frame range of a motion, and a looping stride cut from a walk
that starts and stops, on walks whose true period is known."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from ctroad.avatar import load_skeleton
from ctroad.datafile import DataFileError
from ctroad.motion.capture import CapturedMotion
from ctroad.motion.library import library_path, load_library
from ctroad.rotations import axis_rotations
from ctroad.motion.stride import find_stride

SKELETON = load_skeleton()
LIBRARIES = library_path("start_walk_stop").parent


def _start_walk_stop(period_s: float, rate_hz: float = 100.0) -> CapturedMotion:
    """Hips and shoulders swinging with `period_s`, the knees at twice the rate, ramped
    in from standing over 1 s and out over 1 s: 1 s standing, 6 s walking, 1 s standing."""
    t = np.arange(0.0, 10.0, 1 / rate_hz)
    ramp = np.clip(t - 1.0, 0, 1) - np.clip(t - 8.0, 0, 1)
    phase = 2 * np.pi * t / period_s
    x = np.array([1.0, 0, 0])
    rotations = {
        "root": axis_rotations(np.array([0, 0, 1.0]), 0.05 * ramp * np.sin(phase)),
        "left_hip": axis_rotations(x, -0.4 * ramp * np.sin(phase)),
        "right_hip": axis_rotations(x, 0.4 * ramp * np.sin(phase)),
        "left_knee": axis_rotations(x, 0.5 * ramp * (1 + np.sin(2 * phase + 0.3)) / 2),
        "left_shoulder": axis_rotations(x, 0.3 * ramp * np.sin(phase)),
    }
    position = np.column_stack([np.zeros_like(t), 0.9 + 0.02 * ramp * np.cos(2 * phase), 1.2 * t / period_s])
    return CapturedMotion("synthetic", "synthetic walk", t, position, rotations, False)


@pytest.mark.parametrize("period_s", [1.1, 1.237])
def test_the_stride_of_a_walk_that_starts_and_stops_is_its_true_cycle(period_s):
    motion = _start_walk_stop(period_s)
    stride = find_stride(motion)
    assert stride.period_s == pytest.approx(period_s, abs=0.01), "one cycle, not two, not standing still"
    assert 2.0 <= motion.times_s[stride.first] and motion.times_s[stride.last] <= 8.0, "in the steady walk"
    # a period of whole frames closes exactly; else within a frame's motion
    assert stride.residual_rad < (1e-9 if period_s == 1.1 else 0.02)


def test_a_motion_too_short_for_a_stride_is_refused():
    motion = _start_walk_stop(1.1)
    short = CapturedMotion("short", "short.bvh", motion.times_s[:30], motion.root_position[:30],
                           {j: r[:30] for j, r in motion.rotations.items()}, False)
    with pytest.raises(ValueError, match="holds no stride of 0.5-2.5 s"):
        find_stride(short)


def _library(tmp_path: Path, walk: str) -> Path:
    path = tmp_path / "lib.yaml"
    path.write_text(f"joint_map: {LIBRARIES / 'deepmimic_humanoid3d.map.yaml'}\n"
                    f"motions:\n  walk: {{file: {LIBRARIES / 'start_walk_stop.bvh'}, format: bvh, scale: 0.01, "
                    f"forward: +z, {walk}}}\n"
                    "arm: [walk, raise_arm_forward]\nwaist: [walk, bend_forward]\nwalk: walk\n")
    return path


def test_a_start_walk_stop_capture_gives_the_walk_and_the_legs_cycle():
    # start_walk_stop.bvh: DeepMimic's walk (one stride: 1.2666 s) ramped up from standing and down
    library = load_library(LIBRARIES / "start_walk_stop.yaml", SKELETON)
    walk = library.retargeted[0].motion
    assert walk.loop and walk.duration_s == pytest.approx(76 / 60), "76 frames at 60 Hz: DeepMimic's stride"
    assert library.legs is not None and library.legs.periodic
    report = library.report()
    assert "frames 30..570 of 601 (0.50..9.50 s); stride auto:" in report and "the seam's residual" in report


def test_a_frame_range_cuts_the_motion_and_a_walk_must_still_loop(tmp_path):
    with pytest.raises(DataFileError, match="stride: auto cuts one cycle"):
        load_library(_library(tmp_path, "frames: [120, 300]"), SKELETON)
    path = _library(tmp_path, "frames: [120, 300]")
    path.write_text(path.read_text().replace("walk: walk\n", ""))
    walk = load_library(path, SKELETON).retargeted[0].motion
    assert walk.n_frames == 181 and walk.times_s[0] == 0.0 and walk.duration_s == pytest.approx(3.0)


@pytest.mark.parametrize("walk, match", [
    ("frames: [0, 601]", r"motions\.walk\.frames: expected \[first, last\].*has 601 frames"),
    ("seconds: [2, 1]", r"motions\.walk\.seconds: expected \[start, end\] with 0 <= start < end <= 10.000"),
    ("frames: [0, 10], seconds: [0, 1]", r"motions\.walk\.seconds: expected frames or seconds, not both"),
    ("stride: manual", r"motions\.walk\.stride: expected one of auto"),
    ("frames: [0, 20], stride: auto", r"motions\.walk\.stride: .*holds no stride"),
])
def test_bad_ranges_name_the_field(tmp_path, walk, match):
    with pytest.raises(DataFileError, match=match):
        load_library(_library(tmp_path, walk), SKELETON)


def test_the_committed_capture_is_the_scripts_output():
    pytest.importorskip("pybullet_data")
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_walk", LIBRARIES / "make_start_walk_stop.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.build() == (LIBRARIES / "start_walk_stop.bvh").read_text()
