"""The C-T roadmap search: its rules, its determinism, and what playback shows."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from ctroad.avatar import load_skeleton
from ctroad.avatar.skeleton import LOCAL_GROUPS
from ctroad.collision import CollisionChecker
from ctroad.params import Params
from ctroad.planning import ctroadmap, registry
from ctroad.planning.context import SegmentContext, lipschitz, lipschitz_units
from ctroad.sim.runner import run_pass_test

from .fields import box, obstacle_fields, scene_of

SKELETON = load_skeleton()
SLOW = settings(max_examples=5, deadline=None, suppress_health_check=[HealthCheck.too_slow])
#: The improved search without carrying answers on (``reuse``) and aiming at the nearest
#: free target, held or not (``hold_targets`` off): for tests of what the search does in
#: the close passes and the dead ends that both now keep the runs out of.
NEAREST_TARGETS = {"reuse": False, "hold_targets": False}


@SLOW
@given(obstacle_fields())
def test_playback_never_shows_a_colliding_configuration(scene):
    run = run_pass_test(scene, 4, 0, "ctroadmap", keep_frames=True, skeleton=SKELETON, max_time_s=8)
    checker = CollisionChecker(SKELETON, scene)
    assert run.summary["collisions_shown"] == 0
    for frame in run.frames:
        assert not checker.contacts(frame.q), f"shown at t={frame.time_ns / 1e9:.3f}s"


@SLOW
@given(obstacle_fields())
def test_each_group_moves_at_most_one_edge_per_key_frame(scene):
    """The CTN rule, for both variants: consecutive key frames are closer than r."""
    params = Params()
    for planner in ("ctroadmap", "ctroadmap-paper"):
        run = run_pass_test(scene, 4, 1, planner, keep_frames=True, skeleton=SKELETON, max_time_s=5)
        assert any(kind == "commit" for _, kind in run.history)
        for (a, _), (b, kind) in zip(run.history, run.history[1:]):
            if kind != "commit":
                continue  # a reset restarts from the shown configuration
            assert b.time_ns - a.time_ns == int(round(params.t_interval_s * 1e9))
            for group in LOCAL_GROUPS:
                sl = SKELETON.group_slice(group)
                r = params.r_waist if group == "waist" else params.r_arm
                assert np.linalg.norm(b.q[sl] - a.q[sl]) < r + 1e-9


def test_with_no_obstacles_the_plan_is_the_goal_function():
    run = run_pass_test(scene_of([]), 5, 0, "ctroadmap", keep_frames=True, skeleton=SKELETON, max_time_s=4)
    from ctroad.motion.library import bundled_library
    from ctroad.motion.goal import goal_functions

    goals = goal_functions(SKELETON, bundled_library(Params().arm_clips, Params().waist_clips))
    frames = [f for f, kind in run.history if kind == "commit"]
    assert len(frames) > 10
    for f in frames:
        for group in LOCAL_GROUPS:
            want = goals[group].sample(np.array([f.time_ns / 1e9]), np.array([f.distance]))[0]
            np.testing.assert_allclose(f.q[SKELETON.group_slice(group)], want, atol=1e-12)


@pytest.mark.parametrize("planner", ["ctroadmap", "ctroadmap-paper"])
def test_same_seed_same_plan(planner):
    # the first 8 s hold B's obstacles (and the paper variant's failed calls among them)
    a = run_pass_test("B", 4, 7, planner, skeleton=SKELETON, max_time_s=8).summary
    b = run_pass_test("B", 4, 7, planner, skeleton=SKELETON, max_time_s=8).summary
    assert a["planner_calls_total"] > 10 and a["collision_checks_total"] > 1000
    assert a["keyframes_sha256"] == b["keyframes_sha256"]
    assert a["collision_checks_total"] == b["collision_checks_total"]


def test_motion_check_catches_what_key_frame_checks_miss():
    """A thin obstacle the hand sweeps through between two free key frames."""
    scene = scene_of([box("slat", [0.22, 0.85, 0.30], [0.2, 0.1, 0.02])])
    checker = CollisionChecker(SKELETON, scene)
    parents = np.zeros((2, len(SKELETON.dof_index)))
    parents[:, SKELETON.dof_index["z"]] = [0.0, 0.6]
    lip = lipschitz(SKELETON, "hl")
    ctx = SegmentContext(checker, "hl", parents, lipschitz_env=lip, lipschitz_self=lip)
    q = np.array([0.05, 0.1, 0.0, 0.3])
    env, own = ctx.clearance(0, q[None])
    env1, own1 = ctx.clearance(1, q[None])
    assert env[0] > 0.01 and env1[0] > 0.01  # free at both key frames
    assert not ctx.motion_free(1, q, q, (env[0], own[0]), (env1[0], own1[0]), 8)
    # the compiled bisection finds the hand inside the slat, as the exact one does
    from ctroad.collision import kernels

    motion = [(0, None, 1, q, q, ctx._env_motion(1, q, q)[0])]
    assert ctx.compiled_status(motion, 8)[0] == kernels.COLLIDES
    assert not ctx._bisect_env(motion, 8)[0]


@pytest.mark.parametrize("group", LOCAL_GROUPS)
def test_each_primitive_moves_no_further_than_its_own_bound(group):
    """The motion check bounds each unit by its own primitive's row of
    :func:`lipschitz_units`: over random motions (the root turning, the waist and the
    group moving), no point of a cover sphere or a body box moves further than the sum of
    its rows' terms (plus the root's translation), measured along the interpolation."""
    checker = CollisionChecker(SKELETON, scene_of([]))
    body = checker.bodies[group]
    rows = lipschitz_units(SKELETON, group, body)
    assert np.all(rows <= lipschitz(SKELETON, group) + 1e-12)
    sl, wsl = SKELETON.group_slice(group), SKELETON.group_slice("waist")
    yaw, xz = SKELETON.dof_index["yaw"], [SKELETON.dof_index["x"], SKELETON.dof_index["z"]]
    lo, hi = SKELETON.group_limits(group)
    wlo, whi = SKELETON.group_limits("waist")
    rng = np.random.default_rng(3)
    # the farthest points of each primitive, in its shape's frame: a sphere's centre and
    # the points of its surface on the axes; a box's corners
    local = [body.sphere_local[k] + np.vstack([np.zeros(3), body.sphere_radius[k] * np.vstack([np.eye(3), -np.eye(3)])])
             for k in range(len(body.sphere_shape))]
    local += [np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * h for h in body.box_half]
    shape_of = np.concatenate([body.sphere_shape, body.box_shape])
    dofs = np.arange(len(SKELETON.dof_index))
    turning = [yaw, *dofs[wsl], *dofs[sl]]
    worst = np.zeros(len(local))   # the largest share of its bound a primitive's point used
    for trial in range(40 + 4 * len(turning)):
        qa, qb = np.zeros((2, len(SKELETON.dof_index)))
        for q in (qa, qb):
            q[sl] = rng.uniform(lo, hi)
            q[wsl] = rng.uniform(wlo, whi)
            q[yaw] = rng.uniform(-np.pi, np.pi)
            q[xz] = rng.uniform(-1, 1, 2)
        if trial >= 40:   # one DOF turning alone, where the bound is nearly tight
            j = turning[(trial - 40) // 4]
            qb = qa.copy()
            qb[j] = qa[j] + 0.5
        steps = np.linspace(0.0, 1.0, 65)
        qs = (1 - steps[:, None]) * qa + steps[:, None] * qb
        base = checker.kin.group_base(group, qs)
        world = checker.group_world(group, qs[:, sl], base)                 # (65, S, 4, 4)
        shift = float(np.linalg.norm((qb - qa)[xz]))
        bound = rows @ np.where(np.isin(np.arange(len(qa)), xz), 0.0, np.abs(qb - qa))
        for u, (pts, s) in enumerate(zip(local, shape_of)):
            p = world[:, s, :3, :3] @ pts.T + world[:, s, :3, 3:]          # (65, 3, P)
            path = np.linalg.norm(np.diff(p, axis=0), axis=1).sum(axis=0)   # each point's path length
            assert np.all(path <= bound[u] + shift + 1e-9), (group, u, path.max(), bound[u] + shift)
            if shift == 0 and bound[u] > 0:
                worst[u] = max(worst[u], path.max() / bound[u])
    # the rows are each primitive's own, not the group's: most of them are nearly reached
    assert np.median(worst) > 0.9, worst


@SLOW
@given(obstacle_fields())
def test_a_motion_the_check_passes_is_free_at_every_instant(scene):
    """Random motions of an arm and of the waist through random obstacle fields: every
    one the exact motion check passes is free at 200 instants along it (the batched
    clearance, exact near contact)."""
    passed = 0
    for group, z0, ctx, qa, qb in _random_motions(CollisionChecker(SKELETON, scene), ("waist", "hl"), 8, seed=5):
        ca, cb = ctx.clearance(0, qa[None]), ctx.clearance(1, qb[None])
        ca, cb = (ca[0][0], ca[1][0]), (cb[0][0], cb[1][0])
        if min(ca) <= 0 or min(cb) <= 0 or not ctx.motion_free(1, qa, qb, ca, cb, 6):
            continue
        passed += 1
        for s in np.linspace(0.0, 1.0, 200):
            env, own = ctx.clearance_at(s, ((1 - s) * qa + s * qb)[None])
            assert env[0] > 0 and own[0] > 0, (group, z0, s)
    assert passed > 0


def _random_motions(checker, groups, count, *, seed):
    """(group, z0, context, qa, qb): for each group, `count` one-interval segments along
    the walk (z0 from 0.6 to 3.4 m, a 0.2 m step, the root turning a little), each with a
    random motion of the group of at most 0.5 rad a DOF."""
    rng = np.random.default_rng(seed)
    for group in groups:
        lo, hi = SKELETON.group_limits(group)
        lip = lipschitz(SKELETON, group)
        for z0 in np.linspace(0.6, 3.4, count):
            parents = np.zeros((2, len(SKELETON.dof_index)))
            parents[:, SKELETON.dof_index["z"]] = [z0, z0 + 0.2]
            parents[1, SKELETON.dof_index["yaw"]] = rng.uniform(-0.1, 0.1)
            ctx = SegmentContext(checker, group, parents, lipschitz_env=lip, lipschitz_self=lip,
                                 lipschitz_per_unit=lipschitz_units(SKELETON, group, checker.bodies[group]))
            qa = rng.uniform(lo, hi)
            qb = qa + np.clip(rng.uniform(lo, hi) - qa, -0.5, 0.5)
            yield group, z0, ctx, qa, qb


def test_a_call_that_exhausts_its_budget_is_a_counted_failure():
    params = Params().with_overrides({"check_budget": "30"})
    s = run_pass_test("D", 7, 0, "ctroadmap-paper", params=params, skeleton=SKELETON, max_time_s=3).summary
    assert s["planner_failed_rate"] > 0
    assert s["collision_checks_total"] <= 30 * 3 * s["planner_calls_total"] + 200  # budget per group per call


def test_unknown_planner_lists_the_known_ones():
    with pytest.raises(registry.UnknownPlannerError, match="known planners: canned, ctroadmap, ctroadmap-paper"):
        registry.create("rrt")


@pytest.mark.parametrize("scene,queue,seed", [("A", 3, 2), ("B", 3, 0)])
def test_no_arm_is_shown_inside_the_pelvis(scene, queue, seed):
    """Cells where a planner blind to the pelvis showed a forearm inside it (30 and 15
    frames, refused by the guard): the pelvis is planned around, so nothing is shown."""
    s = run_pass_test(scene, queue, seed, "ctroadmap", skeleton=SKELETON).summary
    assert s["passed"] and s["self_collisions_shown"] == 0 and s["collisions_shown"] == 0


def test_an_arm_whose_every_path_has_a_colliding_motion_tells_the_waist_where():
    """D,6 seed 1: the left arm's paths reach the last key frame, but each has a motion
    into the tilted table; reporting the last key frame as where it got stuck made the
    waist's re-plans forbid frames that did not matter, and the avatar got stuck once.
    Reporting the deepest frame a path was free up to, motions checked, lets the waist
    move out of the way: it passes straight."""
    s = run_pass_test("D", 6, 1, "ctroadmap", skeleton=SKELETON).summary
    assert s["passed"] and s["straight"] and s["collisions_shown"] == 0


def test_a_refused_motion_is_not_rebuilt_under_until_the_call_runs_out():
    """DeepMimic's humanoid with its captured walk in scene D: at panel_right the
    waist's full-depth paths were refused by the motion check into key frame 3 (the
    panel passes the shoulder within that interval), and every refusal let the nodes
    below be expanded again, so its calls spent their 2,000 expansions rebuilding the
    same subtrees and answered 2-frame prefixes: stuck 9 times, never through. Checking
    motions into frames up to a refused one as the search steps into them, it passes."""
    pytest.importorskip("pybullet_data")
    params = Params(skeleton="deepmimic_humanoid", clip_library="deepmimic")
    summary = run_pass_test("D", 3, 0, params=params).summary
    assert summary["passed"] and summary["straight"] and summary["collisions_shown"] == 0


def _a_way_on(search, k: int) -> bool:
    """Exhaustively (no random samples): does any configuration free at key frame k lead
    to full depth, each step one edge of the graph (or staying) with its motion free?"""
    p = search.p
    memo: dict = {}

    def on(v, d) -> bool:
        if d == p.n:
            return True
        if (v, d) not in memo:
            memo[(v, d)] = False
            cv = search.check([v], d)[0]
            for u in search.successors(v, d):
                cu = search.check([u], d + 1)[0]
                if cu is not None and p.context.motions_free(
                        [(d + 1, search.cfg(v), search.cfg(u), cv, cu)], search.opts.motion_max_depth)[0] \
                        and on(u, d + 1):
                    memo[(v, d)] = True
                    break
        return memo[(v, d)]

    idx, _ = search.graph.vertices()
    starts = idx.tolist() + [v for v in search._free[k] if type(v) is ctroadmap.Extra]
    return any(search.check([v], k)[0] is not None and on(v, k) for v in starts)


def test_a_dead_end_beyond_the_queue_ends_the_call_and_is_one(monkeypatch):
    """Scene C, |Q| 5: the right arm's calls meet a key frame (beyond the queue, in the
    lookahead) where one configuration is free and every motion out of it collides.
    Such a call used to search every node before that frame (190 expansions, ~350 ms)
    to fail; it now ends when the frame's last free node fails. Each such answer is
    checked here, at the time of the call, by an exhaustive search from that frame.
    (Carrying the last answer on, ``reuse``, keeps this run out of those dead ends, and
    so does aiming at targets the arm can hold, ``hold_targets``: the search is run
    without either here, as it runs whenever the last answer is no path and the
    anticipated target is one the arm cannot hold.)"""
    proved = []
    run = ctroadmap._Search.run

    def checked(self):
        result = run(self)
        if not result.success and result.reason.startswith("no way on past key frame") and len(proved) < 3:
            k = int(result.reason.rsplit(" ", 1)[1])
            proved.append((self.p.group, k, self.stats.expanded, _a_way_on(self, k)))
        return result

    monkeypatch.setattr(ctroadmap._Search, "run", checked)
    summary = run_pass_test("C", 5, 0, planner_options=NEAREST_TARGETS).summary
    assert summary["passed"] and summary["straight"] and summary["collisions_shown"] == 0
    assert proved, "no call ended at a dead end"
    assert all(not way_on for *_, way_on in proved), proved
    assert all(expanded < 60 for _, _, expanded, _ in proved), proved


def _most_refusals_into_one_key_frame(monkeypatch, *args, **kwargs) -> tuple[dict, int]:
    """A run's summary and the most motions any one call refused into one key frame."""
    import collections

    counts: list[collections.Counter] = []
    refused, drop_below, run = ctroadmap._Search._refused, ctroadmap._Search._drop_below, ctroadmap._Search.run

    def counted_run(self):
        counts.append(collections.Counter())
        return run(self)

    def counted_refused(self, k, d):
        counts[-1][k] += 1
        return refused(self, k, d)

    def counted_drop(self, k):
        counts[-1][k] += 1
        return drop_below(self, k)

    with monkeypatch.context() as m:
        m.setattr(ctroadmap._Search, "run", counted_run)
        m.setattr(ctroadmap._Search, "_refused", counted_refused)
        m.setattr(ctroadmap._Search, "_drop_below", counted_drop)
        summary = run_pass_test(*args, **kwargs).summary
    return summary, max(max(c.values(), default=0) for c in counts)


