"""Random obstacle fields for property-based tests."""
from __future__ import annotations

import numpy as np
from hypothesis import strategies as st

from ctroad.scene.model import Scene
from ctroad.scene.obstacle import Obstacle


def box(name, center, size, yaw=0.0) -> Obstacle:
    pose = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    pose[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    pose[:3, 3] = center
    return Obstacle(name, "box", pose, size=np.asarray(size, float))


def scene_of(obstacles, finish=4.0, name="field") -> Scene:
    return Scene(name, "generated", tuple(obstacles), np.zeros(3), finish, 12.0)


@st.composite
def obstacle_fields(draw, max_obstacles=4):
    """Boxes beside and above the path that leave the torso's footprint free."""
    n = draw(st.integers(1, max_obstacles))
    obs = []
    for i in range(n):
        kind = draw(st.sampled_from(["side_low", "side_high", "overhead"]))
        z = draw(st.floats(1.0, 3.5))
        if kind == "overhead":
            bottom = draw(st.floats(1.62, 1.8))
            obs.append(box(f"o{i}", [0, bottom + 0.25, z], [2.0, 0.5, 0.15]))
            continue
        side = draw(st.sampled_from([-1, 1]))
        inner = draw(st.floats(0.19, 0.35))
        width = draw(st.floats(0.05, 0.6))
        if kind == "side_low":
            top = draw(st.floats(0.6, 1.1))
            centre_y, height = top / 2, top
        else:
            bottom = draw(st.floats(1.2, 1.5))
            centre_y, height = bottom + 0.5, 1.0
        depth = draw(st.floats(0.05, 0.6))
        obs.append(box(f"o{i}", [side * (inner + width / 2), centre_y, z], [width, height, depth]))
    return scene_of(obs)
