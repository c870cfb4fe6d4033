"""Courses that turn: a scene's route (waypoints, rounded corners), walked by the global
planner as its lane, and the user's own turns, which take the nearest clear heading
when the commanded one is blocked."""
from __future__ import annotations

import math

import numpy as np
import pytest

from ctroad.collision import CollisionChecker
from ctroad.datafile import DataFileError
from ctroad.messages import avatar as msg
from ctroad.messages.codec import decode, encode
from ctroad.params import Params
from ctroad.planning.global_planner import TURN_FAN, Command, GlobalPlanner, Lane
from ctroad.planning.segment import SegmentRequest
from ctroad.runtime.refusals import MessageRefused
from ctroad.scene.model import load_scene, scenes_dir
from ctroad.scene.route import Route, RouteError
from ctroad.session import wire
from ctroad.session.world import World
from ctroad.sim.runner import run_pass_test

from .conftest import write_yaml

COURSE = scenes_dir() / "course_s.yaml"


@pytest.mark.parametrize("points", [[[0, 3], [3, 3]], [[0, 3], [-2.5, 3], [-2.5, 6]], [[2, 2], [2, 5], [-1, 8]]])
def test_a_route_has_a_heading_everywhere_and_projects_back_onto_itself(points):
    route = Route(np.vstack([[0.0, 0.0], points]), 1.0)
    s = np.linspace(-1.0, route.length + 1.0, 4001)
    pts, yaw, curv = route.frame(s)
    steps = np.linalg.norm(np.diff(pts, axis=0), axis=1)
    # Arc length is arc length: equal steps everywhere, corners included (no jumps).
    assert np.allclose(steps, s[1] - s[0], rtol=1e-3)
    # The heading is the direction of travel, and a corner turns at 1 / radius at most.
    travel = np.arctan2(np.diff(pts[:, 0]), np.diff(pts[:, 1]))
    assert np.abs(np.angle(np.exp(1j * (travel - yaw[:-1])))).max() < 2 * (s[1] - s[0])
    assert np.abs(curv).max() == pytest.approx(1.0)
    # It starts at the start, ends at the last point, and goes on straight beyond.
    assert np.allclose(route.frame([0.0])[0], [0, 0]) and np.allclose(route.frame([route.length])[0], points[-1])
    for i in range(0, len(s), 97):
        left = np.array([math.cos(yaw[i]), -math.sin(yaw[i])])
        station, lateral = route.project(pts[i] + 0.3 * left)
        assert station == pytest.approx(s[i], abs=1e-6) and lateral == pytest.approx(0.3, abs=1e-6)


def test_points_that_make_no_route_say_which_point_and_why():
    with pytest.raises(RouteError, match="at least 5 cm") as err:
        Route([[0, 0], [0, 2], [0, 2.01]], 1.0)
    assert err.value.index == 1
    with pytest.raises(RouteError, match="at most 150 degrees") as err:
        Route([[0, 0], [0, 2], [0.1, 0]], 0.2)
    assert err.value.index == 0
    with pytest.raises(RouteError, match="at least 2.00 m long for corners of radius 1 m"):
        Route([[0, 0], [0, 3], [1, 3], [1, 6]], 1.0)


def test_the_s_course_finishes_at_its_last_point_across_its_last_leg():
    scene = load_scene(COURSE)
    assert scene.finish_distance == pytest.approx(5 + math.pi)      # 2 + pi/2 + 0.5 + pi/2 + 2.5
    point, yaw = scene.finish_pose()
    assert np.allclose(point, [2.5, 6.5]) and yaw == pytest.approx(0.0)
    assert not scene.passed(2.5, 6.4) and scene.passed(2.5, 6.5) and scene.passed(2.6, 6.6)
    # Progress is along the route: the first corner's middle is 2 + pi/4 m along.
    middle = np.array([1.0, 2.0]) + np.array([-1, 1]) / math.sqrt(2)
    assert scene.progress(*middle) == pytest.approx(2 + math.pi / 4)


