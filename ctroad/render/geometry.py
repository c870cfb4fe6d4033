"""Triangle meshes for what the renderer draws, built once (trimesh, no GL).

Everything is built in its own frame so that per frame only node poses change:
a body part's mesh is in its shape frame (capsules along z, as in
:class:`ctroad.avatar.skeleton.Shape`), an obstacle's in its obstacle frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ctroad.avatar.skeleton import Shape, Skeleton
from ctroad.avatar.walk_cycle import leg_segments
from ctroad.collision.checker import NOT_A_BODY_PART
from ctroad.scene.model import Scene
from ctroad.scene.obstacle import Obstacle

FOOT_SIZE = np.array([0.10, 0.06, 0.24])  # m (x, y, z) box under each ankle


@dataclass(frozen=True)
class Part:
    """One drawn body part: `mesh` in a frame that is `local` (4, 4) in `joint`'s
    frame. `shape` is the collision shape's name (None for drawn-only parts)."""

    name: str
    joint: str
    local: np.ndarray
    mesh: trimesh.Trimesh
    shape: str | None
    smooth: bool
    rgba: tuple | None = None     # its own colour (an imported humanoid's visual's)


def shape_mesh(shape: Shape) -> trimesh.Trimesh:
    """A collision shape as triangles, in the shape's own frame."""
    if shape.kind == "box":
        return trimesh.creation.box(extents=shape.size)
    if shape.kind == "capsule":
        return trimesh.creation.capsule(height=shape.length, radius=shape.radius, count=[16, 16])
    return trimesh.creation.icosphere(subdivisions=2, radius=shape.radius)


def visual_mesh(visual) -> trimesh.Trimesh:
    """An imported humanoid's visual (:class:`ctroad.avatar.urdf.Visual`) as triangles,
    in its own frame."""
    if visual.kind == "mesh":
        mesh = trimesh.load(visual.mesh, force="mesh")
        mesh.apply_scale(visual.mesh_scale)
        return mesh
    if visual.kind == "cylinder":
        return trimesh.creation.cylinder(radius=visual.radius, height=visual.length, sections=24)
    if visual.kind == "box":
        return trimesh.creation.box(extents=visual.size)
    if visual.kind == "capsule":
        return trimesh.creation.capsule(height=visual.length, radius=visual.radius, count=[16, 16])
    return trimesh.creation.icosphere(subdivisions=2, radius=visual.radius)


def body_parts(skeleton: Skeleton) -> list[Part]:
    """The avatar's collision shapes (minus swept volumes such as `stride`), plus a
    capsule for every leg segment and a box for each foot (an imported humanoid: its
    own leg shapes; one with visual geometry: that, its shapes only for red)."""
    parts = [Part(s.name, s.joint, s.local, shape_mesh(s), s.name, s.kind != "box")
             for s in skeleton.shapes.values() if s.name not in NOT_A_BODY_PART]
    if skeleton.visuals:        # an imported humanoid's own look, legs included
        return parts + [Part(f"visual:{v.name}", v.joint, v.local, visual_mesh(v), None, v.kind != "box", v.rgba)
                        for v in skeleton.visuals]
    if skeleton.leg_shapes:     # an imported humanoid's own legs and feet
        return parts + [Part(f"{'foot' if s.kind == 'box' else 'leg'}:{s.name}", s.joint, s.local, shape_mesh(s),
                             None, s.kind != "box") for s in skeleton.leg_shapes]
    legs = leg_segments(skeleton)
    for leg in legs:
        mesh = trimesh.creation.capsule(height=leg.length, radius=leg.radius, count=[16, 16])
        parts.append(Part(leg.name, leg.joint, leg.local, mesh, None, True))
    # A foot under each ankle (a leg joint's child that has no children).
    parents = {j.parent for j in skeleton.joints.values()}
    leg_joints = {leg.joint for leg in legs}
    for ankle in skeleton.joints.values():
        if ankle.parent in leg_joints and ankle.name not in parents:
            foot = np.eye(4)
            # Sole on the floor when standing (the ankle is 4 cm up), toes forward.
            foot[:3, 3] = [0.0, FOOT_SIZE[1] / 2 - 0.04, 0.05]
            parts.append(Part(f"foot:{ankle.name}", ankle.name, foot,
                              trimesh.creation.box(extents=FOOT_SIZE), None, False))
    return parts


