"""The session core, sans IO: the tick, the answer path and the segment protocol."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.planning import registry
from ctroad.planning.base import PlanResult, PlanStats
from ctroad.planning.global_planner import Command, RootPlan
from ctroad.playback.loop import Flow
from ctroad.session import Session, World
from ctroad.session.protocol import (WAIST_ATTEMPTS, GroupCall, GroupInbox, RootAnswer, SegmentAnswers,
                                     SegmentPlanner, WaistRetry, decide, latency_split, parents_for,
                                     waist_conflict)
from ctroad.sim.runner import run_pass_test
from ctroad.units import NS
from tests.core.fields import scene_of

WORLD = World.build(scene_of([]))
SK = WORLD.skeleton
FRAME_NS = int(round(NS / WORLD.params.frame_rate))


def session(planner="ctroadmap", **kw) -> Session:
    return Session(WORLD, 3, 0, planner, registry.specs(planner), **kw)


def ok(frames, checks=5) -> PlanResult:
    return PlanResult(True, np.asarray(frames, float), PlanStats(checks=checks))


def failed(reason="no path", checks=7, reached=0) -> PlanResult:
    return PlanResult(False, None, PlanStats(checks=checks, reached=reached), reason)


def root_plan(n=3) -> RootPlan:
    poses = np.zeros((n + 1, 3))
    poses[:, 1] = np.linspace(0, 0.2 * n, n + 1)
    return RootPlan(True, poses, poses[:, 1].copy(), checks=4)


def test_the_session_starts_standing_at_the_start_and_asks_once_the_user_moves():
    s = session()
    frame, req = s.tick(0, Command())
    assert req is None and frame.flow == Flow.RESET
    np.testing.assert_allclose(frame.q[SK.group_slice("root")], WORLD.scene.start)
    frame, req = s.tick(FRAME_NS, Command(1.0))
    assert req is not None and req.segment_id == 1
    # |Q| = 3 plus the improved search's declared look-ahead of 3
    assert len(req.times_s) == 3 + registry.specs("ctroadmap").lookahead_frames + 1
    assert s.tally.slack_s == [pytest.approx(0.0)]


def test_an_answer_commits_a_segment_and_the_tally_counts_every_call():
    s = session()
    s.tick(0, Command(1.0))
    req = s.playback.outstanding
    plan = SegmentPlanner(WORLD, lambda: registry.create("ctroadmap"), seed=0).plan(req)
    assert plan.success
    assert s.answer(plan, 0, 0.004)
    assert s.tally.call_latencies_s == [0.004] and s.tally.call_checks == [sum(x.checks for x in plan.stats.values())]
    frame, _ = s.tick(FRAME_NS, Command(1.0))
    assert frame.flow == Flow.PLAY and frame.queue_length == 3


def test_a_planner_that_plays_unchecked_turns_the_guard_off():
    assert session("canned").guard is False and session("ctroadmap").guard is True


def test_finish_line_and_time_limit():
    s = session(time_limit_s=1.0)
    assert not s.over(int(1.0 * NS)) and s.over(int(1.0 * NS) + FRAME_NS)
    rec = run_pass_test(scene_of([], finish=1.0), 3, 0)
    assert rec.summary["passed"] and rec.summary["passed_time_s"] < 3
    endless = session(stop_at_finish=False, time_limit_s=float("inf"))
    assert not endless.over(10 ** 15)


def test_a_request_is_abandoned_when_its_answer_is_overdue():
    s = session()
    s.tick(0, Command(1.0))
    assert s.expire(NS, 2 * NS) is None
    assert s.expire(3 * NS, 2 * NS) == 1
    assert s.playback.outstanding is None and s.playback.stats.timeouts == 1


# -- the segment protocol --------------------------------------------------------------------

def test_parents_hold_the_root_everywhere_and_the_waist_from_key_frame_1():
    start = np.arange(len(SK.dof_index), dtype=float)
    root = root_plan()
    waist = np.full((3, 2), 9.0)
    p = parents_for(SK, start, root.poses, waist)
    np.testing.assert_array_equal(p[:, SK.group_slice("root")], root.poses)
    np.testing.assert_array_equal(p[0, SK.group_slice("waist")], start[SK.group_slice("waist")])
    np.testing.assert_array_equal(p[1:, SK.group_slice("waist")], waist)
    np.testing.assert_array_equal(p[:, SK.group_slice("hl")], np.tile(start[SK.group_slice("hl")], (4, 1)))


def test_decide_waits_for_all_groups_and_fails_on_the_first_failure():
    root = root_plan()
    assert decide(1, root, []) is None
    assert decide(1, root, [{"waist": ok(np.zeros((3, 2)))}]) is None
    plan = decide(1, root, [{"waist": failed("blocked")}])
    assert not plan.success and plan.failed_group == "waist" and plan.reason == "blocked"
    arms = {"waist": ok(np.zeros((3, 2))), "hl": ok(np.zeros((3, 4))), "hr": failed()}
    assert decide(1, root, [arms]) is None                 # an arm failed: the waist plans again
    last = [arms] * WAIST_ATTEMPTS
    plan = decide(1, root, last)
    assert not plan.success and plan.failed_group == "hr" and plan.stats["hr"].checks == 7 * WAIST_ATTEMPTS
    again = {"waist": ok(np.ones((3, 2))), "hl": ok(np.zeros((3, 4))), "hr": ok(np.ones((3, 4)))}
    plan = decide(1, root, [arms, again])
    assert plan.success and plan.root_checks == 4 and plan.stats["waist"].checks == 10
    np.testing.assert_array_equal(plan.frames["root"], root.poses[1:])
    np.testing.assert_array_equal(plan.frames["waist"], np.ones((3, 2)))
    bad_root = RootPlan(False, reason="no way past", checks=2)
    assert decide(1, bad_root, []).failed_group == "root"


def test_a_prefix_answer_shortens_the_segment():
    root = root_plan(4)
    answers = {"waist": ok(np.zeros((4, 2))), "hl": ok(np.zeros((2, 4))), "hr": ok(np.zeros((4, 4)))}
    plan = decide(1, root, [answers])
    assert plan.success and plan.partial and len(plan.distances) == 3
    assert all(len(f) == 2 for f in plan.frames.values())


def test_a_late_answer_s_latency_is_split_into_the_waist_the_slower_arm_and_the_rest():
    """Playback logs where a late answer's time went: the waist's calls (every attempt),
    the slower arm's (the arms plan side by side) and what is left for the graph."""
    def timed(result, seconds):
        result.stats.elapsed_s = seconds
        return result

    root = root_plan()
    first = {"waist": timed(ok(np.zeros((3, 2))), 0.010), "hl": timed(ok(np.zeros((3, 4))), 0.004),
             "hr": timed(failed(), 0.020)}
    again = {"waist": timed(ok(np.ones((3, 2))), 0.006), "hl": timed(ok(np.zeros((3, 4))), 0.003),
             "hr": timed(ok(np.ones((3, 4))), 0.005)}
    plan = decide(1, root, [first, again])
    split = latency_split(plan, 0.080)
    assert plan.attempts == split["waist_attempts"] == 2
    assert split["latency_ms"] == pytest.approx(80.0)
    assert split["waist_ms"] == pytest.approx(16.0) and split["arms_ms"] == pytest.approx(25.0)
    assert split["graph_ms"] == pytest.approx(80.0 - 16.0 - 25.0)
    assert decide(1, root, [again]).attempts == 1
    assert "to_waist_ms" not in latency_split(plan, 0.080, 1, 2)   # two attempts: no hops


