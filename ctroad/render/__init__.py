"""Offscreen rendering of pass tests: frames, videos, contact sheets, top views.

    from ctroad.render import Renderer, render_run, draw_top_view

Names are imported lazily so that ``draw_top_view`` (matplotlib only) does not
load pyrender/PyOpenGL; anything GL goes through :mod:`ctroad.render.gl`.
"""
from __future__ import annotations

import importlib

_EXPORTS = {
    "Renderer": "scene_view", "RendererClosed": "scene_view", "COLOURS": "palette",
    "ChaseCamera": "camera",
    "RenderError": "errors", "RenderUnavailable": "errors", "RenderSettingsError": "errors",
    "draw_overlay": "overlay",
    "VideoWriter": "video", "contact_sheet": "video", "write_contact_sheet": "video",
    "draw_top_view": "top_view",
    "render_run": "offline", "RenderResult": "offline", "video_ticks": "offline",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"ctroad.render.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'ctroad.render' has no attribute {name!r}")
