"""Moving obstacles: poses as functions of time, checked at the instant they are shown
and between, a cart waited for, a door held back from, a swinging lamp that only an arm
meets."""
from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from ctroad.collision import CollisionChecker
from ctroad.datafile import DataFileError
from ctroad.scene.model import load_scene, scenes_dir
from ctroad.sim.runner import run_pass_test
from ctroad.session.world import World

from .conftest import write_yaml

CART, DOOR, LAMP = (scenes_dir() / f"moving_{n}.yaml" for n in ("cart", "door", "lamp"))


def _box(**motion):
    return {"name": "b", "type": "box", "size": [0.4, 0.6, 0.2], "motion": motion}


def _scene(tmp_path, *obstacles, name="scene.yaml"):
    data = {"name": "M", "start": {"x": 0, "z": 0}, "finish_distance": 3.0, "obstacles": list(obstacles)}
    return load_scene(write_yaml(tmp_path, name, data))


def test_a_path_moves_linearly_between_its_keys_in_each_mode(tmp_path):
    keys = [{"t": 1.0, "center": [0, 1, 2]}, {"t": 3.0, "center": [2, 1, 2], "yaw_deg": 90}]
    for mode, at_4 in (("once", [2, 1, 2]), ("loop", None), ("back_and_forth", [1, 1, 2])):
        if mode == "loop":
            loop = keys + [{"t": 5.0, "center": [0, 1, 2]}]
            ob = _scene(tmp_path, {**_box(type="path", mode=mode, keys=loop)}).obstacles[0]
            assert np.allclose(ob.pose_at(6.0)[:3, 3], [1, 1, 2])          # 6 s = 2 s into the next lap
            continue
        ob = _scene(tmp_path, _box(type="path", mode=mode, keys=keys)).obstacles[0]
        assert np.allclose(ob.pose_at(0.0)[:3, 3], [0, 1, 2])               # before the first key: its pose
        assert np.allclose(ob.pose_at(2.0)[:3, 3], [1, 1, 2])
        assert np.allclose(ob.pose_at(4.0)[:3, 3], at_4)
    half = _scene(tmp_path, _box(type="path", keys=keys)).obstacles[0].pose_at(2.0)
    assert np.allclose(half[:3, :3] @ [0, 0, 1], [math.sin(math.pi / 4), 0, math.cos(math.pi / 4)])


def test_a_hinge_turns_the_obstacle_about_its_axis(tmp_path):
    door = {"name": "d", "type": "box", "center": [0.5, 1.0, 3.0], "size": [1.0, 2.0, 0.04],
            "motion": {"type": "hinge", "point": [0, 0, 3.0], "axis": [0, 1, 0], "angles_deg": [0, 90],
                       "times": [1.0, 2.0]}}
    ob = _scene(tmp_path, door).obstacles[0]
    assert np.allclose(ob.pose_at(0.5)[:3, 3], [0.5, 1.0, 3.0])
    assert np.allclose(ob.pose_at(2.5)[:3, 3], [0.0, 1.0, 2.5])     # swung a quarter turn about the hinge


@pytest.mark.parametrize("scene", [CART, DOOR, LAMP], ids=["cart", "door", "lamp"])
def test_the_grown_obstacle_of_an_interval_holds_the_obstacle_at_every_instant_of_it(scene):
    rng = np.random.default_rng(0)
    sc = load_scene(scene)
    for ob in (o for o in sc.obstacles if o.motion is not None):
        corners = ob.corners_local()
        for _ in range(60):
            t0 = float(rng.uniform(0, 8))
            t1 = t0 + float(rng.uniform(0, 0.5))
            grown = ob.swept(t0, t1)
            inv = np.linalg.inv(grown.pose)
            for t in np.linspace(t0, t1, 9):
                pose = ob.pose_at(t)
                pts = corners @ pose[:3, :3].T + pose[:3, 3]
                local = pts @ inv[:3, :3].T + inv[:3, 3]
                half = grown.size / 2 if grown.kind == "box" else np.array([grown.radius] * 2 + [grown.height / 2])
                assert np.all(np.abs(local) <= half + 1e-9), (ob.name, t0, t1, t)


