"""Every node against every message it subscribes to: no well-typed bad value, wrong
shape, NaN/inf or huge length crashes it; each one is a counted refusal.

The bad messages are drawn from the message types themselves
(:mod:`ctroad.messages.samples`: each field's constraints say what is refused), the
nodes are the real ones, run through NodeHarness (the real codec and dispatch).
The last tests check what needs the node's own knowledge (the skeleton's sizes, a
scene file that loads): the nodes refuse those with MessageRefused.
"""
from __future__ import annotations

import math
import os
import random
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ctroad.messages import encode
from ctroad.messages.avatar import (AVATAR_STATE, CMD, PLAN_REQUEST, PLAN_ROOT, PLAN_WAIST, SCENE, AvatarState,
                                    Cmd, GroupPlan, PlanRequest, RootPlan, SceneInfo)
from ctroad.messages.samples import bad_values, valid_message
from ctroad.nodes.foxglove import FoxgloveNode
from ctroad.nodes.global_planner import GlobalPlannerNode
from ctroad.nodes.input import InputNode
from ctroad.nodes.local_planner import LocalPlannerNode
from ctroad.nodes.playback import PlaybackNode
from ctroad.nodes.recorder import Recorder
from ctroad.nodes.renderer import RendererNode
from ctroad.nodes.viewer import ViewerNode
from ctroad.runtime.testing import NodeHarness
from ctroad.session import World

FRAME_NS = 33_333_333
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)


def _factories(tmp):
    return {
        "playback": lambda: NodeHarness(PlaybackNode, "playback", params={"scene": "A", "out": str(tmp)}),
        "global_planner": lambda: NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"}),
        "planner_waist": lambda: NodeHarness(LocalPlannerNode, "planner_waist",
                                             params={"scene": "A", "group": "waist"}),
        "planner_hl": lambda: NodeHarness(LocalPlannerNode, "planner_hl", params={"scene": "A", "group": "hl"}),
        "input": lambda: NodeHarness(InputNode, "input"),
        # nice 0: the harness runs in the test process; live_fps 0: no GL context
        "renderer": lambda: NodeHarness(RendererNode, "renderer", params={"nice": 0, "live_fps": 0.0,
                                                                          "video": False}),
        "viewer": lambda: NodeHarness(ViewerNode, "viewer", params={"port": 0}),
        "recorder": lambda: NodeHarness(Recorder, "recorder", params={"out": str(tmp / "r.mcap")}),
        "foxglove": lambda: NodeHarness(FoxgloveNode, "foxglove", params={"port": 0, "nice": 0}),
    }


NODES = list(_factories(None))