def test_the_anticipated_target_is_one_the_arm_can_hold(monkeypatch):
    """Scene B, |Q| 3: the right hand passes a post 0.14 m thick, less than the avatar
    walks between two key frames. The free configuration nearest the natural swing at
    the key frame where the swing meets the post lies where the hand, on its way there,
    sweeps through the post; aiming at it, a call refused 110-120 motions into that one
    key frame, sibling after sibling. Aiming at a configuration the hand can hold
    through the key frames beside it, no call refuses more than a handful, and the run
    still passes straight."""
    held, most_held = _most_refusals_into_one_key_frame(monkeypatch, "B", 3, 0)
    assert held["passed"] and held["straight"] and held["collisions_shown"] == 0
    _, most_nearest = _most_refusals_into_one_key_frame(monkeypatch, "B", 3, 0,
                                                        planner_options={"hold_targets": False})
    assert most_nearest > 60, most_nearest   # the scene still sets the trap
    assert most_held < 30, (most_held, most_nearest)


def _expansions_and_anticipated_answers(monkeypatch, *args, **kwargs) -> tuple[dict, list[int], list]:
    """A run's summary, the expansions of each of its calls, and the calls the
    anticipated path answered (each with its search)."""
    answers, expanded = [], []
    desire_path, run = ctroadmap._Search._desire_path, ctroadmap._Search.run

    def recorded(self):
        found = desire_path(self)
        if found is not None:
            answers.append((self, found))
        return found

    def counted(self):
        result = run(self)
        expanded.append(self.stats.expanded)
        return result

    with monkeypatch.context() as m:
        m.setattr(ctroadmap._Search, "_desire_path", recorded)
        m.setattr(ctroadmap._Search, "run", counted)
        summary = run_pass_test(*args, **kwargs).summary
    return summary, expanded, answers