def test_a_late_answer_s_time_is_followed_hop_by_hop():
    """With the wall clock of the request and of the answer and the calls' own start
    times, the rest of an answer's latency is split into its hops: to the waist's start
    (the root planner's own time in it), from the waist's end to the start of the arm
    that finished last, and from that arm's end to playback."""
    def timed(result, started_ms, seconds):
        result.stats.started_ns, result.stats.elapsed_s = int(1e12 + started_ms * 1e6), seconds
        return result

    root = root_plan()
    root.elapsed_s = 0.004
    answers = {"waist": timed(ok(np.zeros((3, 2))), 20.0, 0.010),              # 20 -> 30 ms
               "hl": timed(ok(np.zeros((3, 4))), 35.0, 0.012),                 # 35 -> 47
               "hr": timed(ok(np.zeros((3, 4))), 33.0, 0.020)}                 # 33 -> 53: last
    plan = decide(1, root, [answers])
    sent, received = int(1e12), int(1e12 + 60e6)
    split = latency_split(plan, 0.060, sent, received)
    assert split["root_ms"] == pytest.approx(4.0)
    assert split["to_waist_ms"] == pytest.approx(20.0)
    assert split["waist_to_arm_ms"] == pytest.approx(3.0)         # hr started at 33, 3 ms after the waist
    assert split["arm_to_answer_ms"] == pytest.approx(7.0)        # hr ended at 53, the answer came at 60
    assert split["to_waist_ms"] + split["waist_ms"] + split["waist_to_arm_ms"] + 20.0 + split["arm_to_answer_ms"] \
        == pytest.approx(split["latency_ms"])
    assert "to_waist_ms" not in latency_split(plan, 0.060)        # without the stamps: the split alone


