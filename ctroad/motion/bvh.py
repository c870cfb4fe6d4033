"""BVH motion capture (Biovision Hierarchy) read into a :class:`CapturedMotion`.

A BVH file is a ``HIERARCHY`` (``ROOT`` / ``JOINT`` / ``End Site`` blocks, each with an
``OFFSET`` and, but the end sites, its ``CHANNELS``) and a ``MOTION`` (``Frames:``,
``Frame Time:``, then one line of channel values a frame). A joint's rotation relative
to its parent is the product of its rotation channels in the order listed
(``Zrotation Xrotation Yrotation``: Rz Rx Ry, degrees); the root's position channels,
times `scale`, are where it is. The file's axes become ctroad's (H-Anim: +y up, faces
+z, +x its left) from the character's `forward` axis at rest (``+z`` by default) and
``+y`` up, the convention of most BVH files.

A BVH skeleton's rest pose is its offsets: often a T-pose, arms out, where ctroad's
avatar hangs them down. The joint map says how the rests differ
(:mod:`ctroad.motion.retarget`, ``rest:``), so the same arm motion is the same on both.

Every malformed part is a :class:`~ctroad.datafile.DataFileError` naming the file, the
line and what was expected.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ctroad.axes import FORWARD_AXES, basis
from ctroad.datafile import DataFileError
from ctroad.motion.capture import CapturedMotion
from ctroad.rotations import axis_rotations

_AXIS = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def format_bvh(joints: list[tuple[str, str | None, tuple]], frames: np.ndarray, frame_time_s: float,
               end_offset: tuple = (0, -5, 0), digits: int = 10) -> str:
    """A BVH file's text: `joints` (name, parent name or None, offset), parents before
    children, the first the root (position channels, then Zrotation Xrotation Yrotation;
    the others the rotations); `frames` (n, channels) their values in that order."""
    lines = ["HIERARCHY"]

    def block(i: int, depth: int) -> None:
        name, _, offset = joints[i]
        pad = "  " * depth
        lines.extend([f"{pad}{'ROOT' if i == 0 else 'JOINT'} {name}", f"{pad}{{",
                      f"{pad}  OFFSET {' '.join(f'{float(v):g}' for v in offset)}",
                      f"{pad}  CHANNELS {6 if i == 0 else 3} " + ("Xposition Yposition Zposition " if i == 0 else "")
                      + "Zrotation Xrotation Yrotation"])
        children = [k for k, j in enumerate(joints) if j[1] == name]
        for k in children:
            block(k, depth + 1)
        if not children:
            lines.extend([f"{pad}  End Site", f"{pad}  {{", f"{pad}    OFFSET {' '.join(f'{v:g}' for v in end_offset)}",
                          f"{pad}  }}"])
        lines.append(f"{pad}}}")

    block(0, 0)
    lines += ["MOTION", f"Frames: {len(frames)}", f"Frame Time: {frame_time_s:.10f}"]
    lines += [" ".join(f"{v:.{digits}f}" for v in row) for row in frames]
    return "\n".join(lines) + "\n"


class _Lines:
    def __init__(self, path: Path, text: str):
        self.path = path
        self.rows = [(i + 1, line.split()) for i, line in enumerate(text.splitlines()) if line.strip()]
        self.i = 0

    def error(self, what: str, line: int | None = None) -> DataFileError:
        at = line if line is not None else (self.rows[min(self.i, len(self.rows) - 1)][0] if self.rows else 1)
        return DataFileError(self.path, "", what, line=at)

    def next(self, what: str) -> tuple[int, list[str]]:
        if self.i >= len(self.rows):
            raise self.error(f"unexpected end of file (expected {what})")
        self.i += 1
        return self.rows[self.i - 1]


def _numbers(lines: _Lines, words: list[str], line: int, n: int | None, what: str) -> np.ndarray:
    try:
        values = np.array([float(w) for w in words], float)
    except ValueError:
        raise lines.error(f"expected numbers for {what}, got {' '.join(words)!r}", line) from None
    if (n is not None and len(values) != n) or not np.all(np.isfinite(values)):
        raise lines.error(f"expected {n} finite numbers for {what}, got {len(values)}: {' '.join(words)[:60]!r}",
                          line)
    return values


def _joint(lines: _Lines, kind: str, name: str, parent: str | None, line: int, joints: list,
           channels: list) -> None:
    """One ROOT / JOINT block, its children too: appends (name, parent) to `joints` and
    (joint, channel) to `channels`, in the file's order."""
    joints.append((name, parent))
    _, words = lines.next("'{'")
    if words != ["{"]:
        raise lines.error(f"expected '{{' after {kind} {name}", line)
    has_channels = False
    while True:
        line, words = lines.next("'}'")
        key = words[0]
        if key == "OFFSET":
            _numbers(lines, words[1:], line, 3, f"{name}'s OFFSET")
        elif key == "CHANNELS":
            if has_channels:
                raise lines.error(f"{name}: CHANNELS given twice", line)
            has_channels = True
            known = {f"{a}{k}" for a in "XYZ" for k in ("rotation", "position")}
            names = words[2:]
            if len(words) < 2 or not words[1].isdigit() or int(words[1]) != len(names) \
                    or not all(n in known for n in names):
                raise lines.error(f"{name}: expected CHANNELS N and N of Xrotation, Yrotation, Zrotation, "
                                  f"Xposition, Yposition, Zposition; got {' '.join(words)!r}", line)
            channels += [(name, n) for n in names]
        elif key == "JOINT":
            child = " ".join(words[1:])
            if not child:
                raise lines.error("expected JOINT NAME", line)
            if any(j == child for j, _ in joints):
                raise lines.error(f"joint {child!r} is named twice", line)
            _joint(lines, "JOINT", child, name, line, joints, channels)
        elif key == "End":
            lines.next("'{'")
            while lines.next("'}' of the End Site")[1] != ["}"]:
                pass
        elif words == ["}"]:
            return
        else:
            raise lines.error(f"{name}: expected OFFSET, CHANNELS, JOINT, End Site or '}}', got {key!r}", line)


