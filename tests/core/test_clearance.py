"""The batched clearance path against the exact one it replaced, on random
configurations: it never claims more room than there is, it is exact near contact,
and its verdicts (free beyond the margin, in collision) are the exact ones."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.avatar.walk_cycle import leg_angles, leg_segments, leg_sweep
from ctroad.collision.exact import ExactClearance
from ctroad.params import Params
from ctroad.planning.context import SegmentContext, lipschitz
from ctroad.session import World

from .fields import box, scene_of

MARGIN = Params().margin_m
N = 400
FIELD = scene_of([box("post", [0.3, 0.9, 1.0], [0.08, 1.8, 0.08]), box("slab", [-0.4, 0.7, 2.0], [0.4, 0.3, 0.6], 0.4),
                  box("beam", [0.0, 1.85, 3.0], [2.0, 0.3, 0.1])])


def random_configs(world: World, group: str, rng: np.random.Generator):
    """(values (N, dof), full configurations (N, D)) along the path; an arm's waist random."""
    sk = world.skeleton
    lo, hi = sk.group_limits(group)
    q = np.zeros((N, len(sk.dof_index)))
    q[:, sk.group_slice(group)] = rng.uniform(lo, hi, (N, len(lo)))
    q[:, sk.dof_index["z"]] = rng.uniform(0.0, world.scene.finish_distance, N)
    q[:, sk.dof_index["x"]] = rng.uniform(-0.1, 0.1, N)
    q[:, sk.dof_index["yaw"]] = rng.uniform(-0.3, 0.3, N)
    if group != "waist":
        wl, wh = sk.group_limits("waist")
        q[:, sk.group_slice("waist")] = rng.uniform(wl, wh, (N, len(wl)))
    return q[:, sk.group_slice(group)], q


def coal_distance(world: World, group: str, shape_world: np.ndarray, shape: int, obstacle: int) -> float:
    """coal's distance between one of a group's shapes (posed at shape_world (4, 4)) and
    one of the scene's obstacles."""
    import coal

    from ctroad.collision.geometry import obstacle_geometry, shape_geometry, transform

    sk, ob = world.skeleton, world.scene.obstacles[obstacle]
    name = world.checker.kin.group_shape_names(group)[shape]
    return coal.distance(shape_geometry(sk.shapes[name]), transform(shape_world), obstacle_geometry(ob),
                         transform(ob.pose), coal.DistanceRequest(), coal.DistanceResult())


def agree(fast: np.ndarray, ref: np.ndarray, exact_below: float) -> None:
    """(Where both say "collides", how deep is not compared: the two estimate depth
    differently.)"""
    free = ref > 0
    assert np.all(fast[free] <= ref[free] + 1e-7), \
        f"claims {np.max(fast[free] - ref[free]) * 1e3:.2f} mm more room than there is"
    near = free & (ref < exact_below)
    np.testing.assert_allclose(fast[near], ref[near], atol=1e-7)
    np.testing.assert_array_equal(fast > MARGIN, ref > MARGIN)
    np.testing.assert_array_equal(fast <= 0, ref <= 0)


@pytest.mark.parametrize("scene", ["A", "B", "C", "D", FIELD], ids=["A", "B", "C", "D", "field"])
@pytest.mark.parametrize("group", ["waist", "hl", "hr"])
def test_batched_clearance_against_the_scene_agrees_with_the_exact_one(scene, group):
    world = World.build(scene)
    checker = world.checker
    values, q = random_configs(world, group, np.random.default_rng(7))
    shapes = checker.group_world(group, values, checker.kin.group_base(group, q))
    ref = ExactClearance(checker).env(group, shapes)
    assert (ref <= 0).any() and (ref > MARGIN).any()        # the sample has both kinds
    agree(checker.env_clearance(group, shapes), ref, checker.exact_below)


@pytest.mark.parametrize("group", ["hl", "hr"])
def test_an_arms_clearance_from_its_own_body_agrees_with_the_exact_one(group):
    world = World.build("A")
    checker = world.checker
    values, q = random_configs(world, group, np.random.default_rng(3))
    exact = ExactClearance(checker)
    agree(checker.self_clearance(group, values), exact.self_(group, checker.group_world(group, values)),
          checker.exact_below)
    # the pelvis, in the root joint's frame, where the waist moves the arm too
    waist = world.skeleton.group_slice("waist")
    frame = np.zeros_like(q)
    frame[:, waist] = q[:, waist]
    kin = checker.kin
    shapes_root = checker.group_world(group, values, np.linalg.inv(kin.group_base("waist", frame))
                                      @ kin.group_base(group, frame))
    ref = exact.root(group, shapes_root)
    assert (ref <= 0).any()
    # the planner's query: both checks in one compiled call, the root joint's frame made
    # there from the waist's values
    own, pelvis = checker.own_clearance(group, values, q[:, waist])
    agree(own, exact.self_(group, checker.group_world(group, values)), checker.exact_below)
    agree(pelvis, ref, checker.exact_below)


