"""The records the collision kernels take: a body, an obstacle set, an arm's own body.

A kernel of :mod:`ctroad.collision.kernels` is called with a few of these (and the
chain of joints of :class:`ctroad.avatar.chain.FkArrays`) instead of the dozens of
arrays they hold: each is a numba structref, one object to pass however many arrays
it holds (its call costs less than the arrays passed one by one), which the kernel
turns into the named tuples its loops read (:func:`body_of`, :func:`obstacles_of`,
:func:`own_of`; a tuple needs no reference counting to be read, and the kernels' loops
are compiled without it). Who builds them: :class:`ctroad.collision.batched.Body` and
:class:`~ctroad.collision.batched.Obstacles`, and the checker for an arm's own body.

An obstacle set may hold several *windows* of the same obstacles (where things move:
each window the scene over one interval of time, every moving obstacle swept over
it): ``n`` obstacles a window, obstacle o of window w in row ``w * n + o``, so that a
pair (shape, obstacle) is the same pair in every window. A query gives each
configuration its window.
"""
from __future__ import annotations

from collections import namedtuple

from numba import njit, types
from numba.experimental import structref

from ctroad.avatar.chain import FK, FK_FIELDS

_INLINE = dict(cache=True, nogil=True, error_model="numpy", inline="always")

#: A body's cover (S shapes): shape_reach (S,) the radius about each shape's origin
#: that holds it; its cover spheres sph_start / sph_count (S,) into sph_local (K, 3),
#: sph_r (K,), sph_inner (K,) (the radius of the capsule or sphere a cover sphere is part
#: of), sph_shape (K,) the shape of each; shape_box (S,) the index into box_half (B, 3)
#: of a box shape, else -1.
COVER_FIELDS = ("shape_reach", "sph_start", "sph_count", "sph_local", "sph_r", "sph_inner", "sph_shape",
                "shape_box", "box_half")
Cover = namedtuple("Cover", COVER_FIELDS)

#: Obstacles, rows of their box forms: kind (R,), centre (R, 3), axes (R, 3, 3) (a box's
#: axes are the columns), half (R, 3), radius (R,) of cylinders, capsules and spheres, hh
#: (R,) a cylinder's half height or a capsule's half segment, chain_start / chain_len (R,)
#: into chain_centre (M, 3), chain_r (M,) (a capsule's or sphere's own spheres), reach
#: (R,) the radius about its centre that holds its box form; n: obstacles a window.
OBSTACLE_FIELDS = ("kind", "centre", "axes", "half", "radius", "hh", "chain_start", "chain_len", "chain_centre",
                   "chain_r", "reach", "n")
ObstacleRows = namedtuple("ObstacleRows", OBSTACLE_FIELDS)

#: An arm's own body: the configuration's width n_full and the waist's columns in it,
#: the root joint's frame inverted (inv_root (4, 4)); the torso, shoulders, neck and
#: head in the arm's base frame (torso: obstacles, torso_mask (S, T) the pairs checked),
#: the pelvis and the legs' boxes in the root's frame (hips, hips_mask (S, H)).
OWN_FIELDS = ("n_full", "waist_cols", "inv_root", "torso", "torso_mask", "hips", "hips_mask")
Own = namedtuple("Own", OWN_FIELDS)


class _Fields(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(t)) for name, t in fields)


@structref.register
class BodyArraysType(_Fields):
    pass


@structref.register
class ObstacleArraysType(_Fields):
    pass


@structref.register
class OwnArraysType(_Fields):
    pass


# Each record is made by a compiled constructor kept on disk (``_new_*``): structref's
# own is compiled anew in every process (a second, where these load in milliseconds).

class BodyArrays(structref.StructRefProxy):
    """A body for the kernels: its forward kinematics (:data:`FK_FIELDS`, the shapes as
    the outputs) and its cover (:data:`COVER_FIELDS`)."""

    def __new__(cls, *arrays):
        return _new_body(*arrays)


class ObstacleArrays(structref.StructRefProxy):
    """An obstacle set for the kernels (:data:`OBSTACLE_FIELDS`)."""

    def __new__(cls, *arrays):
        return _new_obstacles(*arrays)


class OwnArrays(structref.StructRefProxy):
    """An arm's own body for the kernels (:data:`OWN_FIELDS`; torso and hips are
    :class:`ObstacleArrays`)."""

    def __new__(cls, *fields):
        return _new_own(*fields)


structref.define_boxing(BodyArraysType, BodyArrays)
structref.define_constructor(BodyArrays, BodyArraysType, list(FK_FIELDS + COVER_FIELDS))
structref.define_boxing(ObstacleArraysType, ObstacleArrays)
structref.define_constructor(ObstacleArrays, ObstacleArraysType, list(OBSTACLE_FIELDS))
structref.define_boxing(OwnArraysType, OwnArrays)
structref.define_constructor(OwnArrays, OwnArraysType, list(OWN_FIELDS))


@njit(cache=True)
def _new_body(parent, offset, dof_start, dof_count, dof_axis, dof_kind, dof_col, out_joint, out_local, shape_reach,
              sph_start, sph_count, sph_local, sph_r, sph_inner, sph_shape, shape_box, box_half):
    return BodyArrays(parent, offset, dof_start, dof_count, dof_axis, dof_kind, dof_col, out_joint, out_local,
                      shape_reach, sph_start, sph_count, sph_local, sph_r, sph_inner, sph_shape, shape_box, box_half)


@njit(cache=True)
def _new_obstacles(kind, centre, axes, half, radius, hh, chain_start, chain_len, chain_centre, chain_r, reach, n):
    return ObstacleArrays(kind, centre, axes, half, radius, hh, chain_start, chain_len, chain_centre, chain_r, reach,
                          n)


@njit(cache=True)
def _new_own(n_full, waist_cols, inv_root, torso, torso_mask, hips, hips_mask):
    return OwnArrays(n_full, waist_cols, inv_root, torso, torso_mask, hips, hips_mask)


@njit(**_INLINE)
def body_of(s):
    """A :class:`BodyArrays` as the (:data:`FK`, :data:`Cover`) tuples the loops read."""
    return (FK(s.parent, s.offset, s.dof_start, s.dof_count, s.dof_axis, s.dof_kind, s.dof_col, s.out_joint,
               s.out_local),
            Cover(s.shape_reach, s.sph_start, s.sph_count, s.sph_local, s.sph_r, s.sph_inner, s.sph_shape,
                  s.shape_box, s.box_half))


@njit(**_INLINE)
def obstacles_of(s):
    """An :class:`ObstacleArrays` as the :data:`ObstacleRows` tuple the loops read."""
    return ObstacleRows(s.kind, s.centre, s.axes, s.half, s.radius, s.hh, s.chain_start, s.chain_len,
                        s.chain_centre, s.chain_r, s.reach, s.n)


@njit(**_INLINE)
def own_of(s):
    """An :class:`OwnArrays` as the :data:`Own` tuple the loops read."""
    return Own(s.n_full, s.waist_cols, s.inv_root, obstacles_of(s.torso), s.torso_mask, obstacles_of(s.hips),
               s.hips_mask)
