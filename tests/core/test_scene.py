"""Scene files: the bundled A-D, the canned swing colliding in each, and clear errors."""
from __future__ import annotations

import dataclasses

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


LEVEL_ROOM = resolve_scene("A").parent / "level_room.yaml"


def test_a_level_file_gives_one_obstacle_per_mesh_node_placed_by_its_transform():
    scene = load_scene(LEVEL_ROOM)
    by_name = {o.name: o for o in scene.obstacles}
    assert set(by_name) == {f"room/{n}" for n in ("wall_left", "wall_right", "table", "shelf", "chair", "lamp")}
    assert all(o.kind == "mesh" for o in scene.obstacles)
    # the lamp's node scales a unit cylinder: the scale is in its vertices, its pose is rigid
    lamp = by_name["room/lamp"]
    assert np.allclose(np.ptp(lamp.vertices, axis=0), [0.24, 0.24, 0.35], atol=1e-6)
    assert np.allclose(lamp.pose[:3, :3] @ lamp.pose[:3, :3].T, np.eye(3))
    lo, hi = lamp.aabb()
    assert np.allclose([lo[1], hi[1]], [1.25 - 0.175, 1.25 + 0.175], atol=1e-6)   # hanging, axis up
    chair = by_name["room/chair"]           # turned 30 degrees about the vertical
    assert np.degrees(np.arctan2(chair.pose[0, 2], chair.pose[0, 0])) == pytest.approx(30.0)
    assert chair.contains(np.array([[0.62, 0.45, 5.2]])).all()
    assert not chair.contains(np.array([[0.62 + 0.3, 0.45, 5.2]])).any()          # past its corner


def test_the_level_is_walked_with_the_arms_kept_clear_and_drawn(tmp_path):
    rec = run_pass_test(LEVEL_ROOM, 5, 0, keep_frames=True)
    s = rec.summary
    assert s["passed"] and s["collisions_shown"] == 0, s
    from ctroad.render.scene_view import Renderer

    scene = load_scene(LEVEL_ROOM)
    empty = dataclasses.replace(scene, obstacles=())
    frame = rec.frames[60]
    with Renderer(scene, width=96, height=72) as with_level, Renderer(empty, width=96, height=72) as bare:
        assert np.abs(with_level.render(frame).astype(int) - bare.render(frame).astype(int)).mean() > 5


def test_a_level_without_triangles_or_that_does_not_load_names_the_file(tmp_path):
    trimesh.PointCloud(np.random.default_rng(0).random((20, 3))).export(tmp_path / "points.ply")
    (tmp_path / "broken.glb").write_bytes(b"glTF not really")
    for file, message in (("points.ply", "expected a level with triangle meshes, 'points.ply' has none"),
                          ("broken.glb", "expected a level file trimesh can load"),
                          ("missing.glb", "expected a level file trimesh can load")):
        data = _scene(obstacles=[{"name": "room", "type": "level", "file": file}])
        with pytest.raises(DataFileError, match=message) as err:
            load_scene(write_yaml(tmp_path, "scene.yaml", data))
        assert "scene.yaml" in str(err.value) and "obstacles[0].file" in str(err.value)


def _same_obstacles(a, b) -> bool:
    return len(a) == len(b) and all(
        o.kind == p.kind and np.array_equal(o.pose, p.pose) and o.radius == p.radius and o.height == p.height
        and (o.size is None) == (p.size is None) and (o.size is None or np.array_equal(o.size, p.size))
        for o, p in zip(a, b))


def test_scenes_a_to_d_in_vrml_and_x3d_give_the_yaml_scenes_obstacles_and_the_same_run():
    vrml = resolve_scene("A").parent / "vrml"
    for x in "abcd":
        ours, theirs = load_scene(x.upper()), load_scene(vrml / f"scene_{x}.yaml")
        assert _same_obstacles(ours.obstacles, theirs.obstacles), x    # bit for bit, poses and sizes
        assert [o.name for o in theirs.obstacles] == [f"{x}/{o.name}" for o in ours.obstacles]   # the DEFs
    # D: six turned boxes, written in X3D
    assert run_pass_test(vrml / "scene_d.yaml", 5, 0).summary["keyframes_sha256"] == \
        run_pass_test("D", 5, 0).summary["keyframes_sha256"]


def test_vrml_transforms_compose_and_what_is_outside_the_subset_is_named(tmp_path):
    (tmp_path / "nested.wrl").write_text("""#VRML V2.0 utf8
Transform { translation 1 0 0 rotation 0 1 0 1.5707963267948966 scale 2 2 2
  children [ DEF post Transform { translation 0 0.5 1 scale 1 2 1
    children Shape { geometry Cylinder { radius 0.1 height 0.5 } } } ] }
""")
    data = _scene(obstacles=[{"name": "lvl", "type": "level", "file": "nested.wrl"}])
    (post,) = load_scene(write_yaml(tmp_path, "scene.yaml", data)).obstacles
    assert post.name == "lvl/post" and post.kind == "cylinder"
    # x = (1, 0, 0) + R_y(90) * 2 * (0, 0.5, 1): the post stands 2 m along +x, 1 m up
    assert np.allclose(post.pose[:3, 3], [3.0, 1.0, 0.0])
    assert post.radius == pytest.approx(0.2) and post.height == pytest.approx(2.0)
    assert np.allclose(post.pose[:3, 2], [0, 1, 0])        # upright, whatever the turn
    for text, message in (
        ("Transform { children [ Shape { geometry Box { size 1 1 1 } } ] }", "starting with '#VRML V2.0 utf8'"),
        ("#VRML V2.0 utf8\nDEF a Shape { geometry Box { size 1 1 1 } }\nUSE a\n", r"bad\.wrl:3: USE is not supported"),
        ("#VRML V2.0 utf8\nTransform { scale 1 2 1 children [ Transform { rotation 1 0 0 0.5\n"
         " children [ Shape { geometry Box { } } ] } ] }", r"bad\.wrl:2: Transform.rotation: .*shears"),
        ("#VRML V2.0 utf8\nTransform { scale 2 1 1 children [ Shape { geometry Cylinder { } } ] }",
         r"bad\.wrl:2: Cylinder: expected the same scale across its axis"),
        ("#VRML V2.0 utf8\nShape { geometry Sphere { radius 1 } }", r"bad\.wrl:2: Shape.geometry: .*got Sphere"),
        ("#VRML V2.0 utf8\nTransform { children [ Shape { geometry Box { size 1 1 1 } } ]\n",
         r"bad\.wrl:\d+: unexpected end of file"),
    ):
        (tmp_path / "bad.wrl").write_text(text)
        data = _scene(obstacles=[{"name": "lvl", "type": "level", "file": "bad.wrl"}])
        with pytest.raises(DataFileError, match=message):
            load_scene(write_yaml(tmp_path, "scene.yaml", data))
    (tmp_path / "bad.x3d").write_text("<X3D><Scene><Transform><Shape><Box size='1 1'/></Shape></Transform>")
    data = _scene(obstacles=[{"name": "lvl", "type": "level", "file": "bad.x3d"}])
    with pytest.raises(DataFileError, match=r"bad\.x3d:1: not valid XML"):
        load_scene(write_yaml(tmp_path, "scene.yaml", data))