def test_the_planner_sees_an_arm_the_waist_turns_into_the_pelvis_and_so_does_the_guard():
    """The left arm, its elbow bent a little, while the waist twists from -0.9 to 0 rad:
    clear of the pelvis at both key frames, inside it on the way. The planner's motion
    check refuses that motion (the pelvis does not twist with the waist) and the guard
    reports the pair; the arm raised a little sideways makes the same motion free."""
    world = World.build(scene_of([]))
    sk, checker = world.skeleton, world.checker
    parents = np.zeros((2, len(sk.dof_index)))
    parents[:, sk.dof_index["twist"]] = [-0.9, 0.0]
    lip = lipschitz(sk, "hl")
    ctx = SegmentContext(checker, "hl", parents, lipschitz_env=lip, lipschitz_self=lip)
    for abduct, free in ((0.0, False), (0.2, True)):
        arm = np.array([0.0, abduct, 0.0, 0.5])
        ends = [ctx.clearance(d, arm[None]) for d in (0, 1)]
        assert all(own[0] >= MARGIN for _, own in ends)
        ca, cb = ((float(env[0]), float(own[0])) for env, own in ends)
        assert ctx.motion_free(1, arm, arm, ca, cb, 8) is free
        assert bool(ctx.clearance_at(2 / 3, arm[None])[1][0] > 0) is free
    q = parents[0] * 0
    q[sk.dof_index["twist"]] = -0.3
    q[sk.dof_index["l_elbow_flex"]] = 0.5
    assert any(c.shape == "l_forearm" and c.other == "self:pelvis" for c in checker.contacts(q))


def test_an_arm_the_guard_finds_in_a_drawn_leg_is_one_the_planner_refuses():
    """The legs are animated, so the planners keep the arms off the volume they sweep
    (the pelvis and the stride box), and the guard checks the legs as drawn. That is
    safe only if every arm pose the guard finds inside a leg, at any phase of the walk,
    is one the planner's root-frame clearance calls a collision."""
    world = World.build(scene_of([]))
    sk, checker = world.skeleton, world.checker
    rng = np.random.default_rng(0)
    n = 3000
    q = np.zeros((n, len(sk.dof_index)))
    for group in ("waist", "hl", "hr"):
        lo, hi = sk.group_limits(group)
        q[:, sk.group_slice(group)] = rng.uniform(lo, hi, (n, len(lo)))
    q[:, sk.group_slice("legs")] = leg_angles(sk, rng.uniform(0.0, sk.walk_cycle["stride_length"], n))
    in_a_leg = 0
    for i in range(n):
        for c in checker.contacts(q[i]):
            if not c.other.startswith("self:leg:"):
                continue
            in_a_leg += 1
            group = "hl" if c.shape.startswith("l_") else "hr"
            arm, waist = q[i:i + 1, sk.group_slice(group)], q[i:i + 1, sk.group_slice("waist")]
            _, pelvis = checker.own_clearance(group, arm, waist)
            assert pelvis[0] <= 0, (c, q[i])
    assert in_a_leg >= 5        # the sample reaches the legs


