"""Video, contact sheet and top view files (real rendering and encoding)."""
from __future__ import annotations

import imageio.v2 as iio2
import imageio.v3 as iio
import numpy as np
import pytest

from ctroad.render.offline import render_run, video_ticks
from ctroad.render.top_view import draw_top_view
from ctroad.render.video import VideoWriter, contact_sheet
from ctroad.scene.model import load_scene

from .conftest import H, W

FPS = 15


@pytest.fixture(scope="module")
def rendered_run(tmp_path_factory, canned_frames, scene_a):
    out = tmp_path_factory.mktemp("run")
    return render_run(canned_frames, scene_a, out, fps=FPS, width=W, height=H, progress=True), canned_frames


def test_video_frame_count_and_size(rendered_run):
    result, frames = rendered_run
    duration = (frames[-1].time_ns - frames[0].time_ns) / 1e9
    reader = iio2.get_reader(result.video)
    meta = reader.get_meta_data()
    count = sum(1 for _ in reader)
    reader.close()
    assert meta["size"] == (W, H)
    assert meta["fps"] == pytest.approx(FPS)
    assert count == result.video_frames
    assert abs(count - duration * FPS) <= 1.5
    # At half the run's rate every other frame is drawn, none twice.
    assert result.rendered_frames == count
    assert result.render_ms_median > 0


def test_contact_sheet_size(rendered_run):
    result, _ = rendered_run
    sheet = iio.imread(result.contact_sheet)
    label_h, gap = max(12, H // 10), 6
    assert sheet.shape == (2 * (H + label_h + gap) + gap, 4 * (W + gap) + gap, 3)


def test_video_ticks_follow_simulated_time(canned_frames):
    picks = video_ticks(canned_frames, 30)
    assert len(picks) == len(canned_frames)  # a 30 Hz run at 30 fps: one to one
    assert list(picks) == list(range(len(canned_frames)))
    slow = video_ticks(canned_frames, 10)
    assert np.all(np.diff(slow) == 3)
    fast = video_ticks(canned_frames, 60)
    assert len(fast) == 2 * len(canned_frames) - 1 and fast[-1] == len(canned_frames) - 1


def test_top_view_png(tmp_path):
    path = draw_top_view(load_scene("D"), tmp_path / "d.png")
    image = iio.imread(path)
    assert image.ndim == 3 and image.shape[0] > 300 and image.shape[1] > 300


def test_writers_refuse_missing_folder(tmp_path):
    missing = tmp_path / "nope" / "video.mp4"
    with pytest.raises(FileNotFoundError, match="does not exist"):
        VideoWriter(missing)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        draw_top_view(load_scene("A"), tmp_path / "nope" / "a.png")


def test_video_writer_refuses_odd_or_changing_sizes(tmp_path):
    with VideoWriter(tmp_path / "v.mp4", fps=10) as v:
        with pytest.raises(ValueError, match="even"):
            v.append(np.zeros((11, 16, 3), np.uint8))
    with VideoWriter(tmp_path / "w.mp4", fps=10) as v:
        v.append(np.zeros((16, 16, 3), np.uint8))
        with pytest.raises(ValueError, match="16x16"):
            v.append(np.zeros((32, 16, 3), np.uint8))


def test_contact_sheet_layout():
    images = [np.full((20, 30, 3), i * 20, np.uint8) for i in range(5)]
    sheet = contact_sheet(images, 3, [f"{i}" for i in range(5)], gap=2)
    assert sheet.shape == (2 * (20 + 12 + 2) + 2, 3 * (30 + 2) + 2, 3)


def test_a_video_appears_only_complete(tmp_path):
    """Written under a hidden temporary name and renamed when done: an error (or an
    abort) mid-video leaves nothing, neither the video nor its temporary file."""
    import pytest as _pytest

    from ctroad.render.video import VideoWriter
    frame = np.zeros((16, 16, 3), np.uint8)
    with _pytest.raises(RuntimeError):
        with VideoWriter(tmp_path / "cut.mp4", fps=10) as v:
            v.append(frame)
            assert not (tmp_path / "cut.mp4").exists()
            raise RuntimeError("killed mid-video")
    assert list(tmp_path.iterdir()) == []
    with VideoWriter(tmp_path / "ok.mp4", fps=10) as v:
        for _ in range(5):
            v.append(frame)
    assert [p.name for p in tmp_path.iterdir()] == ["ok.mp4"]


def test_the_contact_sheet_shows_where_the_limbs_moved_out_of_the_way():
    from ctroad.render.offline import sheet_ticks

    assert sheet_ticks(8, 100) == {0, 14, 28, 42, 57, 71, 85, 99}          # no scores: even times
    scores = np.zeros(100)
    scores[[30, 31, 32, 70]] = [0.5, 0.9, 0.4, 0.6]                     # two dodges, one of three frames
    picked = sheet_ticks(8, 100, scores)
    assert {0, 31, 70, 99} <= picked and len(picked) == 8
    assert not {30, 32} & picked                                         # one dodge is shown once
    assert sheet_ticks(8, 5, scores[:5]) == {0, 1, 2, 3, 4}              # fewer ticks than pictures


def test_the_sheet_scores_are_the_run_s_own_departure_frame_by_frame():
    from ctroad.session.session import departures
    from ctroad.sim.runner import run_pass_test

    rec = run_pass_test("A", 5, 0, keep_frames=True)
    d = departures(rec.frames)
    assert len(d) == len(rec.frames)
    assert np.mean(d) == pytest.approx(rec.summary["naturalness_rad"], abs=1e-5)   # the summary's figure
