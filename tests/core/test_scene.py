"""Scene files: the bundled A-D, the canned swing colliding in each, and clear errors."""
from __future__ import annotations

import numpy as np
import pytest
import trimesh
import yaml

from ctroad.collision import CollisionChecker
from ctroad.datafile import DataFileError
from ctroad.params import Params
from ctroad.planning.global_planner import Command, GlobalPlanner, Lane
from ctroad.scene import SCENE_NAMES, load_scene
from ctroad.scene.model import resolve_scene
from ctroad.sim.runner import run_pass_test

from .conftest import write_yaml


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_torso_fits_straight_through_every_scene(skeleton, name):
    """As in the paper, the global planner goes straight: the limbs must do the avoiding."""
    scene = load_scene(name)
    planner = GlobalPlanner(CollisionChecker(skeleton, scene), Params())
    times = np.arange(0, 10.0, 0.2)
    plan = planner.plan(scene.start, 0.0, Lane(scene.start[:2], 0.0), Command(1.0), times)
    assert plan.success
    np.testing.assert_allclose(plan.poses[:, 0], 0.0, atol=1e-9)  # never left the straight line


def test_scene_d_has_six_rotated_obstacles():
    scene = load_scene("D")
    assert len(scene.obstacles) == 6
    assert all(not np.allclose(o.pose[:3, :3], np.eye(3)) for o in scene.obstacles)


@pytest.mark.parametrize("name", SCENE_NAMES)
def test_canned_arm_swing_collides_in_every_scene(name):
    """Walking through with the canned animation (what games do) shows collisions,
    and with every obstacle of the scene."""
    run = run_pass_test(name, 5, 0, "canned", keep_frames=True)
    s = run.summary
    assert s["passed"] and s["collisions_shown"] > 0
    scene = load_scene(name)
    from ctroad.avatar import load_skeleton

    checker = CollisionChecker(load_skeleton(), scene)
    hit = {c.other for f in run.frames if f.colliding for c in checker.contacts(f.q)}
    assert hit == {o.name for o in scene.obstacles}


def _scene(**over):
    data = {"name": "T", "start": {"x": 0, "z": 0}, "finish_distance": 3.0,
            "obstacles": [{"name": "b", "type": "box", "center": [0.5, 0.5, 1.0], "size": [0.2, 1.0, 0.2]}]}
    data.update(over)
    return data


BAD_SCENES = [
    ("not a mapping", {"obstacles": 5}, "obstacles: expected a list"),
    ("unknown key", {"colour": "red"}, "colour: unknown field"),
    ("missing finish", None, "missing required field 'finish_distance'"),
    ("negative finish", {"finish_distance": -1}, "finish_distance: expected a positive number"),
    ("obstacle type", {"obstacles": [{"name": "x", "type": "cone", "center": [0, 0, 0]}]}, "obstacles[0].type: expected one of box, cylinder, mesh"),
    ("box size", {"obstacles": [{"name": "x", "type": "box", "center": [0, 0, 0], "size": [1, 0, 1]}]}, "obstacles[0].size: expected a list of 3 positive numbers"),
    ("cylinder radius", {"obstacles": [{"name": "x", "type": "cylinder", "center": [0, 0, 0], "radius": "wide", "height": 1}]}, "obstacles[0].radius: expected a number"),
    ("duplicate names", {"obstacles": [{"name": "x", "type": "box", "center": [0, 0, 0], "size": [1, 1, 1]}] * 2}, "obstacles[1].name: expected a unique name"),
    ("mesh file missing", {"obstacles": [{"name": "m", "type": "mesh", "center": [0, 0, 0], "file": "nope.obj"}]}, "obstacles[0].file: expected a mesh file trimesh can load"),
    ("start field", {"start": {"x": 0, "z": 0, "yaw": 3}}, "start.yaw: unknown field"),
]


@pytest.mark.parametrize("what,over,message", BAD_SCENES, ids=[b[0] for b in BAD_SCENES])
def test_each_bad_scene_field_gets_its_own_error(tmp_path, what, over, message):
    data = _scene(**(over or {}))
    if over is None:
        data.pop("finish_distance")
    path = write_yaml(tmp_path, "scene.yaml", data)
    with pytest.raises(DataFileError) as err:
        load_scene(path)
    assert str(path) in str(err.value) and message in str(err.value)


def test_unknown_scene_name_is_a_clear_error():
    with pytest.raises(DataFileError, match="expected a path or one of A, B, C, D"):
        resolve_scene("E")


def test_mesh_obstacle_from_a_file_is_collision_checked(tmp_path, skeleton):
    trimesh.creation.icosphere(subdivisions=2, radius=0.1).export(tmp_path / "ball.obj")
    data = _scene(obstacles=[{"name": "ball", "type": "mesh", "file": "ball.obj", "center": [0.2, 0.8, 0.0]}])
    scene = load_scene(write_yaml(tmp_path, "scene.yaml", data))
    checker = CollisionChecker(skeleton, scene)
    q = np.zeros(len(skeleton.dof_index))  # the left hand hangs at x=0.2, y~0.8
    assert any(c.other == "ball" for c in checker.contacts(q))
    q[skeleton.dof_index["x"]] = -1.0
    assert not checker.contacts(q)