@pytest.fixture(scope="module")
def harnesses(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("nodes")
    made: dict[str, NodeHarness] = {}

    def get(name: str) -> NodeHarness:
        if name not in made:
            made[name] = _factories(tmp)[name]()
        return made[name]
    yield get
    for name, h in made.items():
        if name != "renderer":        # its on_stop writes into the run folder /scene named
            h.stop()


def subscriptions(h: NodeHarness) -> list[tuple[str, type]]:
    return sorted(h.subscriptions.items())


@pytest.mark.parametrize("name", NODES)
@settings(max_examples=120, **SETTINGS)
@given(data=st.data())
def test_a_well_typed_bad_value_is_a_counted_refusal(harnesses, name, data):
    h = harnesses(name)
    wire, cls = data.draw(st.sampled_from(subscriptions(h)), label="topic")
    bads = bad_values(cls)
    if not bads:
        return
    bad = data.draw(st.sampled_from(bads), label="bad value")
    rng = random.Random(data.draw(st.integers(0, 2**32), label="seed"))
    before = dict(h.refusals)
    h.feed_body(wire, encode(bad.apply(valid_message(cls, rng), rng)))
    new = {k: n - before.get(k, 0) for k, n in h.refusals.items() if n != before.get(k, 0)}
    assert len(new) == 1 and list(new.values()) == [1], new
    (topic, kind), = new
    assert topic == wire and bad.field in kind and bad.what in kind, (kind, bad)
    assert not h.stopped


@pytest.mark.parametrize("name", NODES)
@settings(max_examples=60, **SETTINGS)
@given(data=st.data())
def test_garbage_frames_and_bodies_are_counted_refusals(harnesses, name, data):
    h = harnesses(name)
    wire, _ = data.draw(st.sampled_from(subscriptions(h)), label="topic")
    before = h.node.refusals.total
    if data.draw(st.booleans(), label="framing"):
        h.feed_frames([wire.encode() + b"\0\0" + data.draw(st.binary(max_size=20), label="short")])
    else:
        h.feed_body(wire, data.draw(st.binary(max_size=200), label="body"),
                    seq=data.draw(st.integers(0, 2**64 - 1), label="seq"))
    assert h.node.refusals.total == before + 1
    assert not h.stopped


#: Nodes for which every valid message (values anywhere within their constraints,
#: extremes included) must be handled without a crash. The others need a check of
#: the message against their own context first (below).
ROBUST = ["playback", "input", "viewer", "recorder", "foxglove"]


@pytest.mark.parametrize("name", ROBUST)
@settings(max_examples=80, **SETTINGS)
@given(data=st.data())
def test_valid_extreme_messages_never_crash(harnesses, name, data):
    h = harnesses(name)
    wire, cls = data.draw(st.sampled_from(subscriptions(h)), label="topic")
    rng = random.Random(data.draw(st.integers(0, 2**32), label="seed"))
    msg = valid_message(cls, rng, extreme=data.draw(st.booleans(), label="extreme"))
    h.feed_body(wire, encode(msg))       # raises if a callback crashes


# ------------------------------------------------------------------ the crashes of the issue

def request(**change) -> PlanRequest:
    w = World.build("A")
    d = len(w.skeleton.dof_names)
    base = PlanRequest(1, 0, np.zeros(d), 0.0, np.arange(6, dtype=np.int64) * 200_000_000, 1.0, 0.0,
                       np.zeros(2), 0.0)
    return replace(base, **change)


def test_cmd_with_inf_turn_huge_or_out_of_range_speed_is_refused_at_playback(tmp_path):
    pb = NodeHarness(PlaybackNode, "playback", params={"scene": "A", "out": str(tmp_path)})
    for bad in (dict(turn=math.inf), dict(speed=1e308), dict(speed=-50.0), dict(turn=math.nan)):
        pb.feed(CMD, replace(Cmd(0, 1.0, 0.0, "test"), **bad))
    pb.feed(CMD, Cmd(0, 1.0, 0.0, "test"))
    for _ in range(3):
        pb.advance(FRAME_NS)
    assert pb.bad_messages == {"/cmd": 4}
    reqs = pb.sent(PLAN_REQUEST)
    assert reqs and all(r.speed == 1.0 and r.turn == 0.0 for r in reqs)


@pytest.mark.parametrize("change, kind", [
    (dict(times_ns=np.zeros(0, np.int64)), "field times_ns: wrong shape"),
    (dict(times_ns=np.zeros((3, 2), np.int64)), "field times_ns: wrong shape"),
    (dict(times_ns=np.array([0, 5, 5, 9], np.int64)), "field times_ns: not increasing"),
    (dict(lane_yaw=math.nan), "field lane_yaw: not finite"),
    (dict(turn=math.inf), "field turn: not finite"),
    (dict(speed=1e308), "field speed: out of range"),
    (dict(times_ns=np.arange(100_001, dtype=np.int64) * 1000), "field times_ns: too long"),
])
def test_bad_requests_are_refused_at_the_global_planners_door(change, kind):
    gp = NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"})
    gp.feed(PLAN_REQUEST, request(**change))
    assert gp.refusals == {("/plan/request", kind): 1}
    assert gp.sent(PLAN_ROOT) == []
    gp.feed(PLAN_REQUEST, request())                   # and it goes on planning
    assert len(gp.sent(PLAN_ROOT)) == 1


def test_an_unknown_flow_is_refused_at_the_renderer(tmp_path):
    r = NodeHarness(RendererNode, "renderer", params={"nice": 0, "live_fps": 0.0, "video": False})
    r.feed(SCENE, SceneInfo("A", "A", "", 5, 0, "ctroadmap", "{}", str(tmp_path)))
    state = AvatarState(0, np.zeros(len(World.build("A").skeleton.dof_names)), 0.0, 0.0, "play", 0, False, 0, 0)
    r.feed(AVATAR_STATE, replace(state, flow="sideways"))
    r.feed(AVATAR_STATE, state)
    assert r.refusals == {("/avatar/state", "field flow: not one of the choices"): 1}
    assert r.node.latest is not None and r.node.latest.flow.value == "play"


@pytest.mark.parametrize("keyframes, kind", [
    (np.zeros((5, 2, 2)), "field keyframes: wrong shape"),
    (np.full((5, 2), np.nan), "field keyframes: not finite"),
    (np.zeros((100_000, 2)), "field keyframes: too long"),
])
def test_waist_key_frames_of_a_bad_shape_are_refused_at_the_arm_planner(keyframes, kind):
    arm = NodeHarness(LocalPlannerNode, "planner_hl", params={"scene": "A", "group": "hl"})
    arm.feed(PLAN_WAIST, GroupPlan(1, "waist", "ctroadmap", True, keyframes, 1, 1, 0, 0.0, False, ""))
    assert arm.refusals == {("/plan/waist", kind): 1}


# ------------------------------------------------------------------ what only the nodes can check

def root_plan(start: np.ndarray) -> RootPlan:
    times = np.arange(6, dtype=np.int64) * 200_000_000
    poses = np.zeros((6, 3))
    poses[:, 1] = np.linspace(0, 1, 6)
    return RootPlan(1, True, start, times, poses, poses[:, 1].copy(), 0, "")


def test_a_start_of_the_wrong_length_is_refused_by_the_global_planner():
    gp = NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"})
    gp.feed(PLAN_REQUEST, request(start=np.zeros(2)))
    assert gp.bad_messages == {"/plan/request": 1}


def test_a_root_plan_with_a_start_of_the_wrong_length_is_refused_by_the_waist_planner():
    w = NodeHarness(LocalPlannerNode, "planner_waist", params={"scene": "A", "group": "waist"})
    w.feed(PLAN_ROOT, root_plan(np.zeros(5)))
    assert w.bad_messages == {"/plan/root": 1}


def test_waist_key_frames_of_the_wrong_width_are_refused_by_an_arm_planner():
    d = len(World.build("A").skeleton.dof_names)
    arm = NodeHarness(LocalPlannerNode, "planner_hl", params={"scene": "A", "group": "hl"})
    arm.feed(PLAN_ROOT, root_plan(np.zeros(d)))
    arm.feed(PLAN_WAIST, GroupPlan(1, "waist", "ctroadmap", True, np.zeros((5, 7)), 1, 1, 0, 0.0, False, ""))
    assert arm.bad_messages == {"/plan/waist": 1}


def test_a_scene_that_cannot_be_loaded_is_refused_by_the_renderer(tmp_path):
    r = NodeHarness(RendererNode, "renderer", params={"nice": 0, "live_fps": 0.0, "video": False})
    r.feed(SCENE, SceneInfo("x", str(tmp_path / "nope.yaml"), "", 5, 0, "ctroadmap", "{}", str(tmp_path)))
    assert r.bad_messages == {"/scene": 1}


def test_a_configuration_of_the_wrong_length_is_refused_by_the_foxglove_node(tmp_path):
    fg = NodeHarness(FoxgloveNode, "foxglove", params={"port": 0, "nice": 0})
    fg.feed(SCENE, SceneInfo("A", "A", "", 5, 0, "ctroadmap", "{}", str(tmp_path)))
    d = len(World.build("A").skeleton.dof_names)
    fg.feed(AVATAR_STATE, AvatarState(0, np.zeros(d + 3), 0.0, 0.0, "play", 0, False, 0, 0))
    fg.feed(PLAN_REQUEST, request(start=np.zeros(2)))
    fg.feed(AVATAR_STATE, AvatarState(0, np.zeros(d), 0.0, 0.0, "play", 0, False, 0, 0))
    assert fg.bad_messages == {"/avatar/state": 1, "/plan/request": 1}
    assert not fg.stopped
    fg.stop()
