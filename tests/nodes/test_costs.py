"""What one message may cost a node is bounded before any work is done.

Through the node harness (the real nodes, codec and delivery): a request beyond the
planner's horizon in seconds or with other avatars' tracks dearer than one request may
be is refused with a counted reason and answered with a failure (playback asks again,
lockstep goes on); answers for segments a planner has no root for are dropped at once
and counted, and nothing of them is kept.
"""
from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
import pytest

from ctroad.messages import encode
from ctroad.messages.avatar import (MAX_AVATARS, MAX_KEY_FRAMES, PLAN_HL, PLAN_REQUEST, PLAN_ROOT, PLAN_WAIST,
                                    AvatarTrack, GroupPlan, PlanRequest, RequestCost, RootPlan, planning_horizon_s)
from ctroad.nodes.global_planner import GlobalPlannerNode
from ctroad.nodes.local_planner import LocalPlannerNode
from ctroad.runtime.testing import NodeHarness
from ctroad.session import World

INTERVAL_NS = 200_000_000


@pytest.fixture(scope="module")
def dof() -> int:
    return len(World.build("A").skeleton.dof_names)


def request(dof: int, **change) -> PlanRequest:
    base = PlanRequest(1, 0, np.zeros(dof), 0.0, np.arange(6, dtype=np.int64) * INTERVAL_NS, 1.0, 0.0,
                       np.zeros(2), 0.0)
    return replace(base, **change)


def crowd(dof: int, avatars: int, rows: int) -> list[AvatarTrack]:
    """Other avatars standing in a row 5 m to the side, each track `rows` long."""
    out = []
    for i in range(avatars):
        q = np.zeros((rows, dof))
        q[:, 0], q[:, 1] = 5.0, float(i)
        out.append(AvatarTrack(f"o{i}", 0, np.arange(rows) * 0.2, q, np.zeros(rows)))
    return out


def test_the_cost_model_refuses_what_no_planner_can_afford():
    horizon = planning_horizon_s(0.2)
    assert horizon == MAX_KEY_FRAMES * 0.2
    assert RequestCost(1.0, 5, 60).refusal(horizon, 20) is None
    kind, detail = RequestCost((2**63 - 1) / 1e9, 1, 0).refusal(horizon, 20)
    assert kind == "key frames beyond the planner's horizon" and "220 s" in detail
    kind, detail = RequestCost(1.0, 5, MAX_AVATARS * (MAX_KEY_FRAMES + 1)).refusal(horizon, 20)
    assert kind == "other avatars' tracks beyond what one request may cost" and "at most 16384" in detail


def test_a_request_to_the_end_of_time_is_refused_and_answered_with_a_failure(dof):
    """times_ns = [0, 2**63 - 1]: two key frames, every field valid; it once made the
    global planner allocate 687 GiB."""
    gp = NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"})
    t0 = time.perf_counter()
    for _ in range(7):                                   # more than any respawn cap
        gp.feed(PLAN_REQUEST, request(dof, times_ns=np.array([0, 2**63 - 1], np.int64)))
    assert time.perf_counter() - t0 < 1.0
    assert gp.refusals == {("/plan/request", "key frames beyond the planner's horizon"): 7}
    answers = gp.sent(PLAN_ROOT)
    assert len(answers) == 7 and not any(a.success for a in answers)
    assert answers[0].reason == "refused: key frames beyond the planner's horizon"
    gp.feed(PLAN_REQUEST, request(dof))                  # and it goes on planning
    assert gp.sent(PLAN_ROOT)[-1].success


def test_a_request_with_a_crowd_of_long_tracks_is_refused_before_it_is_planned(dof):
    """64 other avatars' tracks of 1,101 frames (10.7 MB, within every field's limit):
    it grew the global planner by 6.8 GB for 37.6 s."""
    gp = NodeHarness(GlobalPlannerNode, "global_planner", params={"scene": "A"})
    big = request(dof, others=crowd(dof, MAX_AVATARS, MAX_KEY_FRAMES + 1))
    assert len(encode(big)) > 10_000_000
    t0 = time.perf_counter()
    gp.feed(PLAN_REQUEST, big)
    assert time.perf_counter() - t0 < 1.0
    assert gp.refusals == {("/plan/request", "other avatars' tracks beyond what one request may cost"): 1}
    (answer,) = gp.sent(PLAN_ROOT)
    assert not answer.success and answer.others == []
    gp.feed(PLAN_REQUEST, request(dof, others=crowd(dof, 2, 6)))   # a crowd within the cost: planned
    assert gp.sent(PLAN_ROOT)[-1].success and len(gp.refusals) == 1


