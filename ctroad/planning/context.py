"""Collision queries for one group along one segment of key frames.

A local planner plans group ``x`` over key frames ``t_0 … t_n`` on top of what
the groups above it already decided (the root path; for an arm, also the waist's
key frames). :class:`SegmentContext` turns "are these configurations free at these
depths" and "are these motions between key frames free" into batched clearance
queries (:class:`ctroad.collision.checker.CollisionChecker`), against only the
obstacles the group can reach during the segment.

The motion check is exact, not sampled: between two key frames playback
interpolates every DOF linearly, so no point of the group moves further than
``B = sum_j L_j |dq_j|`` (``L_j``: the farthest any of the group's points can be
from DOF j's joint). If the clearances at the two ends add up to more than B,
every intermediate configuration is collision-free; otherwise each (shape, obstacle)
pair is certified across its separating planes (each primitive's displacement bounded
by its own lever arms, :func:`lipschitz_units`), and what is left uncertified is
bisected up to a depth limit: every motion of a batch whole in one compiled call
(:func:`kernels.certify_motions`, the kernels' bounds at the midpoints), the few it
cannot decide (a midpoint within its bounds' slack of an obstacle) level by level
with coal's exact distances near contact, all the midpoints of one level in one batch
(a "rake").

Where obstacles move, key frame ``d`` is checked against the scene over
``[t_{d-1}, t_{d+1}]`` (:meth:`CollisionChecker.at`: each moving obstacle grown to hold
itself throughout), and the midpoints of the motion into ``d`` against the same. Both
ends of a motion then see a static superset of every pose the obstacle takes during
it, so the certificate above holds against the moving obstacle too; and every depth
sees the same obstacles by index, so a pair is the same pair at both ends.
"""
from __future__ import annotations

import itertools
from functools import cached_property

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Skeleton
from ctroad.collision import kernels
from ctroad.collision.batched import Body
from ctroad.collision.checker import CollisionChecker, ObstacleSubset, Units
from ctroad.collision.swept import MovingBodies

#: Slack (m) added to the region a group can reach over a segment, for the arcs the
#: base frame follows between key frames when the root turns.
_REACH_SLACK = 0.05


def lipschitz(skeleton: Skeleton, group: str) -> np.ndarray:
    """(D,) bound on how far (m) a point of `group`'s shapes, or of the primitives that
    bound them (their sphere covers and enclosing spheres), moves per unit of each DOF."""
    joints = skeleton.joints
    names = skeleton.group_shapes(group)
    reach_of = dict(zip(names, Body.of_group(skeleton, group, names).reach()))
    out = np.zeros(len(skeleton.dof_index))

    def chain(joint: str) -> list[str]:
        found = []
        while joint is not None:
            found.append(joint)
            joint = joints[joint].parent
        return found

    for name in names:
        shape = skeleton.shapes[name]
        reach = float(np.linalg.norm(shape.local[:3, 3])) + max(shape.bound_radius, reach_of[name])
        # walk up: reach from each ancestor's origin = offsets below it + the shape
        for joint in chain(shape.joint):
            for dof in joints[joint].dofs:
                i = skeleton.dof_index[dof]
                lj = 1.0 if skeleton.dofs[dof].kind == "translation" else reach
                out[i] = max(out[i], lj)
            reach += float(np.linalg.norm(joints[joint].offset))
    return out


def lipschitz_units(skeleton: Skeleton, group: str, body: Body) -> np.ndarray:
    """(K + B, D): the bound of :func:`lipschitz` for each primitive of `body` (the
    group's, :meth:`Body.of_group`): its K cover spheres, then its B boxes, the order of
    the motion check's units. A primitive near a joint moves less than the group's
    farthest point when the joint turns, so the certificate for a unit uses its own row:
    an upper arm's sphere by the shoulder moves a third as far as the hand."""
    joints = skeleton.joints
    rows = np.zeros((len(body.sphere_shape) + len(body.box_shape), len(skeleton.dof_index)))
    prims = [(body.names[s], c, r) for s, c, r in zip(body.sphere_shape, body.sphere_local, body.sphere_radius)]
    prims += [(body.names[s], np.zeros(3), float(np.linalg.norm(h))) for s, h in zip(body.box_shape, body.box_half)]
    for row, (name, centre, radius) in zip(rows, prims):
        shape = skeleton.shapes[name]
        # the farthest point of the primitive from its joint's origin, then up the chain
        reach = float(np.linalg.norm(shape.local[:3, :3] @ centre + shape.local[:3, 3])) + radius
        joint = shape.joint
        while joint is not None:
            for dof in joints[joint].dofs:
                i = skeleton.dof_index[dof]
                row[i] = max(row[i], 1.0 if skeleton.dofs[dof].kind == "translation" else reach)
            reach += float(np.linalg.norm(joints[joint].offset))
            joint = joints[joint].parent
    return rows


