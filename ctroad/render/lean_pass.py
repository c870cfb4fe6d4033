"""A forward pass for the Lambert program that sets per frame what is the same for the frame.

pyrender's forward pass, for every primitive it draws, looks its program up again
(building the program's defines anew), sets the view, the projection and every
light, and sets the blending, culling, polygon mode and point size state; it sorts
every mesh node of the scene, visible or not, by its distance to the camera. The
live view's Lambert program draws some two dozen primitives a frame from one or
two programs, so most of that is the same call with the same value: with the
uniform cache of :mod:`ctroad.render.gl` it costs no GL work, but it is ~8 ms of
Python a 640x480 frame, as much as llvmpipe's rasterising.

:func:`lean_forward_pass` gives an offscreen renderer that draws with the Lambert
program a pass that draws the same primitives in the same order with the same
uniforms, but sets the camera and the lights once per program a frame, the GL
state only when it changes, and finds a primitive's program once per kind of
primitive (its vertex buffers and textures). The pictures are the same, pixel for
pixel (tests/render/test_scene_view.py compares them). A pass with other flags
(shadows, segmentation, depth only, wireframe) is pyrender's own.
"""
from __future__ import annotations

import ctypes
import types

import numpy as np

from ctroad.render.gl import pyrender

__all__ = ["lean_forward_pass"]

_RF = pyrender.RenderFlags
# Flags the lean pass does not draw: pyrender's pass draws them.
_NOT_LEAN = (_RF.SEG | _RF.DEPTH_ONLY | _RF.FLAT | _RF.ALL_WIREFRAME | _RF.FLIP_WIREFRAME | _RF.SKIP_CULL_FACES
             | _RF.SHADOWS_DIRECTIONAL | _RF.SHADOWS_SPOT | _RF.SHADOWS_POINT | _RF.VERTEX_NORMALS
             | _RF.FACE_NORMALS)


def _lean_pass(self, scene, flags, seg_node_map=None):
    """The Lambert program's forward pass (a method of pyrender's Renderer)."""
    if flags & _NOT_LEAN:
        return self._full_forward_pass(scene, flags, seg_node_map=seg_node_map)
    from OpenGL import GL
    from pyrender.constants import GLTF, ProgramFlags, TexFlags

    self._configure_forward_pass_viewport(flags)
    GL.glClearColor(*scene.bg_color)
    GL.glClear(GL.GL_COLOR_BUFFER_BIT | GL.GL_DEPTH_BUFFER_BIT)
    GL.glEnable(GL.GL_MULTISAMPLE)
    GL.glEnable(GL.GL_BLEND)
    GL.glDisable(GL.GL_PROGRAM_POINT_SIZE)
    V, P = self._get_camera_matrices(scene)
    cam = scene.get_pose(scene.main_camera_node)[:3, 3]

    # Visible mesh nodes in pyrender's order: the opaque ones, then the transparent
    # ones, each farthest from the camera first (a stable sort of the visible nodes
    # keeps the order pyrender's sort of all of them gives them).
    drawn = []
    for node in scene.mesh_nodes:
        if node.mesh.is_visible:
            pose = scene.get_pose(node)
            drawn.append((node.mesh.is_transparent, -float(np.linalg.norm(pose[:3, 3] - cam)), node, pose))
    solid = sorted((d for d in drawn if not d[0]), key=lambda d: d[1])
    clear = sorted((d for d in drawn if d[0]), key=lambda d: d[1])

    max_lights = self._compute_max_n_lights(flags)
    directional = [n for n in scene.light_nodes if isinstance(n.light, pyrender.DirectionalLight)]
    directional = directional[:max_lights[0]]
    programs = self.__dict__.setdefault("_lean_programs", {})
    state = {}
    program = None
    for _, _, node, pose in solid + clear:
        for primitive in node.mesh.primitives:
            material = primitive.material
            kind = (primitive.buf_flags, material.tex_flags, type(material))
            p = programs.get(kind)
            if p is None or not p._in_context():
                p = programs[kind] = self._get_primitive_program(primitive, flags, ProgramFlags.USE_MATERIAL)
            if p is not program:
                program = p
                program._bind()
                program.set_uniform("V", V)
                program.set_uniform("P", P)
                program.set_uniform("ambient_light", scene.ambient_light)
                program.set_uniform("n_directional_lights", len(directional))
                for i, n in enumerate(directional):
                    b = f"directional_lights[{i}]."
                    program.set_uniform(b + "direction", -scene.get_pose(n)[:3, 2])
                    program.set_uniform(b + "color", n.light.color)
                    program.set_uniform(b + "intensity", n.light.intensity)
            program.set_uniform("M", pose)
            GL.glBindVertexArray(primitive._vaid)
            if material.tex_flags & TexFlags.BASE_COLOR:
                self._bind_texture(material.baseColorTexture, "material.base_color_texture", program)
            program.set_uniform("material.base_color_factor", material.baseColorFactor)
            _state(state, _blend, material.alphaMode == "BLEND")
            _state(state, _wireframe, bool(material.wireframe))
            _state(state, _cull, not material.doubleSided)
            points = primitive.mode == GLTF.POINTS
            _state(state, _point_size, points)
            if points:
                GL.glPointSize(self.point_size)
            instances = 1 if primitive.poses is None else len(primitive.poses)
            if primitive.indices is not None:
                GL.glDrawElementsInstanced(primitive.mode, primitive.indices.size, GL.GL_UNSIGNED_INT,
                                           ctypes.c_void_p(0), instances)
            else:
                GL.glDrawArraysInstanced(primitive.mode, 0, len(primitive.positions), instances)
            self._reset_active_textures()
    GL.glBindVertexArray(0)
    GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_FILL)
    if program is not None:
        program._unbind()
    GL.glFlush()
    if flags & _RF.OFFSCREEN:
        return self._read_main_framebuffer(scene, flags)
    return None


def _state(state: dict, apply, value: bool) -> None:
    """Set a piece of GL state (`apply` sets it) only when it is not already `value`
    in this pass."""
    if state.get(apply) is not value:
        apply(value)
        state[apply] = value


def _blend(on: bool) -> None:
    from OpenGL import GL

    if on:
        GL.glBlendFunc(GL.GL_SRC_ALPHA, GL.GL_ONE_MINUS_SRC_ALPHA)
    else:
        GL.glBlendFunc(GL.GL_ONE, GL.GL_ZERO)


def _wireframe(on: bool) -> None:
    from OpenGL import GL

    GL.glPolygonMode(GL.GL_FRONT_AND_BACK, GL.GL_LINE if on else GL.GL_FILL)


def _cull(on: bool) -> None:
    from OpenGL import GL

    if on:
        GL.glEnable(GL.GL_CULL_FACE)
        GL.glCullFace(GL.GL_BACK)
    else:
        GL.glDisable(GL.GL_CULL_FACE)


def _point_size(on: bool) -> None:
    from OpenGL import GL

    (GL.glEnable if on else GL.glDisable)(GL.GL_PROGRAM_POINT_SIZE)


def lean_forward_pass(r: "pyrender.OffscreenRenderer", on: bool = True) -> None:
    """Make `r` (whose mesh program is the Lambert one, see
    :func:`ctroad.render.gl.lambert_shading`) draw with the lean pass, or (`on`
    false) with pyrender's again."""
    renderer = r._renderer
    if "_full_forward_pass" not in renderer.__dict__:
        renderer._full_forward_pass = renderer._forward_pass
    renderer._forward_pass = types.MethodType(_lean_pass, renderer) if on else renderer._full_forward_pass
