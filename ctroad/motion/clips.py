"""Animation clips as data: key frames of one group's DOFs over the clip's own time.

A clip file gives ``group`` (``waist``, or ``arm`` for either arm: the skeleton's
axes mirror the right arm, so one clip serves both), ``periodic`` and ``keys``:
rows ``[time, value_1 … value_dof]`` with strictly increasing times from 0 to 1.
Sampling is linear between keys; a periodic clip wraps around.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import ctroad.scenes
from ctroad.datafile import Document

CLIP_GROUPS = {"waist": ("waist",), "arm": ("hl", "hr")}
CLIP_DOF = {"waist": 2, "arm": 4}


@dataclass(frozen=True)
class Clip:
    name: str
    group: str  # "waist" | "arm"
    periodic: bool
    times: np.ndarray  # (m,) in [0, 1]
    values: np.ndarray  # (m, dof)

    def sample(self, t: np.ndarray | float) -> np.ndarray:
        """Clip time(s) -> values: (n,) -> (n, dof). Periodic clips wrap; others clamp."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        t = np.mod(t, 1.0) if self.periodic else np.clip(t, 0.0, 1.0)
        return np.stack([np.interp(t, self.times, self.values[:, j]) for j in range(self.values.shape[1])], axis=-1)

    def interpolate(self, k: int) -> np.ndarray:
        """The paper's step 1: k configurations at equal clip-time steps -> (k, dof).
        A periodic clip's last step stops short of 1 (it equals 0)."""
        t = np.arange(k) / k if self.periodic else np.linspace(0.0, 1.0, k)
        return self.sample(t)


def clips_dir() -> Path:
    return Path(ctroad.scenes.__file__).parent / "clips"


_LOADED: dict[tuple, Clip] = {}


def load_clip(path: str | Path) -> Clip:
    """Raises DataFileError on any bad field. Kept per process, by file and time: every
    world a process builds (a bench builds hundreds) reads the same bundled clips."""
    path = Path(path)
    try:
        st = path.stat()
        key = (str(path.resolve()), st.st_mtime_ns, st.st_size)
    except OSError:
        return _read_clip(path)      # the read names the missing file
    if key not in _LOADED:
        _LOADED[key] = _read_clip(path)
    return _LOADED[key]


def _read_clip(path: Path) -> Clip:
    doc = Document.load(path)
    doc.mapping((), ["name", "group", "periodic", "keys"], required=["name", "group", "keys"])
    name = doc.string(("name",))
    group = doc.string(("group",), tuple(CLIP_GROUPS))
    periodic = doc.data.get("periodic", False)
    if not isinstance(periodic, bool):
        raise doc.error(("periodic",), f"expected true or false, got {periodic!r}")
    rows = doc.sequence(("keys",), min_length=2)
    width = CLIP_DOF[group] + 1
    for i in range(len(rows)):
        doc.vector(("keys", i), width)
    keys = np.array(rows, dtype=float)
    if keys[0, 0] != 0.0 or keys[-1, 0] != 1.0 or np.any(np.diff(keys[:, 0]) <= 0):
        raise doc.error(("keys",), "expected key times strictly increasing from 0 to 1")
    if periodic and not np.allclose(keys[0, 1:], keys[-1, 1:]):
        raise doc.error(("keys",), "expected a periodic clip's last key to equal its first")
    times, values = keys[:, 0].copy(), keys[:, 1:].copy()
    times.setflags(write=False)      # shared by every caller: nobody may change it in place
    values.setflags(write=False)
    return Clip(name, group, periodic, times, values)


def load_clips(names: list[str] | None = None, directory: str | Path | None = None) -> dict[str, Clip]:
    """All clips in `directory` (default: the bundled ones), or the named ones."""
    root = Path(directory) if directory else clips_dir()
    files = [root / f"{n}.yaml" for n in names] if names else sorted(root.glob("*.yaml"))
    clips = [load_clip(f) for f in files]
    return {c.name: c for c in clips}
