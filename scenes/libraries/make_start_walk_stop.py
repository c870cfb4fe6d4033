"""Build scenes/libraries/start_walk_stop.bvh: a person standing, starting to walk,
walking, stopping and standing again, as a capture session records one (BVH, 60 Hz,
centimetres, y up, facing +z). The walking is DeepMimic's captured walk (pybullet's
``humanoid3d_walk.txt``, one stride of 1.267 s), played at a speed that ramps up from
standing and back down to it: each joint's rotation goes from rest (standing straight,
arms down) to the captured one as the ramp does, and the walk's phase advances at the
ramp's rate. So the file does not loop, and its steady part repeats the captured
stride exactly: a stride cut from it (``stride: auto``) should last 1.267 s. Joints
keep DeepMimic's names, so its joint map (deepmimic_humanoid3d.map.yaml) reads it.
The committed file is this script's output (needs pybullet):

    python scenes/libraries/make_start_walk_stop.py
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet_data
from scipy.spatial.transform import Rotation, Slerp

from ctroad.motion.bvh import format_bvh
from ctroad.motion.capture import load_deepmimic

RATE_HZ = 60
#: Standing, ramping up, walking, ramping down, standing (s).
STAND_S, RAMP_S, WALK_S = 1.0, 1.5, 5.0
# (joint, parent, offset in cm): DeepMimic's humanoid3d (x 25 cm per unit), y up, facing +z.
JOINTS = [("root", None, (0, 85, 0)), ("chest", "root", (0, 24, 0)), ("neck", "chest", (0, 22, 0)),
          ("left_shoulder", "chest", (18, 24, 0)), ("left_elbow", "left_shoulder", (0, -27, 0)),
          ("right_shoulder", "chest", (-18, 24, 0)), ("right_elbow", "right_shoulder", (0, -27, 0)),
          ("left_hip", "root", (8.5, 0, 0)), ("left_knee", "left_hip", (0, -42, 0)),
          ("left_ankle", "left_knee", (0, -41, 0)),
          ("right_hip", "root", (-8.5, 0, 0)), ("right_knee", "right_hip", (0, -42, 0)),
          ("right_ankle", "right_knee", (0, -41, 0))]
OUT = Path(__file__).with_name("start_walk_stop.bvh")


def _ramp(t: np.ndarray) -> np.ndarray:
    """0 standing, 1 walking, smoothstep between."""
    up = np.clip((t - STAND_S) / RAMP_S, 0, 1)
    down = np.clip((t - STAND_S - RAMP_S - WALK_S) / RAMP_S, 0, 1)
    w = up - down
    return w * w * (3 - 2 * w)


def build() -> str:
    walk = load_deepmimic(Path(pybullet_data.getDataPath()) / "data" / "motions" / "humanoid3d_walk.txt")
    period = walk.duration_s
    t = np.arange(int(round((2 * STAND_S + 2 * RAMP_S + WALK_S) * RATE_HZ)) + 1) / RATE_HZ
    w = _ramp(t)
    phase = np.concatenate([[0.0], np.cumsum((w[1:] + w[:-1]) / 2 / RATE_HZ)]) / period   # cycles
    at = np.mod(phase, 1.0) * period
    step = walk.root_position[-1] - walk.root_position[0]     # one stride's travel
    height = walk.root_position[:, 1].mean()
    bob = np.interp(at, walk.times_s, walk.root_position[:, 1] - height)
    position = np.column_stack([phase * step[0], height + w * bob, phase * step[2]]) * 100.0
    channels = []
    for name, _, _ in JOINTS:
        captured = Slerp(walk.times_s, Rotation.from_matrix(walk.rotations[name]))(at).as_rotvec()
        channels.append(Rotation.from_rotvec(captured * w[:, None]).as_euler("ZXY", degrees=True))
    frames = np.column_stack([position, *channels])
    return format_bvh(JOINTS, frames, 1 / RATE_HZ, end_offset=(0, -8, 0), digits=4)


if __name__ == "__main__":
    OUT.write_text(build())
    print(f"wrote {OUT}")