def test_the_s_course_passes_straight_with_the_arms_out_of_the_way_at_both_corners(queue_size=4):
    run = run_pass_test(COURSE, queue_size, 0, keep_frames=True)
    s = run.summary
    assert s["passed"] and s["straight"] and s["collisions_shown"] == 0 and s["self_collisions_shown"] == 0
    scene = load_scene(COURSE)
    # The torso keeps to the route (nothing blocks it) and turns with it.
    lateral = [scene.route.project(f.q[:2])[1] for f in run.frames]
    assert np.abs(lateral).max() < 0.05
    assert run.frames[-1].q[2] == pytest.approx(0.0, abs=0.05)
    yaws = np.array([f.q[2] for f in run.frames])
    assert yaws.max() > math.radians(80)              # facing +x on the middle leg
    # The corners were a test: the canned swing hits something at each of them.
    canned = run_pass_test(COURSE, queue_size, 0, "canned", keep_frames=True)
    checker = CollisionChecker(World.build(COURSE).skeleton, scene)
    hit = {c.other for f in canned.frames if f.colliding for c in checker.contacts(f.q)}
    assert {"inner_post_1", "outer_shelf_1", "inner_post_2", "outer_crate_2"} <= hit


def _course(**route):
    return {"name": "T", "start": {"x": 0, "z": 0},
            "route": {"points": [{"x": 0, "z": 3}, {"x": 3, "z": 3}], **route},
            "obstacles": [{"name": "pillar", "type": "box", "center": [3.0, 1.0, 3.0], "size": [0.4, 2.0, 0.4]}]}


BAD_ROUTES = [
    ("finish distance too", dict(finish_distance=4.0), "finish_distance: a scene with a route finishes at"),
    ("point inside an obstacle", dict(), "route.points[1]: expected a point the avatar can stand at; the route "
                                         "passes x=3, z=3 inside obstacle 'pillar'"),
    ("not a point", dict(route={"points": [{"x": 0, "y": 3}]}), "route.points[0].y: unknown field"),
    ("too sharp", dict(route={"points": [{"x": 0, "z": 3}, {"x": 0.2, "z": 0}]}),
     "route.points[0]: expected a turn of at most 150 degrees"),
    ("radius too big", dict(route={"points": [{"x": 0, "z": 3}, {"x": 1, "z": 3}], "turn_radius_m": 2}),
     "route.points[1]: expected the leg to this point to be at least 2.00 m long"),
    ("radius not positive", dict(route={"points": [{"x": 0, "z": 3}], "turn_radius_m": 0}),
     "route.turn_radius_m: expected a positive number"),
    ("heading not the first leg", dict(start={"x": 0, "z": 0, "yaw_deg": 30}),
     "route.points[0]: expected a point straight ahead of the start (yaw_deg 30)"),
    ("no points", dict(route={"points": []}), "route.points: expected a list of at least 1"),
]


@pytest.mark.parametrize("what,over,message", BAD_ROUTES, ids=[b[0] for b in BAD_ROUTES])
def test_each_bad_route_field_gets_its_own_error_with_its_line(tmp_path, what, over, message):
    data = _course()
    data.update(over)
    path = write_yaml(tmp_path, "course.yaml", data)
    with pytest.raises(DataFileError) as err:
        load_scene(path)
    assert message in str(err.value), str(err.value)
    assert err.value.file == str(path) and err.value.line is not None


def test_a_route_point_is_checked_where_the_rounded_corner_passes_it(tmp_path):
    # Outside a corner, beyond the rounded path, a thing may cover the waypoint itself.
    data = _course(turn_radius_m=1.0)
    data["route"]["points"].append({"x": 3, "z": 6})
    data["obstacles"] = [{"name": "corner", "type": "box", "center": [3.0, 1.0, 3.0], "size": [0.4, 2.0, 0.4]}]
    assert load_scene(write_yaml(tmp_path, "ok.yaml", data)).route is not None
    data["obstacles"][0]["size"] = [1.4, 2.0, 1.4]
    with pytest.raises(DataFileError, match=r"route.points\[1\].*the rounded corner at this point"):
        load_scene(write_yaml(tmp_path, "bad.yaml", data))


def _wall_scene(tmp_path):
    # A wall ahead-left: turning left hard runs into it, a gentler turn passes.
    data = {"name": "W", "start": {"x": 0, "z": 0}, "finish_distance": 5.0,
            "obstacles": [{"name": "wall", "type": "box", "center": [0.9, 1.0, 0.9], "size": [1.0, 2.0, 0.1]}]}
    return load_scene(write_yaml(tmp_path, "wall.yaml", data))


