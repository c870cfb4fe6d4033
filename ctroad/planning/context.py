"""Collision queries for one group along one segment of key frames.

A local planner plans group ``x`` over key frames ``t_0 … t_n`` on top of what
the groups above it already decided (the root path; for an arm, also the waist's
key frames). :class:`SegmentContext` turns "is configuration q free at depth d"
and "is the motion from q_a at d-1 to q_b at d free" into clearance queries.

The motion check is exact, not sampled: between two key frames playback
interpolates every DOF linearly, so no point of the group moves further than
``B = sum_j L_j |dq_j|`` (``L_j``: the farthest any of the group's points can be
from DOF j's joint). If the clearances at the two ends add up to more than B,
every intermediate configuration is collision-free; otherwise the motion is
bisected (one more check per midpoint) up to a depth limit.
"""
from __future__ import annotations

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Skeleton
from ctroad.collision.checker import CollisionChecker


def lipschitz(skeleton: Skeleton, group: str) -> np.ndarray:
    """(D,) bound on how far (m) a point of `group`'s shapes moves per unit of each DOF."""
    joints = skeleton.joints
    shapes = [skeleton.shapes[s] for s in skeleton.group_shapes(group)]
    out = np.zeros(len(skeleton.dof_index))

    def chain(joint: str) -> list[str]:
        names = []
        while joint is not None:
            names.append(joint)
            joint = joints[joint].parent
        return names

    for shape in shapes:
        path = chain(shape.joint)  # shape's joint up to the root
        reach = float(np.linalg.norm(shape.local[:3, 3])) + shape.bound_radius
        # walk up: reach from each ancestor's origin = offsets below it + the shape
        for name in path:
            for dof in joints[name].dofs:
                i = skeleton.dof_index[dof]
                lj = 1.0 if skeleton.dofs[dof].kind == "translation" else reach
                out[i] = max(out[i], lj)
            reach += float(np.linalg.norm(joints[name].offset))
    return out


class ClearanceCache:
    """Collision results kept across a group's planning calls.

    A configuration's clearance is fully determined by the pose of the frame the
    group hangs from (``base``) and the group's own values, so consecutive calls,
    which re-plan the same look-ahead frames along the same root path, need not
    test them again. Self-collision of an arm with the torso, shoulders, neck and
    head depends on the arm's own DOFs only, so it is kept for the graph's life.
    Bounded: everything is forgotten past `limit` entries.
    """

    def __init__(self, limit: int = 200_000, *, memoize_env: bool = True):
        self.limit = limit
        self.memoize_env = memoize_env
        self.self_nodes: dict[bytes, float] = {}
        self.self_edges: dict[tuple[bytes, bytes], bool] = {}
        self.env_nodes: dict[tuple[bytes, bytes], float] = {}
        self.env_edges: dict[tuple[bytes, ...], bool] = {}
        self.hits = 0

    def trim(self) -> None:
        if len(self.self_nodes) + len(self.self_edges) + len(self.env_nodes) + len(self.env_edges) > self.limit:
            for table in (self.self_nodes, self.self_edges, self.env_nodes, self.env_edges):
                table.clear()