def test_the_anticipated_path_answers_by_the_rules_with_fewer_expansions(monkeypatch):
    """Scene B, |Q| 3 (a hand and a shoulder meet obstacles): calls the goal and the last
    answer cannot answer are answered by the path that steps toward the anticipated
    targets, before any search. Each such answer keeps the search's rules, checked here
    apart from the check that accepted it: each key frame within r of the one before
    (the start first), each free at its time, and each motion free at 50 instants. The
    run passes straight, with fewer expansions than the search spent without it."""
    summary, expanded, answers = _expansions_and_anticipated_answers(monkeypatch, "B", 3, 0)
    assert summary["passed"] and summary["straight"] and summary["collisions_shown"] == 0
    assert answers, "no call was answered by the anticipated path"
    for search, found in answers:
        p, frames = search.p, found.keyframes
        path = np.vstack([search.cfg(search.start)[None, :], frames])
        assert np.all(np.linalg.norm(np.diff(path, axis=0), axis=1) < search.graph.r)
        for d in range(1, p.n + 1):
            for f in np.linspace(0.0, 1.0, 50):
                q = (1 - f) * path[d - 1] + f * path[d]
                env, own = p.context.clearance_at(d - 1 + f, q[None])
                assert min(env[0], own[0]) > 0, (p.group, d, f)
    without, expanded_without, none = _expansions_and_anticipated_answers(
        monkeypatch, "B", 3, 0, planner_options={"anticipated_path": False})
    assert without["passed"] and not none
    assert sum(expanded) < sum(expanded_without), (sum(expanded), sum(expanded_without))