BAD_MOTIONS = [
    ("times not increasing", _box(type="path", keys=[{"t": 2, "center": [0, 0, 1]}, {"t": 1, "center": [1, 0, 1]}]),
     "obstacles[0].motion.keys[1].t: expected a time after the one before (2 s), got 1"),
    ("one key", _box(type="path", keys=[{"t": 2, "center": [0, 0, 1]}]),
     "obstacles[0].motion.keys: expected a list of at least 2"),
    ("hinge without an axis", {"name": "d", "type": "box", "center": [0, 1, 2], "size": [1, 2, 0.1],
                               "motion": {"type": "hinge", "point": [0, 0, 2], "angles_deg": [0, 90], "times": [0, 1]}},
     "obstacles[0].motion: missing required field 'axis'"),
    ("hinge axis zero", {"name": "d", "type": "box", "center": [0, 1, 2], "size": [1, 2, 0.1],
                         "motion": {"type": "hinge", "point": [0, 0, 2], "axis": [0, 0, 0], "angles_deg": [0, 90],
                                    "times": [0, 1]}},
     "obstacles[0].motion.axis: expected a direction"),
    ("hinge times", {"name": "d", "type": "box", "center": [0, 1, 2], "size": [1, 2, 0.1],
                     "motion": {"type": "hinge", "point": [0, 0, 2], "axis": [0, 1, 0], "angles_deg": [0, 90],
                                "times": [2, 2]}},
     "obstacles[0].motion.times: expected a time after the one before"),
    ("a loop that does not close", _box(type="path", mode="loop", keys=[{"t": 0, "center": [0, 0, 1]},
                                                                        {"t": 1, "center": [1, 0, 1]}]),
     "obstacles[0].motion.mode: a loop starts over where it began"),
    ("a path with a centre", {**_box(type="path", keys=[{"t": 0, "center": [0, 0, 1]}, {"t": 1, "center": [1, 0, 1]}]),
                              "center": [0, 0, 1]},
     "obstacles[0].center: a path motion's keys give the centre"),
    ("unknown type", {**_box(type="spin"), "center": [0, 0, 1]}, "obstacles[0].motion.type: expected one of path, hinge"),
    ("unknown mode", _box(type="path", mode="sometimes", keys=[]), "obstacles[0].motion.mode: expected one of once"),
]


@pytest.mark.parametrize("what,obstacle,message", BAD_MOTIONS, ids=[b[0] for b in BAD_MOTIONS])
def test_bad_motion_data_names_the_file_the_line_and_the_field(tmp_path, what, obstacle, message):
    with pytest.raises(DataFileError) as err:
        _scene(tmp_path, obstacle)
    assert message in str(err.value), str(err.value)
    assert err.value.file.endswith("scene.yaml") and err.value.line is not None


def _instants_in_contact(run, checker: CollisionChecker) -> list[tuple[float, str, str]]:
    """Every shown frame, and 8 instants between each two, against the obstacles where
    they are at that instant (the configuration interpolated as playback does)."""
    found = []
    for a, b in zip(run.frames[:-1], run.frames[1:]):
        for f in np.linspace(0.0, 1.0, 10)[:-1]:
            t = (a.time_ns + f * (b.time_ns - a.time_ns)) / 1e9
            for c in checker.at(t).contacts((1 - f) * a.q + f * b.q):
                found.append((round(t, 3), c.shape, c.other))
    return found


def test_the_avatar_waits_for_the_cart_and_nothing_touches_at_any_instant():
    run = run_pass_test(CART, 4, 0, keep_frames=True)
    s = run.summary
    assert s["passed"] and s["straight"] and s["collisions_shown"] == 0
    assert _instants_in_contact(run, World.build(CART).checker) == []
    assert s["waits"] > 0
    # It waited rather than walked into the cart's lane: when the cart crosses the
    # walk (t = 4 s) the avatar is short of the cart's near side (z = 2.9).
    at_4 = min(run.frames, key=lambda f: abs(f.time_ns - 4_000_000_000))
    assert at_4.q[1] < 2.9 - 0.15
    # Slowing for it cost time: 6 m at walking speed would take 6 s.
    assert s["passed_time_s"] > 6.0 + 1.0


def test_the_avatar_holds_back_while_the_door_swings_open_towards_it():
    run = run_pass_test(DOOR, 4, 0, keep_frames=True)
    s = run.summary
    assert s["passed"] and s["collisions_shown"] == 0 and s["waits"] > 0
    assert _instants_in_contact(run, World.build(DOOR).checker) == []
    # The door opens until t = 4 s: the avatar is not in the doorway before it is open.
    for f in run.frames:
        if f.time_ns < 3_500_000_000:
            assert f.q[1] < 3.0 - 0.4, (f.time_ns, f.q[1])


