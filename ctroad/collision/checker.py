"""Distances between the avatar's body parts and the scene, and between body parts.

The unit of work the paper counts is a *collision check*: one configuration of one
group tested against the whole scene (and, for an arm, against the avatar's own
torso, shoulders, neck and head). :class:`CollisionChecker` counts exactly that, per
group, however many configurations one call holds.

Every query returns a *clearance*: a lower bound of the distance (m) between the
group's shapes and the obstacles. Configurations are checked in batches by the
compiled kernels of :mod:`ctroad.collision.batched` (sphere covers and box bounds);
every (shape, obstacle) pair whose bound is below ``exact_below`` gets its exact
distance instead (worked out by the kernels for a capsule or sphere and for two boxes;
coal's for the rest, and where directions are kept), so a clearance is exact wherever
it is near the planner's margin and a conservative bound elsewhere. A clearance <= 0 is
a collision.
"""
from __future__ import annotations

import copy
from collections import Counter
from dataclasses import dataclass, replace

import coal
import numpy as np

from ctroad.avatar.chain import FkArrays
from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import LOCAL_GROUPS, Skeleton
from ctroad.avatar.walk_cycle import leg_segments, leg_sweep
from ctroad.collision import kernels
from ctroad.collision.batched import (FINE_BELOW, Body, Bounds, Obstacles, bounds, kernel_input,
                                     kernel_windows)
from ctroad.collision.structs import OwnArrays
from ctroad.collision.others import PAD_M
from ctroad.collision.swept import MovingBodies
from ctroad.collision.geometry import obstacle_geometry, shape_geometry, transform
from ctroad.scene.model import Scene
from ctroad.scene.obstacle import Obstacle

#: The world frame, which the footprint test poses the whole avatar from.
_EYE = np.eye(4)
#: The chain of a group that hangs from the world: none (its one output unused).
_NO_CHAIN = FkArrays(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64),
                     np.zeros((0, 3)), np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(1, np.int64),
                     np.zeros((1, 4, 4)))

# Arms are checked against the waist group's shapes (torso, shoulders, neck, head):
# their relative pose depends on the arm's own DOFs only; and, in the root's frame
# (where they move by the waist's DOFs and their own), against the pelvis and the
# boxes that hold the legs at every phase of the walk (:func:`leg_sweep`). The legs
# are animated, not planned, and are no collision shapes of their own; the playback
# guard checks them as drawn (:func:`leg_segments`). The stride box is the global
# planner's swept volume for the obstacles, not a body part.
SELF_TARGET_GROUPS = ("waist",)
ROOT_TARGETS = ("pelvis",)
NOT_A_BODY_PART = frozenset({"stride"})
#: Pairs nearer than this by their bound get their exact distance (m); at least the
#: planner's margin, so a free / colliding verdict is the exact one.
EXACT_BELOW = 0.03


@dataclass(frozen=True)
class Contact:
    shape: str
    other: str  # obstacle name, or "self:<shape>"
    distance: float


@dataclass(frozen=True)
class ObstacleSubset:
    """Some of the scene's obstacles, as a query takes them: their indices in the scene
    (`index`: obstacles 0..len(index)-1 of the arrays), and the arrays, which may hold
    several windows of time (:meth:`CollisionChecker.window_obstacles`: each window the
    scene over an interval, its moving obstacles swept over it; `views`, each window's
    view of the scene, whose swept obstacles a pair near contact is measured against)
    and, after the scene's, other avatars' parts (boxes). `keys`: per window, what a
    clearance against it depends on beside the configuration (b"": nothing that changes)."""

    index: np.ndarray
    obstacles: Obstacles
    views: tuple = ()
    keys: tuple = ()

    def __len__(self) -> int:
        return len(self.obstacles)

    def geometry(self, checker: "CollisionChecker", window: int, o: int) -> tuple:
        """Obstacle o of window `window` for coal: (geometry, transform, is it a mesh)."""
        if o < len(self.index):
            k = int(self.index[o])
            where = self.views[window] if self.views else checker
            return where._ob_geom[k], where._ob_tf[k], bool(checker._ob_mesh[k])
        made = self.__dict__.setdefault("_boxes", {})
        got = made.get((window, o))
        if got is None:   # another avatar's part: a box
            row = window * len(self.obstacles) + o
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = self.obstacles.axes[row], self.obstacles.centre[row]
            got = made[(window, o)] = (coal.Box(*(2 * self.obstacles.half[row])), transform(pose), False)
        return got


@dataclass
class Units:
    """N configurations' distance bounds for the exact motion check, unit by unit (a
    cover sphere or a body box against an obstacle): d (N, U) the bounds, n (N, U, 3)
    the directions from the obstacle to the body part (zero: none), pair (U,) the
    (shape, obstacle) pair of each unit, numbered shape * O + obstacle, and the
    configurations' clearances (N,). Where coal gave a pair's exact distance, its units
    carry that distance and coal's direction (the tighter bound)."""

    d: np.ndarray
    n: np.ndarray
    pair: np.ndarray
    clearance: np.ndarray
    n_pairs: int


