"""The key-frame queue and the control loop's rules (flows A, B, C)."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.avatar import load_skeleton
from ctroad.collision import CollisionChecker
from ctroad.collision.others import Track, planned_around
from ctroad.params import Params
from ctroad.planning.global_planner import Command, Lane
from ctroad.planning.segment import SegmentPlan
from ctroad.playback import Flow, KeyFrameQueue, Playback
from ctroad.playback.queue import QueueError

from .fields import box, scene_of

SK = load_skeleton()
D = len(SK.dof_index)
T = 200_000_000  # ns


def test_queue_samples_linearly_and_consumes_what_was_played():
    q = KeyFrameQueue(SK, 3, T)
    a = np.zeros(D)
    b = np.ones(D)
    q.reset(0, a, 0.0)
    q.commit([T], b[None], np.array([0.2]))
    mid, dist = q.sample(T // 4)
    np.testing.assert_allclose(mid, 0.25)
    assert dist == pytest.approx(0.05)
    assert q.pending(T // 4) == 1 and q.free_slots(T // 4) == 2
    assert q.consume(T) == 1 and q.frames[0].time_ns == T
    np.testing.assert_allclose(q.sample(5 * T)[0], 1.0)  # holds the tail past its end
    with pytest.raises(QueueError, match="does not follow the tail"):
        q.commit([3 * T], b[None], np.array([0.4]))


def test_fingerprint_depends_on_every_committed_frame():
    def run(value):
        q = KeyFrameQueue(SK, 3, T)
        q.reset(0, np.zeros(D), 0.0)
        q.commit([T, 2 * T], np.full((2, D), value), np.zeros(2))
        return q.fingerprint()
    assert run(1.0) == run(1.0) != run(1.0 + 1e-12)


def make_playback(scene=None, guard=True):
    scene = scene or scene_of([])
    checker = CollisionChecker(SK, scene)
    start = np.zeros(D)
    return Playback(SK, checker, Params(), 3, start=start, lane=Lane(np.zeros(2), 0.0), guard=guard)


def plan_for(req, success=True, group_values=None):
    n = len(req.times_s) - 1
    frames = {g: np.tile(req.start[SK.group_slice(g)], (n, 1)) for g in ("root", "waist", "hl", "hr")}
    frames["root"][:, 1] = np.linspace(0.2, 0.2 * n, n)
    if group_values:
        frames.update(group_values)
    return SegmentPlan(req.segment_id, success, frames, np.linspace(0, 0.2 * n, n + 1))


def test_a_segment_is_committed_only_when_all_groups_succeeded():
    pb = make_playback()
    pb.command(0, Command(1.0))
    req = pb.want_plan(0)
    assert req is not None and pb.want_plan(0) is None  # one request outstanding at a time
    assert not pb.on_plan(plan_for(req, success=False), 0)
    assert pb.queue.pending(0) == 0 and pb.stats.failures == 1
    req = pb.want_plan(T)  # retried one T_interval later
    assert req is not None
    assert pb.on_plan(plan_for(req), T)
    assert pb.queue.pending(T) == 3 and pb.flow == Flow.PLAY


def test_stale_answers_are_dropped_and_reversal_resets():
    pb = make_playback()
    pb.command(0, Command(1.0))
    req = pb.want_plan(0)
    pb.command(10, Command(-1.0))  # reversed: flow C, the outstanding request is stale
    assert pb.flow == Flow.RESET
    assert not pb.on_plan(plan_for(req), 10)
    assert pb.stats.stale_answers == 1
    assert pb.want_plan(10).command.speed == -1.0


def test_replanning_starts_after_more_than_one_key_frame_was_consumed():
    pb = make_playback()
    pb.command(0, Command(1.0))
    pb.on_plan(plan_for(pb.want_plan(0)), 0)
    pb.show(T)
    assert pb.want_plan(T) is None  # one consumed: keep playing
    pb.show(2 * T)
    req = pb.want_plan(2 * T)  # two consumed: plan from the tail
    assert req is not None and req.times_s[0] == pytest.approx(0.6)


def test_the_guard_refuses_a_colliding_frame_and_resets():
    scene = scene_of([box("wall", [0.0, 1.0, 0.5], [2.0, 2.0, 0.1])])
    for guard in (True, False):
        pb = make_playback(scene, guard=guard)
        pb.command(0, Command(1.0))
        req = pb.want_plan(0)
        pb.on_plan(plan_for(req), 0)  # walks straight into the wall
        shown = [pb.show(t) for t in range(0, 3 * T, T // 8)]
        assert pb.stats.collisions_shown > 0
        checker = CollisionChecker(SK, scene)
        displayed_colliding = [f for f in shown if checker.contacts(f.q)]
        if guard:
            assert not displayed_colliding and pb.stats.resets >= 2
        else:
            assert displayed_colliding  # canned animation, as games show it


def test_the_queue_running_dry_is_flow_c():
    pb = make_playback()
    pb.command(0, Command(1.0))
    pb.on_plan(plan_for(pb.want_plan(0)), 0)
    frame = pb.show(4 * T)
    assert pb.stats.starvations == 1 and frame.flow == Flow.RESET


def prefix_for(req, k):
    """A successful anytime answer with only the first k key frames, the arms moving."""
    plan = plan_for(req)
    frames = {g: f[:k].copy() for g, f in plan.frames.items()}
    frames["hl"][:, 0] = np.linspace(0.05, 0.05 * k, k)
    return SegmentPlan(req.segment_id, True, frames, plan.distances[:k + 1], partial=True)


def test_an_anytime_prefix_is_committed_and_the_rest_asked_for_at_once():
    """A prefix fills part of the queue; the next request starts at its last frame, at
    once, and what is shown never jumps between the two answers."""
    pb = make_playback()
    pb.command(0, Command(1.0))
    req = pb.want_plan(0)
    assert pb.on_plan(prefix_for(req, 1), 0)
    assert pb.queue.pending(0) == 1 and pb.stats.prefixes == 1
    nxt = pb.want_plan(0)                       # due now, not after two frames are consumed
    assert nxt is not None and nxt.times_s[0] == pytest.approx(T / 1e9)
    np.testing.assert_allclose(nxt.start, pb.queue.tail.q)
    assert pb.on_plan(plan_for(nxt), 0)
    assert pb.queue.pending(0) == 3
    shown = np.array([pb.show(t).q for t in range(0, 3 * T, T // 20)])
    steps = np.abs(np.diff(shown[:, SK.group_slice("hl")], axis=0)).max()
    assert steps <= 0.05 / 20 + 1e-9            # the prefix's slope, nothing more: no jump
    assert pb.stats.starvations == 0 and pb.flow == Flow.PLAY


def test_a_prefix_no_longer_than_the_lookahead_is_a_failure():
    """Committing frames without the look-ahead's free way after them could walk into the
    dead end the look-ahead is there to see."""
    scene = scene_of([])
    pb = Playback(SK, CollisionChecker(SK, scene), Params(), 3, start=np.zeros(D), lane=Lane(np.zeros(2), 0.0),
                  lookahead_frames=2)
    pb.command(0, Command(1.0))
    req = pb.want_plan(0)
    assert len(req.times_s) - 1 == 3 + 2
    assert not pb.on_plan(prefix_for(req, 2), 0)
    assert pb.queue.pending(0) == 0 and pb.stats.failures == 1
    req = pb.want_plan(T)
    assert pb.on_plan(prefix_for(req, 4), T)     # 4 answered, 2 of them committed
    assert pb.queue.pending(T) == 2


def _walking(name: str, x: float, times_s) -> Track:
    """Another avatar's track: x (m) beside the lane, walking along it at 1 m/s, with key
    frames committed at times_s (s)."""
    times = np.asarray(times_s, float)
    q = np.zeros((len(times), D))
    q[:, SK.dof_index["x"]] = x
    q[:, SK.dof_index["z"]] = times
    return Track(name, times, q, times.copy())


def _yielding(*others: Track) -> Playback:
    pb = Playback(SK, CollisionChecker(SK, scene_of([])), Params(), 3, start=np.zeros(D),
                  lane=Lane(np.zeros(2), 0.0), yields_to=("a0",))
    pb.others = others
    pb.command(0, Command(1.0))
    return pb


def test_an_avatar_commits_nothing_near_one_with_the_right_of_way_past_what_that_one_committed():
    """Two avatars that both committed key frames past what the other had would each
    have planned around the other's arms held as they were: the one that comes later in
    the scene's order (here after a0, before a2) waits for a0's frames there, and asks
    for the rest once a0 has committed further."""
    a2 = _walking("a2", 0.8, [0.0, 0.1])               # comes after: it holds nothing back
    pb = _yielding(_walking("a0", 0.8, [0.0, 0.2, 0.4]), a2)
    req = pb.want_plan(0)
    assert pb.on_plan(plan_for(req), 0)
    assert [f.time_ns for f in pb.queue.frames][1:] == [T, 2 * T]    # up to a0's last key frame
    assert pb.stats.yields == 1 and pb.stats.failures == 0 and pb.stats.prefixes == 0
    assert pb.want_plan(T) is None                      # a0 has committed nothing further
    pb.others = (_walking("a0", 0.8, [0.2, 0.4, 0.6, 0.8, 1.0]), a2)
    nxt = pb.want_plan(T)                               # now it has: at once
    assert nxt is not None and nxt.times_s[0] == pytest.approx(0.4)
    assert pb.on_plan(plan_for(nxt), T)
    assert pb.queue.tail.time_ns == 4 * T and pb.stats.yields == 1   # the room there was, all within a0's


def test_an_answer_wholly_past_the_right_of_way_waits_and_is_no_failure():
    pb = _yielding(_walking("a0", 0.8, [0.0, 0.1]))
    req = pb.want_plan(0)
    assert not pb.on_plan(plan_for(req), 0)             # its first frame (0.2 s) is past a0's
    assert pb.queue.pending(0) == 0
    assert pb.stats.failures == 0 and pb.stats.successes == 1 and pb.stats.yields == 1
    assert pb.want_plan(0) is None
    pb.others = (_walking("a0", 0.8, [0.1, 0.3, 0.5]),)
    req = pb.want_plan(0)
    assert req is not None and pb.on_plan(plan_for(req), 0)
    assert pb.queue.pending(0) == 2                     # 0.2 and 0.4 s: not 0.6


def test_the_right_of_way_holds_only_near():
    pb = _yielding(_walking("a0", 5.0, [0.0, 0.1]))    # roots 5 m apart
    req = pb.want_plan(0)
    assert pb.on_plan(plan_for(req), 0) and pb.queue.pending(0) == 3 and pb.stats.yields == 0


def test_an_avatar_whose_track_has_run_out_holds_no_one_up():
    """Its last key frame is behind the clock: it stands there, or its pipeline is gone
    (a wall-clock graph keeps the last track heard); waiting for it would wait for ever."""
    pb = _yielding(_walking("a0", 0.8, [0.0, 0.1, 0.2, 0.4]))
    req = pb.want_plan(0)
    assert pb.on_plan(plan_for(req), 0) and pb.queue.pending(0) == 2
    assert pb.want_plan(T) is None                       # waiting for a0 to commit past 0.4 s
    assert pb.want_plan(3 * T) is not None               # 0.6 s: a0's track ran out at 0.4 s


def test_the_right_of_way_is_off_at_zero_and_then_planners_see_the_predicted_tracks_alone():
    pb = Playback(SK, CollisionChecker(SK, scene_of([])), Params(right_of_way_m=0.0), 3, start=np.zeros(D),
                  lane=Lane(np.zeros(2), 0.0), yields_to=("a0",))
    pb.others = (_walking("a0", 0.8, [0.0, 0.1]),)
    pb.command(0, Command(1.0))
    req = pb.want_plan(0)
    assert pb.on_plan(plan_for(req), 0) and pb.queue.pending(0) == 3 and pb.stats.yields == 0
    a0, a2 = _walking("a0", 0.8, [0.0, 0.2]), _walking("a2", -0.8, [0.0, 0.2])
    assert [t.name for t in planned_around((a0, a2), None)] == ["a0", "a2"]
    # a0, which this avatar yields to, walks on; a2 yields to this avatar: as committed,
    # standing where its track ends (it waits for this one)
    both = planned_around((a0, a2), frozenset({"a0"}))
    assert [t.name for t in both] == ["a0", "a2"] and both[1] is a2
    assert both[0].times_s[-1] > a0.times_s[-1]          # the predicted one walks on past the track