def obstacle_mesh(obstacle: Obstacle) -> trimesh.Trimesh:
    """An obstacle as triangles, in the obstacle's own frame (cylinder axis z)."""
    if obstacle.kind == "box":
        return trimesh.creation.box(extents=obstacle.size)
    if obstacle.kind == "cylinder":
        return trimesh.creation.cylinder(radius=obstacle.radius, height=obstacle.height, sections=32)
    return trimesh.Trimesh(vertices=obstacle.vertices, faces=obstacle.faces, process=False)


def lane_frame(scene: Scene) -> np.ndarray:
    """(4, 4) frame at the start on the ground, its +z along the start heading."""
    yaw = float(scene.start[2])
    m = np.eye(4)
    m[:3, :3] = [[np.cos(yaw), 0, np.sin(yaw)], [0, 1, 0], [-np.sin(yaw), 0, np.cos(yaw)]]
    m[0, 3], m[2, 3] = scene.start[0], scene.start[1]
    return m


def _in_lane_frame(scene: Scene, xz: np.ndarray) -> np.ndarray:
    """World ground points (m, 2) as (lateral x, along z) in the lane frame."""
    yaw = float(scene.start[2])
    rel = np.asarray(xz, float) - scene.start[:2]
    ahead, left = np.array([np.sin(yaw), np.cos(yaw)]), np.array([np.cos(yaw), -np.sin(yaw)])
    return np.column_stack([rel @ left, rel @ ahead])


def ground_tiles(scene: Scene, tile: float = 1.0, half_width: float = 8.0,
                 behind: float = 8.0, beyond: float = 10.0) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Two meshes (light and dark squares) of a checkerboard floor at y = 0, in the
    lane frame (:func:`lane_frame`), covering the course (straight ahead, or the
    route's bounding box) with margins. The checker pattern is there so that motion
    reads in the video even where no obstacle is in view."""
    if scene.route is None:
        lo, hi = np.array([0.0, 0.0]), np.array([0.0, scene.finish_distance])
    else:
        course = _in_lane_frame(scene, scene.route.polyline(step=0.25))
        lo, hi = course.min(axis=0), course.max(axis=0)
    xs = np.arange(np.floor(lo[0]) - half_width, hi[0] + half_width, tile)
    zs = np.arange(np.floor(lo[1]) - behind, hi[1] + beyond, tile)
    quads = [[], []]
    for i, x in enumerate(xs):
        for j, z in enumerate(zs):
            quads[(i + j) % 2].append((x, z))
    out = []
    for cells in quads:
        cells = np.array(cells)
        corners = np.array([[0, 0], [tile, 0], [tile, tile], [0, tile]])
        v2 = (cells[:, None, :] + corners[None]).reshape(-1, 2)
        vertices = np.column_stack([v2[:, 0], np.zeros(len(v2)), v2[:, 1]])
        base = 4 * np.arange(len(cells))[:, None]
        # Wound so the normals point up (+y).
        faces = np.concatenate([base + [0, 2, 1], base + [0, 3, 2]])
        out.append(trimesh.Trimesh(vertices=vertices, faces=faces, process=False))
    return out[0], out[1]


def finish_line(scene: Scene, width: float = 6.0, depth: float = 0.12) -> trimesh.Trimesh:
    """A flat strip across the course at the finish line, in the lane frame, raised
    5 mm above the floor so it does not z-fight with it."""
    strip = trimesh.creation.box(extents=[width, 0.01, depth])
    if scene.route is None:
        strip.apply_translation([0.0, 0.0, scene.finish_distance])
        return strip
    point, yaw = scene.finish_pose()
    (x, z), = _in_lane_frame(scene, point[None])
    turn = yaw - float(scene.start[2])
    strip.apply_transform(trimesh.transformations.rotation_matrix(turn, [0, 1, 0]))
    strip.apply_translation([x, 0.0, z])
    return strip
