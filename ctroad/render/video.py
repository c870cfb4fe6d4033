"""MP4 video (H.264, yuv420p, fixed fps) and contact sheets (PNG figure strips).

The encoder is the ffmpeg binary that the imageio-ffmpeg wheel ships, so no
system ffmpeg and no network are needed.

Both files appear only complete: they are written under a hidden temporary name in
the same folder and renamed into place when done (a rename is atomic), so a kill or an
interrupted stop never leaves a truncated ``video.mp4``. The temporary file is removed
on an error or an abort (:mod:`ctroad.runtime.abort`), and at any exit of the process
short of SIGKILL.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import imageio.v3 as iio
import imageio_ffmpeg
import numpy as np
from PIL import Image, ImageDraw

from ctroad.render.errors import RenderSettingsError
from ctroad.render.overlay import _font
from ctroad.runtime import abort


def _check_folder(path: Path) -> Path:
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: the folder {path.parent} does not exist")
    return path


def temporary_name(path: Path) -> Path:
    """Where `path` is written until it is complete: hidden, same folder (so the final
    rename stays on one file system), same extension (ffmpeg picks the format by it)."""
    return path.with_name(f".{path.stem}.part-{os.getpid()}{path.suffix}")


class VideoWriter:
    """Write (H, W, 3) uint8 RGB frames to an MP4 file at a fixed `fps`.

        with VideoWriter("out/video.mp4", fps=30) as v:
            v.append(image)

    The size is taken from the first frame; every frame must have it. H and W must
    be even (yuv420p halves the chroma resolution). ``frames`` counts frames written.
    """

    def __init__(self, path: str | Path, fps: float = 30.0, *, crf: int = 23, preset: str = "veryfast"):
        self.path = _check_folder(Path(path))
        self.part = temporary_name(self.path)
        if fps <= 0:
            raise RenderSettingsError(f"expected fps > 0, got {fps}")
        self.fps = float(fps)
        self.crf, self.preset = int(crf), preset
        self.frames = 0
        self._gen = None
        self._size: tuple[int, int] | None = None

    def append(self, image: np.ndarray) -> None:
        """Encode one (H, W, 3) uint8 frame."""
        image = np.asarray(image)
        if image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            raise RenderSettingsError(f"expected an (H, W, 3) uint8 image, got {image.shape} {image.dtype}")
        h, w = image.shape[:2]
        if self._gen is None:
            if h % 2 or w % 2:
                raise RenderSettingsError(f"expected even width and height for yuv420p, got {w}x{h}")
            self._size = (w, h)
            # macro_block_size=1: never rescale behind the caller's back.
            abort.temporary(self.part)
            self._gen = imageio_ffmpeg.write_frames(
                str(self.part), (w, h), fps=self.fps, codec="libx264", pix_fmt_out="yuv420p",
                macro_block_size=1, quality=None, ffmpeg_log_level="error",
                output_params=["-preset", self.preset, "-crf", str(self.crf)])
            self._gen.send(None)
        elif (w, h) != self._size:
            raise RenderSettingsError(f"expected every frame to be {self._size[0]}x{self._size[1]}, got {w}x{h}")
        self._gen.send(np.ascontiguousarray(image))
        self.frames += 1

    def close(self) -> None:
        """Finish the file (writes the MP4 index) and move it into place. Safe to call twice."""
        if self._gen is not None:
            gen, self._gen = self._gen, None
            try:
                gen.close()
                os.replace(self.part, self.path)
            finally:
                self._forget()

    def discard(self) -> None:
        """Stop encoding and remove what was written: no file appears."""
        if self._gen is not None:
            gen, self._gen = self._gen, None
            try:
                gen.close()
            finally:
                self._forget()

    def _forget(self) -> None:
        try:
            os.unlink(self.part)
        except FileNotFoundError:
            pass
        abort.finished(self.part)

    def __enter__(self) -> "VideoWriter":
        return self

    def __exit__(self, exc_type, *exc) -> None:
        if exc_type is None:
            self.close()
        else:           # an error or an abort mid-video: no half a file under the real name
            self.discard()


def contact_sheet(images: Sequence[np.ndarray], columns: int, labels: Sequence[str] | None = None, *,
                  gap: int = 6, background: tuple[int, int, int] = (255, 255, 255)) -> np.ndarray:
    """Lay equally sized (h, w, 3) uint8 images out in a grid, `columns` wide, each
    with its label centred under it -> (rows * (h + label + gap) + gap,
    columns * (w + gap) + gap, 3) uint8, where label is the label strip's height."""
    if not images:
        raise RenderSettingsError("expected at least one image")
    h, w = images[0].shape[:2]
    if any(im.shape[:2] != (h, w) for im in images):
        raise RenderSettingsError("expected images of one size")
    if labels is not None and len(labels) != len(images):
        raise RenderSettingsError(f"expected {len(images)} labels, got {len(labels)}")
    columns = max(1, min(int(columns), len(images)))
    rows = -(-len(images) // columns)
    label_h = max(12, h // 10) if labels is not None else 0
    cell_h = h + label_h
    sheet = Image.new("RGB", (columns * (w + gap) + gap, rows * (cell_h + gap) + gap), background)
    draw = ImageDraw.Draw(sheet)
    font = _font(max(9, int(label_h * 0.7)))
    for i, im in enumerate(images):
        r, c = divmod(i, columns)
        x, y = gap + c * (w + gap), gap + r * (cell_h + gap)
        sheet.paste(Image.fromarray(np.asarray(im, np.uint8)), (x, y))
        if labels is not None:
            box = draw.textbbox((0, 0), labels[i], font=font)
            draw.text((x + (w - box[2]) // 2, y + h + (label_h - box[3]) // 2), labels[i], font=font, fill=(0, 0, 0))
    return np.asarray(sheet)


def write_contact_sheet(path: str | Path, frames_images: Sequence[np.ndarray], times: Sequence[float], *,
                        columns: int = 4) -> Path:
    """Save a contact sheet of `frames_images` labelled with their `times` (s) as PNG."""
    path = _check_folder(Path(path))
    labels = [f"t = {t:.2f} s" for t in times]
    part = temporary_name(path)
    abort.temporary(part)
    try:
        iio.imwrite(part, contact_sheet(frames_images, columns, labels))
        os.replace(part, path)
    finally:
        if part.exists():
            part.unlink()
        abort.finished(part)
    return path
