"""The offscreen renderer: a pass test's scene and avatar seen by a chase camera.

    with Renderer(load_scene("A"), width=640, height=480) as r:
        image = r.render(frame)          # (480, 640, 3) uint8, frame: ShownFrame

All geometry is built once in the constructor (no GL there); :meth:`open`
creates the EGL context, :meth:`render` only moves nodes, flips a few visibility
flags (each coloured part has a red twin for collisions) and draws. Rendering
must happen in the process (and thread) that opened the renderer; never fork
after :meth:`open`.
"""
from __future__ import annotations

import math
from typing import Mapping, Sequence

import numpy as np
import trimesh

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Skeleton, load_skeleton
from ctroad.collision.checker import CollisionChecker
from ctroad.playback.loop import ShownFrame
from ctroad.render.camera import ChaseCamera, look_at
from ctroad.render.errors import RenderSettingsError
from ctroad.render.geometry import body_parts, finish_line, ground_tiles, lane_frame, obstacle_mesh
from ctroad.render.gl import SHADINGS, colour_only, lambert_shading, msaa_samples, offscreen, pyrender, release
from ctroad.render.lean_pass import lean_forward_pass
from ctroad.render.overlay import draw_overlay
from ctroad.render.palette import COLOURS, part_colour as _part_colour
from ctroad.scene.model import Scene
from ctroad.units import NS

GHOST_ALPHA = 0.3


def _material(name: str, ghost: bool = False) -> "pyrender.MetallicRoughnessMaterial":
    rgba = COLOURS[name][:3] + ((GHOST_ALPHA,) if ghost else (1.0,))
    return pyrender.MetallicRoughnessMaterial(baseColorFactor=rgba, metallicFactor=0.0, roughnessFactor=0.85,
                                              alphaMode="BLEND" if ghost else "OPAQUE")


