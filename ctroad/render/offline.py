"""Render a finished run to a video and a contact sheet, in this process.

The video plays the run's *simulated* time at a steady `fps`: video tick k
(time t0 + k / fps) shows the latest frame at or before it, so the video lasts
as long as the run whatever rate playback ticked at. GL work happens in the
calling process; never fork after it (see :mod:`ctroad.render.gl`).
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ctroad.playback.loop import ShownFrame
from ctroad.progress import bar as progress_bar
from ctroad.render.scene_view import Renderer
from ctroad.render.video import VideoWriter, write_contact_sheet
from ctroad.runtime import abort
from ctroad.scene.model import Scene
from ctroad.units import NS


@dataclass(frozen=True)
class RenderResult:
    video: Path
    contact_sheet: Path
    video_frames: int         # frames in the video
    rendered_frames: int      # distinct frames drawn (a held frame is drawn once)
    render_ms_median: float   # per drawn frame, GL + overlay, encode excluded
    render_ms_p99: float


def video_ticks(frames: Sequence[ShownFrame], fps: float) -> np.ndarray:
    """Index into `frames` of the frame each video tick shows: (N,) int, with
    N = floor((t_last - t0) * fps) + 1 (a 30 Hz run at fps=30 maps one to one)."""
    times = np.array([f.time_ns for f in frames], dtype=np.int64)
    if len(times) == 0:
        raise ValueError("expected at least one frame")
    if np.any(np.diff(times) < 0):
        raise ValueError("expected frames in time order")
    n = int(np.floor((times[-1] - times[0]) * fps / NS + 1e-3)) + 1  # tolerance: run clocks truncate ns
    ticks = times[0] + np.round(np.arange(n) * (NS / fps)).astype(np.int64)
    return np.searchsorted(times, ticks, side="right") - 1


def sheet_ticks(count: int, frames: int, scores: np.ndarray | None = None) -> set[int]:
    """Which of `frames` video ticks the contact sheet shows (`count` of them): spread
    evenly over the run; or, with each tick's score (how far the limbs are from their
    natural motion, rad), the first and the last tick and between them the ticks where
    the score peaks, no two closer than a (2 `count`)-th of the run (so one obstacle's
    dodge is shown once), topped up evenly where nothing moved out of the way."""
    count = min(count, frames)
    even = set(np.unique(np.round(np.linspace(0, frames - 1, count)).astype(int)).tolist())
    if scores is None or count < 3:
        return even
    gap = max(1, frames // (2 * count))
    chosen = {0, frames - 1}
    for k in np.argsort(-np.asarray(scores, float), kind="stable"):
        if len(chosen) >= count or scores[k] <= 1e-3:
            break
        if all(abs(int(k) - c) >= gap for c in chosen):
            chosen.add(int(k))
    for k in sorted(even, key=lambda e: -min(abs(e - c) for c in chosen)):   # the emptiest stretches first
        if len(chosen) >= count:
            break
        chosen.add(k)
    return chosen


def render_run(frames: Sequence[ShownFrame], scene: Scene, out_dir: str | Path, fps: float = 30, width: int = 640,
               height: int = 480, progress: bool = True, *, sheet_frames: int = 8, sheet_columns: int = 4,
               others: Mapping[str, Sequence[ShownFrame]] | None = None, sheet_scores: Sequence[float] | None = None,
               **renderer_options) -> RenderResult:
    """Write ``out_dir/video.mp4`` and ``out_dir/contact_sheet.png`` for a run's frames.

    `others`: the frames of other avatars in the same world (a scene with several), by
    name: each is drawn at every video tick as its latest frame then showed it.

    `renderer_options` go to :class:`Renderer` (msaa, shadows, overlay, skeleton...).
    The contact sheet holds `sheet_frames` video ticks, taken from the video pass (the
    same pictures, no second render): evenly spread over the run, or, given each
    frame's `sheet_scores` (:func:`ctroad.session.session.departures`: how far the
    waist and arms are from their natural motion), where the limbs moved out of the
    way most (:func:`sheet_ticks`). Both files appear only complete (see
    :mod:`ctroad.render.video`).

    Raises:
        Aborted: an abort was requested (:mod:`ctroad.runtime.abort`); no video is left.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise FileNotFoundError(f"output folder {out} does not exist")
    picks = video_ticks(frames, fps)
    if sheet_scores is not None and len(sheet_scores) != len(frames):
        raise ValueError(f"expected one sheet score per frame: {len(sheet_scores)} scores, {len(frames)} frames")
    sheet_at = sheet_ticks(sheet_frames, len(picks), None if sheet_scores is None else np.asarray(sheet_scores)[picks])
    sheet_images, sheet_times = [], []
    ms: list[float] = []
    others = dict(others or {})
    other_times = {n: np.array([f.time_ns for f in fs], dtype=np.int64) for n, fs in others.items()}
    with Renderer(scene, width=width, height=height, others=tuple(others), **renderer_options) as renderer, \
            VideoWriter(out / "video.mp4", fps=fps) as video, \
            progress_bar(len(picks), "render", unit="frame", disable=not progress) as bar:
        last_key, image = None, None
        for k, index in enumerate(picks):
            # A second Ctrl-C (or a launcher that died) while the video is made: give
            # up between frames; VideoWriter then removes its unfinished file.
            abort.check(f"video {out / 'video.mp4'} ({k} of {len(picks)} frames)")
            now = frames[picks[0]].time_ns + int(round(k * NS / fps))
            shown = {n: int(np.searchsorted(ts, now, side="right")) - 1 for n, ts in other_times.items()}
            key = (index, tuple(shown.values()))
            if key != last_key:  # a frame held over several ticks is drawn once
                t = time.perf_counter()
                image = renderer.render(frames[index], {n: others[n][i].q for n, i in shown.items() if i >= 0})
                ms.append((time.perf_counter() - t) * 1e3)
                last_key = key
            video.append(image)
            if k in sheet_at:
                sheet_images.append(image)
                sheet_times.append(frames[index].time_ns / NS)
            bar.update()
    sheet = write_contact_sheet(out / "contact_sheet.png", sheet_images, sheet_times, columns=sheet_columns)
    return RenderResult(out / "video.mp4", sheet, len(picks), len(ms), float(np.median(ms)),
                        float(np.percentile(ms, 99)))