def load_bvh(path: str | Path, name: str | None = None, *, scale: float = 1.0, forward: str = "+z",
             loop: bool = False) -> CapturedMotion:
    """A BVH file -> CapturedMotion in ctroad's axes (see the module's notes). `scale`:
    the file's length unit in metres (0.01 for centimetres); `loop`: the last frame leads
    back into the first (BVH does not say).

    Raises:
        DataFileError: missing, or malformed (naming the line and what was expected).
    """
    path = Path(path)
    if forward not in FORWARD_AXES:
        raise ValueError(f"forward must be one of {', '.join(FORWARD_AXES)}, got {forward!r}")
    try:
        text = path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataFileError(path, "", f"cannot read the file ({exc})") from None
    lines = _Lines(path, text)
    line, words = lines.next("HIERARCHY")
    if words != ["HIERARCHY"]:
        raise lines.error("expected a BVH file starting with HIERARCHY", line)
    line, words = lines.next("ROOT")
    if words[0] != "ROOT" or len(words) < 2:
        raise lines.error("expected ROOT NAME", line)
    joints: list[tuple[str, str | None]] = []
    channels: list[tuple[str, str]] = []
    _joint(lines, "ROOT", " ".join(words[1:]), None, line, joints, channels)
    line, words = lines.next("MOTION")
    if words != ["MOTION"]:
        raise lines.error(f"expected MOTION after the hierarchy, got {' '.join(words)!r}", line)
    line, words = lines.next("Frames:")
    if words[:1] != ["Frames:"] or len(words) != 2 or not words[1].isdigit() or int(words[1]) < 2:
        raise lines.error(f"expected 'Frames: N' with N >= 2, got {' '.join(words)!r}", line)
    n = int(words[1])
    line, words = lines.next("Frame Time:")
    if words[:2] != ["Frame", "Time:"] or len(words) != 3:
        raise lines.error(f"expected 'Frame Time: SECONDS', got {' '.join(words)!r}", line)
    dt = float(_numbers(lines, words[2:], line, 1, "the frame time")[0])
    if dt <= 0:
        raise lines.error(f"expected a positive frame time, got {dt:g}", line)
    data = np.empty((n, len(channels)))
    for k in range(n):
        line, words = lines.next(f"frame {k} of {n}")
        data[k] = _numbers(lines, words, line, len(channels), f"frame {k} ({len(channels)} channels)")
    if lines.i < len(lines.rows):
        raise lines.error(f"more frame lines than 'Frames: {n}' says")
    b = basis(forward)
    root = joints[0][0]
    rotations: dict[str, np.ndarray] = {}
    position = np.zeros((n, 3))
    for joint, _ in joints:
        r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        for c, (owner, channel) in enumerate(channels):
            if owner != joint:
                continue
            axis = channel[0]
            if channel.endswith("rotation"):
                r = r @ axis_rotations(_AXIS[axis], np.radians(data[:, c]))
            elif joint == root:
                position[:, "XYZ".index(axis)] = data[:, c] * scale
        rotations["root" if joint == root else joint] = b @ r @ b.T
    return CapturedMotion(name or path.stem, str(path), np.arange(n) * dt, position @ b.T, rotations, loop)