class SegmentContext:
    """Clearance and motion queries for `group` at depths 0..n of one segment.

    parents: (n+1, D) full configurations holding the already-planned groups
    (root, and the waist for an arm) at each key frame; other entries unused.
    """

    def __init__(self, checker: CollisionChecker, group: str, parents: np.ndarray, *,
                 lipschitz_env: np.ndarray, lipschitz_self: np.ndarray,
                 cache: ClearanceCache | None = None):
        self.checker = checker
        self.kin: Kinematics = checker.kin
        self.group = group
        self.parents = np.asarray(parents, dtype=float)
        self.sl = checker.skeleton.group_slice(group)
        self._base = self.kin.group_base(group, self.parents)  # (n+1, 4, 4)
        self._has_self = bool(checker._self_pairs.get(group))
        self._cache = cache if cache is not None else ClearanceCache(memoize_env=False)
        self._local_nodes: dict = {}  # this call's results when nothing is kept across calls
        self._base_key = [b.tobytes() for b in self._base]
        self._l_env = lipschitz_env.copy()
        self._l_self = lipschitz_self
        # Root translation is bounded by its Euclidean length, not per axis.
        self._xz = [checker.skeleton.dof_index["x"], checker.skeleton.dof_index["z"]]
        self._l_env[self._xz] = 0.0

    @property
    def depth(self) -> int:
        return len(self.parents) - 1

    # -- configurations ------------------------------------------------------------------
    def clearance(self, depth: int, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, dof) group configurations at key frame `depth` -> (env (m,), self (m,)).
        Counts m collision checks (self-collision is cached per configuration)."""
        configs = np.atleast_2d(configs)
        bk = self._base_key[depth]
        keys = [(bk, c.tobytes()) for c in configs]
        table = self._cache.env_nodes if self._cache.memoize_env else self._local_nodes
        todo = [i for i, k in enumerate(keys) if k not in table]
        self._cache.hits += len(keys) - len(todo)
        local = self.kin.group_shapes_local(self.group, configs)
        if todo:
            values, pairs = self.checker.env_pairs(self.group, self._base[depth][None, None] @ local[todo])
            for i, v, pr in zip(todo, values, pairs):
                table[keys[i]] = (float(v), pr)
            self._cache.trim()
        env = np.array([table[k][0] for k in keys])
        return env, self._self_clearance(configs, local)

    def clearance_at(self, s: float, configs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(m, dof) group configurations at fractional key-frame position `s` in [0, n]
        -> (env (m,), self (m,)) clearances (m). The parents are interpolated linearly
        between key frames ceil(s)-1 and ceil(s), as playback does. For planners in
        continuous time; counts m collision checks; env results are not memoised."""
        configs = np.atleast_2d(np.asarray(configs, dtype=float))
        d = min(max(int(np.ceil(s)), 1), self.depth)
        f = float(s) - (d - 1)
        p = (1 - f) * self.parents[d - 1] + f * self.parents[d]
        base = self.kin.group_base(self.group, p[None, :])[0]
        local = self.kin.group_shapes_local(self.group, configs)
        env = self.checker.env_clearance(self.group, base[None, None] @ local)
        return env, self._self_clearance(configs, local)

    def _self_clearance(self, configs: np.ndarray, local: np.ndarray) -> np.ndarray:
        out = np.full(len(configs), self.checker.cap)
        if not self._has_self:
            return out
        nodes = self._cache.self_nodes
        keys = [c.tobytes() for c in configs]
        todo = [i for i, k in enumerate(keys) if k not in nodes]
        if todo:
            values = self.checker.self_clearance(self.group, local[todo])
            for i, v in zip(todo, values):
                nodes[keys[i]] = float(v)
        for i, k in enumerate(keys):
            out[i] = nodes[k]
        return out

    # -- motions -------------------------------------------------------------------------
    def motion_bounds(self, depth: int, qa: np.ndarray, qb: np.ndarray) -> tuple[float, float]:
        """(B_env, B_self): bounds on any point's displacement over the motion, in
        the world and relative to the avatar's own torso."""
        translation, rotation = self._env_motion(depth, qa, qb)
        return float(np.linalg.norm(translation) + rotation), self._self_bound(qa, qb)

    def _env_motion(self, depth: int, qa: np.ndarray, qb: np.ndarray) -> tuple[np.ndarray, float]:
        """The root's translation (3,) over the motion, and the bound on how far any point
        of the group moves by all the rotations (root yaw, the waist, the group's own)."""
        dq = np.abs(self.parents[depth] - self.parents[depth - 1])
        dq[self.sl] = np.abs(qb - qa)
        dx, dz = (self.parents[depth] - self.parents[depth - 1])[self._xz]
        return np.array([dx, 0.0, dz]), float(dq @ self._l_env)

    def _self_bound(self, qa: np.ndarray, qb: np.ndarray) -> float:
        return float(np.abs(qb - qa) @ self._l_self[self.sl])

    def _pairs_at_key(self, depth: int, q: np.ndarray) -> tuple[float, dict]:
        table = self._cache.env_nodes if self._cache.memoize_env else self._local_nodes
        key = (self._base_key[depth], q.tobytes())
        if key not in table:
            self.clearance(depth, q[None, :])
        return table[key]

    def motion_free(self, depth: int, qa: np.ndarray, qb: np.ndarray, ca: tuple[float, float],
                    cb: tuple[float, float], max_depth: int) -> bool:
        """Is the interpolated motion from qa (key frame depth-1, clearances ca) to qb
        (key frame depth, clearances cb) collision-free at every instant?

        Against the scene, pair by pair: a body shape and a convex obstacle at
        distance d are split by a plane with normal n; over the motion the root's
        translation t moves every point by exactly s·t and the rotations by at most
        s·B_rot, so their separation stays above d + s (t·n - B_rot). Where the two
        ends' bounds do not cover the whole motion, it is bisected."""
        cache = self._cache
        qa_key, qb_key = qa.tobytes(), qb.tobytes()
        env_key = (self._base_key[depth - 1], self._base_key[depth], qa_key, qb_key)
        ok = cache.env_edges.get(env_key) if cache.memoize_env else None
        if ok is None:
            translation, rotation = self._env_motion(depth, qa, qb)
            a = self._pairs_at_key(depth - 1, qa)
            b = self._pairs_at_key(depth, qb)
            ok = self._certify_env(depth, qa, qb, 0.0, 1.0, a, b, translation, rotation, max_depth)
            if cache.memoize_env:
                cache.env_edges[env_key] = ok
        else:
            cache.hits += 1
        if not ok:
            return False
        if not self._has_self or ca[1] + cb[1] > self._self_bound(qa, qb):
            return True
        key = (qa_key, qb_key)
        ok = cache.self_edges.get(key)
        if ok is None:
            ok = self._certify_self(qa, qb, ca[1], cb[1], self._self_bound(qa, qb), max_depth)
            cache.self_edges[key] = ok
            cache.trim()
        return ok

    def _pairs_safe(self, a: tuple[float, dict], b: tuple[float, dict], t: np.ndarray, rot: float) -> bool:
        (ma, pa), (mb, pb) = a, b
        if ma <= 0 or mb <= 0:
            return False
        iso = float(np.linalg.norm(t)) + rot
        if ma + mb > iso:
            return True
        cap = self.checker.cap
        if 2 * cap <= iso:
            return False  # pairs beyond the cap at both ends are not certain either
        for key in pa.keys() | pb.keys():
            da, na = pa.get(key, (cap, None))
            db, nb = pb.get(key, (cap, None))
            if da <= 0 or db <= 0:
                return False
            ka = rot - float(t @ na) if na is not None else iso
            kb = rot + float(t @ nb) if nb is not None else iso
            if ka <= 0 or kb <= 0:
                continue  # seen from that end the separation never shrinks
            if da / ka + db / kb <= 1.0:
                return False
        return True

    def _certify_env(self, depth, qa, qb, s0, s1, a, b, t, rot, levels) -> bool:
        if self._pairs_safe(a, b, t, rot):
            return True
        if levels == 0 or a[0] <= 0 or b[0] <= 0:
            return False
        sm = (s0 + s1) / 2
        qm = (qa + qb) / 2
        p = (1 - sm) * self.parents[depth - 1] + sm * self.parents[depth]
        base = self.kin.group_base(self.group, p[None, :])[0]
        local = self.kin.group_shapes_local(self.group, qm[None, :])
        values, pairs = self.checker.env_pairs(self.group, base[None, None] @ local)
        m = (float(values[0]), pairs[0])
        if m[0] <= 0:
            return False
        return (self._certify_env(depth, qa, qm, s0, sm, a, m, t / 2, rot / 2, levels - 1)
                and self._certify_env(depth, qm, qb, sm, s1, m, b, t / 2, rot / 2, levels - 1))

    def _certify_self(self, qa, qb, ca, cb, bound, levels) -> bool:
        if ca + cb > bound:
            return True
        if levels == 0 or ca <= 0 or cb <= 0:
            return False
        qm = (qa + qb) / 2
        cm = float(self._self_clearance(qm[None, :], self.kin.group_shapes_local(self.group, qm[None, :]))[0])
        if cm <= 0:
            return False
        return (self._certify_self(qa, qm, ca, cm, bound / 2, levels - 1)
                and self._certify_self(qm, qb, cm, cb, bound / 2, levels - 1))