def test_the_boxes_the_arms_are_planned_against_hold_the_legs_at_every_phase():
    """Points on the drawn legs' surfaces at random phases (not the ones the boxes were
    fitted to), in the root joint's frame, each inside one of the boxes."""
    world = World.build(scene_of([]))
    sk, kin = world.skeleton, world.checker.kin
    boxes = leg_sweep(sk)
    centre = np.array([b.local[:3, 3] for b in boxes])
    half = np.array([b.size / 2 for b in boxes])
    rng = np.random.default_rng(1)
    n = 400
    q = np.zeros((n, len(sk.dof_index)))
    q[:, sk.group_slice("legs")] = leg_angles(sk, rng.uniform(0.0, sk.walk_cycle["stride_length"], n))
    world = kin.world(q)
    to_root = np.linalg.inv(world["humanoid_root"])
    for leg in leg_segments(sk):
        frames = to_root @ world[leg.joint] @ leg.local
        u = rng.normal(size=(n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        t = rng.uniform(-0.5, 0.5, n)[:, None]
        points = frames[:, :3, 3] + t * leg.length * frames[:, :3, 2] + leg.radius * u
        inside = (np.abs(points[:, None, :] - centre[None]) <= half[None] + 1e-9).all(axis=2).any(axis=1)
        assert inside.all(), points[~inside][:3]
    # sideways as tight as the legs: an arm hanging straight keeps its centimetre
    assert np.isclose(half[:, 0].max(), 0.09 + 0.06)


def bounded(scene: str, group: str):
    """A group's random configurations in a scene, their shapes posed, and their bounds
    as a clearance query asks for them: (world, values, base, shapes, bounds)."""
    from ctroad.collision.batched import bounds

    world = World.build(scene)
    checker = world.checker
    values, q = random_configs(world, group, np.random.default_rng(11))
    base = np.ascontiguousarray(checker.kin.group_base(group, q))
    shapes = checker.group_world(group, values, base)
    return world, values, base, shapes, bounds(checker.bodies[group], shapes, checker.obstacles,
                                               exact_below=checker.exact_below)


@pytest.mark.parametrize("scene", ["B", "D", FIELD], ids=["B", "D", "field"])
@pytest.mark.parametrize("group", ["waist", "hr"])
def test_the_kernels_make_a_pair_near_contact_exact_where_they_can_and_leave_coal_the_rest(scene, group):
    """A pair near contact gets its exact distance: from the kernel for a box against a
    box and for a capsule or sphere against anything but a mesh, from coal for the rest.
    Where the two are apart the kernel's is a lower bound of coal's, within 1e-7 m;
    where they touch or overlap it says so."""
    world, _, _, shapes, b = bounded(scene, group)
    checker = world.checker
    np.testing.assert_array_equal(b.least, b.pair.min(axis=(1, 2)))
    assert b.near == int(b.coal.sum())
    near = b.pair < checker.exact_below
    assert not (b.coal & ~near).any()
    body = checker.bodies[group]
    kinds = np.array([ob.kind for ob in world.scene.obstacles])
    i, s, o = np.nonzero(near & ~b.coal)
    box_pair = body.shape_box[s] >= 0
    assert (kinds[o[box_pair]] == "box").all() and (kinds[o[~box_pair]] != "mesh").all()
    assert box_pair.any() and (~box_pair).any()
    _, cs, co = np.nonzero(b.coal)
    assert ((kinds[co] == "mesh") | ((body.shape_box[cs] >= 0) & (kinds[co] != "box"))).all()
    exact = np.array([coal_distance(world, group, shapes[a, c], c, k) for a, c, k in zip(i, s, o)])
    found, apart = b.pair[i, s, o], exact > 1e-7
    assert apart.any() and (~apart).any()
    assert np.all(found[apart] <= exact[apart] + 1e-12)
    np.testing.assert_allclose(found[apart], exact[apart], rtol=0, atol=1e-7)
    assert np.all(found[~apart] <= 1e-7)


@pytest.mark.parametrize("scene", ["B", "D", FIELD], ids=["B", "D", "field"])
@pytest.mark.parametrize("group", ["waist", "hr"])
def test_a_query_posed_and_bounded_in_one_call_is_the_two_step_one_bit_for_bit(scene, group):
    """The planner's queries pose and bound a group's shapes in one compiled call, and
    take a configuration's clearance from the kernel's least pair when no pair is left
    for coal: the same numbers as posing first, bounding every pair, and taking the
    least of the matrix after coal."""
    world, values, base, shapes, b = bounded(scene, group)
    checker = world.checker
    clear = checker.env_clearance_of(group, values, base)
    np.testing.assert_array_equal(clear, checker.env_clearance(group, shapes))
    # a configuration's clearance is its least pair, coal's where it asked coal
    far = ~b.coal.any(axis=(1, 2))
    assert far.any()
    np.testing.assert_array_equal(clear[far], np.minimum(b.least[far], checker.cap))
    fused, two_step = checker.env_units_of(group, values, base), checker.env_units(group, shapes)
    for name in ("d", "n", "pair", "clearance"):
        np.testing.assert_array_equal(getattr(fused, name), getattr(two_step, name))


def test_the_compiled_forward_kinematics_pose_every_shape_as_the_skeleton_does():
    """The kernels' forward kinematics (rotations and translations kept apart, products
    of rigid transforms without their last rows) against the skeleton's own, in numpy:
    each group on its base frame, and the whole avatar, the root's translations too."""
    from ctroad.collision.batched import Body

    world = World.build("B")
    checker, sk = world.checker, world.skeleton
    rng = np.random.default_rng(5)
    q = np.zeros((200, len(sk.dof_index)))
    for group in sk.groups:
        lo, hi = sk.group_limits(group)
        q[:, sk.group_slice(group)] = rng.uniform(np.maximum(lo, -3.0), np.minimum(hi, 3.0), (200, len(lo)))
    expected = checker.kin.shapes_world(q)
    for group in ("waist", "hl", "hr"):
        names = checker.kin.group_shape_names(group)
        posed = checker.group_world(group, q[:, sk.group_slice(group)], checker.kin.group_base(group, q))
        for i, name in enumerate(names):
            np.testing.assert_allclose(posed[:, i], expected[name], rtol=0, atol=1e-12)
    names = tuple(sk.shapes)
    posed = Body.whole(sk, names).world(q)
    assert np.ptp(q[:, sk.dof_index["z"]]) > 1.0           # the translations moved
    for i, name in enumerate(names):
        np.testing.assert_allclose(posed[:, i], expected[name], rtol=0, atol=1e-12)


@pytest.mark.parametrize("scene", ["B", "D", FIELD], ids=["B", "D", "field"])
@pytest.mark.parametrize("group", ["waist", "hr"])
def test_a_query_bounds_an_obstacle_beyond_the_cap_by_the_cap_alone_and_clears_the_same(scene, group):
    """A clearance query reads no bound beyond the checker's cap, so the kernel bounds
    each pair with an obstacle that is that far from all of a configuration's shapes by
    the cap, with one distance for all of them: a true lower bound of every such pair,
    and the same clearances and pairs for coal as bounding every pair."""
    from ctroad.collision.batched import bounds

    world, values, base, shapes, b = bounded(scene, group)
    checker = world.checker
    cut = bounds(checker.bodies[group], shapes, checker.obstacles, exact_below=checker.exact_below, far=checker.cap)
    beyond = cut.pair != b.pair
    assert beyond.any() and (~beyond).any()
    assert (cut.pair[beyond] == checker.cap).all() and (b.pair[beyond] >= checker.cap).all()
    # a whole obstacle at once: beyond for one shape, beyond for all of them
    assert (beyond.all(axis=1) == beyond.any(axis=1)).all()
    i, s, o = np.nonzero(beyond)
    pick = np.random.default_rng(0).choice(len(i), size=min(60, len(i)), replace=False)
    assert all(coal_distance(world, group, shapes[i[k], s[k]], s[k], o[k]) >= checker.cap for k in pick)
    np.testing.assert_array_equal(cut.coal, b.coal)
    np.testing.assert_array_equal(np.minimum(cut.least, checker.cap), np.minimum(b.least, checker.cap))
    np.testing.assert_array_equal(checker.env_clearance(group, shapes), checker.env_clearance_of(group, values, base))


def test_the_warm_up_compiles_every_kernel_the_planners_call():
    """After `warm_up`, planning a segment of every group, from arrays as a message
    decodes them (read-only), compiles nothing: a kernel specialised anew in a planner's
    first call took 13 s on a fresh machine while the avatar stood."""
    from ctroad.avatar import chain
    from ctroad.collision import kernels
    from ctroad.motion.goal import goal_functions
    from ctroad.planning import registry
    from ctroad.planning.global_planner import Command, Lane
    from ctroad.planning.segment import SegmentRequest
    from ctroad.session.protocol import SegmentPlanner
    from ctroad.session.world import initial_configuration

    world = World.build("C")
    world.checker.warm_up()
    names = ("group_bounds", "env_bounds", "own_bounds", "intervals_safe", "certify_motions",
             "certify_self_motions", "_bounds", "_intervals_safe", "_certify_motions", "_own_bounds",
             "_certify_self_motions", "capsule_gap", "box_distance")
    kernel = {**{name: getattr(kernels, name) for name in names}, "fk_frames": chain.fk_frames, "fk_core": chain.fk_core}
    compiled = {name: len(k.signatures) for name, k in kernel.items()}
    start = initial_configuration(world.skeleton, world.scene, goal_functions(world.skeleton, world.library))
    start.setflags(write=False)
    times = 0.2 * np.arange(11)
    times.setflags(write=False)
    planners = SegmentPlanner(world, lambda: registry.create("ctroadmap"), seed=0)
    plan = planners.plan(SegmentRequest(1, start, 0.0, times, Command(1.0), Lane(np.zeros(2), 0.0)))
    assert set(plan.stats) == {"waist", "hl", "hr"} and all(s.checks > 0 for s in plan.stats.values())
    assert {name: len(k.signatures) for name, k in kernel.items()} == compiled


def _random_frame(rng: np.random.Generator, spread: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    m = np.eye(4)
    m[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    m[:3, 3] = rng.uniform(-spread, spread, 3)
    return m


def test_a_capsule_s_gap_from_an_obstacle_is_a_lower_bound_and_exact_where_they_are_apart():
    """The motion check's kernel bounds a capsule its cover spheres put inside an
    obstacle by the gap between the two along one direction (`capsule_gap`): never more
    than coal's distance, equal to it (to 1e-5 m) where they are apart, and -inf only
    where coal finds them touching or the capsule's axis is inside the obstacle."""
    import coal

    from ctroad.avatar.skeleton import Shape
    from ctroad.collision import kernels
    from ctroad.collision.batched import Obstacles
    from ctroad.collision.geometry import obstacle_geometry, shape_geometry, transform
    from ctroad.scene.obstacle import Obstacle

    rng = np.random.default_rng(3)
    req, res = coal.DistanceRequest(), coal.DistanceResult()
    nrm = np.empty(3)
    apart = close = 0
    for trial in range(600):
        kind = ("box", "cylinder", "capsule", "sphere")[trial % 4]
        pose = _random_frame(rng, 0.2)
        if kind in ("box", "cylinder"):
            ob = Obstacle("o", kind, pose, size=rng.uniform(0.05, 0.6, 3), radius=float(rng.uniform(0.03, 0.3)),
                          height=float(rng.uniform(0.05, 0.8)))
            obs, geom = Obstacles.of_scene([ob]), obstacle_geometry(ob)
        else:
            shape = Shape("o", kind, "j", np.eye(4), radius=float(rng.uniform(0.03, 0.2)),
                          length=float(rng.uniform(0.05, 0.5)) if kind == "capsule" else 0.0)
            obs, geom = Obstacles.of_shapes([shape], [pose]), shape_geometry(shape)
        r, length = float(rng.uniform(0.02, 0.08)), float(rng.uniform(0.05, 0.4))
        m = _random_frame(rng, 0.6)
        gap = kernels.capsule_gap(m, -length / 2, length / 2, r, 0, obs.rows, nrm)
        res.clear()
        d = coal.distance(coal.Capsule(r, length), transform(m), geom, transform(pose), req, res)
        assert gap <= d + 1e-7, (kind, gap, d)
        if d > 1e-4:
            apart += 1
            close += abs(gap - d) < 1e-5     # (coal's own GJK answers to ~1e-6 m)
            assert gap > -np.inf
            assert abs(np.linalg.norm(nrm) - 1.0) < 1e-9
    assert apart > 200 and close == apart


@pytest.mark.parametrize("count", [6, 80], ids=["few, as floats", "many, in numpy"])
def test_the_obstacles_near_a_region_are_those_whose_bounds_meet_it_and_one_subset_per_set(count):
    """A planning call takes the obstacles within the cap of the region its group can
    reach: a few are tested as Python floats, many in one numpy comparison. Either way
    they are exactly those whose bounds meet the region (edges touching included), in
    scene order, and the same set of obstacles is the same subset object every call."""
    from ctroad.collision.checker import CollisionChecker

    rng = np.random.default_rng(count)
    field = scene_of([box(f"b{i}", rng.uniform([-3, 0, -1], [3, 2, 9]), rng.uniform(0.05, 1.2, 3),
                          rng.uniform(-np.pi, np.pi)) for i in range(count)])
    checker = CollisionChecker(World.build("A").skeleton, field)
    olo, ohi = checker.obstacles.lo_hi()
    cap = checker.cap
    for trial in range(300):
        centre = rng.uniform([-3, 0, -1], [3, 2, 9])
        half = rng.uniform(0.0, 1.5, 3)
        lo, hi = centre - half, centre + half
        if trial % 10 == 0:   # a region whose edge touches an obstacle's bounds exactly
            k = rng.integers(count)
            lo[0] = ohi[k, 0] + cap
        got = checker.near_obstacles(lo, hi)
        want = np.flatnonzero(np.all(olo <= hi + cap, axis=1) & np.all(ohi >= lo - cap, axis=1))
        assert got.index.tolist() == want.tolist()
        assert got.obstacles.names == tuple(field.obstacles[i].name for i in want)
        assert checker.near_obstacles(lo.tolist(), hi.tolist()) is got