def _most_expansions(monkeypatch, *cell, **options) -> int:
    """The most expansions in one call of a run that must pass straight."""
    summary, expanded, _ = _expansions_and_anticipated_answers(monkeypatch, *cell, planner_options=options)
    assert summary["passed"] and summary["straight"] and summary["collisions_shown"] == 0
    return max(expanded)


def test_a_search_that_starts_too_late_starts_over_earlier(monkeypatch):
    """Scene A, |Q| 3, the waist's targets given the arms' lead (one key frame): under the
    beam the waist must be bent past the beam's sweep a key frame sooner than that. Searching
    depth first, the call that meets the beam tried every way that starts bending too
    late first (130 expansions); restarted after 40 with the target given one key frame
    earlier, it gets through soon after, and the run still passes straight."""
    restarted = _most_expansions(monkeypatch, "A", 3, 0, waist_lead=1)
    searched_on = _most_expansions(monkeypatch, "A", 3, 0, waist_lead=1, restart_after=0)
    assert searched_on > 100, searched_on    # the scene still sets the trap
    assert restarted < 60, (restarted, searched_on)


def test_the_waist_starts_bending_in_time(monkeypatch):
    """Scene A, |Q| 3: with its targets given two key frames of lead (``waist_lead``), the
    waist starts bending early enough to pass under the beam without a restart: its worst
    call takes a few expansions (12 measured), against the restart's 48 with one frame."""
    early = _most_expansions(monkeypatch, "A", 3, 0, restart_after=0)
    late = _most_expansions(monkeypatch, "A", 3, 0, waist_lead=1)
    assert early < 25 < late, (early, late)


