"""What rendering raises to a user (no GL is loaded to name them)."""
from __future__ import annotations

from ctroad import CtroadError


class RenderError(CtroadError):
    """Root of the rendering errors."""


class RenderUnavailable(RenderError):
    """No offscreen GL context could be created (EGL missing or broken)."""


class RenderSettingsError(RenderError, ValueError):
    """A picture size, frame rate or shading that cannot be drawn or encoded (a
    ValueError too: these are bad argument values)."""