def group_reach(skeleton: Skeleton, group: str) -> float:
    """How far (m) any point of the group's bounding primitives can be from the origin
    of the frame the group hangs from, whatever its configuration."""
    joints = skeleton.joints
    names = skeleton.group_shapes(group)
    reach_of = dict(zip(names, Body.of_group(skeleton, group, names).reach()))
    best = 0.0
    for name in names:
        shape = skeleton.shapes[name]
        r = float(np.linalg.norm(shape.local[:3, 3])) + max(shape.bound_radius, reach_of[name])
        joint = shape.joint
        while joint is not None and skeleton.joint_group.get(joint) == group:
            r += float(np.linalg.norm(joints[joint].offset))
            joint = joints[joint].parent
        best = max(best, r)
    return best


def _translation_free(lipschitz_env: np.ndarray, per_unit: np.ndarray | None, xz: list[int], body: Body
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The group's bound (D,), each primitive's ((K + B, D); default: the group's for
    all) and each shape's ((S, D): the most of its primitives') with the root's
    translation DOFs at zero (a motion's translation is bounded by its Euclidean length
    instead). Kept per pair of arrays: a planner passes the same ones to every call, and
    making them anew was a tenth of a context's cost."""
    key = (id(lipschitz_env), id(per_unit), id(body))
    got = _TRANSLATION_FREE.get(key)
    if got is not None and got[0] is lipschitz_env and got[1] is per_unit and got[2] is body:
        return got[3], got[4], got[5]
    l_env = np.array(lipschitz_env, float)
    l_env[xz] = 0.0
    n_prims = len(body.sphere_shape) + len(body.box_shape)
    l_units = (np.broadcast_to(lipschitz_env, (n_prims, len(lipschitz_env))) if per_unit is None
               else np.asarray(per_unit, float)).copy()
    l_units[:, xz] = 0.0
    l_shapes = np.zeros((body.n_shapes, len(lipschitz_env)))
    np.maximum.at(l_shapes, np.concatenate([body.sphere_shape, body.box_shape]), l_units)
    for a in (l_env, l_units, l_shapes):
        a.setflags(write=False)   # shared by every context of the planner
    if len(_TRANSLATION_FREE) > 64:
        _TRANSLATION_FREE.clear()
    _TRANSLATION_FREE[key] = (lipschitz_env, per_unit, body, l_env, l_units, l_shapes)
    return l_env, l_units, l_shapes


#: _translation_free's results, with the arrays they were made from (so an id is never
#: taken for another array's).
_TRANSLATION_FREE: dict[tuple[int, int, int], tuple] = {}


def row_bytes(a: np.ndarray) -> list[bytes]:
    """Each row of `a` as bytes, equal to ``row.tobytes()`` (the caches' keys): sliced
    from one copy of the whole, a third of the cost of a view and a copy per row."""
    a = np.ascontiguousarray(a)
    if a.ndim < 2:
        a = a.reshape(len(a), -1)
    blob, w = a.tobytes(), a.shape[1] * a.itemsize
    return [blob[i:i + w] for i in range(0, len(a) * w, w)] if w else [b""] * len(a)


