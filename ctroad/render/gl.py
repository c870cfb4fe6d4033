"""The one door to pyrender: EGL platform, the numpy-2 shim, and MSAA control.

Import pyrender only as ``from ctroad.render.gl import pyrender``. Importing this
module creates no GL context; :func:`offscreen` does.

Why each step:

* ``PYOPENGL_PLATFORM`` must be set before PyOpenGL is first imported, or PyOpenGL
  binds to GLX and fails without a display. EGL on Mesa (llvmpipe) works here;
  OSMesa does not with pyrender's pinned PyOpenGL 3.1.0. A value already set by
  the user is respected.
* pyrender 0.1.45 uses ``np.infty`` (removed in numpy 2) in ``Mesh.bounds``.
* pyrender's offscreen path hard-codes a 4x multisampled framebuffer. On llvmpipe
  MSAA costs ~25-35 % per frame, so :func:`offscreen` can ask for 0 samples (a
  plain single-sampled renderbuffer, valid GL) instead.
* pyrender always reads back (and linearises, in numpy) the depth buffer too;
  :func:`colour_only` reads colour alone, and without MSAA straight from the
  single-sampled buffer (no blit).
* pyrender's EGL ``delete_context`` calls ``eglTerminate`` on the display, which
  is shared by every context of the process: closing one renderer killed the
  others (seen in this package's tests). :func:`release` terminates the display
  only when the last context goes.
* pyrender's one mesh program is physically based (Cook-Torrance with three light
  kinds); on llvmpipe it is two thirds of a frame's GL time. :func:`lambert_shading`
  gives a renderer ctroad's Lambert program (``shaders/lambert.*``) in its place, with
  the same attributes and uniforms, for a live view that must keep up.
* pyrender sets some 360 uniforms a frame (every light, for every primitive), each
  with a ``glGetUniformLocation`` through PyOpenGL's wrappers, and an exception for a
  uniform the program lacks (the Lambert program lacks 144 of them), though a program
  keeps its uniforms' values and most (view, projection, lights) are the same for every
  primitive: :func:`_set_uniform` keeps each program's locations and last values and
  sends GL only what changed (the same pixels).
* Never fork a process after it created a GL context (it hangs): spawn workers.
"""
from __future__ import annotations

import os
import threading

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

import numpy as np  # noqa: E402

if not hasattr(np, "infty"):  # numpy >= 2
    np.infty = np.inf  # type: ignore[attr-defined]

import pyrender  # noqa: E402
import pyrender.renderer as _pr_renderer  # noqa: E402

from ctroad.render.errors import RenderUnavailable  # noqa: E402

__all__ = ["pyrender", "offscreen", "release", "colour_only", "lambert_shading", "RenderUnavailable", "msaa_samples",
           "SHADINGS"]

#: The shadings a renderer can draw with: pyrender's physically based one, or Lambert's.
SHADINGS = ("pbr", "lambert")
_SHADERS = os.path.join(os.path.dirname(os.path.abspath(__file__)), "shaders")


# Sample count used when pyrender (lazily, on the first render of a size) creates
# its "multisample" framebuffer. Thread-local because a GL context is current in
# one thread only; set around every render call by :func:`msaa_samples`.
_samples = threading.local()
_original_storage = _pr_renderer.glRenderbufferStorageMultisample


def _storage_multisample(target, samples, internalformat, width, height):
    return _original_storage(target, getattr(_samples, "value", samples), internalformat, width, height)


_pr_renderer.glRenderbufferStorageMultisample = _storage_multisample

_Program = pyrender.shader_program.ShaderProgram


def _set_uniform(self, name, value, unsigned=False):
    """pyrender's ShaderProgram.set_uniform, with the program's uniform locations kept
    (a program's are fixed once it is linked), a uniform it lacks skipped, and a value
    it already holds not set again."""
    from OpenGL import GL

    known = self.__dict__.get("_locations")
    if known is None:
        known = self.__dict__["_locations"] = {}
    loc = known.get(name)
    if loc is None:
        loc = known[name] = GL.glGetUniformLocation(self._program_id, name)
    if loc == -1:
        return
    # A program keeps its uniforms' values: the view, projection and every light, set
    # again for each primitive drawn with it, need not go to GL again.
    last = self.__dict__.get("_values")
    if last is None:
        last = self.__dict__["_values"] = {}
    key = (value.tobytes(), value.dtype.str, value.shape, unsigned) if isinstance(value, np.ndarray) else \
        (type(value), value, unsigned)
    if last.get(name) == key:
        return
    try:   # as pyrender does, a value GL refuses is dropped (and not taken as held)
        if isinstance(value, np.ndarray):
            if value.ndim == 1:
                if np.issubdtype(value.dtype, np.unsignedinteger) or unsigned:
                    self._FUNC_MAP[(value.shape[0], "u")](loc, 1, value.astype(np.uint32))
                elif np.issubdtype(value.dtype, np.integer):
                    self._FUNC_MAP[(value.shape[0], "i")](loc, 1, value.astype(np.int32))
                else:
                    self._FUNC_MAP[(value.shape[0], "f")](loc, 1, value.astype(np.float32))
            else:
                self._FUNC_MAP[(value.shape[0], value.shape[1])](loc, 1, GL.GL_TRUE, value)
        elif isinstance(value, float):
            GL.glUniform1f(loc, value)
        elif isinstance(value, (bool, int)):   # (pyrender tests int first: a bool is set as an int too)
            (GL.glUniform1ui if unsigned else GL.glUniform1i)(loc, int(value))
        else:
            return
    except Exception:
        return
    last[name] = key