def test_a_user_turning_into_a_wall_gets_the_nearest_clear_turn_rate(tmp_path, skeleton):
    scene = _wall_scene(tmp_path)
    checker = CollisionChecker(skeleton, scene)
    planner = GlobalPlanner(checker, Params())
    times = np.linspace(0.0, 1.2, 7)
    lane = Lane.of_scene(scene)
    commanded = Command(1.0, 1.2)
    plan = planner.plan(scene.start, 0.0, lane, commanded, times)
    assert plan.success and plan.reason.startswith("turned")
    # The path it took is clear of the wall, sampled finely.
    fine = np.column_stack([np.interp(np.linspace(0, 1.2, 60), times, plan.poses[:, i]) for i in range(3)])
    assert checker.root_clear(fine, margin=0.0).all()
    # It is the arc at the clear rate nearest to the command: asked for directly, that
    # rate is taken as it is, and every rate nearer to the command is blocked.
    rate = (plan.poses[-1, 2] - plan.poses[0, 2]) / times[-1]
    taken = planner.plan(scene.start, 0.0, lane, Command(1.0, rate), times)
    assert taken.reason == "" and np.allclose(taken.poses, plan.poses)
    nearer = [commanded.turn + o for o in TURN_FAN if abs(o) < abs(rate - commanded.turn) - 1e-9]
    assert nearer and all(planner.plan(scene.start, 0.0, lane, Command(1.0, r), times).reason.startswith("turned")
                          for r in [commanded.turn] + nearer)
    # A user turning into a wall on both sides gets no path at all.
    boxed = load_scene(write_yaml(tmp_path, "boxed.yaml", {
        "name": "B", "start": {"x": 0, "z": 0}, "finish_distance": 5.0,
        "obstacles": [{"name": "front", "type": "box", "center": [0, 1.0, 0.7], "size": [4.0, 2.0, 0.1]}]}))
    stuck = GlobalPlanner(CollisionChecker(skeleton, boxed), Params()).plan(boxed.start, 0.0, Lane.of_scene(boxed),
                                                                            commanded, times)
    assert not stuck.success and stuck.reason == "turning path blocked"


def test_a_route_lane_crosses_the_wire_and_plans_the_same_root_path(skeleton):
    scene = load_scene(COURSE)
    times = np.arange(13) * 200_000_000 / 1e9        # as playback makes them: whole nanoseconds
    req = SegmentRequest(3, np.zeros(len(skeleton.dof_index)), 0.0, times, Command(1.0), Lane.of_scene(scene))
    req.start[:3] = scene.route.frame([1.5])[0][0].tolist() + [0.0]
    back = wire.request_from_message(decode(encode(wire.request_message(req, 1)), "/plan/request"), skeleton)
    assert back.lane.route is not None and back.lane.route.key == req.lane.route.key
    planner = GlobalPlanner(CollisionChecker(skeleton, scene), Params())
    a = planner.plan(req.start[:3], 0.0, req.lane, req.command, req.times_s)
    b = planner.plan(back.start[:3], 0.0, back.lane, back.command, back.times_s)
    assert a.success and np.array_equal(a.poses, b.poses)
    assert a.poses[-1, 2] > 0.5                         # it turns into the first corner


def test_a_request_logged_before_routes_still_reads_as_a_straight_lane(skeleton):
    m = msg.PlanRequest(1, 2, np.zeros(len(skeleton.dof_index)), 0.0, np.array([0, 10**8]), 1.0, 0.0,
                        np.array([1.0, 2.0]), 0.5)
    envelope = ["ctroad/PlanRequest", 2, {k: v for k, v in vars(m).items()
                                          if k not in ("lane_route", "lane_turn_radius")}]
    import msgpack

    from ctroad.messages.codec import _default
    old = decode(msgpack.packb(envelope, default=_default, use_bin_type=True), "/plan/request")
    lane = wire.request_from_message(old, skeleton).lane
    assert lane.route is None and np.array_equal(lane.origin, [1.0, 2.0]) and lane.yaw == 0.5


def test_a_route_that_is_no_route_is_refused_at_the_edge(skeleton):
    m = msg.PlanRequest(1, 2, np.zeros(len(skeleton.dof_index)), 0.0, np.array([0, 10**8]), 1.0, 0.0,
                        np.zeros(2), 0.0, 0, np.array([[0.0, 0.0], [0.0, 2.0], [0.0, 2.01]]), 1.0)
    with pytest.raises(MessageRefused, match="a lane route that is not a route"):
        wire.request_from_message(decode(encode(m), "/plan/request"), skeleton)