class ClearanceCache:
    """Collision results kept across a group's planning calls.

    A configuration's clearance is fully determined by the pose of the frame the
    group hangs from (``base``) and the group's own values, so consecutive calls,
    which re-plan the same look-ahead frames along the same root path, need not
    test them again. Self-collision of an arm with the torso, shoulders, neck and
    head depends on the arm's own DOFs only, and with the pelvis on the arm's and the
    waist's, so both are kept for the graph's life.
    Bounded: past `limit` entries the older half of every table is forgotten (dicts
    keep insertion order), so what the current look-ahead uses stays. A call adds a
    few hundred entries (C,5: 200 for an arm) and re-uses those of the call before, so
    20 000 keep some fifty calls; an entry costs about 200 bytes, so the bound is some
    4 MiB a group (50 000 let a 30-minute soak's waist planner grow 10 MiB).
    """

    def __init__(self, limit: int = 20_000, *, memoize_env: bool = True):
        self.limit = limit
        self.memoize_env = memoize_env
        self.self_nodes: dict[bytes, float] = {}
        self.pelvis_nodes: dict[tuple[bytes, bytes], float] = {}
        self.self_edges: dict[tuple[bytes, ...], bool] = {}
        self.env_nodes: dict[tuple[bytes, bytes], float] = {}
        self.env_edges: dict[tuple[bytes, ...], bool] = {}
        # A search's anticipated target at a key frame, by what decides it (the planner's;
        # see ctroadmap._Search._anticipated_targets): a call asks again for the key
        # frames the last one planned, and their targets are the same.
        self.targets: dict[tuple, int] = {}
        self.hits = 0

    def _tables(self) -> tuple[dict, ...]:
        return (self.self_nodes, self.pelvis_nodes, self.self_edges, self.env_nodes, self.env_edges, self.targets)

    def size(self) -> int:
        """Entries in all of :meth:`_tables`."""
        return (len(self.self_nodes) + len(self.pelvis_nodes) + len(self.self_edges) + len(self.env_nodes)
                + len(self.env_edges) + len(self.targets))

    def trim(self) -> None:
        """Past the limit, forget the older half of every table (asked after every batch
        a call adds, so the sum is spelled out: a generator over the tables cost more)."""
        if self.size() > self.limit:
            for table in self._tables():
                for key in list(itertools.islice(table, len(table) - len(table) // 2)):
                    del table[key]


class SegmentContext:
    """Clearance and motion queries for `group` at depths 0..n of one segment.

    parents: (n+1, D) full configurations holding the already-planned groups
    (root, and the waist for an arm) at each key frame; other entries unused.
    """

    def __init__(self, checker: CollisionChecker, group: str, parents: np.ndarray, *,
                 lipschitz_env: np.ndarray, lipschitz_self: np.ndarray, reach: float | None = None,
                 cache: ClearanceCache | None = None, times_s: np.ndarray | None = None,
                 lipschitz_per_unit: np.ndarray | None = None, movers: MovingBodies | None = None):
        self.checker = checker
        self.kin: Kinematics = checker.kin
        self.group = group
        self.parents = np.asarray(parents, dtype=float)
        self.sl = checker.skeleton.group_slice(group)
        self._has_self = bool(checker._self_pairs.get(group))
        # An arm against the pelvis: in the root joint's frame, where the arm moves by the
        # waist's DOFs and its own; the waist's values at each key frame key the cache.
        self._has_root = checker.has_root_pairs(group)
        self._wsl = checker.skeleton.group_slice("waist")
        if self._has_self:   # an arm: the waist's values (its pelvis clearance depends on them) and their keys
            self._waist = np.ascontiguousarray(self.parents[:, self._wsl])
            self._waist_key = row_bytes(self._waist)
        self._cache = cache if cache is not None else ClearanceCache(memoize_env=False)
        self._local_nodes: dict = {}  # this call's results when nothing is kept across calls
        self._units: dict[tuple[bytes, bytes], tuple[np.ndarray, np.ndarray, float]] = {}
        self._unit_prim: dict[int, np.ndarray] = {}  # per unit count: each unit's primitive
        self._unit_pair = np.zeros(0, np.int64)
        self._l_self = lipschitz_self
        # Root translation is bounded by its Euclidean length, not per axis.
        self._xz = [checker.skeleton.dof_index["x"], checker.skeleton.dof_index["z"]]
        self._l_env, self._l_units, self._l_shapes = _translation_free(lipschitz_env, lipschitz_per_unit,
                                                                       self._xz, checker.bodies[group])
        self._reach = group_reach(checker.skeleton, group) if reach is None else reach
        self._movers = movers if movers else None   # other avatars, as moving bodies
        self._moving = (bool(checker.moving) or self._movers is not None) and times_s is not None
        self._times = None if times_s is None else np.asarray(times_s, float)
        # A key frame's clearances depend on the frame the group hangs from, which the
        # values of the DOFs above it decide: those values key the caches, so that a call
        # the caches answer never works the frames out (a third of a context's cost).
        base_key = row_bytes(self.parents[:, self.kin.base_dofs(group)])
        if self._moving:
            # ... and on what moves near it during its window (the scene's moving
            # obstacles, other avatars that come within reach): the keys of the windows
            keys = self.obstacles.keys
            base_key = [k + keys[d] for d, k in enumerate(base_key)] if keys else base_key
        self._base_key = base_key

    # What a context works out only when a query needs it (a call its caches answer
    # needs none of it).
    @cached_property
    def _base(self) -> np.ndarray:
        """The frames the group hangs from at each key frame (n+1, 4, 4)."""
        return np.ascontiguousarray(self.kin.group_base(self.group, self.parents))

    def _frame_steps(self) -> None:
        """The steps into each key frame, made together (every motion check needs them,
        and made one by one they were some 35 us of a 500-650 us median call): ``_dq``,
        ``_translation`` and ``_frame_reach``."""
        p = self.parents
        diff = p[1:] - p[:-1]
        dq = np.zeros(p.shape)   # (a quarter of zeros_like's cost, 0.3 against 1.1 us)
        np.abs(diff, out=dq[1:])
        t = np.zeros((len(p), 3))
        t[1:, 0] = diff[:, self._xz[0]]
        t[1:, 2] = diff[:, self._xz[1]]
        step_len = np.sqrt(t[:, 0] * t[:, 0] + t[:, 2] * t[:, 2])
        lever = self._l_env.copy()
        lever[self.sl] = 0.0   # the same products as zeroing the group's columns of dq, without copying dq
        rotation = dq @ lever
        d = self.__dict__
        d["_dq"], d["_translation"], d["_frame_reach"] = dq, t, step_len + rotation

    @cached_property
    def _dq(self) -> np.ndarray:
        """Per key frame d >= 1: how far the DOFs above the group move into it (|parents[d]
        - parents[d-1]|, row 0 zero); every motion check into d starts from it."""
        self._frame_steps()
        return self.__dict__["_dq"]

    @cached_property
    def _translation(self) -> np.ndarray:
        """The root's translation into each key frame (n+1, 3), row 0 zero."""
        self._frame_steps()
        return self.__dict__["_translation"]

    @cached_property
    def _frame_reach(self) -> np.ndarray:
        """(n+1,): how far any of the group's points moves into each key frame by the
        frames above it: the root's translation's length, and how far the rotations
        (root yaw, the waist for an arm) move it; a motion's bound before its own DOFs."""
        self._frame_steps()
        return self.__dict__["_frame_reach"]

    @cached_property
    def _waist_step(self) -> np.ndarray:
        """How far the waist's motion between key frames d-1 and d moves an arm's point
        relative to the pelvis (n+1,): part of the self bound when the pelvis is checked."""
        out = np.zeros(len(self.parents))
        if self._has_root:
            out[1:] = self._dq[1:, self._wsl] @ self._l_env[self._wsl]
        return out

    @cached_property
    def obstacles(self) -> ObstacleSubset:
        """The obstacles the group can reach during the segment; where things move (or
        other avatars are about), one window of them for each key frame d, the scene over
        ``[t_{d-1}, t_{d+1}]`` (:meth:`CollisionChecker.window_obstacles`)."""
        # as Python floats: the frames are a handful, and numpy's reductions of so few
        # cost more than the loop
        pad = self._reach + _REACH_SLACK
        axes = self._base[:, :3, 3].T.tolist()
        lo, hi = [min(a) - pad for a in axes], [max(a) + pad for a in axes]
        if not self._moving:
            return self.checker.near_obstacles(lo, hi)
        t, n = self._times, len(self.parents) - 1
        spans = np.array([[t[max(d - 1, 0)], t[min(d + 1, n)]] for d in range(n + 1)])
        return self.checker.window_obstacles(lo, hi, spans, self._movers)

    def _window(self, depths) -> np.ndarray | None:
        """The windows of `obstacles` that configurations at key frames `depths` are
        checked against: where there are several, each its own key frame's (None: the one)."""
        return np.asarray(depths, np.int64) if self.obstacles.obstacles.windows > 1 else None

    @cached_property
    def _n_pairs(self) -> int:
        return len(self.checker.bodies[self.group].names) * len(self.obstacles)

    def _env_clearance(self, depths: np.ndarray, world: np.ndarray) -> np.ndarray:
        """Clearances (m,) of the group's shapes `world` (m, S, 4, 4), each at key frame
        `depths` (m,), from the scene as it is around then."""
        return self.checker.env_clearance(self.group, world, self.obstacles, self._window(depths))

    def _env_units(self, depths: np.ndarray, world: np.ndarray) -> Units:
        """The same with the units of the exact motion check (:meth:`env_units`)."""
        return self.checker.env_units(self.group, world, self.obstacles, self._window(depths))

    @property
    def depth(self) -> int:
        return len(self.parents) - 1

    @property
    def cache(self) -> ClearanceCache:
        """What is kept across the group's calls."""
        return self._cache

    def frame_key(self, depth: int) -> bytes:
        """What a configuration's clearance at key frame `depth` depends on beside its own
        values: the frame the group hangs from (with the time window and the other
        avatars, where things move). For an arm, the DOFs that decide that frame include
        the waist's, so the pelvis is in it too. (The waist's own parents carry the call's
        start in its columns, which its clearance does not depend on: keyed by them, the
        waist's anticipated targets were found again only when the waist stood still.)"""
        return self._base_key[depth]

    @property
    def checks_self(self) -> bool:
        """Whether the group is checked against the avatar's own body (an arm)."""
        return self._has_self

    # -- configurations ------------------------------------------------------------------
    def clearance(self, depth: int, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, dof) group configurations at key frame `depth` -> (env (m,), self (m,)).
        Counts one collision check per configuration not known yet."""
        configs = np.atleast_2d(np.asarray(configs, dtype=float))
        return self.clearance_many(np.full(len(configs), depth, dtype=np.int64), configs)

    def clearance_many(self, depths: np.ndarray, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Configurations (m, dof) each at its own key frame depths (m,) -> (env, self),
        in one batch. Counts one collision check per configuration not known yet.

        A configuration's key (the frame its group hangs from, and its values) decides
        both clearances: for an arm the frame's DOFs include the waist's, which with
        the arm's decide its clearance from its own body. So the table keeps both, and a
        configuration known already is one lookup (its own-body clearance from the
        tables of :meth:`_self_clearance` only when it is new here: those are shared by
        every frame, and were looked up for every configuration, known or not)."""
        configs = np.ascontiguousarray(np.atleast_2d(configs), dtype=float)
        depths = np.asarray(depths)
        at = depths.tolist()
        table = self._cache.env_nodes if self._cache.memoize_env else self._local_nodes
        rows = row_bytes(configs)   # each configuration's key, made once for every table
        base_key = self._base_key
        keys = [(base_key[d], r) for d, r in zip(at, rows)]
        get = table.get
        got = [get(k) for k in keys]
        todo = [i for i, v in enumerate(got) if v is None]
        self._cache.hits += len(keys) - len(todo)
        if todo:
            if len(todo) == len(keys):   # all new: the arrays as they are, not copies
                q, d = configs, depths
            else:
                idx = np.array(todo)
                q, d = configs[idx], depths[idx]
            # posed and bounded in one compiled call
            found = self.checker.env_clearance_of(self.group, q, self._base[d], self.obstacles, self._window(d))
            if self._has_self:
                waist = self._waist[d] if self._has_root else None
                own = self._self_clearance(q, waist, [rows[i] for i in todo], [self._waist_key[at[i]] for i in todo])
                for i, e, o in zip(todo, found.tolist(), own.tolist()):
                    table[keys[i]] = got[i] = (e, o)
            else:
                for i, v in zip(todo, found.tolist()):
                    table[keys[i]] = got[i] = v
            self._cache.trim()
        if self._has_self:
            return np.array([v[0] for v in got]), np.array([v[1] for v in got])
        return np.array(got), np.full(len(configs), self.checker.cap)

    def clearance_at(self, s: float, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, dof) group configurations at fractional key-frame position `s` in [0, n]
        -> (env (m,), self (m,)) clearances (m). The parents are interpolated linearly
        between key frames ceil(s)-1 and ceil(s), as playback does. For planners in
        continuous time; counts m collision checks; env results are not memoised."""
        configs = np.ascontiguousarray(np.atleast_2d(configs), dtype=float)
        p = self._parents_at(np.array([float(s)]))
        base = np.ascontiguousarray(self.kin.group_base(self.group, p))
        world = self.checker.group_world(self.group, configs, np.repeat(base, len(configs), axis=0))
        # The window of the key frame that ends the interval holding s holds instant s.
        env = self._env_clearance(np.full(len(configs), min(max(int(np.ceil(s)), 1), self.depth)), world)
        return env, self._self_clearance(configs, np.repeat(p[:, self._wsl], len(configs), axis=0))

    def _parents_at(self, s: np.ndarray) -> np.ndarray:
        """The parents (m, D) at fractional key-frame positions s (m,), as playback
        interpolates them."""
        d = np.clip(np.ceil(s).astype(int), 1, self.depth)
        f = (s - (d - 1))[:, None]
        return (1 - f) * self.parents[d - 1] + f * self.parents[d]

    def _base_at(self, s: np.ndarray) -> np.ndarray:
        """Base frames (m, 4, 4) at fractional key-frame positions s (m,)."""
        return np.ascontiguousarray(self.kin.group_base(self.group, self._parents_at(s)))

    def _self_clearance(self, configs: np.ndarray, waist: np.ndarray | None, rows: list[bytes] | None = None,
                        waist_rows: list[bytes] | None = None) -> np.ndarray:
        """Clearances (m,) of configurations (m, dof) from the avatar's own body: the
        torso, shoulders, neck and head, and (with the waist's values (m, 2)) the pelvis.
        rows, waist_rows: the configurations' and the waist values' keys (row_bytes),
        where the caller has them. The first depends on the arm's values alone, the
        second on the waist's too: each is kept in its own table, and what either lacks
        is bounded in one call (:meth:`CollisionChecker.own_clearance`)."""
        if not self._has_self:
            return np.full(len(configs), self.checker.cap)
        nodes = self._cache.self_nodes
        keys = row_bytes(configs) if rows is None else rows
        get = nodes.get
        out = [get(k) for k in keys]
        if not self._has_root:
            todo = [i for i, v in enumerate(out) if v is None]
            if todo:
                for i, v in zip(todo, self.checker.own_clearance(self.group, configs[todo])[0].tolist()):
                    nodes[keys[i]] = out[i] = v
            return np.array(out)
        pelvis_nodes = self._cache.pelvis_nodes
        pelvis_keys = list(zip(row_bytes(waist) if waist_rows is None else waist_rows, keys))
        get = pelvis_nodes.get
        pelvis = [get(k) for k in pelvis_keys]
        todo = [i for i, (v, p) in enumerate(zip(out, pelvis)) if v is None or p is None]
        if todo:
            own, low = self.checker.own_clearance(self.group, configs[todo], waist[todo])
            for i, v, p in zip(todo, own.tolist(), low.tolist()):
                nodes[keys[i]] = out[i] = v
                pelvis_nodes[pelvis_keys[i]] = pelvis[i] = p
        return np.minimum(np.array(out), np.array(pelvis))

    # -- motions -------------------------------------------------------------------------
    def motion_bounds(self, depth: int, qa: np.ndarray, qb: np.ndarray) -> tuple[float, float]:
        """(B_env, B_self): bounds on any point's displacement over the motion, in
        the world and relative to the avatar's own torso."""
        translation, rotation = self._env_motion(depth, qa, qb)
        return float(np.linalg.norm(translation) + rotation), self._self_bound(depth, qa, qb)

    def _env_motion(self, depth: int, qa: np.ndarray, qb: np.ndarray) -> tuple[np.ndarray, float]:
        """The root's translation (3,) over the motion (the context's own row: read, do
        not write), and the bound on how far any point of the group moves by all the
        rotations (root yaw, the waist, the group's own)."""
        dq = self._dq[depth].copy()
        dq[self.sl] = np.abs(qb - qa)
        return self._translation[depth], float(dq @ self._l_env)

    def _self_bound(self, depth: int, qa: np.ndarray, qb: np.ndarray) -> float:
        """How far any of the group's points moves relative to the avatar's own body: by
        its own DOFs, and (against the pelvis) by the waist's between the key frames."""
        return float(np.abs(qb - qa) @ self._l_self[self.sl]) + float(self._waist_step[depth])

    def motion_free(self, depth: int, qa: np.ndarray, qb: np.ndarray, ca: tuple[float, float],
                    cb: tuple[float, float], max_depth: int) -> bool:
        """Is the interpolated motion from qa (key frame depth-1, clearances ca) to qb
        (key frame depth, clearances cb) collision-free at every instant?"""
        return self.motions_free([(depth, qa, qb, ca, cb)], max_depth)[0]

    def motions_free(self, motions: list[tuple[int, np.ndarray, np.ndarray, tuple[float, float], tuple[float, float]]],
                     max_depth: int) -> list[bool]:
        """Several motions (depth, qa, qb, ca, cb) at once: against the scene and against
        the avatar's own body, every level of bisection of all of them is one batch."""
        cache = self._cache
        todo = []
        keys = [(self._base_key[m[0] - 1], self._base_key[m[0]], m[1].tobytes(), m[2].tobytes()) for m in motions]
        out: list[bool | None] = [cache.env_edges.get(k) for k in keys] if cache.memoize_env else [None] * len(motions)
        ask = [i for i, ok in enumerate(out) if ok is None]
        cache.hits += len(motions) - len(ask)
        if ask:
            # the motions not known yet, bounded all at once: how far the rotations move
            # any of the group's points (the frames above it, and the group's own DOFs)
            depth = np.array([motions[i][0] for i in ask])
            step = np.abs(np.array([motions[i][2] for i in ask]) - np.array([motions[i][1] for i in ask]))
            reach = (self._frame_reach[depth] + step @ self._l_env[self.sl]).tolist()
            for i, r in zip(ask, reach):
                depth_i, qa, qb, ca, cb = motions[i]
                if ca[0] <= 0 or cb[0] <= 0:
                    out[i] = False
                elif ca[0] + cb[0] > r:
                    out[i] = True   # the two ends' clearances cover the whole motion
                else:
                    todo.append((i, keys[i], depth_i, qa, qb, self._translation[depth_i]))
        if todo:
            for (i, key, *_), ok in zip(todo, self._certify_env(todo, max_depth)):
                out[i] = ok
                if cache.memoize_env:
                    cache.env_edges[key] = ok
        if self._has_self:
            live = [i for i, ok in enumerate(out) if ok]
            own = []
            if live:
                depth = np.array([motions[i][0] for i in live])
                step = np.abs(np.array([motions[i][2] for i in live]) - np.array([motions[i][1] for i in live]))
                bound = (step @ self._l_self[self.sl] + self._waist_step[depth]).tolist()
                for i, b in zip(live, bound):
                    depth_i, qa, qb, ca, cb = motions[i]
                    if ca[1] + cb[1] > b:
                        continue
                    key = (self._waist_key[depth_i - 1], self._waist_key[depth_i], keys[i][2], keys[i][3])
                    ok = cache.self_edges.get(key)
                    if ok is None:
                        own.append((i, key, depth_i, qa, qb, ca[1], cb[1]))
                    else:
                        out[i] = ok
            if own:
                for (i, key, *_), ok in zip(own, self._certify_self(own, max_depth)):
                    out[i] = ok
                    cache.self_edges[key] = ok
                cache.trim()
        return [bool(v) for v in out]

    def units(self, depths: np.ndarray, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The unit bounds of configurations qs (m, dof) at key frames `depths` (m,):
        (d (m, U), n (m, U, 3), clearance (m,)); kept for the call, counted as checks
        the first time."""
        keys = list(zip([self._base_key[d] for d in np.asarray(depths).tolist()], row_bytes(qs)))
        todo, asked = [], set()   # each configuration once (a path's motions share their ends)
        for i, k in enumerate(keys):
            if k not in self._units and k not in asked:
                asked.add(k)
                todo.append(i)
        if todo:
            idx = np.array(todo)
            at = np.asarray(depths)[idx]
            # posed and bounded in one compiled call
            u = self.checker.env_units_of(self.group, qs[idx], self._base[at], self.obstacles, self._window(at))
            for j, i in enumerate(todo):
                self._units[keys[i]] = (u.d[j], u.n[j], float(u.clearance[j]))
            self._unit_pair = u.pair
        rows = [self._units[k] for k in keys]
        return (np.array([r[0] for r in rows]), np.array([r[1] for r in rows]), np.array([r[2] for r in rows]))

    def _end_units(self, depth: np.ndarray, qa: np.ndarray, qb: np.ndarray) -> tuple[np.ndarray, ...]:
        """The units of motions' two ends, qa (m, dof) at key frames depth-1 and qb at
        depth, in one batch: (da, na, db, nb)."""
        m = len(depth)
        d, n, _ = self.units(np.concatenate([depth - 1, depth]), np.concatenate([qa, qb]))
        return d[:m], n[:m], d[m:], n[m:]

    def _unit_rotation(self, depth: np.ndarray, qa: np.ndarray, qb: np.ndarray, n_units: int) -> np.ndarray:
        """How far the rotations move each unit over each motion, (m, U): by its own
        primitive's bound (the units are each primitive against each obstacle, in that
        order)."""
        dq = self._dq[depth]
        dq[:, self.sl] = np.abs(qb - qa)
        prim = self._unit_prim.get(n_units)
        if prim is None:
            prim = self._unit_prim[n_units] = np.arange(n_units) // max(len(self.obstacles), 1)
        return np.ascontiguousarray((dq @ self._l_units.T)[:, prim])

    def _certify_env(self, motions: list, max_depth: int) -> list[bool]:
        """The motions whose ends do not certify them, bisected: all in one compiled call
        (:func:`kernels.certify_motions`: the midpoints bounded by the kernels, no coal;
        one call per key frame where obstacles move), which leaves to :meth:`_bisect_env`
        only the motions with a midpoint its bounds cannot tell from a collision: a level
        of bisection in numpy and Python cost ~0.1 ms, most of a refused motion's cost."""
        status = self.compiled_status(motions, max_depth)
        out = status == kernels.CERTIFIED
        undecided = np.nonzero(status == kernels.UNDECIDED)[0]
        if len(undecided):
            out[undecided] = self._bisect_env([motions[i] for i in undecided], max_depth)
        return out.tolist()

    def compiled_status(self, motions: list, max_depth: int, gapped: np.ndarray | None = None) -> np.ndarray:
        """:meth:`CollisionChecker.certify_motions`' status of each motion (its depth, qa,
        qb and the root's translation at [2:6]; each unit's rotation bound is worked out
        here). Where obstacles move, the midpoints of a motion into key frame d see the
        scene as key frame d does, as in :meth:`_bisect_env`. Counts a check per midpoint
        bounded. `gapped` (len(motions),), when given, receives the pairs each motion's
        midpoints had bounded by a capsule's gap."""
        depth = np.array([m[2] for m in motions], np.int64)
        qa = np.array([m[3] for m in motions], float)
        qb = np.array([m[4] for m in motions], float)
        t = np.array([m[5] for m in motions], float)
        ends = self._end_units(depth, qa, qb)
        rot = self._unit_rotation(depth, qa, qb, ends[0].shape[1])
        status, midpoints, gaps = self.checker.certify_motions(
            self.group, qa, qb, depth, self.parents, t, rot, ends, self._unit_pair, self._n_pairs, max_depth,
            self.obstacles, self._window(depth))
        if gapped is not None:
            gapped[:] = gaps
        self.checker.checks[self.group] += int(midpoints.sum())   # a midpoint is a check, as below
        return status

    def _bisect_env(self, motions: list, max_depth: int) -> list[bool]:
        """Bisect, level by level, the motions whose ends do not certify them; each level's
        midpoints (of every motion still open) are one batched query (coal's exact
        distance for the pairs near contact), and each level's intervals are certified
        in one kernel call."""
        n = len(motions)
        depth = np.array([m[2] for m in motions])
        qa = np.array([m[3] for m in motions])
        qb = np.array([m[4] for m in motions])
        t = np.array([m[5] for m in motions])
        da, na, db, nb = self._end_units(depth, qa, qb)
        rot = self._unit_rotation(depth, qa, qb, da.shape[1])
        # the open intervals: which motion, where (s0, s1 in [0, 1]), their ends and units
        which, s0, s1 = np.arange(n), np.zeros(n), np.ones(n)
        verdict = np.ones(n, bool)
        for level in range(max_depth + 1):
            open_ = ~self.checker.intervals_safe(da, na, db, nb, t, rot, self._unit_pair, self._n_pairs)
            if not open_.any():
                break
            if level == max_depth:
                verdict[which[open_]] = False
                break
            which, s0, s1 = which[open_], s0[open_], s1[open_]
            qa, qb, t, rot = qa[open_], qb[open_], t[open_] / 2, rot[open_] / 2
            da, na, db, nb = da[open_], na[open_], db[open_], nb[open_]
            # the midpoints of every open interval, in one batch
            sm = (s0 + s1) / 2
            qm = (qa + qb) / 2
            world = self.checker.group_world(self.group, qm, self._base_at(depth[which] - 1 + sm))
            u = self._env_units(depth[which], world)
            hit = u.clearance <= 0
            verdict[which[hit]] = False
            alive = ~hit & verdict[which]
            # each open interval becomes its two halves
            which = np.concatenate([which[alive], which[alive]])
            s0, s1 = np.concatenate([s0[alive], sm[alive]]), np.concatenate([sm[alive], s1[alive]])
            qa, qb = np.concatenate([qa[alive], qm[alive]]), np.concatenate([qm[alive], qb[alive]])
            da, db = np.concatenate([da[alive], u.d[alive]]), np.concatenate([u.d[alive], db[alive]])
            na, nb = np.concatenate([na[alive], u.n[alive]]), np.concatenate([u.n[alive], nb[alive]])
            t, rot = np.concatenate([t[alive], t[alive]]), np.concatenate([rot[alive], rot[alive]])
            if not len(which):
                break
        return verdict.tolist()

    def _certify_self(self, motions: list, max_depth: int) -> list[bool]:
        """The motions (depth, qa, qb, ca, cb: the ends' own-body clearances) against the
        avatar's own body, each of the arm's shapes with its own Lipschitz bound: of the
        arm's own DOFs against the torso (it does not move relative to the arm's base),
        and of the waist's too against the pelvis (it does): all in one compiled call
        (:func:`kernels.certify_self_motions`), the motions it cannot certify with its
        bounds bisected by :meth:`_bisect_self` with coal (with the arm's bound, the
        hand's)."""
        status = self.compiled_self_status(motions, max_depth)
        out = status == kernels.CERTIFIED
        undecided = np.nonzero(~out)[0]
        if len(undecided):
            out[undecided] = self._bisect_self([motions[i] for i in undecided], max_depth)
        return out.tolist()

    def compiled_self_status(self, motions: list, max_depth: int) -> np.ndarray:
        """:meth:`CollisionChecker.certify_self_motions`' status of each motion. Counts a
        self check per midpoint and part of the body bounded, as :meth:`_bisect_self` does."""
        checker, group = self.checker, self.group
        depth = np.array([m[2] for m in motions], np.int64)
        qa = np.array([m[3] for m in motions], float)
        qb = np.array([m[4] for m in motions], float)
        ca = np.array([m[5] for m in motions], float)
        cb = np.array([m[6] for m in motions], float)
        # how far each shape moves: relative to the torso by the arm's DOFs, relative to
        # the pelvis by the waist's too
        lever = self._l_shapes
        bound = np.empty((len(motions), 2, lever.shape[0]))
        bound[:, 0] = np.abs(qb - qa) @ lever[:, self.sl].T
        bound[:, 1] = bound[:, 0] + self._dq[depth][:, self._wsl] @ lever[:, self._wsl].T
        status, midpoints = checker.certify_self_motions(group, qa, qb, self._waist[depth - 1], self._waist[depth],
                                                         ca, cb, bound, max_depth, bool(self._has_root))
        own = checker._self_obstacles[group][0]
        checker.self_checks[group] += int(midpoints.sum()) * ((len(own) > 0) + self._has_root)
        return status

    def _bisect_self(self, motions: list, max_depth: int) -> list[bool]:
        """:meth:`_certify_self` level by level, coal's distances near contact."""
        n = len(motions)
        depth = np.array([m[2] for m in motions])
        qa = np.array([m[3] for m in motions])
        qb = np.array([m[4] for m in motions])
        ca = np.array([m[5] for m in motions])
        cb = np.array([m[6] for m in motions])
        bound = np.abs(qb - qa) @ self._l_self[self.sl] + self._waist_step[depth]
        which, s0, s1 = np.arange(n), np.zeros(n), np.ones(n)
        verdict = np.ones(n, bool)
        for level in range(max_depth + 1):
            open_ = ~((ca + cb > bound) & (ca > 0) & (cb > 0))
            if not open_.any():
                break
            if level == max_depth:
                verdict[which[open_]] = False
                break
            which, qa, qb, ca, cb, bound = which[open_], qa[open_], qb[open_], ca[open_], cb[open_], bound[open_] / 2
            s0, s1 = s0[open_], s1[open_]
            sm = (s0 + s1) / 2
            qm = (qa + qb) / 2
            cm = self._self_clearance(qm, self._parents_at(depth[which] - 1 + sm)[:, self._wsl])
            verdict[which[cm <= 0]] = False
            alive = (cm > 0) & verdict[which]
            which = np.concatenate([which[alive], which[alive]])
            s0, s1 = np.concatenate([s0[alive], sm[alive]]), np.concatenate([sm[alive], s1[alive]])
            qa, qb = np.concatenate([qa[alive], qm[alive]]), np.concatenate([qm[alive], qb[alive]])
            ca, cb = np.concatenate([ca[alive], cm[alive]]), np.concatenate([cm[alive], cb[alive]])
            bound = np.concatenate([bound[alive], bound[alive]])
            if not len(which):
                break
        return verdict.tolist()
