"""Fixtures for the renderer tests: real EGL offscreen rendering, small images.

If no GL context can be created the tests fail (with the reason), they do not
skip: a machine that cannot render must not look green.
"""
from __future__ import annotations

import pytest

from ctroad.render.errors import RenderUnavailable
from ctroad.render.scene_view import Renderer
from ctroad.scene.model import load_scene
from ctroad.sim.runner import run_pass_test

W, H = 160, 120


@pytest.fixture(scope="session")
def scene_a():
    return load_scene("A")


@pytest.fixture(scope="session")
def canned_frames():
    """Frames of the canned arm swing through scene A (it collides)."""
    return run_pass_test("A", 5, 0, "canned", keep_frames=True).frames


@pytest.fixture(scope="session")
def open_renderer():
    """Factory: an opened Renderer (closed at the end of the session)."""
    made = []

    def make(scene, **options):
        options.setdefault("width", W)
        options.setdefault("height", H)
        r = Renderer(scene, **options)
        try:
            r.open()
        except RenderUnavailable as exc:
            pytest.fail(f"offscreen rendering is unavailable on this machine: {exc}", pytrace=False)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()


@pytest.fixture(scope="session")
def renderer_a(open_renderer, scene_a):
    return open_renderer(scene_a, overlay=False)

