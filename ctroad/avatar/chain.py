"""Compiled forward kinematics of a chain of joints, and its arrays as one struct.

A planner asks for a group's base frame thousands of times a call, and for the other
avatars' bodies whole-body frames a few configurations at a time: with numpy's
per-call cost (~5 us an operation, a dozen operations a joint) that was most of it, so
the product of the joints' transforms is a compiled loop (numba). The joints' arrays
travel to the compiled code as one record, :class:`FkArrays` (a numba structref: one
object to pass, whatever the number of arrays), which a kernel turns into the
:data:`FK` tuple its loops read by name.

The collision kernels (:mod:`ctroad.collision.kernels`) build on :func:`fk_core`: a
body's shapes are posed the same way, bit for bit.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit, types
from numba.experimental import structref

from ctroad.avatar.skeleton import Skeleton

ROTATION, TRANSLATION = 0, 1

_OPTS = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_OPTS, inline="always")
#: Compiled without numba's reference counting (see :mod:`ctroad.collision.kernels`):
#: a core allocates nothing; the public kernel around it passes its scratch in.
_CORE = dict(_OPTS, _nrt=False)

#: The fields of a chain's arrays: joints in topological order (parent (J,), -1: the
#: base; offset (J, 3)); their DOFs (start, count (J,) into axis (M, 3), kind (M,),
#: col (M,): the column of a configuration each reads); the outputs (out_joint (S,) the
#: joint each hangs from, out_local (S, 4, 4) its transform there).
FK_FIELDS = ("parent", "offset", "dof_start", "dof_count", "dof_axis", "dof_kind", "dof_col", "out_joint",
             "out_local")
#: What a compiled loop reads (a tuple: no reference counting needed to read it).
FK = namedtuple("FK", FK_FIELDS)


@structref.register
class FkArraysType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


class FkArrays(structref.StructRefProxy):
    """A chain's arrays (:data:`FK_FIELDS`) as one record a kernel takes."""

    def __new__(cls, parent, offset, dof_start, dof_count, dof_axis, dof_kind, dof_col, out_joint, out_local):
        return _new_fk(parent, offset, dof_start, dof_count, dof_axis, dof_kind, dof_col, out_joint, out_local)


structref.define_boxing(FkArraysType, FkArrays)
structref.define_constructor(FkArrays, FkArraysType, list(FK_FIELDS))


@njit(cache=True)
def _new_fk(parent, offset, dof_start, dof_count, dof_axis, dof_kind, dof_col, out_joint, out_local):
    """The record made by compiled code kept on disk (structref's own constructor is
    compiled anew in every process: a second, where this loads in milliseconds)."""
    return FkArrays(parent, offset, dof_start, dof_count, dof_axis, dof_kind, dof_col, out_joint, out_local)


@njit(**_INLINE)
def fk_of(s):
    """An :class:`FkArrays` as the :data:`FK` tuple the loops read."""
    return FK(s.parent, s.offset, s.dof_start, s.dof_count, s.dof_axis, s.dof_kind, s.dof_col, s.out_joint,
              s.out_local)


def joint_arrays(skeleton: Skeleton, joints: list[str], columns: dict[str, int]) -> tuple[np.ndarray, ...]:
    """The joint and DOF arrays of :data:`FK` for `joints` (topological; a joint whose
    parent is not among them hangs from the base): (parent, offset, dof_start,
    dof_count, dof_axis, dof_kind, dof_col), the DOF columns from `columns` (DOF name ->
    column of the values)."""
    index = {j: i for i, j in enumerate(joints)}
    parent = np.array([index.get(skeleton.joints[j].parent, -1) for j in joints], np.int64)
    offset = np.array([skeleton.joints[j].offset for j in joints], float).reshape(-1, 3)
    starts, counts, axis, kind, col = [], [], [], [], []
    for j in joints:
        starts.append(len(axis))
        counts.append(len(skeleton.joints[j].dofs))
        for d in skeleton.joints[j].dofs:
            dof = skeleton.dofs[d]
            axis.append(dof.axis)
            kind.append(ROTATION if dof.kind == "rotation" else TRANSLATION)
            col.append(columns[d])
    return (parent, offset, np.array(starts, np.int64), np.array(counts, np.int64),
            np.array(axis, float).reshape(-1, 3), np.array(kind, np.int64), np.array(col, np.int64))


@njit(**_INLINE)
def mul_rigid(a, b, out):
    """out = a b for rigid transforms (4, 4) whose last rows are 0 0 0 1. The products
    of those rows' zeros are left out: each is a signed zero, and adding one changes no
    sum, so this is a full 4 x 4 product bit for bit at under half the work."""
    for i in range(3):
        a0, a1, a2 = a[i, 0], a[i, 1], a[i, 2]
        for j in range(3):
            out[i, j] = a0 * b[0, j] + a1 * b[1, j] + a2 * b[2, j]
        out[i, 3] = a0 * b[0, 3] + a1 * b[1, 3] + a2 * b[2, 3] + a[i, 3]
    out[3, 0] = out[3, 1] = out[3, 2] = 0.0
    out[3, 3] = 1.0


@njit(**_INLINE)
def fk_scratch(nj):
    """:func:`fk_core`'s scratch for a chain of nj joints: their frames, a local transform."""
    return np.empty((nj, 4, 4)), np.empty((4, 4))


