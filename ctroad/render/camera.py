"""A chase camera: behind and above the avatar, looking along its heading.

Pure numpy, no GL. World frame as everywhere in ctroad: +y up, yaw 0 faces +z.
The camera follows a smoothed copy of the root's position and yaw (exponential
smoothing in *simulated* time, so a video of a run is the same on every machine
and a held frame does not move the camera).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ctroad.units import NS


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray = np.array([0.0, 1.0, 0.0])) -> np.ndarray:
    """Camera pose (4, 4) at `eye` (3,) looking at `target` (3,), in the OpenGL
    convention pyrender uses: the camera looks down its -z, +y is up."""
    back = np.asarray(eye, float) - np.asarray(target, float)
    back /= np.linalg.norm(back)
    right = np.cross(up, back)
    right /= np.linalg.norm(right)
    pose = np.eye(4)
    pose[:3, 0] = right
    pose[:3, 1] = np.cross(back, right)
    pose[:3, 2] = back
    pose[:3, 3] = eye
    return pose


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2 * math.pi) - math.pi


@dataclass
class ChaseCamera:
    """Chase camera parameters (metres, seconds, radians) and smoothing state.

    ``back``/``height``: the eye's offset behind and above the root (ground level);
    ``ahead``/``target_height``: the point looked at, ahead of the avatar;
    ``tau_position_s``/``tau_yaw_s``: smoothing time constants (0 = none). Yaw is
    smoothed harder than position: the root path's small heading corrections are
    what makes a chase view shake, its position changes smoothly anyway.
    """

    back: float = 3.6
    height: float = 2.7
    ahead: float = 2.5
    target_height: float = 0.8
    yfov_rad: float = math.radians(55.0)
    tau_position_s: float = 0.15
    tau_yaw_s: float = 0.6
    max_gap_s: float = 1.0  # a larger jump in time (or a step back) snaps instead

    def __post_init__(self):
        self.reset()

    def reset(self) -> None:
        self._t_ns: int | None = None
        self._xz = np.zeros(2)
        self._yaw = 0.0

    def update(self, time_ns: int, x: float, z: float, yaw: float) -> np.ndarray:
        """Advance to `time_ns` (int ns) with the root at (x, z) m facing `yaw` rad;
        returns the camera pose (4, 4)."""
        dt = None if self._t_ns is None else (time_ns - self._t_ns) / NS
        if dt is None or dt < 0 or dt > self.max_gap_s:
            self._xz = np.array([x, z], float)
            self._yaw = float(yaw)
        elif dt > 0:
            a_p = 1.0 - math.exp(-dt / self.tau_position_s) if self.tau_position_s > 0 else 1.0
            a_y = 1.0 - math.exp(-dt / self.tau_yaw_s) if self.tau_yaw_s > 0 else 1.0
            self._xz = self._xz + a_p * (np.array([x, z], float) - self._xz)
            self._yaw = _wrap(self._yaw + a_y * _wrap(yaw - self._yaw))
        self._t_ns = int(time_ns)
        return self.pose()

    def pose(self) -> np.ndarray:
        """The pose (4, 4) for the current smoothed state."""
        heading = np.array([math.sin(self._yaw), 0.0, math.cos(self._yaw)])
        root = np.array([self._xz[0], 0.0, self._xz[1]])
        eye = root - self.back * heading + np.array([0.0, self.height, 0.0])
        target = root + self.ahead * heading + np.array([0.0, self.target_height, 0.0])
        return look_at(eye, target)