def _root(seg, n=3):
    return RootAnswer(seg, np.zeros(len(SK.dof_index)), np.arange(n + 1) * 0.2, root_plan(n))


def test_an_arm_plans_on_each_waist_answer_of_its_segment_and_drops_older_segments():
    inbox = GroupInbox("hl")
    assert inbox.add_root(_root(1)) == []             # waits for the waist
    assert inbox.add_root(_root(2)) == []
    assert inbox.add_waist(2, 0, failed()) == []      # a failed waist makes no call
    (call,) = inbox.add_waist(2, 0, ok(np.zeros((3, 2))))
    assert call.segment == 2 and call.attempt == 0 and call.waist.shape == (3, 2)
    (again,) = inbox.add_waist(2, 1, ok(np.ones((3, 2))))   # the waist planned again
    assert again.attempt == 1 and again.waist[0, 0] == 1.0
    assert inbox.waiting == 1                         # segment 1 was superseded; 2's root stays
    early = GroupInbox("hr")          # the bus keeps order: a waist answer never precedes its root
    assert early.unknown(3) == "unknown" and early.add_waist(3, 0, ok(np.zeros((3, 2)))) == []
    assert early.add_root(_root(3)) == [] and early.waiting == 1      # nothing of it was kept
    assert inbox.unknown(1) == "expired" and inbox.add_waist(1, 0, ok(np.zeros((3, 2)))) == []
    waist = GroupInbox("waist")
    assert waist.add_waist(1, 0, ok(np.zeros((3, 2)))) == []   # the waist needs only the root
    assert [c.segment for c in waist.add_root(_root(3))] == [3]


def test_the_waist_plans_again_avoiding_where_an_arm_got_stuck():
    retry = WaistRetry()
    call = GroupCall("waist", _root(4))
    own = ok(np.arange(6, dtype=float).reshape(3, 2))
    retry.add_own(call, own)
    assert retry.add_arm(4, "hl", 0, failed(reached=1)) is None     # the other arm has not answered
    nxt = retry.add_arm(4, "hr", 0, ok(np.zeros((3, 4))))
    assert nxt.group == "waist" and nxt.attempt == 1 and nxt.segment == 4
    np.testing.assert_array_equal(nxt.conflict[1], own.keyframes[0:1])   # key frames 1..3 around the stall
    np.testing.assert_array_equal(nxt.conflict[3], own.keyframes[2:3])
    assert waist_conflict(own.keyframes, {"hl": ok(np.zeros((3, 4)))}) is None
    fine = WaistRetry()
    fine.add_own(call, own)
    fine.add_arm(4, "hl", 0, ok(np.zeros((3, 4))))
    assert fine.add_arm(4, "hr", 0, ok(np.zeros((3, 4)))) is None  # both arms fine: nothing to do