@SLOW
@given(obstacle_fields())
def test_the_compiled_bisection_agrees_with_the_exact_one(scene):
    """Random motions of an arm and of the waist through random obstacle fields: a
    motion the compiled bisection certifies is free at 200 instants along it; one it
    finds colliding the exact bisection (coal at the midpoints) refuses too; one it
    cannot decide is the exact bisection's to decide; and it refuses, uncertified at
    full depth, few that the exact one passes (its bounds are looser: more conservative,
    never less)."""
    from ctroad.collision import kernels

    seen = {kernels.CERTIFIED: 0, kernels.REFUSED: 0, kernels.COLLIDES: 0, kernels.UNDECIDED: 0}
    stricter = 0
    for group, z0, ctx, qa, qb in _random_motions(CollisionChecker(SKELETON, scene), ("waist", "hl", "hr"), 12,
                                                  seed=11):
        ca, cb = ctx.clearance(0, qa[None])[0][0], ctx.clearance(1, qb[None])[0][0]
        if ca <= 0 or cb <= 0:
            continue
        motion = [(0, None, 1, qa, qb, ctx._env_motion(1, qa, qb)[0])]
        status = int(ctx.compiled_status(motion, 6)[0])
        exact = ctx._bisect_env(motion, 6)[0]
        if ctx.checks_self:   # an arm against its own body: certified only where the exact check passes too
            own_a, own_b = ctx.clearance(0, qa[None])[1][0], ctx.clearance(1, qb[None])[1][0]
            own_motion = [(0, None, 1, qa, qb, own_a, own_b)]
            if ctx.compiled_self_status(own_motion, 6)[0] == kernels.CERTIFIED:
                assert ctx._bisect_self(own_motion, 6)[0]
                for s in np.linspace(0.0, 1.0, 50):
                    assert ctx.clearance_at(s, ((1 - s) * qa + s * qb)[None])[1][0] > 0
        seen[status] += 1
        if status == kernels.CERTIFIED:
            for s in np.linspace(0.0, 1.0, 200):
                assert ctx.clearance_at(s, ((1 - s) * qa + s * qb)[None])[0][0] > 0, (group, z0, s)
        elif status == kernels.COLLIDES:
            assert not exact
        elif status == kernels.REFUSED:
            stricter += exact
    assert seen[kernels.CERTIFIED] > 0
    assert stricter <= max(1, sum(seen.values()) // 10)


def test_each_of_an_arm_s_shapes_is_certified_against_the_body_by_its_own_bound():
    """The own-body motion check bounds how far each of the arm's shapes moves by its own
    lever arms (an upper arm by the shoulder moves a third as far as the hand), and the
    torso's pairs without the waist's motion: on random arm motions it bounds fewer
    midpoints than with the hand's bound for every shape, never more on any one, and
    certifies every motion that bound certifies."""
    from ctroad.collision import kernels

    checker = CollisionChecker(SKELETON, scene_of([]))
    own, hand, asked = 0, 0, 0
    for group, _, ctx, qa, qb in _random_motions(checker, ("hl", "hr"), 40, seed=5):
        ca, cb = ctx.clearance(0, qa[None])[1][0], ctx.clearance(1, qb[None])[1][0]
        if ca <= 0 or cb <= 0:
            continue
        motion = [(0, None, 1, qa, qb, ca, cb)]
        counts = []
        for lever in (ctx._l_shapes, np.broadcast_to(ctx._l_shapes.max(axis=0), ctx._l_shapes.shape)):
            ctx.__dict__["_l_shapes"] = lever
            before = checker.self_checks[group]
            counts.append((int(ctx.compiled_self_status(motion, 6)[0]), checker.self_checks[group] - before))
        (by_own, n_own), (by_hand, n_hand) = counts
        assert n_own <= n_hand
        assert by_hand != kernels.CERTIFIED or by_own == kernels.CERTIFIED
        own, hand, asked = own + n_own, hand + n_hand, asked + 1
    assert asked > 20 and own < 0.8 * hand, (asked, own, hand)


def test_a_motion_whose_midpoints_a_capsule_s_gap_bounds_is_judged_no_more_leniently_than_by_coal(monkeypatch):
    """Where a capsule's cover spheres reach into an obstacle at a midpoint, the compiled
    bisection bounds the capsule by its gap from it instead of leaving the motion to coal
    (B,4 seed 1 has such motions: a forearm passing a post closely). A motion so judged
    colliding, the exact bisection refuses too; one so certified, it passes and it is
    free at 100 instants along it."""
    from ctroad.collision import kernels

    found = []
    compiled = SegmentContext.compiled_status

    def recorded(self, motions, max_depth, gapped=None):
        gaps = np.zeros(len(motions), np.int64)
        status = compiled(self, motions, max_depth, gaps)
        found.extend((self, m, max_depth, int(s)) for m, s, g in zip(motions, status, gaps) if g > 0)
        if gapped is not None:
            gapped[:] = gaps
        return status

    monkeypatch.setattr(SegmentContext, "compiled_status", recorded)
    # the search's motions: carrying answers on, and aiming at targets the arm can hold,
    # pass that post by other paths
    assert run_pass_test("B", 4, 1, "ctroadmap", skeleton=SKELETON, planner_options=NEAREST_TARGETS
                         ).summary["collisions_shown"] == 0
    monkeypatch.undo()
    assert len(found) >= 10, "no motion's midpoint was bounded by a capsule's gap"
    verdicts = {kernels.CERTIFIED: 0, kernels.COLLIDES: 0, kernels.REFUSED: 0, kernels.UNDECIDED: 0}
    for ctx, motion, max_depth, status in found:
        verdicts[status] += 1
        exact = ctx._bisect_env([motion], max_depth)[0]
        if status == kernels.COLLIDES:
            assert not exact
        elif status == kernels.CERTIFIED:
            d, qa, qb = motion[2], motion[3], motion[4]
            assert exact
            for f in np.linspace(0.0, 1.0, 100):
                assert ctx.clearance_at(d - 1 + f, ((1 - f) * qa + f * qb)[None])[0][0] > 0, (d, f)
    assert verdicts[kernels.COLLIDES] > 0


def test_targets_kept_across_calls_are_the_ones_found_anew(monkeypatch):
    """A key frame's anticipated target is kept across a group's calls under what decides
    it (the frames it is held over, the goal there, the graph's vertices). Scene B, |Q| 5:
    some calls take kept targets, and the run plans the same key frames as one that
    looks for every target anew."""
    key, kept = ctroadmap._Search._target_key, []

    def noted(self, d):
        k = key(self, d)
        kept.append(k in self.p.context.cache.targets)
        return k

    fresh = iter(range(10**9))
    with monkeypatch.context() as m:
        m.setattr(ctroadmap._Search, "_target_key", noted)
        with_kept = run_pass_test("B", 5, 0, "ctroadmap", skeleton=SKELETON).summary
    with monkeypatch.context() as m:
        m.setattr(ctroadmap._Search, "_target_key", lambda self, d: ("never kept", next(fresh)))
        anew = run_pass_test("B", 5, 0, "ctroadmap", skeleton=SKELETON).summary
    assert any(kept), "no call took a kept target: the test no longer sees the cache"
    assert with_kept["passed"] and with_kept["keyframes_sha256"] == anew["keyframes_sha256"]


@pytest.mark.parametrize("group", ["waist", "hl", "hr"])
def test_clearances_kept_across_calls_are_the_ones_worked_out_afresh(group):
    """A group's clearances at a key frame are kept across its calls under what decides
    them (the frame it hangs from, and its values; an arm's own-body clearance with its
    scene clearance). Asked again, in other orders, with repeats, mixed with new
    configurations and from a later call that shares key frames, they are bit for bit
    those a context with nothing kept works out, and only the new ones are checked."""
    from ctroad.planning.context import ClearanceCache

    checker = CollisionChecker(SKELETON, scene_of([box("post", [0.3, 0.9, 1.0], [0.08, 1.8, 0.08]),
                                                   box("slab", [-0.4, 0.7, 1.4], [0.4, 0.3, 0.6], 0.4)]))
    rng = np.random.default_rng(7)
    lo, hi = SKELETON.group_limits(group)
    lip = lipschitz(SKELETON, group)
    frames = np.zeros((6, len(SKELETON.dof_index)))
    frames[:, SKELETON.dof_index["z"]] = np.linspace(0.6, 1.6, 6)
    frames[:, SKELETON.dof_index["yaw"]] = rng.uniform(-0.2, 0.2, 6)
    frames[:, SKELETON.group_slice("waist")] = rng.uniform(*SKELETON.group_limits("waist"), (6, 2))
    pool = rng.uniform(lo, hi, (12, len(lo)))
    kept = ClearanceCache()

    def ask(first: int, cache):
        ctx = SegmentContext(checker, group, frames[first:first + 4], lipschitz_env=lip, lipschitz_self=lip,
                             cache=cache)
        depths = rng.integers(0, 4, 30)
        configs = pool[rng.integers(0, len(pool), 30)]
        return ctx, depths, configs

    for first in (0, 0, 1, 2, 1):   # calls that share key frames with the ones before
        ctx, depths, configs = ask(first, kept)
        keys = [(ctx.frame_key(d), q.tobytes()) for d, q in zip(depths.tolist(), configs)]
        new = sum(k not in kept.env_nodes for k in keys)   # (a batch checks a repeat of a new one again)
        before = checker.checks[group]
        env, own = ctx.clearance_many(depths, configs)
        checked = checker.checks[group] - before
        fresh = SegmentContext(checker, group, frames[first:first + 4], lipschitz_env=lip, lipschitz_self=lip,
                               cache=ClearanceCache(memoize_env=False))
        env0, own0 = fresh.clearance_many(depths, configs)
        np.testing.assert_array_equal(env, env0)
        np.testing.assert_array_equal(own, own0)
        before = checker.checks[group]
        again_env, again_own = ctx.clearance_many(depths[::-1], configs[::-1])
        np.testing.assert_array_equal(again_env, env[::-1])
        np.testing.assert_array_equal(again_own, own[::-1])
        assert checked == new and checker.checks[group] == before   # asked again: nothing checked
    assert 0 < len(kept.env_nodes) < 6 * len(pool)
    assert kept.size() == sum(len(t) for t in kept._tables())   # every table counts towards the bound