_Program.set_uniform = _set_uniform


class msaa_samples:
    """Context manager: framebuffers pyrender creates inside use `n` samples (0 = off)."""

    def __init__(self, n: int):
        self.n = int(n)

    def __enter__(self):
        self._prev = getattr(_samples, "value", None)
        _samples.value = self.n

    def __exit__(self, *exc):
        if self._prev is None:
            del _samples.value
        else:
            _samples.value = self._prev


_live = 0  # open contexts created by offscreen(), all on the one default EGL display


def offscreen(width: int, height: int) -> "pyrender.OffscreenRenderer":
    """Create an offscreen renderer (width, height in pixels), or raise
    :class:`RenderUnavailable` with the platform and the underlying error."""
    global _live
    try:
        r = pyrender.OffscreenRenderer(int(width), int(height))
        _live += 1
        return r
    except Exception as exc:  # PyOpenGL/EGL raise many kinds; all mean "no GL here"
        platform = os.environ.get("PYOPENGL_PLATFORM")
        raise RenderUnavailable(
            f"cannot create an offscreen GL context (PYOPENGL_PLATFORM={platform!r}): "
            f"{type(exc).__name__}: {exc}. Needs EGL (Mesa libegl1 + libgl1-mesa-dri) "
            "and PYOPENGL_PLATFORM unset or 'egl'."
        ) from exc


def release(r: "pyrender.OffscreenRenderer") -> None:
    """Free an offscreen renderer from :func:`offscreen`: its GL objects and its
    context; the EGL display too, but only if no other context of ours uses it."""
    global _live
    _live = max(0, _live - 1)
    platform = getattr(r, "_platform", None)
    if _live == 0 or platform is None or not hasattr(platform, "_egl_display"):
        r.delete()
        return
    from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglDestroyContext, eglMakeCurrent

    platform.make_current()
    r._renderer.delete()
    eglMakeCurrent(platform._egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)
    eglDestroyContext(platform._egl_display, platform._egl_context)
    platform._egl_context = platform._egl_display = None
    r._renderer = r._platform = None


def colour_only(r: "pyrender.OffscreenRenderer", samples: int) -> None:
    """Make `r.render(...)` return (color (H, W, 3) uint8, None): no depth readback.
    `samples` must be the sample count its framebuffer is (or will be) made with."""
    import types

    from OpenGL import GL

    def read(self, scene, flags):
        width, height = self._main_fb_dims
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb_ms)
        if samples > 0:  # resolve the multisampled buffer first
            GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
            GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
            GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)  # rows of any width, unpadded
        buf = GL.glReadPixels(0, 0, width, height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        return np.frombuffer(buf, dtype=np.uint8).reshape(height, width, 3)[::-1], None

    r._renderer._read_main_framebuffer = types.MethodType(read, r._renderer)


class _LambertPrograms(pyrender.shader_program.ShaderProgramCache):
    """pyrender's program cache with ctroad's Lambert program for its mesh program:
    every other program (depth, shadow maps, text) is pyrender's own."""

    def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
        if vertex_shader == "mesh.vert" and fragment_shader == "mesh.frag" and geometry_shader is None:
            # an absolute path: os.path.join(shader_dir, path) is the path itself
            vertex_shader = os.path.join(_SHADERS, "lambert.vert")
            fragment_shader = os.path.join(_SHADERS, "lambert.frag")
        return super().get_program(vertex_shader, fragment_shader, geometry_shader, defines)


def lambert_shading(r: "pyrender.OffscreenRenderer") -> None:
    """Make `r` draw meshes with ctroad's Lambert program (the base colour, vertex
    colours and base-colour texture, lit by the ambient and directional lights; no
    specular light, no shadows) instead of pyrender's physically based one."""
    old = r._renderer._program_cache
    r._renderer._program_cache = _LambertPrograms()
    old.clear()