def test_playback_side_gathers_answers_per_segment_and_attempt_and_ignores_unknown_ones():
    answers = SegmentAnswers()
    answers.expect(5)
    assert answers.add_group(6, "waist", 0, ok(np.zeros((3, 2)))) is None and 6 not in answers
    assert answers.add_group(5, "hl", 0, ok(np.zeros((3, 4)))) is None     # before the root: held
    assert answers.add_root(5, root_plan()) is None
    assert answers.add_group(5, "waist", 0, ok(np.zeros((3, 2)))) is None
    assert answers.add_group(5, "hr", 0, failed(reached=2)) is None        # waits for the waist's re-plan
    assert answers.add_group(5, "waist", 1, ok(np.zeros((3, 2)))) is None
    assert answers.add_group(5, "hl", 1, ok(np.zeros((3, 4)))) is None
    plan = answers.add_group(5, "hr", 1, ok(np.zeros((3, 4))))
    assert plan.success and 5 not in answers and len(answers) == 0


@pytest.mark.parametrize("jitter_ms", [0.0, 3.0])
def test_the_pass_test_user_backs_off_one_window_after_the_avatar_stopped(jitter_ms):
    # A wall clock's frames are not exactly one tick apart: the stuck test must fire one
    # window after the avatar stopped whatever the spacing, not only when a sample falls
    # exactly one window back (it used to wait ten seconds in the process graph).
    from ctroad.params import Params
    from ctroad.sim.driver import PassTestDriver
    p = Params()
    driver = PassTestDriver(p)
    rng = np.random.default_rng(0)
    t, progress, stopped_at, backed_at = 0.0, 0.0, 2.0, None
    while t < 6.0 and backed_at is None:
        cmd = driver.command(t, progress)
        if cmd.speed < 0:
            backed_at = t
        if t < stopped_at:
            progress += cmd.speed * p.walk_speed / p.frame_rate
        t += 1 / p.frame_rate + rng.uniform(-jitter_ms, jitter_ms) / 1e3
    assert backed_at is not None and driver.stuck_times == 1
    assert abs(backed_at - stopped_at - p.stuck_window_s) <= 2 / p.frame_rate


def test_the_garbage_collector_runs_between_planning_calls_not_inside_them():
    """A full collection of a planner's heap is longer than a call may take, so a
    segment's planning runs with the collector off: even set to collect at every
    allocation, it makes no pass inside the call, makes them again after (nothing goes
    uncollected), and a collector the caller had turned off stays off."""
    import gc

    s = session()
    s.tick(0, Command(1.0))
    req = s.playback.outstanding
    planner = SegmentPlanner(World.build("C"), lambda: registry.create("ctroadmap"), seed=0)
    inside, passes = [False], {"inside": 0, "after": 0}

    def seen(phase, info):
        if phase == "start":
            passes["inside" if inside[0] else "after"] += 1

    body = planner._plan   # what runs inside the deferral

    def marked(r):
        inside[0] = True
        try:
            return body(r)
        finally:
            inside[0] = False

    planner._plan = marked
    timed = planner.plan

    threshold = gc.get_threshold()
    gc.callbacks.append(seen)
    try:
        gc.set_threshold(1)
        assert timed(req).success
        [object() for _ in range(3)], [[] for _ in range(3)]
        assert passes == {"inside": 0, "after": passes["after"]} and passes["after"] > 0
        gc.disable()
        timed(req)
        assert not gc.isenabled()
    finally:
        gc.enable()
        gc.set_threshold(*threshold)
        gc.callbacks.remove(seen)
