"""Forward kinematics, vectorised over many configurations at once.

A full configuration is a vector over :attr:`Skeleton.dof_names` (groups in the
skeleton file's order). Every function takes ``(n, dof)`` arrays and returns
``(n, 4, 4)`` homogeneous transforms, so a planner can evaluate a whole batch of
candidate configurations in one call.
"""
from __future__ import annotations

import numpy as np

from ctroad.avatar.chain import Chain
from ctroad.avatar.skeleton import Skeleton

def _skew(axis: np.ndarray) -> np.ndarray:
    x, y, z = axis
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _translation(offset: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m


class _DofOp:
    """One DOF's transform as a function of its value, vectorised."""

    __slots__ = ("index", "kind", "axis", "k", "k2")

    def __init__(self, index: int, kind: str, axis: np.ndarray):
        self.index = index
        self.kind = kind
        self.axis = axis
        self.k = _skew(axis)
        self.k2 = self.k @ self.k

    def matrices(self, values: np.ndarray) -> np.ndarray:
        """(n,) values -> (n, 4, 4)."""
        n = values.shape[0]
        out = np.zeros((n, 4, 4))
        out[:, 3, 3] = 1.0
        if self.kind == "rotation":
            s = np.sin(values)[:, None, None]
            c = np.cos(values)[:, None, None]
            out[:, :3, :3] = np.eye(3) + s * self.k + (1.0 - c) * self.k2
        else:
            out[:, 0, 0] = out[:, 1, 1] = out[:, 2, 2] = 1.0
            out[:, :3, 3] = values[:, None] * self.axis
        return out


class Kinematics:
    """Forward kinematics of one skeleton."""

    def __init__(self, skeleton: Skeleton):
        self.skeleton = skeleton
        self._ops = {
            name: [_DofOp(skeleton.dof_index[d], skeleton.dofs[d].kind, skeleton.dofs[d].axis) for d in joint.dofs]
            for name, joint in skeleton.joints.items()
        }
        self._offset = {name: _translation(j.offset) for name, j in skeleton.joints.items()}
        # For each group: its joints (topological) and the single joint its chain hangs from.
        self._group_joints: dict[str, list[str]] = {}
        self._group_parent: dict[str, str | None] = {}
        for group in skeleton.groups:
            names = [j for j, g in skeleton.joint_group.items() if g == group]
            tops = {skeleton.joints[j].parent for j in names if skeleton.joints[j].parent not in names}
            if len(tops) != 1:
                raise ValueError(f"group {group!r} hangs from several joints: {sorted(map(str, tops))}")
            self._group_joints[group] = names
            self._group_parent[group] = tops.pop()
        self._group_shapes = {g: skeleton.group_shapes(g) for g in skeleton.groups}
        self._closures: dict[frozenset[str], frozenset[str]] = {}
        self._chains: dict[str, Chain] = {}
        self._base_dofs: dict[str, np.ndarray] = {}
        self._trees: dict[frozenset[str], Chain] = {}

    # -- whole body ---------------------------------------------------------------------
    def world(self, q: np.ndarray, joints: frozenset[str] | None = None) -> dict[str, np.ndarray]:
        """q: (n, D) full configurations -> {joint: (n, 4, 4) world transform}.

        With `joints`, only those and their ancestors are computed."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        key = joints if joints is not None else frozenset()
        if key not in self._trees:
            needed = self._closure(joints) if joints is not None else None
            names = [n for n in self.skeleton.joints if needed is None or n in needed]
            self._trees[key] = Chain(self.skeleton, names, names)
        tree = self._trees[key]
        frames = tree.frames(q)
        return {name: np.ascontiguousarray(frames[:, i]) for i, name in enumerate(tree.outputs)}

    def _closure(self, joints: frozenset[str]) -> frozenset[str]:
        key = joints
        if key not in self._closures:
            out = set()
            for j in joints:
                while j is not None and j not in out:
                    out.add(j)
                    j = self.skeleton.joints[j].parent
            self._closures[key] = frozenset(out)
        return self._closures[key]

    def shapes_world(self, q: np.ndarray, shapes: tuple[str, ...] | None = None) -> dict[str, np.ndarray]:
        """q: (n, D) -> {shape: (n, 4, 4) world transform of the shape's own frame}."""
        names = shapes if shapes is not None else tuple(self.skeleton.shapes)
        world = self.world(q, frozenset(self.skeleton.shapes[s].joint for s in names))
        return {s: world[self.skeleton.shapes[s].joint] @ self.skeleton.shapes[s].local for s in names}

    # -- one group on top of a fixed parent ---------------------------------------------
    def group_parent_joint(self, group: str) -> str | None:
        return self._group_parent[group]

    def group_base(self, group: str, q: np.ndarray) -> np.ndarray:
        """World transform of the joint the group hangs from: (n, D) -> (n, 4, 4).

        Only the DOFs of the groups above `group` matter."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        parent = self._group_parent[group]
        if parent is None:
            return np.broadcast_to(np.eye(4), (q.shape[0], 4, 4)).copy()
        return self._chain(group).frame(q)

    def base_chain(self, group: str) -> "Chain | None":
        """The compiled chain of joints from the world to the frame `group` hangs from
        (None: it hangs from the world), for kernels that need the base frame of
        configurations they make themselves."""
        return None if self._group_parent[group] is None else self._chain(group)

    def base_dofs(self, group: str) -> np.ndarray:
        """The columns of the DOFs that decide the frame `group` hangs from (sorted; none
        where it hangs from the world): what a cache of its clearances is keyed by."""
        got = self._base_dofs.get(group)
        if got is None:
            chain = self.base_chain(group)
            got = self._base_dofs[group] = np.unique(chain.col) if chain is not None else np.zeros(0, np.int64)
        return got

    def _chain(self, group: str) -> "Chain":
        if group not in self._chains:
            chain = []
            j = self._group_parent[group]
            while j is not None:
                chain.append(j)
                j = self.skeleton.joints[j].parent
            self._chains[group] = Chain(self.skeleton, chain[::-1], chain[:1])
        return self._chains[group]

    def group_shapes_local(self, group: str, q_group: np.ndarray) -> np.ndarray:
        """Shapes of `group` relative to its base, for (n, dof) group values -> (n, S, 4, 4).

        The order of S is :meth:`group_shape_names`."""
        q_group = np.atleast_2d(np.asarray(q_group, dtype=float))
        full = np.zeros((q_group.shape[0], len(self.skeleton.dof_index)))
        full[:, self.skeleton.group_slice(group)] = q_group
        local: dict[str, np.ndarray] = {}
        for name in self._group_joints[group]:
            m = self._joint_local(name, full)
            parent = self.skeleton.joints[name].parent
            local[name] = local[parent] @ m if parent in local else m
        shapes = self._group_shapes[group]
        out = np.empty((q_group.shape[0], len(shapes), 4, 4))
        for i, s in enumerate(shapes):
            shape = self.skeleton.shapes[s]
            out[:, i] = local[shape.joint] @ shape.local
        return out

    def group_shape_names(self, group: str) -> tuple[str, ...]:
        return self._group_shapes[group]

    def _joint_local(self, name: str, q: np.ndarray) -> np.ndarray:
        ops = self._ops[name]
        if not ops:
            return np.broadcast_to(self._offset[name], (q.shape[0], 4, 4))
        m = self._offset[name] @ ops[0].matrices(q[:, ops[0].index])
        for op in ops[1:]:
            m = m @ op.matrices(q[:, op.index])
        return m