def _segment_hits_box(a: np.ndarray, b: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> bool:
    """Does the segment a-b (3,) meet the axis-aligned box [lo, hi]? (slab test)"""
    d = b - a
    t0, t1 = 0.0, 1.0
    for k in range(3):
        if abs(d[k]) < 1e-12:
            if a[k] < lo[k] or a[k] > hi[k]:
                return False
            continue
        u, v = (lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
        if t0 > t1:
            return False
    return True


def _skin_colours(skeleton: Skeleton) -> np.ndarray:
    """(V, 4) uint8 vertex colours of a skin, by the joint that moves each vertex most:
    head and hands skin, legs trousers, feet shoes, the rest the shirt."""
    skin = skeleton.skin
    joint = np.array(skin.joints)[skin.index[np.arange(len(skin.index)), np.argmax(skin.weights, axis=1)]]
    legs = set(skeleton.groups.get("legs", ()))
    names = []
    for j in skin.joints:
        jt = skeleton.joints[j]
        if j == "skullbase" or j.endswith("_wrist"):
            names.append("skin")
        elif j.endswith("_ankle"):
            names.append("shoes")
        elif j == "humanoid_root" or any(d in legs for d in jt.dofs):
            names.append("trousers")
        else:
            names.append("shirt")
    table = {j: (np.array(COLOURS[c]) * 255).astype(np.uint8) for j, c in zip(skin.joints, names)}
    return np.stack([table[j] for j in joint])


class RendererClosed(RuntimeError):
    """render() was called on a Renderer that is not open."""


class Renderer:
    """Draws :class:`ShownFrame` s of one scene.

    width, height: pixels. msaa: 4x multisampling (off by default: ~30 % cheaper on
    llvmpipe, see benchmarks/render_bench.py). shadows: directional shadow map (off
    by default, nearly doubles the cost). shading: ``"pbr"`` (pyrender's physically
    based program) or ``"lambert"`` (diffuse light only, about a third of its cost per
    pixel on llvmpipe; no shadows). overlay: the text overlay. show_avatar: a
    public attribute, may be changed between frames. ``last_contacts`` holds the
    contacts of the last rendered frame; ``camera`` the :class:`ChaseCamera`.
    """

    def __init__(self, scene: Scene, skeleton: Skeleton | None = None, *, width: int = 640, height: int = 480,
                 msaa: bool = False, shadows: bool = False, shading: str = "pbr", overlay: bool = True,
                 show_avatar: bool = True,
                 camera: ChaseCamera | None = None, checker: CollisionChecker | None = None,
                 others: Sequence[str] = ()):
        if width < 8 or height < 8:
            raise RenderSettingsError(f"expected width and height >= 8 pixels, got {width}x{height}")
        if shading not in SHADINGS:
            raise RenderSettingsError(f"expected shading to be one of {', '.join(SHADINGS)}, got {shading!r}")
        if shading == "lambert" and shadows:
            raise RenderSettingsError("shadows need the physically based shading (shading='pbr')")
        self.shading = shading
        self.scene = scene
        self.skeleton = skeleton or load_skeleton()
        self.width, self.height = int(width), int(height)
        self.msaa, self.shadows, self.overlay, self.show_avatar = bool(msaa), bool(shadows), overlay, show_avatar
        self._samples = 4 if self.msaa else 0
        self.camera = camera or ChaseCamera()
        self.checker = checker or CollisionChecker(self.skeleton, scene)
        self.kin = Kinematics(self.skeleton)
        self.others = tuple(others)
        self.last_contacts: list = []
        self._gl = None
        self._build()

    # -- scene graph, built once -----------------------------------------------------------
    def _build(self) -> None:
        s = pyrender.Scene(bg_color=COLOURS["sky"], ambient_light=(0.35, 0.35, 0.38))
        self._pr = s
        lane = lane_frame(self.scene)
        light, dark = ground_tiles(self.scene)
        s.add(pyrender.Mesh.from_trimesh(light, material=_material("floor_light"), smooth=False), pose=lane)
        s.add(pyrender.Mesh.from_trimesh(dark, material=_material("floor_dark"), smooth=False), pose=lane)
        s.add(pyrender.Mesh.from_trimesh(finish_line(self.scene), material=_material("finish"), smooth=False),
              pose=lane)
        # Each coloured thing is a pair of meshes (normal, red) and one of them is
        # visible: swapping a material in place is not something pyrender supports.
        self._obstacles: dict[str, tuple] = {}
        self._moving_nodes: list[tuple] = []    # (obstacle, its nodes): posed at each frame's time
        for ob in self.scene.obstacles:
            tm = obstacle_mesh(ob)
            smooth = ob.kind == "cylinder"
            # (normal, red, normal see-through, red see-through): an obstacle between
            # the chase camera and the avatar (a beam it walks under) is drawn
            # see-through so the avatar stays in view.
            variants = tuple(pyrender.Mesh.from_trimesh(tm, material=_material(c, ghost), smooth=smooth)
                             for ghost in (False, True) for c in (ob.kind, "collision"))
            nodes = []
            for m in variants:
                m.is_visible = m is variants[0]
                nodes.append(s.add(m, pose=ob.pose))
            corners = ob.corners_local()
            self._obstacles[ob.name] = (variants, np.linalg.inv(ob.pose), corners.min(0), corners.max(0))
            if ob.motion is not None:
                self._moving_nodes.append((ob, nodes))
        self._sight_joints = [j for j in ("skullbase", "humanoid_root", "l_ankle", "r_ankle") if j in self.skeleton.joints]
        # An imported character's skin is drawn itself, deformed at every frame (linear
        # blend skinning); its collision shapes are drawn only when red, over it.
        self._skin = self.skeleton.skin
        self._skin_node = None
        if self._skin is not None:
            self._skin_colours = _skin_colours(self.skeleton)
            self._skin_material = pyrender.MetallicRoughnessMaterial(baseColorFactor=(1.0, 1.0, 1.0, 1.0),
                                                                     metallicFactor=0.0, roughnessFactor=0.85)
        self._parts = body_parts(self.skeleton)
        self._part_nodes = []
        # Drawn as its collision shapes unless it has a look of its own (a skin, visuals).
        self._by_shapes = self._skin is None and not self.skeleton.visuals
        for part in self._parts:
            material = _material(_part_colour(part.name)) if part.rgba is None else \
                pyrender.MetallicRoughnessMaterial(baseColorFactor=tuple(part.rgba), metallicFactor=0.0,
                                                   roughnessFactor=0.85)
            meshes = [pyrender.Mesh.from_trimesh(part.mesh, material=material, smooth=part.smooth)]
            if part.shape is not None:  # only collision shapes can turn red
                meshes.append(pyrender.Mesh.from_trimesh(part.mesh, material=_material("collision"),
                                                         smooth=part.smooth))
                meshes[1].is_visible = False
            self._part_nodes.append((part, meshes, [s.add(m) for m in meshes]))
        # Other avatars: the same body, another shirt; drawn where their frames say.
        self._other_nodes: dict[str, list] = {}
        # (A skinned character's others are drawn as its shapes; one with visuals, as those.)
        other_parts = [part for part in self._parts if part.shape is None or not self.skeleton.visuals]
        for name in self.others:
            nodes = []
            for part in other_parts:
                colour = _part_colour(part.name)
                colour = "other_shirt" if colour == "shirt" else colour
                m = pyrender.Mesh.from_trimesh(part.mesh, material=_material(colour), smooth=part.smooth)
                m.is_visible = False
                nodes.append((part, m, s.add(m)))
            self._other_nodes[name] = nodes
        # Sun from above, behind-left of the start heading; directional lights shine
        # along their node's -z.
        yaw = float(self.scene.start[2])
        sun = pyrender.DirectionalLight(color=np.ones(3), intensity=2.6)
        d = np.array([0.35 * math.cos(yaw) - 0.5 * math.sin(yaw), -1.0, -0.35 * math.sin(yaw) - 0.5 * math.cos(yaw)])
        s.add(sun, pose=look_at(np.zeros(3) - d, np.zeros(3), up=np.array([0.0, 0.0, 1.0])))
        cam = pyrender.PerspectiveCamera(yfov=self.camera.yfov_rad, aspectRatio=self.width / self.height,
                                         znear=0.05, zfar=80.0)
        self._cam_node = s.add(cam, pose=np.eye(4))

    # -- GL lifetime -------------------------------------------------------------------------
    @property
    def is_open(self) -> bool:
        return self._gl is not None

    def open(self) -> "Renderer":
        """Create the offscreen GL context (EGL). Raises RenderUnavailable if it cannot."""
        if self._gl is None:
            self._gl = offscreen(self.width, self.height)
            colour_only(self._gl, self._samples)
            if self.shading == "lambert":
                lambert_shading(self._gl)
                lean_forward_pass(self._gl)
        return self

    def close(self) -> None:
        """Free the GL context and everything uploaded to it; the renderer may be reopened."""
        if self._gl is not None:
            gl, self._gl = self._gl, None
            release(gl)

    def __enter__(self) -> "Renderer":
        return self.open()

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):  # a forgotten close() should not leak a context
        try:
            self.close()
        except Exception:
            pass

    # -- per frame ---------------------------------------------------------------------------
    def pose(self, frame: ShownFrame, others: Mapping[str, np.ndarray] | None = None) -> None:
        """Move the avatar, colour contacts red and move the camera for `frame` (no GL);
        `others`: each other avatar's configuration now (one named at construction and
        missing here is not drawn)."""
        q = np.asarray(frame.q, float)
        # The frame's own flag decides; contacts only say *what* to colour. (With the
        # playback guard on, a colliding sample is not shown, so its shown q may
        # have no contacts: then only the overlay's tag says so.)
        t = frame.time_ns / 1e9
        self.last_contacts = self.checker.at(t).contacts(q) if frame.colliding else []
        for ob, nodes in self._moving_nodes:
            pose = ob.pose_at(t)
            for n in nodes:
                self._pr.set_pose(n, pose)
            variants, _, lo, hi = self._obstacles[ob.name]
            self._obstacles[ob.name] = (variants, np.linalg.inv(pose), lo, hi)
        red_shapes = {c.shape for c in self.last_contacts} | {c.other[5:] for c in self.last_contacts
                                                              if c.other.startswith("self:")}
        red_obstacles = {c.other for c in self.last_contacts}
        world = self.kin.world(q[None])
        root = q[self.skeleton.group_slice("root")]
        cam_pose = self.camera.update(frame.time_ns, root[0], root[1], root[2])
        self._pr.set_pose(self._cam_node, cam_pose)
        eye = cam_pose[:3, 3]
        # Lines of sight to the head, the hips and the feet decide what occludes the avatar.
        sights = [world[j][0][:3, 3] for j in self._sight_joints] if self.show_avatar else []
        for name, (variants, inv_pose, lo, hi) in self._obstacles.items():
            occludes = any(_segment_hits_box(inv_pose[:3, :3] @ eye + inv_pose[:3, 3],
                                             inv_pose[:3, :3] @ p + inv_pose[:3, 3], lo, hi) for p in sights)
            shown = 2 * occludes + (name in red_obstacles)
            for i, m in enumerate(variants):
                m.is_visible = i == shown
        for part, meshes, nodes in self._part_nodes:
            pose = world[part.joint][0] @ part.local
            is_red = part.shape in red_shapes
            own_look = part.shape is None or self._by_shapes
            for i, (m, n) in enumerate(zip(meshes, nodes)):
                m.is_visible = self.show_avatar and (i == 1) == is_red and (own_look or is_red)
                self._pr.set_pose(n, pose)
        if self._skin is not None:
            self._pose_skin(world)
        others = others or {}
        for name, nodes in self._other_nodes.items():
            q_other = others.get(name)
            other_world = self.kin.world(np.asarray(q_other, float)[None]) if q_other is not None else None
            for part, m, n in nodes:
                m.is_visible = other_world is not None
                if other_world is not None:
                    self._pr.set_pose(n, other_world[part.joint][0] @ part.local)

    def _pose_skin(self, world: dict) -> None:
        """The skinned mesh at this frame: a new mesh each frame (pyrender uploads it and
        frees the last one's buffers)."""
        if self._skin_node is not None:
            self._pr.remove_node(self._skin_node)
            self._skin_node = None
        if not self.show_avatar:
            return
        vertices = self._skin.deform({j: m[0] for j, m in world.items()})
        normals = trimesh.Trimesh(vertices, self._skin.faces, process=False).vertex_normals
        primitive = pyrender.Primitive(positions=vertices, normals=normals, indices=self._skin.faces,
                                       color_0=self._skin_colours, material=self._skin_material)
        self._skin_node = self._pr.add(pyrender.Mesh([primitive]))

    def render(self, frame: ShownFrame, others: Mapping[str, np.ndarray] | None = None) -> np.ndarray:
        """Draw `frame` (and the other avatars at `others`) -> (height, width, 3) uint8
        RGB, overlay included if enabled."""
        if self._gl is None:
            raise RendererClosed("Renderer is not open: call open() or use it as a context manager")
        self.pose(frame, others)
        flags = pyrender.RenderFlags.SHADOWS_DIRECTIONAL if self.shadows else pyrender.RenderFlags.NONE
        with msaa_samples(self._samples):
            color, _depth = self._gl.render(self._pr, flags=flags)
        if self.overlay:
            color = draw_overlay(color, time_s=frame.time_ns / NS, queue_length=frame.queue_length,
                                 flow=getattr(frame.flow, "value", str(frame.flow)), colliding=frame.colliding,
                                 distance_m=frame.distance)
        return np.ascontiguousarray(color)
