"""Captured motion read from files, in ctroad's axes.

A :class:`CapturedMotion` is a source skeleton's motion as it was captured: frame
times, the root's position, and every joint's rotation relative to its parent (the
root's relative to the world), all expressed in ctroad's axes (H-Anim: +y up, the
character faces +z at rest, +x is its left). The source's joints keep their own
names; :mod:`ctroad.motion.retarget` maps them onto an avatar's DOFs.

Formats:

* **DeepMimic** motion files (``pybullet_data/data/motions/humanoid3d_*.txt``): JSON
  with ``Loop`` and ``Frames``; a frame of the humanoid3d character is 44 numbers —
  its duration, the root's position and rotation, then each joint's rotation
  (quaternions w, x, y, z; the knees and elbows one angle about their z axis). The
  character faces +x with +y up and its right side towards +z.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctroad.datafile import DataFileError, Document
from ctroad.rotations import axis_rotations, quaternions_to_matrices


@dataclass(frozen=True)
class CapturedMotion:
    name: str
    source: str                         # the file it was read from
    times_s: np.ndarray                 # (n,) frame times, from 0
    root_position: np.ndarray           # (n, 3) metres
    rotations: dict[str, np.ndarray]    # joint -> (n, 3, 3); "root": its orientation in the world
    loop: bool                          # the last frame leads back into the first

    @property
    def n_frames(self) -> int:
        return len(self.times_s)

    @property
    def duration_s(self) -> float:
        return float(self.times_s[-1])

    @property
    def joints(self) -> tuple[str, ...]:
        return tuple(self.rotations)


# DeepMimic's humanoid3d: each joint's slice of a frame, after the duration (index 0).
# Spherical joints are quaternions; "revolute" ones one angle about the joint's z.
DEEPMIMIC_HUMANOID3D = (
    ("root_position", 3), ("root", 4), ("chest", 4), ("neck", 4),
    ("right_hip", 4), ("right_knee", 1), ("right_ankle", 4), ("right_shoulder", 4), ("right_elbow", 1),
    ("left_hip", 4), ("left_knee", 1), ("left_ankle", 4), ("left_shoulder", 4), ("left_elbow", 1),
)
DEEPMIMIC_WIDTH = 1 + sum(n for _, n in DEEPMIMIC_HUMANOID3D)   # 44

#: DeepMimic's axes into ctroad's: its forward (+x) is ctroad's +z, its up (+y) is
#: +y, its right (+z) is ctroad's -x. Rows: ctroad's x, y, z in DeepMimic's axes.
DEEPMIMIC_TO_CTROAD = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def _load_json(path: str | Path) -> Document:
    """DeepMimic's files are JSON: read as JSON (YAML's reader is 100x slower on them)."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise DataFileError(path, "", f"cannot read the file ({exc.strerror or exc})") from None
    try:
        data = json.loads(text)
    except ValueError as exc:
        raise DataFileError(path, "", f"not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise DataFileError(path, "", f"expected a JSON object with Loop and Frames, got {type(data).__name__}")
    return Document(path, data, {})


def load_deepmimic(path: str | Path, name: str | None = None) -> CapturedMotion:
    """A DeepMimic humanoid3d motion file -> CapturedMotion in ctroad's axes.

    Raises:
        DataFileError: the file is missing, not JSON/YAML, or a field is malformed
            (naming the frame and what was expected).
    """
    doc = _load_json(path)
    # RightJoints / LeftJoints (some files): the joints DeepMimic swaps to mirror a clip.
    doc.mapping((), ["Loop", "Frames", "RightJoints", "LeftJoints"], required=["Frames"])
    loop = doc.data.get("Loop", "none")
    if loop not in ("wrap", "none", "mirror"):
        raise doc.error(("Loop",), f"expected one of wrap, none, mirror, got {loop!r}")
    frames = doc.sequence(("Frames",), min_length=2)
    for i, row in enumerate(frames):
        if (not isinstance(row, list) or len(row) != DEEPMIMIC_WIDTH
                or not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in row)):
            got = f"{len(row)} values" if isinstance(row, list) else repr(row)[:40]
            raise doc.error(("Frames", i), f"expected {DEEPMIMIC_WIDTH} finite numbers (DeepMimic's humanoid3d: "
                                           f"duration, root position and rotation, 12 joints), got {got}")
    data = np.array(frames, dtype=float)
    durations = data[:, 0]
    if np.any(durations[:-1] <= 0) or durations[-1] < 0:
        bad = int(np.nonzero(durations[:-1] <= 0)[0][0]) if np.any(durations[:-1] <= 0) else len(durations) - 1
        raise doc.error(("Frames", bad, 0), f"expected a positive frame duration, got {durations[bad]:g}")
    times = np.concatenate([[0.0], np.cumsum(durations[:-1])])
    b = DEEPMIMIC_TO_CTROAD
    rotations: dict[str, np.ndarray] = {}
    column = 1
    position = None
    for joint, width in DEEPMIMIC_HUMANOID3D:
        block = data[:, column:column + width]
        if joint == "root_position":
            position = block @ b.T
        elif width == 4:
            norms = np.linalg.norm(block, axis=1)
            if np.any(norms < 1e-6):
                bad = int(np.nonzero(norms < 1e-6)[0][0])
                raise doc.error(("Frames", bad, column), f"expected {joint}'s rotation as a unit quaternion, got zeros")
            rotations[joint] = b @ quaternions_to_matrices(block) @ b.T
        else:
            rotations[joint] = b @ axis_rotations(np.array([0.0, 0.0, 1.0]), block[:, 0]) @ b.T
        column += width
    return CapturedMotion(name or Path(path).stem, str(path), times, position, rotations, loop == "wrap")


def cut(motion: CapturedMotion, first: int, last: int, *, loop: bool = False) -> CapturedMotion:
    """Frames `first`..`last` (inclusive) of a motion, its times from 0; `loop`: the cut's
    last frame leads back into its first (a stride cut a cycle long)."""
    if not 0 <= first < last < motion.n_frames:
        raise ValueError(f"expected 0 <= first < last < {motion.n_frames}, got {first}, {last}")
    keep = slice(first, last + 1)
    return CapturedMotion(motion.name, motion.source, motion.times_s[keep] - motion.times_s[first],
                          motion.root_position[keep], {j: r[keep] for j, r in motion.rotations.items()}, loop)
