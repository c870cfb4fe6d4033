"""A scene seen from above, as a PNG figure (matplotlib, Agg, no pyplot state).

Drawn as a true top view: the start heading points up the page and the avatar's
left (+x at yaw 0) is on the page's left, so the x axis runs right to left.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from ctroad.avatar.skeleton import Skeleton, load_skeleton
from ctroad.scene.model import Scene
from ctroad.scene.obstacle import Obstacle

_FILL = {"box": "#6189c7", "cylinder": "#4da88c", "mesh": "#9e99b3"}


def _turn(o, a, b) -> float:
    """z of the cross product (a - o) x (b - o): > 0 for a left turn."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of (n, 2) points, counter-clockwise (Andrew's monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 9))))
    if len(pts) < 3:
        return np.array(pts)

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def footprint(obstacle: Obstacle) -> tuple[np.ndarray, float, float]:
    """(hull (m, 2) of world (x, z) points, lowest y, highest y) in metres."""
    if obstacle.kind == "cylinder":
        a = np.linspace(0, 2 * np.pi, 48, endpoint=False)
        ring = np.column_stack([obstacle.radius * np.cos(a), obstacle.radius * np.sin(a), np.zeros_like(a)])
        local = np.concatenate([ring + [0, 0, -obstacle.height / 2], ring + [0, 0, obstacle.height / 2]])
    else:
        local = obstacle.corners_local()
    world = local @ obstacle.pose[:3, :3].T + obstacle.pose[:3, 3]
    return _hull(world[:, [0, 2]]), float(world[:, 1].min()), float(world[:, 1].max())


def torso_half_width(skeleton: Skeleton) -> float:
    """Half the sideways (x) extent (m) of what the global planner keeps clear: the
    root group's shapes and the upright torso."""
    names = [s for s, g in skeleton.shape_group.items() if g == "root"] + ["torso"]
    half = 0.0
    for name in names:
        s = skeleton.shapes.get(name)
        if s is None:
            continue
        ext = s.size[0] / 2 if s.kind == "box" else s.radius + (s.length / 2 if s.kind == "capsule" else 0.0)
        half = max(half, abs(s.local[0, 3]) + ext)
    return half


def draw_top_view(scene: Scene, path: str | Path, *, skeleton: Skeleton | None = None, dpi: int = 120) -> Path:
    """Draw `scene` from above and save it as a PNG at `path` (its folder must exist)."""
    path = Path(path)
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: the folder {path.parent} does not exist")
    skeleton = skeleton or load_skeleton()
    fig = Figure(figsize=(5.0, 7.0), dpi=dpi)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    start, heading = scene.start[:2], scene.heading
    side = np.array([heading[1], -heading[0]])  # the avatar's left in (x, z)
    end = start + heading * (scene.finish_distance + 0.5)
    half = torso_half_width(skeleton)
    if scene.route is None:
        course = np.array([start, end])
        normals = np.broadcast_to(side, (2, 2))
    else:
        s = np.linspace(0.0, scene.route.length + 0.5, 200)
        course, yaw, _ = scene.route.frame(s)
        normals = np.column_stack([np.cos(yaw), -np.sin(yaw)])
        end = course[-1]
    for sign in (-1, 1):
        edge = course + sign * half * normals
        ax.plot(edge[:, 0], edge[:, 1], "--", color="0.35", lw=1,
                label=f"torso footprint ({2 * half:.2f} m)" if sign > 0 else None)
    for ob in scene.obstacles:
        hull, lo, hi = footprint(ob)
        hanging = lo > 0.05
        ax.add_patch(Polygon(hull, closed=True, facecolor=_FILL[ob.kind], edgecolor="k", lw=0.8,
                             alpha=0.45 if hanging else 0.85, hatch="//" if hanging else None))
        c = hull.mean(axis=0)
        # Label outside the footprint, on the obstacle's side of the path (page
        # left is +x): away from the dashed lines and the other labels.
        left = np.dot(c - start, side) >= 0
        edge = start + side * ((hull - start) @ side).max() if left else start + side * ((hull - start) @ side).min()
        anchor = edge + heading * np.dot(c - start, heading)
        text = anchor + side * (0.35 if left else -0.35)
        ax.annotate(f"{ob.name}\ny {lo:.2f}–{hi:.2f} m", anchor, xytext=text, fontsize=7, va="center",
                    ha="right" if left == (side[0] >= 0) else "left",
                    arrowprops=dict(arrowstyle="-", color="0.4", lw=0.6))
    finish, finish_yaw = scene.finish_pose()
    across = np.array([np.cos(finish_yaw), -np.sin(finish_yaw)])
    f0, f1 = finish + 1.2 * across, finish - 1.2 * across
    ax.plot([f0[0], f1[0]], [f0[1], f1[1]], color="#d4a800", lw=3, label=f"finish ({scene.finish_distance:.3g} m)")
    ax.plot(*start, "o", color="k", ms=6, label="start")
    ax.annotate("", start + 0.8 * heading, start, arrowprops=dict(arrowstyle="-|>", color="k", lw=1.5))
    ax.set_aspect("equal")
    ax.invert_xaxis()  # top view: +x (the avatar's left) on the left
    pts = np.concatenate([course, np.array([start, end, f0, f1])] + [footprint(o)[0] for o in scene.obstacles])
    lo, hi = pts.min(axis=0) - 0.6, pts.max(axis=0) + 0.6
    ax.set_xlim(max(hi[0] + 1.6, start[0] + 3.0), min(lo[0] - 1.6, start[0] - 3.0))
    ax.set_ylim(lo[1], hi[1])
    ax.set_xlabel("x (m)  ← avatar's left")
    ax.set_ylabel("z (m)")
    ax.set_title(f"Scene {scene.name}: {scene.description}" if scene.description else f"Scene {scene.name}",
                 fontsize=8, wrap=True)
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.plot([], [], " ", label="hatched: hanging above the floor")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.legend(*ax.get_legend_handles_labels(), loc="lower center", ncol=2, fontsize=7, frameon=False)
    fig.savefig(path, dpi=dpi)
    return path