def root_plan(dof: int, segment: int = 1, others: list | None = None) -> RootPlan:
    times = np.arange(6, dtype=np.int64) * INTERVAL_NS
    poses = np.zeros((6, 3))
    poses[:, 1] = np.linspace(0, 1, 6)
    return RootPlan(segment, True, np.zeros(dof), times, poses, poses[:, 1].copy(), 0, "", others=others or [])


def test_a_local_planner_refuses_a_root_dearer_than_one_request_may_be(dof):
    waist = NodeHarness(LocalPlannerNode, "planner_waist", params={"scene": "A", "group": "waist"})
    waist.feed(PLAN_ROOT, root_plan(dof, others=crowd(dof, MAX_AVATARS, MAX_KEY_FRAMES + 1)))
    assert waist.refusals == {("/plan/root", "other avatars' tracks beyond what one request may cost"): 1}
    (answer,) = waist.sent(PLAN_WAIST)
    assert not answer.success and answer.segment == 1 and answer.reason.startswith("refused:")


def waist_answer(segment: int, attempt: int = 0) -> GroupPlan:
    return GroupPlan(segment, "waist", "ctroadmap", True, np.zeros((5, 2)), 1, 1, 0, 0.0, False, "", attempt)


def test_answers_for_segments_without_a_root_are_dropped_at_once_and_kept_nowhere(dof):
    """3,000 waist answers for segments nobody asked for once grew each arm planner by
    ~53 MB, never freed."""
    arm = NodeHarness(LocalPlannerNode, "planner_hl", params={"scene": "A", "group": "hl"})
    for s in range(2, 3002):
        arm.feed(PLAN_WAIST, waist_answer(s))
    assert arm.refusals == {("/plan/waist", "an answer for an unknown segment"): 3000}
    assert arm.node.inbox.waiting == 0
    arm.feed(PLAN_ROOT, root_plan(dof, segment=5000))
    arm.feed(PLAN_WAIST, waist_answer(5000))             # the real one is planned
    assert [a.segment for a in arm.sent(PLAN_HL)] == [5000]
    arm.feed(PLAN_WAIST, waist_answer(4999))             # older than the newest root: expired
    arm.feed(PLAN_WAIST, waist_answer(5000, attempt=9))  # an attempt the waist never makes
    assert arm.refusals[("/plan/waist", "an answer for an expired segment")] == 1
    assert arm.refusals[("/plan/waist", "an attempt the waist never makes")] == 1
    assert arm.node.inbox.waiting == 1                   # the root of 5000 alone


def test_the_waist_refuses_arm_answers_to_answers_it_never_gave(dof):
    waist = NodeHarness(LocalPlannerNode, "planner_waist", params={"scene": "A", "group": "waist"})
    arm = GroupPlan(7, "hl", "ctroadmap", False, np.zeros((0, 4)), 1, 1, 0, 0.0, False, "stuck")
    for _ in range(100):
        waist.feed(PLAN_HL, arm)
    assert waist.refusals == {("/plan/hl", "an answer for an unknown segment"): 100}
    assert waist.sent(PLAN_WAIST) == []


def test_valid_messages_on_ever_new_names_cannot_grow_the_log_for_good(tmp_path):
    from ctroad.messages.demo import DemoSample
    from ctroad.nodes.recorder import MAX_CHANNELS, Recorder
    rec = NodeHarness(Recorder, "recorder", params={"out": str(tmp_path / "r.mcap")})
    body = encode(DemoSample(1, 0, 1.0, np.zeros(4, np.uint8)))
    for i in range(MAX_CHANNELS + 10):
        rec.feed_body(f"/fuzz/t{i}", body, sender="cli/1")
    assert rec.refusals == {(f"/fuzz/t{i}", "more topics than a log holds"): 1
                            for i in range(MAX_CHANNELS, MAX_CHANNELS + 10)}
    rec.stop()
    assert rec.node.stats()["topics"] == MAX_CHANNELS


def test_playback_refuses_answers_for_segments_it_has_no_open_request_for(tmp_path):
    """Answers for segments playback never asked for (or has decided) are refused and
    counted at its door, and nothing is kept for them; the avatar plans on."""
    from ctroad.messages.avatar import CMD, PLAN_REQUEST, Cmd
    from ctroad.nodes.playback import PlaybackNode

    pb = NodeHarness(PlaybackNode, "playback", params={"scene": "A", "queue_size": 4, "out": str(tmp_path)})
    pb.advance(33_333_333)
    pb.feed(CMD, Cmd(pb.now_ns, 1.0, 0.0, "test"))
    pb.advance(33_333_333)
    (req,) = pb.sent(PLAN_REQUEST)
    for s in range(100, 1100):
        pb.feed(PLAN_ROOT, root_plan(len(req.start), segment=s))
    assert pb.refusals == {("/plan/root", "an answer for a segment not open"): 1000}
    assert len(pb.node.answers) == 1 and req.segment in pb.node.answers