def test_a_swinging_lamp_is_avoided_by_the_arm_with_the_root_unchanged(tmp_path):
    run = run_pass_test(LAMP, 5, 0, keep_frames=True)
    s = run.summary
    assert s["passed"] and s["straight"] and s["collisions_shown"] == 0 and s["waits"] == 0
    checker = World.build(LAMP).checker
    assert _instants_in_contact(run, checker) == []
    # The lamp is in the arm's way: the canned swing hits it.
    canned = run_pass_test(LAMP, 5, 0, "canned", keep_frames=True)
    assert {(c.shape[:2], c.other) for f in canned.frames if f.colliding
            for c in checker.at(f.time_ns / 1e9).contacts(f.q)} >= {("l_", "lamp")}
    # The root walks exactly as without the lamp.
    data = yaml.safe_load(LAMP.read_text())
    data["obstacles"] = []
    bare = run_pass_test(write_yaml(tmp_path, "bare.yaml", data), 5, 0, keep_frames=True)
    assert [f.q[:3].tolist() for f in run.frames] == [f.q[:3].tolist() for f in bare.frames]


def test_a_scene_where_nothing_moves_is_checked_as_before():
    scene = load_scene("C")
    checker = World.build("C").checker
    assert scene.moving == () and checker.at(1.0, 2.0) is checker


def test_a_cart_never_runs_into_a_drawn_foot(tmp_path, monkeypatch):
    """A generated crossing (seed 1, |Q| 5) where a cart passes just ahead of the left
    foot: checked frame by frame as drawn (the renderer's meshes, python-fcl), no part of
    the avatar is ever in the cart. With the feet left out of what the global planner
    keeps clear and the guard off, the same check finds the cart 1 cm into the foot."""
    from ctroad.avatar import walk_cycle
    from ctroad.cli.scene_check import torso_passes
    from ctroad.render.audit import DrawnAudit
    from ctroad.scene.generate import generate

    scene, _ = generate("crossing", 1, tmp_path / "crossing_1.yaml", check=torso_passes)
    world = World.build(scene)
    audit = DrawnAudit(world.skeleton, world.scene)
    run = run_pass_test(scene, 5, 0, keep_frames=True)
    assert run.summary["passed"] and run.summary["collisions_shown"] == 0
    assert audit.run(run.frames) == [] and audit.pairs_tested > 0

    monkeypatch.setattr(walk_cycle, "feet", lambda skeleton: [])
    monkeypatch.setattr(walk_cycle, "_SWEEPS", {})
    blind = run_pass_test(scene, 5, 0, keep_frames=True, guard=False)
    assert {(c.part, c.obstacle) for c in audit.run(blind.frames)} == {("foot:l_ankle", "cart_0")}


def test_the_guard_refuses_a_frame_with_a_foot_in_a_moving_box():
    """A kerb-high box sliding into where the left foot stands: the guard's check names
    the foot (the legs and feet as drawn are among the shapes it checks), and not before
    the box gets there."""
    from ctroad.avatar.walk_cycle import feet
    from ctroad.scene.model import Obstacle, Scene
    from ctroad.scene.motion import Motion

    world = World.build("C")
    sk = world.skeleton
    q = np.zeros(len(sk.dof_index))
    foot = next(f for f in feet(sk) if f.name == "foot:l_ankle")
    at = world.checker.kin.world(q[None])[foot.joint][0] @ foot.local
    rest = np.eye(4)
    rest[:3, 3] = [at[0, 3] + 1.0, 0.05, at[2, 3]]
    end = [at[0, 3], 0.05, at[2, 3]]
    slide = Motion("path", "once", times=np.array([0.0, 1.0]), centres=np.array([rest[:3, 3], end]), yaws=np.zeros(2))
    kerb = Obstacle("kerb", "box", rest, size=np.array([0.3, 0.1, 0.3]), motion=slide)
    checker = CollisionChecker(sk, Scene("K", "generated", (kerb,), np.zeros(3), 4.0, 12.0))
    assert checker.at(0.0).contacts(q) == []
    hits = checker.at(1.0).contacts(q)
    assert {c.shape for c in hits} >= {"foot:l_ankle"} and {c.other for c in hits} == {"kerb"}