class CollisionChecker:
    """Clearance queries for one skeleton in one scene.

    Attributes ``checks`` and ``self_checks`` (Counters by group) and
    ``guard_checks`` count work."""

    def __init__(self, skeleton: Skeleton, scene: Scene, *, cap: float = 0.5, exact_below: float = EXACT_BELOW):
        self.skeleton = skeleton
        self._swept: _SweptObstacles | None = None    # a time view's moving obstacles, made when asked
        self.scene = scene
        self.kin = Kinematics(skeleton)
        self.cap = float(cap)
        self.exact_below = float(exact_below)
        self.checks: Counter[str] = Counter()
        self.self_checks: Counter[str] = Counter()
        self.guard_checks = 0
        self.obstacles = Obstacles.of_scene(scene.obstacles)
        self._ob_geom = [obstacle_geometry(o) for o in scene.obstacles]
        self._ob_tf = [transform(o.pose) for o in scene.obstacles]
        self._ob_mesh = np.array([o.kind == "mesh" for o in scene.obstacles], bool)
        self._geom = {name: shape_geometry(s) for name, s in skeleton.shapes.items()}
        self._group_shapes = {g: self.kin.group_shape_names(g) for g in skeleton.groups}
        self.bodies = {g: Body.of_group(skeleton, g, self._group_shapes[g]) for g in skeleton.groups}
        self._self_targets = self._waist_frame_shapes()
        self._self_pairs = {g: self._pairs_for(g) for g in skeleton.groups}
        self._self_obstacles = {g: self._self_obstacles_for(g) for g in skeleton.groups}
        # The arms' targets in the root's frame: the pelvis, and the boxes that hold the legs.
        self.root_shapes = {t: skeleton.shapes[t] for t in ROOT_TARGETS if t in skeleton.shapes}
        self.root_shapes.update((box.name, box) for box in leg_sweep(skeleton))
        self._geom.update((name, shape_geometry(box)) for name, box in self.root_shapes.items())
        self._root_targets = {t: shape.local for t, shape in self.root_shapes.items()}
        self._root_pairs = {g: self._root_pairs_for(g) for g in skeleton.groups}
        names = sorted(self._root_targets)
        self.root_obstacles = Obstacles.of_shapes([self.root_shapes[t] for t in names],
                                                  [self._root_targets[t] for t in names])
        self._root_mask = {}
        for g in skeleton.groups:
            mask = np.zeros((len(self._group_shapes[g]), len(names)), bool)
            for j, t in self._root_pairs[g]:
                mask[j, names.index(t)] = True
            self._root_mask[g] = mask
        self._legs = leg_segments(skeleton)
        self._legs_geom = {leg.name: shape_geometry(leg) for leg in self._legs}
        self._leg_joints = frozenset(leg.joint for leg in self._legs)
        self._guard = None   # the guard's own-body pairs, made on first use (_guard_pairs)
        body_shapes = tuple(s for s in skeleton.shapes if s not in NOT_A_BODY_PART)
        self._whole = Body.whole(skeleton, body_shapes)
        # The global planner's footprint: the pelvis, the boxes that hold the legs as
        # drawn at every phase (whatever their cycle, captured or not) and the upright
        # torso. (The skeleton's own `stride` box is a hand-set guess at the legs' sweep.)
        sweep = {name: box for name, box in self.root_shapes.items() if name not in ROOT_TARGETS}
        walking = replace(skeleton, shapes={**skeleton.shapes, **sweep})
        root_names = tuple(s for s in self._group_shapes["root"] if s not in NOT_A_BODY_PART) + tuple(sweep) + ("torso",)
        # posed by the joints that carry those shapes alone (a lattice's thousand cells a
        # call: the arms' and the legs' joints would be most of their forward kinematics)
        carrying = set()
        for name in root_names:
            j = walking.shapes[name].joint
            while j is not None and j not in carrying:
                carrying.add(j)
                j = walking.joints[j].parent
        self._footprint = Body(walking, [j for j in walking.joints if j in carrying], root_names,
                               dict(walking.dof_index))
        self._req = coal.DistanceRequest()
        self._res = coal.DistanceResult()
        self._tf_a = coal.Transform3s()
        self._tf_b = coal.Transform3s()
        self._base: CollisionChecker | None = None   # the checker a time view was made from
        self._inv_root: np.ndarray | None = None     # root_frame_inverse(), made when first asked
        self._own: dict[str, tuple] = {}              # own_body, per group
        self._chains: dict[str, tuple] = {}           # base_chain, per group
        self._counts: CollisionChecker = self        # the one whose guard_checks count (views, others share it)
        self.moving = scene.moving
        self._views: dict[tuple[int, int], CollisionChecker] = {}
        self._moving_only: CollisionChecker | None = None
        self._static_only: CollisionChecker | None = None
        #: whether queries leave out the other avatars that come nowhere near (the
        #: verdicts are the same either way: tested)
        self.cull_others = True

    @property
    def scene(self) -> Scene:
        """The scene this checker checks against (a time view's: the moving obstacles
        swept over its interval, made when first asked)."""
        if self._scene is None:
            self._scene = self._swept.scene()
        return self._scene

    @scene.setter
    def scene(self, value: Scene) -> None:
        self._scene = value

    # -- the scene in time ----------------------------------------------------------------------
    def moving_only(self) -> "CollisionChecker":
        """A checker against the moving obstacles alone (for asking whether a place is
        safe to stand while they go by); its time views are its own."""
        base = self._base or self
        if base._moving_only is None:
            base._moving_only = base._with_obstacles([base.scene.obstacles[i] for i in base.moving], [
                (base._ob_geom[i], base._ob_tf[i]) for i in base.moving])
        return base._moving_only

    def static_only(self) -> "CollisionChecker":
        """A checker against the obstacles that stand still alone (itself where none
        moves)."""
        base = self._base or self
        if not base.moving:
            return base
        if base._static_only is None:
            keep = [i for i in range(len(base.scene.obstacles)) if i not in set(base.moving)]
            base._static_only = base._with_obstacles([base.scene.obstacles[i] for i in keep], [
                (base._ob_geom[i], base._ob_tf[i]) for i in keep])
        return base._static_only

    def _with_obstacles(self, obstacles, geometry=None) -> "CollisionChecker":
        """A checker of its own (its own time views) against `obstacles` instead of the
        scene's, sharing everything about the avatar and the counters. geometry: their
        (coal geometry, transform) when known."""
        out = copy.copy(self)
        out._base = None
        out.scene = replace(self.scene, obstacles=tuple(obstacles))
        out.obstacles = Obstacles.of_scene(out.scene.obstacles)
        geometry = geometry or [(obstacle_geometry(o), transform(o.pose)) for o in obstacles]
        out._ob_geom = [g for g, _ in geometry]
        out._ob_tf = [tf for _, tf in geometry]
        out._ob_mesh = np.array([o.kind == "mesh" for o in obstacles], bool)
        out.moving = out.scene.moving
        out._views, out._moving_only, out._static_only = {}, None, None
        return out

    def at(self, t0: float, t1: float | None = None) -> "CollisionChecker":
        """This checker against the scene over the time interval [t0, t1] (s; an instant
        when t1 is None): every moving obstacle stands still, posed at the middle and
        grown to hold itself at every instant of the interval (:meth:`Obstacle.swept`).
        A clearance it gives is a lower bound of the distance at every instant of the
        interval. The same checker in a scene where nothing moves. Views share the
        counters, and keep the obstacles' order (so pairs number the same)."""
        if not self.moving:
            return self
        base = self._base or self
        t1 = t0 if t1 is None else t1
        key = (round(t0 * 1e9), round(t1 * 1e9))
        view = base._views.get(key)
        if view is None:
            if len(base._views) > 512:    # bounded over a long walk
                base._views.clear()
            view = base._views[key] = base._swept_view(t0, t1)
        return view

    def _swept_view(self, t0: float, t1: float) -> "CollisionChecker":
        """The view of :meth:`at`. The moving obstacles' swept poses and growths are
        written into the batched arrays directly; the swept obstacles as objects, and
        their coal geometry, are made only when a query asks for one (a pair the batched
        bound cannot settle, a contact's name)."""
        base = self
        view = copy.copy(base)
        view._base = base
        obstacles = base.scene.obstacles
        sweeps = {i: obstacles[i].motion.sweep(obstacles[i].pose, obstacles[i].corners_local(), t0, t1)
                  for i in base.moving if obstacles[i].kind != "mesh"}
        index = np.array(sorted(sweeps), np.int64)
        arrays = base.obstacles
        if len(index):
            pose = np.stack([sweeps[i][0] for i in index])
            grow = np.stack([sweeps[i][1] for i in index])
            kind, centre, axes = arrays.kind.copy(), arrays.centre.copy(), arrays.axes.copy()
            half, radius, hh = arrays.half.copy(), arrays.radius.copy(), arrays.hh.copy()
            # Obstacle.swept: a box grows; a cylinder grown anywhere is held by its box grown so
            boxed = (kind[index] == kernels.BOX) | np.any(grow > 0, axis=1)
            centre[index], axes[index] = pose[:, :3, 3], pose[:, :3, :3]
            half[index] = half[index] + grow
            kind[index] = np.where(boxed, kernels.BOX, kind[index])
            radius[index] = np.where(boxed, 0.0, radius[index])
            hh[index] = np.where(boxed, 0.0, hh[index])
            arrays = replace(arrays, kind=kind, centre=centre, axes=axes, half=half, radius=radius, hh=hh)
        meshes = [i for i in base.moving if i not in sweeps]
        for i in meshes:             # a moving mesh: swept as an object, now
            sweeps[i] = None
        view._swept = _SweptObstacles(base, t0, t1, sweeps, arrays)
        if meshes:
            rows = Obstacles.of_scene([view._swept.obstacle(i) for i in meshes])
            centre, axes, half = arrays.centre.copy(), arrays.axes.copy(), arrays.half.copy()
            centre[meshes], axes[meshes], half[meshes] = rows.centre, rows.axes, rows.half
            arrays = replace(arrays, centre=centre, axes=axes, half=half)
            view._swept.arrays = arrays
        view.obstacles = arrays
        view._scene = None
        view._ob_geom = _Lazy(base._ob_geom, view._swept.geometry, sweeps)
        view._ob_tf = _Lazy(base._ob_tf, view._swept.transform, sweeps)
        return view

    # -- other avatars --------------------------------------------------------------------------
    def movers(self, tracks, *, pad: float = PAD_M) -> MovingBodies:
        """Other avatars' tracks as moving bodies for this checker's queries, each body
        part grown by `pad` (:mod:`ctroad.collision.swept`)."""
        return MovingBodies(self.skeleton, tracks, pad, cull=self.cull_others)

    def window_obstacles(self, lo, hi, spans, movers: MovingBodies | None = None, *, with_keys: bool = True
                         ) -> ObstacleSubset:
        """The obstacles that can come within `cap` of the box lo..hi (3 floats each) over
        each of W windows of time (spans (W, 2) s, [a, b] each): the scene's (the moving
        ones swept over each window, :meth:`at`; one window's worth where nothing moves and
        no other avatar is given) and, after them, the parts of the other avatars among
        `movers` that come near in some window (their boxes over each window). `with_keys`:
        what a clearance against each window depends on (:attr:`ObstacleSubset.keys`), for
        a caller that keeps clearances."""
        spans = np.asarray(spans, float).reshape(-1, 2)
        base = self._base or self
        if base.moving:
            views = tuple(base.at(float(a), float(b)) for a, b in spans)
            index = np.unique(np.concatenate([v.near_obstacles(lo, hi).index for v in views]).astype(np.int64))
            scene = Obstacles.stack([v.obstacles.take(index) for v in views])
            keys = [span.tobytes() for span in spans] if with_keys else []
        else:
            near = base.near_obstacles(lo, hi)
            views, index, scene, keys = (), near.index, near.obstacles, [b""] * len(spans) if with_keys else []
        rows = movers.rows(spans, lo, hi, self.cap, with_keys=with_keys) if movers else None
        if rows is None or not len(rows.obstacles):
            if not base.moving:
                return near
            return ObstacleSubset(index, scene, views, tuple(keys))
        return ObstacleSubset(index, Obstacles.side_by_side(scene, rows.obstacles), views,
                              tuple(k + m for k, m in zip(keys, rows.keys)))

    # -- set-up -------------------------------------------------------------------------------
    def _pairs_for(self, group: str) -> list[tuple[int, str]]:
        """(index of own shape, other shape) pairs a group is self-checked against."""
        if group not in ("hl", "hr"):
            return []
        targets = [s for g in SELF_TARGET_GROUPS for s in self._group_shapes[g] if s not in NOT_A_BODY_PART]
        return [
            (i, t) for i, s in enumerate(self._group_shapes[group]) for t in targets
            if frozenset((s, t)) not in self.skeleton.self_exclude
        ]

    def _root_pairs_for(self, group: str) -> list[tuple[int, str]]:
        """(index of own shape, root-group shape) pairs an arm is checked against in the
        root's frame."""
        if group not in ("hl", "hr"):
            return []
        return [(i, t) for i, s in enumerate(self._group_shapes[group]) for t in self.root_shapes
                if frozenset((s, t)) not in self.skeleton.self_exclude]

    def has_root_pairs(self, group: str) -> bool:
        return bool(self._root_pairs.get(group))

    def root_frame_inverse(self) -> np.ndarray:
        """The root joint's frame at the zero configuration, inverted (4, 4): the pelvis
        check's frame. The skeleton's alone, so made once (a motion check of every arm
        call asked for it, ~0.1 ms a time)."""
        if self._inv_root is None:
            zero = np.zeros((1, len(self.skeleton.dof_index)))
            self._inv_root = np.ascontiguousarray(np.linalg.inv(self.kin.group_base("waist", zero)[0]))
        return self._inv_root

    def _waist_frame_shapes(self) -> dict[str, np.ndarray]:
        """The waist group's shapes in the frame the arms hang from (constant)."""
        q = np.zeros((1, len(self.skeleton.dof_index)))
        world = self.kin.world(q)
        names = self._group_shapes["waist"]
        frame = np.linalg.inv(world[self.kin.group_parent_joint("hl")][0])
        return {s: frame @ world[self.skeleton.shapes[s].joint][0] @ self.skeleton.shapes[s].local for s in names}

    def _self_obstacles_for(self, group: str) -> tuple[Obstacles, np.ndarray]:
        """The self targets of `group` as obstacles in its base frame, and a mask
        (S, T) of the (own shape, target) pairs that are checked."""
        targets = sorted({t for _, t in self._self_pairs[group]})
        obs = Obstacles.of_shapes([self.skeleton.shapes[t] for t in targets], [self._self_targets[t] for t in targets])
        mask = np.zeros((len(self._group_shapes[group]), len(targets)), bool)
        for i, t in self._self_pairs[group]:
            mask[i, targets.index(t)] = True
        return obs, mask

    def warm_up(self) -> None:
        """Run every compiled kernel once on a tiny input, so that loading them (a few
        seconds on a small machine, the first time in a process) happens now and not in
        the first planning call. Counts nothing."""
        q = np.zeros((1, len(self.skeleton.dof_index)))
        checks, self_checks, guard = Counter(self.checks), Counter(self.self_checks), self.guard_checks
        for group in ("waist", "hl"):
            world = self.group_world(group, np.zeros((1, len(self.skeleton.groups[group]))))
            self.env_units(group, world)
            values, base = np.zeros((1, len(self.skeleton.groups[group]))), np.eye(4)[None, :, :].copy()
            self.env_clearance_of(group, values, base)
            self.env_units_of(group, values, base)
            self.self_clearance(group, np.zeros((1, len(self.skeleton.groups[group]))))
        self.contacts(q[0])
        one = np.zeros((1, 1))
        self.intervals_safe(one, np.zeros((1, 1, 3)), one, np.zeros((1, 1, 3)), np.zeros((1, 3)), np.zeros((1, 1)),
                            np.zeros(1, np.int64), 1)
        # the motion check's whole bisection: one motion that stands still, no units
        dof = len(self.skeleton.groups["hl"])
        self.certify_motions("hl", np.zeros((1, dof)), np.zeros((1, dof)), np.ones(1, np.int64),
                             np.zeros((2, len(self.skeleton.dof_index))), np.zeros((1, 3)), np.zeros((1, 0)),
                             (np.zeros((1, 0)), np.zeros((1, 0, 3)), np.zeros((1, 0)), np.zeros((1, 0, 3))),
                             np.zeros(0, np.int64), 0, 1, self.obstacles)
        # and against the avatar's own body: one motion whose ends are far apart enough
        # to need one midpoint
        waist = self.skeleton.group_slice("waist")
        self.certify_self_motions("hl", np.zeros((1, dof)), np.zeros((1, dof)), np.zeros((1, waist.stop - waist.start)),
                                  np.zeros((1, waist.stop - waist.start)), np.full(1, 0.01), np.full(1, 0.01),
                                  np.ones((1, 2, len(self._group_shapes["hl"]))), 1, True)
        # In place: time views (:meth:`at`) share these counters.
        self.checks.clear()
        self.checks.update(checks)
        self.self_checks.clear()
        self.self_checks.update(self_checks)
        self.guard_checks = guard

    # -- kinematics -----------------------------------------------------------------------------
    def group_world(self, group: str, values: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """World transforms (N, S, 4, 4) of a group's shapes for (N, dof) values on
        (N, 4, 4) base frames (:meth:`Kinematics.group_base`; default the world)."""
        return self.bodies[group].world(values, base)

    def near_obstacles(self, lo, hi) -> "ObstacleSubset":
        """The obstacles within `cap` of the box lo..hi (3 floats each): the only ones a
        body inside that box can come within `cap` of. The same subset object for the same
        obstacles, call after call (never written)."""
        cap, obs = self.cap, self.obstacles
        index = obs.near([float(v) - cap for v in lo], [float(v) + cap for v in hi])
        return obs.kept(("near", index), lambda: ObstacleSubset(np.array(index, np.int64), obs.take(index)))

    # -- the planner's queries ------------------------------------------------------------------
    # Each takes the obstacles that can matter (an ObstacleSubset: default all) and, where
    # the subset holds several windows of time (:meth:`ObstacleSubset.windows`), each
    # configuration's window (window (N,) int64; None: the first).
    def env_clearance(self, group: str, shapes_world: np.ndarray, obstacles: ObstacleSubset | None = None,
                      window: np.ndarray | None = None) -> np.ndarray:
        """Clearances (m) of N configurations of one group from the scene: (N, S, 4, 4)
        world transforms of the group's shapes (:meth:`Kinematics.group_shape_names`
        order) -> (N,). Counts N collision checks for the group."""
        self.checks[group] += shapes_world.shape[0]
        obs = self.obstacles if obstacles is None else obstacles.obstacles
        b = bounds(self.bodies[group], shapes_world, obs, window=window, exact_below=self.exact_below, far=self.cap)
        return self._refined(group, shapes_world, obstacles, b, window, exact_pairs=False)[0]

    def env_clearance_of(self, group: str, values: np.ndarray, base: np.ndarray,
                         obstacles: ObstacleSubset | None = None, window: np.ndarray | None = None) -> np.ndarray:
        """:meth:`env_clearance` of N configurations ((N, dof) values on (N, 4, 4) base
        frames), their shapes posed and bounded in one compiled call. Counts N checks."""
        self.checks[group] += len(values)
        obs = self.obstacles if obstacles is None else obstacles.obstacles
        world, b = self.bodies[group].bounds_of(values, base, obs, self.exact_below, window=window, far=self.cap)
        return self._refined(group, world, obstacles, b, window, exact_pairs=False)[0]

    def env_units(self, group: str, shapes_world: np.ndarray, obstacles: ObstacleSubset | None = None,
                  window: np.ndarray | None = None) -> Units:
        """Like :meth:`env_clearance`, with the configurations' units for the exact
        motion check. Counts N checks."""
        self.checks[group] += shapes_world.shape[0]
        obs = self.obstacles if obstacles is None else obstacles.obstacles
        b = bounds(self.bodies[group], shapes_world, obs, window=window, units=True, exact_below=self.exact_below)
        return self._units(group, shapes_world, obstacles, b, window)

    def env_units_of(self, group: str, values: np.ndarray, base: np.ndarray,
                     obstacles: ObstacleSubset | None = None, window: np.ndarray | None = None) -> Units:
        """:meth:`env_units` of N configurations ((N, dof) values on (N, 4, 4) base
        frames), posed and bounded in one compiled call. Counts N checks."""
        self.checks[group] += len(values)
        obs = self.obstacles if obstacles is None else obstacles.obstacles
        world, b = self.bodies[group].bounds_of(values, base, obs, self.exact_below, window=window, units=True)
        return self._units(group, world, obstacles, b, window)

    def _units(self, group: str, shapes_world: np.ndarray, obstacles: ObstacleSubset | None, b: Bounds,
               window: np.ndarray | None) -> Units:
        """The units of bounds `b` (with units) of the shapes `shapes_world`, coal's exact
        distance and direction given to every unit of a pair near contact."""
        body = self.bodies[group]
        clearance, exact = self._refined(group, shapes_world, obstacles, b, window)
        o = b.pair.shape[2]
        pair = body.unit_pairs(o)
        d, nrm = b.unit_d, b.unit_n
        for i, pairs in exact.items():
            for (s, k), (de, ne) in pairs.items():
                mask = pair == s * o + k
                d[i, mask] = de
                nrm[i, mask] = ne
        return Units(d, nrm, pair, clearance, body.n_shapes * o)

    def _refined(self, group: str, shapes_world: np.ndarray, obstacles: ObstacleSubset | None, b: Bounds,
                 window: np.ndarray | None, *, exact_pairs: bool = True
                 ) -> tuple[np.ndarray, dict[int, dict[tuple[int, int], tuple[float, np.ndarray]]]]:
        """The clearances with coal's exact distance for every pair the kernel left
        for coal (`b.coal`), and (with `exact_pairs`; else none) those exact pairs per
        configuration: {i: {(s, o): (d, n)}} (o: position in `obstacles`; n zero for a
        mesh, which has no separating plane)."""
        exact: dict[int, dict[tuple[int, int], tuple[float, np.ndarray]]] = {}
        if not b.near:   # no pair for coal: the kernel's least are the clearances
            return np.minimum(b.least, self.cap), exact
        # some pairs are for coal (the kernel counted them), so there are pairs at all
        names = self._group_shapes[group]
        pair = b.pair.copy()
        res, req, tf = self._res, self._req, self._tf_a
        for i, s, o in zip(*(a.tolist() for a in np.nonzero(b.coal))):
            # the obstacle as the configuration's window has it (swept, where it moves)
            if obstacles is None:
                geom, ob_tf, mesh = self._ob_geom[o], self._ob_tf[o], bool(self._ob_mesh[o])
            else:
                geom, ob_tf, mesh = obstacles.geometry(self, int(window[i]) if window is not None else 0, o)
            transform(shapes_world[i, s], tf)
            res.clear()
            d = coal.distance(self._geom[names[s]], tf, geom, ob_tf, req, res)
            pair[i, s, o] = max(d, pair[i, s, o])
            if exact_pairs:
                normal = np.zeros(3) if mesh or d <= 0 else -np.array(res.normal, dtype=float)
                exact.setdefault(int(i), {})[(int(s), int(o))] = (float(pair[i, s, o]), normal)
        return np.minimum(pair.min(axis=(1, 2)), self.cap), exact

    def self_clearance(self, group: str, values: np.ndarray) -> np.ndarray:
        """Clearances (m) of N arm configurations ((N, dof) values) from the avatar's own
        torso, shoulders, neck and head. Depends on the arm's DOFs only, so callers
        cache it. Counts N self checks."""
        return self.own_clearance(group, values)[0]

    def own_clearance(self, group: str, values: np.ndarray, waist: np.ndarray | None = None
                      ) -> tuple[np.ndarray, np.ndarray | None]:
        """An arm's N configurations ((N, dof) values) against the avatar's own body:
        their clearances (m) from the torso, shoulders, neck and head (:meth:`self_clearance`)
        and, with the waist's values (N, 2), from the pelvis and the legs' boxes in the
        root joint's frame (where the arm moves by the waist's DOFs and its own; else
        None), both bounded in one compiled call (:func:`kernels.own_bounds`), the pairs near
        contact exact (coal's distance for those the kernel leaves). Counts N self checks
        for each."""
        values = kernel_input(np.atleast_2d(values))
        n = values.shape[0]
        obs, _ = self._self_obstacles[group]
        with_root = waist is not None and self.has_root_pairs(group)
        if not len(obs) and not with_root:
            return np.full(n, self.cap), None
        chain, own = self.own_body(group)
        n_shapes = len(self._group_shapes[group])
        waist_cols = len(self.skeleton.groups["waist"])
        w = kernel_input(np.atleast_2d(waist)) if with_root else np.zeros((n, waist_cols))
        local = np.empty((n, n_shapes, 4, 4))
        root = np.empty((n if with_root else 0, n_shapes, 4, 4))
        s_pair = np.empty((n, n_shapes, len(obs)))
        r_pair = np.empty((n if with_root else 0, n_shapes, len(self.root_obstacles)))
        s_least, r_least = np.empty(n), np.empty(n)
        s_coal, r_coal = np.empty(s_pair.shape, np.bool_), np.empty(r_pair.shape, np.bool_)
        near = kernels.own_bounds(values, w, chain, self.bodies[group].struct, own, with_root, FINE_BELOW,
                                  self.exact_below, local, root, s_pair, r_pair, s_least, r_least, s_coal, r_coal)
        if not near:   # no pair for coal: the kernel's least are the clearances
            self.self_checks[group] += n * (bool(len(obs)) + with_root)
            own_c = np.minimum(s_least, self.cap)
            return own_c, (np.minimum(r_least, self.cap) if with_root else None)
        own_c = np.full(n, self.cap)
        if len(obs):
            self.self_checks[group] += n
            self._exact_near(group, s_pair, s_coal, local, self._self_targets, obs)
            own_c = np.minimum(s_pair.min(axis=(1, 2)), self.cap)
        if not with_root:
            return own_c, None
        self.self_checks[group] += n
        self._exact_near(group, r_pair, r_coal, root, self._root_targets, self.root_obstacles)
        pelvis = np.minimum(r_pair.min(axis=(1, 2)), self.cap) if r_pair.size else np.full(n, self.cap)
        return own_c, pelvis

    def _exact_near(self, group: str, pair: np.ndarray, for_coal: np.ndarray, shapes: np.ndarray,
                    targets: dict[str, np.ndarray], obs: Obstacles) -> None:
        """coal's exact distance, in place, for every pair of `pair` (N, S, T) the kernel
        left for coal (for_coal, as pair): the group's shapes (N, S, 4, 4) against the
        avatar's own `targets` (T, in `obs`' order, each posed in the same frame)."""
        names = self._group_shapes[group]
        res, req, ta, tb = self._res, self._req, self._tf_a, self._tf_b
        for i, s, t in zip(*(a.tolist() for a in np.nonzero(for_coal))):
            transform(shapes[i, s], ta)
            transform(targets[obs.names[t]], tb)
            res.clear()
            d = coal.distance(self._geom[names[s]], ta, self._geom[obs.names[t]], tb, req, res)
            pair[i, s, t] = max(d, pair[i, s, t])

    def base_chain(self, group: str) -> tuple[FkArrays, bool]:
        """The compiled chain of joints to the frame `group` hangs from and whether there
        is one (a group that hangs from the world has none: an empty chain stands in)."""
        got = self._chains.get(group)
        if got is None:
            chain = self.kin.base_chain(group)
            got = self._chains[group] = (chain.struct, True) if chain is not None else (_NO_CHAIN, False)
        return got

    def own_body(self, group: str) -> tuple[FkArrays, OwnArrays]:
        """An arm's records for the own-body kernels (:func:`kernels.own_bounds`,
        :func:`kernels.certify_self_motions`): the chain to its base, and the avatar's
        own parts (:class:`~ctroad.collision.structs.OwnArrays`). Made once per group."""
        got = self._own.get(group)
        if got is None:
            own, own_mask = self._self_obstacles[group]
            waist = self.skeleton.group_slice("waist")
            got = self._own[group] = (self.base_chain(group)[0], OwnArrays(
                int(len(self.skeleton.dof_index)), np.arange(waist.start, waist.stop, dtype=np.int64),
                self.root_frame_inverse(), own.struct, np.ascontiguousarray(own_mask), self.root_obstacles.struct,
                np.ascontiguousarray(self._root_mask[group])))
        return got

    # -- the motion checks ----------------------------------------------------------------------
    def intervals_safe(self, da: np.ndarray, na: np.ndarray, db: np.ndarray, nb: np.ndarray, translation: np.ndarray,
                       rot: np.ndarray, unit_pair: np.ndarray, n_pairs: int) -> np.ndarray:
        """For M motions between two ends a and b, whether no (shape, obstacle) pair can
        meet (:func:`kernels.intervals_safe`): each end's unit bounds da, db (M, U) and
        directions na, nb (M, U, 3), the root's translation (M, 3), each unit's rotation
        bound rot (M, U), each unit's pair unit_pair (U,) in 0..n_pairs. -> (M,) bool."""
        out = np.empty(len(da), bool)
        t = np.ascontiguousarray(np.asarray(translation, float).T)
        kernels.intervals_safe(da, na, db, nb, t[0].copy(), t[1].copy(), t[2].copy(), rot,
                               np.ascontiguousarray(unit_pair, np.int64), int(n_pairs), out)
        return out

    def certify_motions(self, group: str, qa: np.ndarray, qb: np.ndarray, depth: np.ndarray, parents: np.ndarray,
                        translation: np.ndarray, rot: np.ndarray, ends: tuple[np.ndarray, ...], unit_pair: np.ndarray,
                        n_pairs: int, max_depth: int, obstacles: ObstacleSubset | Obstacles,
                        window: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The exact motion check of M motions of `group` against `obstacles`, bisection
        and all, with the kernels' bounds at the midpoints (:func:`kernels.certify_motions`):
        motion i from values qa[i] at key frame depth[i]-1 to qb[i] at depth[i], the groups
        above it moving as `parents` (n+1, D) interpolated; the root's translation (M, 3)
        and each unit's rotation bound rot (M, U); the ends' units ends = (da, na, db, nb);
        motion i's midpoints against window window[i] (None: the first). -> (status (M,),
        midpoints bounded (M,), pairs bounded by a capsule's gap (M,)); a midpoint is not
        counted here (the caller counts its checks)."""
        f = kernel_input   # writable C float64 arrays: the types the warm-up compiled for
        obs = obstacles.obstacles if isinstance(obstacles, ObstacleSubset) else obstacles
        m = len(qa)
        status, midpoints, gapped = np.empty(m, np.int64), np.zeros(m, np.int64), np.zeros(m, np.int64)
        tx, ty, tz = np.ascontiguousarray(np.asarray(translation, float).T)
        chain, has_chain = self.base_chain(group)
        da, na, db, nb = ends
        kernels.certify_motions(f(qa), f(qb), np.ascontiguousarray(depth, np.int64), kernel_windows(window),
                                f(parents), tx, ty, tz, f(rot), f(da), f(na), f(db), f(nb),
                                np.ascontiguousarray(unit_pair, np.int64), int(n_pairs), int(max_depth), chain,
                                has_chain, self.bodies[group].struct, obs.struct, FINE_BELOW, status, midpoints, gapped)
        return status, midpoints, gapped

    def certify_self_motions(self, group: str, qa: np.ndarray, qb: np.ndarray, wa: np.ndarray, wb: np.ndarray,
                             ca: np.ndarray, cb: np.ndarray, bound: np.ndarray, max_depth: int, with_root: bool
                             ) -> tuple[np.ndarray, np.ndarray]:
        """The motion check of an arm against the avatar's own body, bisection and all
        (:func:`kernels.certify_self_motions`): the arm from qa[i] to qb[i] while the waist
        goes from wa[i] to wb[i], the ends' own-body clearances ca, cb, each shape's motion
        bound (M, 2, S) (relative to the torso, and to the pelvis); `with_root`: the
        pelvis and the legs checked too. -> (status (M,), midpoints bounded (M,)); counts
        nothing (the caller does)."""
        f = kernel_input
        m = len(qa)
        status, midpoints = np.empty(m, np.int64), np.zeros(m, np.int64)
        chain, own = self.own_body(group)
        kernels.certify_self_motions(f(qa), f(qb), f(wa), f(wb), f(ca), f(cb), f(bound), int(max_depth), chain,
                                     self.bodies[group].struct, own, bool(with_root), FINE_BELOW, self.exact_below,
                                     status, midpoints)
        return status, midpoints

    # -- the playback guard's query ------------------------------------------------------------
    def contacts(self, q_full: np.ndarray, *, margin: float = 0.0, span: tuple[float, float] | None = None,
                 movers: MovingBodies | None = None) -> list[Contact]:
        """Every (shape, obstacle-or-own-shape) pair closer than `margin` for one full
        configuration (D,): against the scene (over `span` (s) where things move: what
        may be anywhere then), against the avatar's own body, and against `movers`'
        parts over `span` (named ``<avatar>:<part>``). Exact for every pair that is near by
        its bound; counts one guard check."""
        self._counts.guard_checks += 1
        q = np.atleast_2d(np.asarray(q_full, dtype=float))
        world = self._whole.world(q)                                   # (1, S, 4, 4)
        names = self._whole.names
        found: list[Contact] = []
        res, req, ta, tb = self._res, self._req, self._tf_a, self._tf_b
        scene = self.at(*span) if span is not None and self.moving else self
        if len(scene.obstacles):
            pair = bounds(self._whole, world, scene.obstacles).pair[0]
            for s, k in np.argwhere(pair <= margin):
                transform(world[0, s], ta)
                res.clear()
                d = coal.distance(self._geom[names[s]], ta, scene._ob_geom[k], scene._ob_tf[k], req, res)
                if d <= margin:
                    found.append(Contact(names[s], scene.scene.obstacles[k].name, float(d)))
        if movers:
            found += self._mover_contacts(world, margin, span, movers)
        # The arms against the legs as drawn at this frame's phase of the walk.
        legs = []
        if self._legs:
            joints = self.kin.world(q, self._leg_joints)
            legs = [joints[leg.joint][0] @ leg.local for leg in self._legs]
        centre = world[0, :, :3, 3]
        for own, other, reach, with_legs in self._guard_pairs():
            # the pairs whose bounding spheres meet, in one go; coal for those
            near = np.nonzero(np.linalg.norm(centre[own] - centre[other], axis=1) - reach <= margin)[0].tolist()
            pairs = [(own[i], world[0, other[i]], self._geom[names[other[i]]], names[other[i]]) for i in near]
            if with_legs and legs:
                leg_centre = np.array([m[:3, 3] for m in legs])
                gaps = (np.linalg.norm(centre[with_legs][:, None] - leg_centre[None], axis=2)
                        - self._shape_bounds[with_legs][:, None] - self._leg_bounds[None])
                pairs += [(with_legs[j], legs[k], self._legs_geom[self._legs[k].name], self._legs[k].name)
                          for j, k in np.argwhere(gaps <= margin).tolist()]
            for a, b, geom, other_name in pairs:
                transform(world[0, a], ta)
                transform(b, tb)
                res.clear()
                d = coal.distance(self._geom[names[a]], ta, geom, tb, req, res)
                if d <= margin:
                    found.append(Contact(names[a], f"self:{other_name}", float(d)))
        return found

    def _mover_contacts(self, world: np.ndarray, margin: float, span, movers: MovingBodies) -> list[Contact]:
        """The pairs of the whole body (world (1, S, 4, 4)) and `movers`' parts over
        `span` closer than `margin`: every pair's bound at once (the kernels make a near
        pair's exact against a box, which every part is), coal for what they leave."""
        reach = self._whole.shape_reach
        centre = world[0, :, :3, 3]
        lo, hi = (centre - reach[:, None]).min(axis=0), (centre + reach[:, None]).max(axis=0)
        rows = movers.rows(np.array([span if span is not None else (0.0, 0.0)], float), lo, hi, max(margin, 0.0))
        if not len(rows.obstacles):
            return []
        names = self._whole.names
        b = bounds(self._whole, world, rows.obstacles, exact_below=max(margin, 0.0) + self.exact_below)
        found = []
        sub = ObstacleSubset(np.zeros(0, np.int64), rows.obstacles)
        res, req, ta = self._res, self._req, self._tf_a
        for s, o in np.argwhere(b.pair[0] <= margin).tolist():
            d = float(b.pair[0, s, o])
            if b.coal[0, s, o]:
                geom, tf, _ = sub.geometry(self, 0, o)
                transform(world[0, s], ta)
                res.clear()
                d = coal.distance(self._geom[names[s]], ta, geom, tf, req, res)
            if d <= margin:
                found.append(Contact(names[s], rows.obstacles.names[o], d))
        return found

    def _guard_pairs(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]]:
        """Per local group, the guard's own-body pairs as indices into the whole body's
        shapes: (own (P,), other (P,), the two bounding radii added (P,), the group's
        shapes checked against the legs as drawn). Made once: the guard asks every frame."""
        if self._guard is None:
            names = self._whole.names
            index = {n: i for i, n in enumerate(names)}
            self._shape_bounds = np.array([self.skeleton.shapes[n].bound_radius for n in names])
            self._leg_bounds = np.array([leg.bound_radius for leg in self._legs])
            self._guard = []
            for group in LOCAL_GROUPS:
                own = self._group_shapes[group]
                pairs = [(index[own[j]], index[other]) for j, other in self._self_pairs[group] + self._root_pairs[group]
                         if other in index]
                a = np.array([p[0] for p in pairs], np.int64)
                b = np.array([p[1] for p in pairs], np.int64)
                with_legs = [index[n] for n in own] if self._root_pairs[group] else []
                self._guard.append((a, b, self._shape_bounds[a] + self._shape_bounds[b], with_legs))
        return self._guard

    def root_clear(self, poses: np.ndarray, *, margin: float, spans: np.ndarray | None = None,
                   window: np.ndarray | None = None, movers: MovingBodies | None = None) -> np.ndarray:
        """Footprint test for the global planner: (n, 3) root (x, z, yaw) with the waist
        upright -> (n,) bool, True where the root's shapes and the upright torso are
        farther than `margin` from every obstacle. With `spans` (W, 2) s, pose i is tested
        against the scene over window window[i] (None: the first), its moving obstacles
        swept over it, and against `movers`' parts then: every pose of a lattice's rows,
        each at its own time, in one call. Counts n root checks."""
        poses = np.atleast_2d(poses)
        n = poses.shape[0]
        q = np.zeros((n, len(self.skeleton.dof_index)))
        q[:, self.skeleton.group_slice("root")] = poses
        self.checks["root"] += n
        if spans is None:
            subset, window = None, None
            obs = self.obstacles
        else:
            # the region the footprints can reach: about the roots, as far as the footprint
            radius, low, high = self._footprint_extent
            lo = [float(poses[:, 0].min()) - radius, low, float(poses[:, 1].min()) - radius]
            hi = [float(poses[:, 0].max()) + radius, high, float(poses[:, 1].max()) + radius]
            subset = self.window_obstacles(lo, hi, spans, movers, with_keys=False)
            obs = subset.obstacles
            window = window if obs.windows > 1 else None
        if not len(obs):
            return np.ones(n, bool)
        frames = np.empty((n, 4, 4))
        frames[:] = _EYE
        # posed and bounded in one compiled call; pairs beyond the margin are all this
        # test reads: the far ones are bounded so, and the near ones made exact where the
        # kernel can (the footprint's shapes are boxes: against a box, exactly)
        beyond = float(np.nextafter(margin, np.inf))
        world, b = self._footprint.bounds_of(q, frames, obs, beyond, window=window, far=beyond)
        pair, clear = b.pair, b.least > margin
        if not b.near:
            return clear
        res, req, tf = self._res, self._req, self._tf_a
        names = self._footprint.names
        for i in np.nonzero(~clear & b.coal.any(axis=(1, 2)))[0]:
            # the pairs within the margin: exact ones decide, coal for those left to it
            if (pair[i] <= margin)[~b.coal[i]].any():
                continue
            ok = True
            for s, k in np.argwhere(b.coal[i]):
                if subset is None:
                    geom, ob_tf = self._ob_geom[k], self._ob_tf[k]
                else:
                    geom, ob_tf, _ = subset.geometry(self, int(window[i]) if window is not None else 0, int(k))
                transform(world[i, s], tf)
                res.clear()
                if coal.distance(self._geom[names[s]], tf, geom, ob_tf, req, res) <= margin:
                    ok = False
                    break
            clear[i] = ok
        return clear

    def overhang(self) -> float:
        """How far (m) the upper body standing upright reaches sideways beyond the torso
        the footprint holds: the shoulders beside it, what a root path beside a wall must
        leave room for when it need not (the global planner's keeping to a side)."""
        got = self.__dict__.get("_overhang")
        if got is None:
            names = tuple(n for n in self._group_shapes["waist"] if n not in NOT_A_BODY_PART)
            body = Body.whole(self.skeleton, names)
            world = body.world(np.zeros((1, len(self.skeleton.dof_index))))[0]

            def side(name: str, m: np.ndarray) -> float:
                shape = self.skeleton.shapes[name]
                if shape.kind == "box":
                    reach = float(np.abs(m[0, :3]) @ (np.asarray(shape.size) / 2))
                else:
                    reach = shape.radius + (abs(m[0, 2]) * shape.length / 2 if shape.kind == "capsule" else 0.0)
                return abs(float(m[0, 3])) + reach

            widths = {n: side(n, m) for n, m in zip(names, world)}
            got = self.__dict__["_overhang"] = max(0.0, max(widths.values()) - widths.get("torso", 0.0))
        return got

    @property
    def _footprint_extent(self) -> tuple[float, float, float]:
        """How far (m) the footprint reaches from the root across the ground, and how low
        and high: (radius, lowest, highest), whatever the yaw."""
        got = self.__dict__.get("_footprint_reach")
        if got is None:
            zero = np.zeros((1, len(self.skeleton.dof_index)))
            centre = self._footprint.world(zero)[0, :, :3, 3]
            reach = self._footprint.shape_reach
            got = self.__dict__["_footprint_reach"] = (
                float((np.hypot(centre[:, 0], centre[:, 2]) + reach).max()),
                float((centre[:, 1] - reach).min()), float((centre[:, 1] + reach).max()))
        return got


class _SweptObstacles:
    """A time view's moving obstacles as objects, made one by one when asked: index ->
    the swept pose and growth (None: sweep the obstacle itself), the arrays they went
    into (the kinds there say box or cylinder)."""

    def __init__(self, base: CollisionChecker, t0: float, t1: float, sweeps: dict, arrays: Obstacles):
        self.base, self.t0, self.t1, self.sweeps, self.arrays = base, t0, t1, sweeps, arrays
        self._made: dict[int, object] = {}
        self._geom: dict[int, coal.CollisionGeometry] = {}
        self._tf: dict[int, coal.Transform3s] = {}

    def obstacle(self, i: int):
        ob = self._made.get(i)
        if ob is None:
            original = self.base.scene.obstacles[i]
            sweep = self.sweeps[i]
            if sweep is None:
                ob = original.swept(self.t0, self.t1)
            elif self.arrays.kind[i] == kernels.BOX:
                ob = Obstacle(original.name, "box", sweep[0], size=2 * self.arrays.half[i])
            else:
                ob = replace(original, pose=sweep[0], motion=None)
            self._made[i] = ob
        return ob

    def geometry(self, i: int) -> coal.CollisionGeometry:
        if i not in self._geom:
            self._geom[i] = obstacle_geometry(self.obstacle(i))
        return self._geom[i]

    def transform(self, i: int) -> coal.Transform3s:
        if i not in self._tf:
            self._tf[i] = transform(self.obstacle(i).pose)
        return self._tf[i]

    def scene(self) -> Scene:
        obstacles = list(self.base.scene.obstacles)
        for i in self.sweeps:
            obstacles[i] = self.obstacle(i)
        return replace(self.base.scene, obstacles=tuple(obstacles))


class _Lazy:
    """A list whose entries at the swept indices are made when first read."""

    def __init__(self, items: list, make, swept):
        self._items, self._make, self._swept = items, make, swept

    def __getitem__(self, i):
        i = int(i)
        return self._make(i) if i in self._swept else self._items[i]

    def __len__(self) -> int:
        return len(self._items)

    def __iter__(self):
        return (self[i] for i in range(len(self)))
