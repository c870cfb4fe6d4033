"""The avatar nodes through the test double, without processes: a request in, the
answers out; and the whole pipeline as harnesses, which commits what `ctroad run`
commits (the lockstep graph's equivalence, with only the sockets taken away)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ctroad.messages.avatar import (AVATAR_STATE, CMD, OBSTACLE_POSES, PLAN_HL, PLAN_REQUEST, PLAN_ROOT,
                                    PLAN_WAIST, RUN_SUMMARY, Cmd, GroupPlan)
from ctroad.nodes.global_planner import GlobalPlannerNode
from ctroad.nodes.input import InputNode
from ctroad.nodes.local_planner import LocalPlannerNode
from ctroad.nodes.playback import PlaybackNode
from ctroad.params import Params
from ctroad.planning import registry
from ctroad.planning.global_planner import GlobalPlanner
from ctroad.planning.segment import GroupPlanner
from ctroad.runtime.node import NodeError
from ctroad.runtime.testing import HarnessGraph, NodeHarness
from ctroad.scene.model import scenes_dir
from ctroad.session import World
from ctroad.session.protocol import GroupCall, plan_group, plan_root
from ctroad.session.wire import request_from_message, root_from_message
from ctroad.sim.runner import run_pass_test
from ctroad.units import NS

FRAME_NS = 33_333_333


def playback(tmp_path, **params) -> NodeHarness:
    return NodeHarness(PlaybackNode, "playback", params={"scene": "A", "queue_size": 4, "out": str(tmp_path),
                                                         **params})


def first_request(tmp_path):
    pb = playback(tmp_path)
    pb.advance(FRAME_NS)                        # the first frame: standing, not asked to move
    pb.feed(CMD, Cmd(pb.now_ns, 1.0, 0.0, "test"))
    pb.advance(FRAME_NS)
    return pb, pb.sent(PLAN_REQUEST)[0]


def test_playback_shows_a_frame_each_tick_and_asks_for_a_plan_when_the_user_moves(tmp_path):
    pb, req = first_request(tmp_path)
    states = pb.sent(AVATAR_STATE)
    assert len(states) == 2 and states[-1].flow == "reset" and states[-1].queue_length == 0
    lookahead = registry.specs("ctroadmap").lookahead_frames
    assert req.segment == 1 and len(req.times_ns) == 4 + lookahead + 1   # |Q| + the search's look-ahead
    assert ("plan", 1) in pb.holding                              # lockstep waits for the answer


def test_the_global_planner_answers_a_request_with_the_root_path(tmp_path):
    _, req = first_request(tmp_path)
    gp = NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"})
    gp.feed(PLAN_REQUEST, req)
    (root,) = gp.sent(PLAN_ROOT)
    world = World.build("A")
    expected = plan_root(GlobalPlanner(world.checker, world.params), world.skeleton, request_from_message(req))
    assert root.segment == req.segment and root.success
    np.testing.assert_array_equal(root.poses, expected.poses)
    np.testing.assert_array_equal(root.times_ns, req.times_ns)


def test_an_arm_waits_for_the_waist_and_answers_what_its_planner_answers_in_process(tmp_path):
    _, req = first_request(tmp_path)
    gp = NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"})
    gp.feed(PLAN_REQUEST, req)
    (root,) = gp.sent(PLAN_ROOT)
    waist = NodeHarness(LocalPlannerNode, "planner_waist", params={"scene": "A", "group": "waist"})
    arm = NodeHarness(LocalPlannerNode, "planner_hl", params={"scene": "A", "group": "hl"})
    waist.feed(PLAN_ROOT, root)
    arm.feed(PLAN_ROOT, root)
    (w,) = waist.sent(PLAN_WAIST)
    assert w.success and w.keyframes.shape == (len(req.times_ns) - 1, 2)
    assert arm.sent(PLAN_HL) == []                   # not before the waist's answer
    arm.feed(PLAN_WAIST, w)
    (hl,) = arm.sent(PLAN_HL)
    world = World.build("A")
    core = GroupPlanner("hl", world.checker, world.params, registry.create("ctroadmap"), seed=0, library=world.library)
    from ctroad.session.wire import group_from_message
    expected = plan_group(core, GroupCall("hl", root_from_message(root), group_from_message(w).keyframes))
    assert hl.success and hl.keyframes.tobytes() == expected.keyframes.tobytes()
    assert hl.checks == expected.stats.checks


def test_a_failed_waist_answer_makes_the_arms_plan_nothing(tmp_path):
    _, req = first_request(tmp_path)
    gp = NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"})
    gp.feed(PLAN_REQUEST, req)
    arm = NodeHarness(LocalPlannerNode, "planner_hl", params={"scene": "A", "group": "hl"})
    arm.feed(PLAN_ROOT, gp.sent(PLAN_ROOT)[0])
    arm.feed(PLAN_WAIST, GroupPlan(req.segment, "waist", "ctroadmap", False, np.zeros((0, 2)), 1, 10, 0, 0.0,
                                   True, "budget exhausted"))
    assert arm.sent(PLAN_HL) == []


def test_bad_node_parameters_are_refused_at_setup(tmp_path):
    with pytest.raises(NodeError, match=r"parameter queue_size: expected an integer >= 1.*got 0"):
        playback(tmp_path, queue_size=0)
    with pytest.raises(NodeError, match="unknown planner 'nope'"):
        playback(tmp_path, planner="nope")
    with pytest.raises(NodeError, match=r"parameter group: expected one of waist, hl, hr"):
        NodeHarness(LocalPlannerNode, params={"scene": "A", "group": "legs"})
    with pytest.raises(NodeError, match="unknown parameter 'qeue_size'"):
        playback(tmp_path, qeue_size=3)


# (Through real processes: tests/pipeline, the lockstep launch of scene C.)
@pytest.mark.parametrize("scene,queue,seed,replans,overrides", [
    ("C", 3, 0, True, "arm_clips=arm_swing,pull_arm_in"),
    (str(scenes_dir() / "course_s.yaml"), 4, 0, False, ""),
    (str(scenes_dir() / "moving_cart.yaml"), 4, 0, False, ""),
    ("A", 4, 0, False, "clip_library=deepmimic skeleton=deepmimic_humanoid"),
])
def test_the_pipeline_of_harnesses_commits_exactly_what_ctroad_run_commits(tmp_path, scene, queue, seed, replans,
                                                                           overrides):
    """C,3,0 with arms that only swing and pull in is a run where an arm finds no path
    under the waist's first answer: the waist node hears it and plans again
    (cross-group backtracking), in both drivers. (With every arm clip, no run of the
    paper's scenes needs that any more: aiming at targets the arm can hold, it finds a
    way under the waist's first answer.)
    The S-course's requests carry its route as their lane, through the codec; in the
    cart's scene playback also places the cart at every frame. With the captured
    clips every node retargets the same library the same way, onto the same imported
    humanoid (DeepMimic's, from its URDF)."""
    common = {"scene": scene, "params": overrides}
    pb = NodeHarness(PlaybackNode, "playback", params={**common, "queue_size": queue, "seed": seed,
                                                       "out": str(tmp_path), "await_cmd": True})
    nodes = [pb, NodeHarness(InputNode, "input"), NodeHarness(GlobalPlannerNode, "global_planner", params=common)]
    nodes += [NodeHarness(LocalPlannerNode, f"planner_{g}", params={**common, "group": g, "seed": seed})
              for g in ("waist", "hl", "hr")]
    graph = HarnessGraph(*nodes)
    for _ in range(int(40 * NS / FRAME_NS)):
        graph.tick(FRAME_NS)
        if pb.stopped:
            break
        assert not pb.holding, pb.holding          # every answer came within the tick
    assert pb.stopped and pb.stop_reason == "run finished"
    graph_summary = json.loads(pb.sent(RUN_SUMMARY)[0].json)
    local = run_pass_test(scene, queue, seed, params=Params().with_overrides(overrides)).summary
    assert graph_summary["keyframes_sha256"] == local["keyframes_sha256"]
    params = Params().with_overrides(overrides)
    assert graph_summary["clip_library"] == local["clip_library"] == params.clip_library
    assert graph_summary["skeleton"] == local["skeleton"] == World.build(scene, params).skeleton.name
    for key in ("passed", "stuck_times", "passed_time_s", "planner_calls_total", "collision_checks_total",
                "collisions_shown"):
        assert graph_summary[key] == local[key], key
    assert all(not h.bad_messages for h in nodes)
    waist_answers = nodes[3].sent(PLAN_WAIST)
    assert any(m.attempt > 0 for m in waist_answers) == replans
    world = World.build(scene)
    placed = pb.sent(OBSTACLE_POSES)
    assert len(placed) == (len(pb.sent(AVATAR_STATE)) if world.scene.moving else 0)
    for m in placed[::25]:
        ob = world.scene.obstacles[world.scene.moving[0]]
        assert [o.name for o in m.obstacles] == [ob.name]
        assert np.allclose(m.obstacles[0].pose, ob.pose_at(m.stamp_ns / NS))