@njit(**_CORE)
def fk_core(q, base, fk, out, scratch):
    """The outputs' world transforms for N configurations.

    q (N, D) values (columns as fk.dof_col reads them); base (N, 4, 4) the frame the
    chain hangs from; fk: an :data:`FK`; out: (N, S, 4, 4); scratch: :func:`fk_scratch`.

    A joint's frame is its parent's (or the base) times translate(offset) times each
    DOF's rotation or translation in turn. The local part is kept as a rotation (r..)
    and a translation (t.): a rotation DOF turns the first and leaves the second (the
    full product would add signed zeros to it), a translation DOF moves the second along
    the first's axes and leaves the first (it adds zeros and multiplies by ones). So the
    result is the product of full 4 x 4 matrices bit for bit, with far fewer operations
    (600 arm configurations: 280 -> 180 us)."""
    n, nj, ns = q.shape[0], fk.parent.shape[0], fk.out_joint.shape[0]
    joint_offset, dof_start, dof_count, dof_axis = fk.offset, fk.dof_start, fk.dof_count, fk.dof_axis
    frames, m = scratch
    m[3, 0] = m[3, 1] = m[3, 2] = 0.0
    m[3, 3] = 1.0
    for c in range(n):
        for j in range(nj):
            r00, r01, r02, r10, r11, r12, r20, r21, r22 = 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0
            tx, ty, tz = joint_offset[j, 0], joint_offset[j, 1], joint_offset[j, 2]
            first = True   # the rotation is still the identity: a product with it is exact
            for k in range(dof_start[j], dof_start[j] + dof_count[j]):
                v = q[c, fk.dof_col[k]]
                x, y, z = dof_axis[k, 0], dof_axis[k, 1], dof_axis[k, 2]
                if fk.dof_kind[k] == ROTATION:
                    s, co = np.sin(v), np.cos(v)
                    t = 1.0 - co
                    a00, a01, a02 = co + t * x * x, t * x * y - s * z, t * x * z + s * y
                    a10, a11, a12 = t * x * y + s * z, co + t * y * y, t * y * z - s * x
                    a20, a21, a22 = t * x * z - s * y, t * y * z + s * x, co + t * z * z
                    if first:
                        r00, r01, r02, r10, r11, r12, r20, r21, r22 = a00, a01, a02, a10, a11, a12, a20, a21, a22
                        first = False
                        continue
                    r00, r01, r02 = (r00 * a00 + r01 * a10 + r02 * a20, r00 * a01 + r01 * a11 + r02 * a21,
                                     r00 * a02 + r01 * a12 + r02 * a22)
                    r10, r11, r12 = (r10 * a00 + r11 * a10 + r12 * a20, r10 * a01 + r11 * a11 + r12 * a21,
                                     r10 * a02 + r11 * a12 + r12 * a22)
                    r20, r21, r22 = (r20 * a00 + r21 * a10 + r22 * a20, r20 * a01 + r21 * a11 + r22 * a21,
                                     r20 * a02 + r21 * a12 + r22 * a22)
                else:
                    vx, vy, vz = v * x, v * y, v * z
                    tx, ty, tz = (r00 * vx + r01 * vy + r02 * vz + tx, r10 * vx + r11 * vy + r12 * vz + ty,
                                  r20 * vx + r21 * vy + r22 * vz + tz)
            m[0, 0], m[0, 1], m[0, 2], m[0, 3] = r00, r01, r02, tx
            m[1, 0], m[1, 1], m[1, 2], m[1, 3] = r10, r11, r12, ty
            m[2, 0], m[2, 1], m[2, 2], m[2, 3] = r20, r21, r22, tz
            p = fk.parent[j]
            if p < 0:
                mul_rigid(base[c], m, frames[j])
            else:
                mul_rigid(frames[p], m, frames[j])
        for s_ in range(ns):
            mul_rigid(frames[fk.out_joint[s_]], fk.out_local[s_], out[c, s_])


@njit(**_OPTS)
def fk_frames(q, base, fk, out):
    """:func:`fk_core` for an :class:`FkArrays` `fk`, its scratch made here."""
    s = fk_of(fk)
    fk_core(q, base, s, out, fk_scratch(s.parent.shape[0]))


#: The identity, made once (a chain's frames start from it at every call).
_EYE = np.eye(4)


class Chain:
    """Some joints of a skeleton (topological, each one's parent among them or none) and
    the joints whose world frames are wanted (`outputs`), compiled (:func:`fk_frames`).
    ``struct``: the arrays as one :class:`FkArrays`, for kernels that pose frames of
    configurations they make themselves."""

    def __init__(self, skeleton: Skeleton, joints: list[str], outputs: list[str]):
        self.outputs = list(outputs)
        (self.parent, self.offset, self.start, self.count, self.axis, self.kind,
         self.col) = joint_arrays(skeleton, joints, skeleton.dof_index)
        index = {j: i for i, j in enumerate(joints)}
        self.out_joint = np.array([index[j] for j in outputs], np.int64)
        self.local = np.repeat(np.eye(4)[None], len(outputs), axis=0)
        self.struct = FkArrays(self.parent, self.offset, self.start, self.count, self.axis, self.kind, self.col,
                               self.out_joint, self.local)

    def frames(self, q: np.ndarray) -> np.ndarray:
        """(n, D) full configurations -> the outputs' world transforms (n, K, 4, 4)."""
        q = np.ascontiguousarray(q, dtype=np.float64)
        if not q.flags.writeable:
            q = q.copy()
        n = q.shape[0]
        base = np.empty((n, 4, 4))
        base[:] = _EYE
        out = np.empty((n, len(self.outputs), 4, 4))
        fk_frames(q, base, self.struct, out)
        return out

    def frame(self, q: np.ndarray) -> np.ndarray:
        """(n, D) -> the first output's world transform (n, 4, 4)."""
        return self.frames(q)[:, 0]
