"""`ctroad render FILE.mcap`: a recorded scene C run re-rendered without the graph
(real EGL rendering and encoding, small images to stay quick)."""
from __future__ import annotations

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from ctroad.bag.reader import BagReader
from ctroad.bag.writer import BagWriter

from .support import ctroad
from runtime.support import recorded_scene_c

W, H, FPS = 96, 72, 10


@pytest.fixture(scope="module")
def rendered(tmp_path_factory):
    src = recorded_scene_c(tmp_path_factory)
    out = tmp_path_factory.mktemp("render")
    p = ctroad("render", str(src), "--out", str(out), "--width", str(W), "--height", str(H), "--fps", str(FPS),
               timeout=120)
    return src, out, p


def test_video_lasts_the_run(rendered):
    src, out, p = rendered
    assert p.returncode == 0, p.stdout + p.stderr
    with BagReader(src) as bag:
        stamps = [m.stamp_ns for _, _, m in bag.decoded(["/avatar/state"])]
    duration = (max(stamps) - min(stamps)) / 1e9
    assert duration > 3   # scene C takes about 6 s: a short log would make this test weak
    reader = iio2.get_reader(out / "video.mp4")
    meta = reader.get_meta_data()
    count = sum(1 for _ in reader)
    reader.close()
    assert meta["size"] == (W, H)
    assert meta["fps"] == pytest.approx(FPS)
    assert count == int(np.floor(duration * FPS + 1e-3)) + 1
    assert f"({count} frames" in p.stdout
    assert "render: 100%" in p.stderr and f"{count}/{count}" in p.stderr   # the progress bar, as lines


def test_contact_sheet_shows_the_run(rendered):
    _, out, _ = rendered
    sheet = iio.imread(out / "contact_sheet.png")
    label_h, gap = max(12, H // 10), 6
    assert sheet.shape == (2 * (H + label_h + gap) + gap, 4 * (W + gap) + gap, 3)
    assert sheet.std() > 10               # pictures, not a blank canvas


def test_render_needs_a_recorded_scene(tmp_path):
    path = tmp_path / "no_scene.mcap"
    with BagWriter(path):
        pass
    p = ctroad("render", str(path), "--width", str(W), "--height", str(H))
    assert p.returncode == 2 and "no /scene message" in p.stderr
    assert not (tmp_path / "no_scene_render").exists()
