"""Batched clearance bounds: many configurations of a body group against many
obstacles in one compiled call (the VAMP idea: see :mod:`ctroad.collision.kernels`).

A group's body shapes become primitives (:class:`Body`): a capsule or a sphere is
covered by spheres on its axis (a conservative cover: every point of the shape is in
some sphere, and no sphere reaches more than ``tolerance`` beyond the shape), a box
stays a box (spheres cover boxes badly: a 1 cm cover of the torso would take ~1,400
of them; the separating-axis bound is a lower bound too). Obstacles are boxes,
cylinders, capsules, spheres, or meshes bounded by their boxes (:class:`Obstacles`).

:func:`bounds` gives, for N configurations, a lower bound of each (shape, obstacle)
distance and, with ``units``, the bound and separating direction of every primitive
pair, which the exact motion check uses. Every value is a lower bound of the true
distance, so a clearance taken from them never claims more room than there is; the
collision checker asks coal for the exact distance of the pairs that are near, so
verdicts near the margin are exact.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctroad.avatar.chain import FkArrays, fk_frames, joint_arrays
from ctroad.avatar.skeleton import Shape, Skeleton
from ctroad.collision import kernels
from ctroad.collision.structs import BodyArrays, ObstacleArrays, ObstacleRows

#: Default reach of a sphere cover beyond the capsule it covers (m).
COVER_TOLERANCE = 0.003
_KIND = {"box": kernels.BOX, "cylinder": kernels.CYLINDER, "capsule": kernels.CAPSULE, "sphere": kernels.SPHERE,
         "mesh": kernels.MESH}


def capsule_spheres(radius: float, length: float, tolerance: float = COVER_TOLERANCE
                    ) -> tuple[np.ndarray, float]:
    """Sphere centres (k, 3) on the z axis from -length/2 to length/2 and their common
    radius R, so that the spheres contain the capsule and R - radius <= tolerance."""
    half_gap = np.sqrt((radius + tolerance) ** 2 - radius ** 2)   # a sphere of R covers the slab |z| <= half_gap
    k = max(2, int(np.ceil(length / (2 * half_gap))) + 1)
    z = np.linspace(-length / 2, length / 2, k)
    step = length / (k - 1)
    return np.column_stack([np.zeros(k), np.zeros(k), z]), float(np.sqrt(radius ** 2 + (step / 2) ** 2))


def kernel_input(a: np.ndarray) -> np.ndarray:
    """`a` as a writable C-contiguous float64 array, copied only when it is not one.

    A compiled kernel is specialised by its arguments' types, and numba types a
    read-only array (a broadcast view, or an array decoded from a message) apart from a
    writable one: such an argument made the arm planners compile fk_shapes again in
    their first call (13 s on a fresh machine, while the avatar stood and the user
    backed off), after the warm-up had compiled it for writable ones."""
    if a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64, order="C")


class Body:
    """Some of a skeleton's joints and shapes, compiled for the kernels: their forward
    kinematics (from a base frame and the values of their DOFs) and their cover.

    Args:
        joints: joint names in topological order; a joint whose parent is not among
            them hangs from the base.
        shapes: shape names (each on one of the joints), in the order of the results.
        columns: DOF name -> column of the values given to :meth:`world`.
    """

    def __init__(self, skeleton: Skeleton, joints: list[str], shapes: tuple[str, ...], columns: dict[str, int],
                 tolerance: float = COVER_TOLERANCE):
        index = {j: i for i, j in enumerate(joints)}
        self.names = tuple(shapes)
        (self.joint_parent, self.joint_offset, self.dof_start, self.dof_count, self.dof_axis, self.dof_kind,
         self.dof_col) = joint_arrays(skeleton, joints, columns)
        objs = [skeleton.shapes[s] for s in shapes]
        self.shape_joint = np.array([index[s.joint] for s in objs], np.int64)
        self.shape_local = np.array([s.local for s in objs], float).reshape(-1, 4, 4)
        sph_shape, sph_local, sph_r, sph_inner, box_shape, box_half = [], [], [], [], [], []
        for i, s in enumerate(objs):
            if s.kind == "box":
                box_shape.append(i)
                box_half.append(np.asarray(s.size, float) / 2)
                continue
            centres, r = capsule_spheres(s.radius, s.length, tolerance) if s.kind == "capsule" else (np.zeros((1, 3)),
                                                                                                      s.radius)
            sph_shape += [i] * len(centres)
            sph_local += list(centres)
            sph_r += [r] * len(centres)
            sph_inner += [s.radius] * len(centres)   # a sphere of the shape's own radius: inside it
        self.sphere_shape = np.array(sph_shape, np.int64)
        self.sphere_local = np.array(sph_local, float).reshape(-1, 3)
        self.sphere_radius = np.array(sph_r, float)
        self.sphere_inner = np.array(sph_inner, float)
        self.box_shape = np.array(box_shape, np.int64)
        self.box_half = np.array(box_half, float).reshape(-1, 3)
        # per shape: its spheres (contiguous), its box (or -1), its enclosing radius
        self.sphere_start = np.array([np.searchsorted(self.sphere_shape, i) for i in range(len(objs))], np.int64)
        self.sphere_count = np.array([int(np.sum(self.sphere_shape == i)) for i in range(len(objs))], np.int64)
        self.shape_box = np.full(len(objs), -1, np.int64)
        self.shape_box[self.box_shape] = np.arange(len(self.box_shape))
        self.shape_reach = self.reach()
        self._unit_pairs: dict[int, np.ndarray] = {}
        fk = (self.joint_parent, self.joint_offset, self.dof_start, self.dof_count, self.dof_axis, self.dof_kind,
              self.dof_col, self.shape_joint, self.shape_local)
        #: the body as the kernels take it: its forward kinematics, then its cover
        self.struct = BodyArrays(*fk, self.shape_reach, self.sphere_start, self.sphere_count, self.sphere_local,
                                 self.sphere_radius, self.sphere_inner, self.sphere_shape, self.shape_box,
                                 self.box_half)
        self._fk = FkArrays(*fk)

    @classmethod
    def of_group(cls, skeleton: Skeleton, group: str, shapes: tuple[str, ...] | None = None,
                 **kw) -> "Body":
        """A planned group relative to the frame it hangs from; values are the group's."""
        joints = [j for j, g in skeleton.joint_group.items() if g == group]
        names = shapes if shapes is not None else skeleton.group_shapes(group)
        return cls(skeleton, joints, names, {d: i for i, d in enumerate(skeleton.groups[group])}, **kw)

    @classmethod
    def whole(cls, skeleton: Skeleton, shapes: tuple[str, ...], **kw) -> "Body":
        """The whole skeleton from the world frame; values are full configurations."""
        return cls(skeleton, list(skeleton.joints), shapes, dict(skeleton.dof_index), **kw)

    @property
    def n_shapes(self) -> int:
        return len(self.names)

    def unit_pairs(self, n_obstacles: int) -> np.ndarray:
        """The (shape, obstacle) pair of each unit against `n_obstacles` obstacles (U,):
        shape * n_obstacles + obstacle, the cover spheres' units first, then the boxes'
        (the order of :func:`bounds`' units). Made once per count: a motion check asks
        for it at every call."""
        got = self._unit_pairs.get(n_obstacles)
        if got is None:
            o = n_obstacles
            got = self._unit_pairs[o] = np.concatenate([(self.sphere_shape[:, None] * o + np.arange(o)[None, :]).ravel(),
                                                        (self.box_shape[:, None] * o + np.arange(o)[None, :]).ravel()])
        return got

    def world(self, values: np.ndarray, base: np.ndarray | None = None) -> np.ndarray:
        """(N, dof) values and (N, 4, 4) base frames (default: the world) -> the shapes'
        transforms (N, S, 4, 4)."""
        values = kernel_input(np.atleast_2d(values))
        n = values.shape[0]
        base = np.eye(4) if base is None else np.asarray(base)
        # a broadcast view is read-only (a copy); base frames given whole are passed as they are
        base = kernel_input(base if base.shape == (n, 4, 4) else np.broadcast_to(base, (n, 4, 4)))
        out = np.empty((n, self.n_shapes, 4, 4))
        fk_frames(values, base, self._fk, out)
        return out

    def unit_arrays(self, n: int, n_obstacles: int, units: bool) -> tuple[np.ndarray, np.ndarray]:
        """Room for the units' bounds and directions of n configurations ((n, U), (n, U, 3);
        empty without units), as the kernels write them."""
        shape = (n, (len(self.sphere_shape) + len(self.box_shape)) * n_obstacles) if units else (0, 0)
        return np.empty(shape), np.empty(shape + (3,))

    def bounds_of(self, values: np.ndarray, base: np.ndarray, obs: "Obstacles", exact_below: float, *,
                  window: np.ndarray | None = None, units: bool = False, far: float = np.inf
                  ) -> tuple[np.ndarray, "Bounds"]:
        """:meth:`world` and :func:`bounds` in one compiled call, for (N, dof) values on
        (N, 4, 4) base frames, configuration i against window window[i] of `obs` (None:
        the first): (the shapes' transforms, their bounds)."""
        values = kernel_input(values)
        n, o = values.shape[0], len(obs)
        world = np.empty((n, self.n_shapes, 4, 4))
        pair = np.empty((n, self.n_shapes, o))
        ud, un = self.unit_arrays(n, o, units)
        least = np.empty(n)
        coal = np.empty(pair.shape, np.bool_)
        near = kernels.env_bounds(values, kernel_input(base), self.struct, obs.struct, kernel_windows(window),
                                  FINE_BELOW, units, world, pair, ud, un, least, float(exact_below), coal, float(far))
        return world, Bounds(pair, least, near, coal, *((ud, un) if units else ()))

    def reach(self) -> np.ndarray:
        """(S,) how far any point of each shape's cover is from the shape's origin (m)."""
        out = np.zeros(self.n_shapes)
        if len(self.sphere_shape):
            np.maximum.at(out, self.sphere_shape, np.linalg.norm(self.sphere_local, axis=1) + self.sphere_radius)
        if len(self.box_shape):
            out[self.box_shape] = np.linalg.norm(self.box_half, axis=1)
        return out


#: Up to this many obstacles, :meth:`Obstacles.near` compares Python floats.
_NEAR_IN_PYTHON = 32


@dataclass(frozen=True)
class Obstacles:
    """Obstacles as primitive arrays. Every obstacle has a box form (centre, axes,
    half: its oriented bounding box, exact for a box); radius (O,) for cylinders,
    capsules and spheres; hh (O,) the half height of a cylinder or the half length of
    a capsule's segment (along the frame's z); capsules and spheres also as chains of
    spheres (chain_start, chain_len into chain_centre, chain_r).

    With ``windows`` > 1 the arrays hold that many windows of the same obstacles (the
    scene over several intervals of time, :meth:`stack`): row ``w * len(self) + o`` is
    obstacle o (named ``names[o]``) in window w."""

    names: tuple[str, ...]
    kind: np.ndarray
    centre: np.ndarray
    axes: np.ndarray
    half: np.ndarray
    radius: np.ndarray
    hh: np.ndarray
    chain_start: np.ndarray
    chain_len: np.ndarray
    chain_centre: np.ndarray
    chain_r: np.ndarray
    windows: int = 1

    def __len__(self) -> int:
        return len(self.names)

    @property
    def struct(self) -> ObstacleArrays:
        """The arrays as the kernels take them (made once: the arrays are never written)."""
        got = self.__dict__.get("_struct")
        if got is None:
            got = self.__dict__["_struct"] = ObstacleArrays(*self.rows)
        return got

    @property
    def rows(self) -> ObstacleRows:
        """The arrays as the kernels' loops read them (:data:`ObstacleRows`)."""
        h = self.half
        # each box form's enclosing radius, in the kernels' order of operations
        reach = np.sqrt(h[:, 0] * h[:, 0] + h[:, 1] * h[:, 1] + h[:, 2] * h[:, 2])
        return ObstacleRows(self.kind, self.centre, self.axes, self.half, self.radius, self.hh, self.chain_start,
                            self.chain_len, self.chain_centre, self.chain_r, reach, len(self.names))

    @classmethod
    def stack(cls, sets: "list[Obstacles]") -> "Obstacles":
        """Windows of the same obstacles (each set one window, their names alike) as one
        set, in that order."""
        first = sets[0]
        if len(sets) == 1:
            return first
        offsets = np.cumsum([0] + [len(s.chain_r) for s in sets[:-1]])
        return cls(first.names, *(np.concatenate([getattr(s, f) for s in sets]) for f in
                                   ("kind", "centre", "axes", "half", "radius", "hh")),
                   np.concatenate([s.chain_start + k for s, k in zip(sets, offsets)]),
                   np.concatenate([s.chain_len for s in sets]), np.concatenate([s.chain_centre for s in sets]),
                   np.concatenate([s.chain_r for s in sets]), windows=len(sets))

    def window(self, w: int) -> "Obstacles":
        """The obstacles of window w alone."""
        if self.windows == 1:
            return self
        n = len(self.names)
        rows = slice(w * n, (w + 1) * n)
        first = int(self.chain_start[w * n]) if n else 0
        end = int(self.chain_start[(w + 1) * n - 1] + self.chain_len[(w + 1) * n - 1]) if n else 0
        return Obstacles(self.names, self.kind[rows], self.centre[rows], self.axes[rows], self.half[rows],
                         self.radius[rows], self.hh[rows], self.chain_start[rows] - first, self.chain_len[rows],
                         self.chain_centre[first:end], self.chain_r[first:end])

    @classmethod
    def side_by_side(cls, a: "Obstacles", b: "Obstacles") -> "Obstacles":
        """Window by window, `a`'s obstacles then `b`'s (both with the same windows, or
        `a` with one: the same obstacles in every window)."""
        w = b.windows
        if a.windows == 1 and w > 1:
            if len(a.chain_r) == 0:
                a = cls(a.names, *(np.tile(getattr(a, f), (w,) + (1,) * (getattr(a, f).ndim - 1)) for f in
                                   ("kind", "centre", "axes", "half", "radius", "hh", "chain_start", "chain_len")),
                        a.chain_centre, a.chain_r, windows=w)
            else:
                a = cls.stack([a] * w)
        if len(a.chain_r) or len(b.chain_r):   # chains renumbered window by window
            return cls.stack([cls.join(a.window(k), b.window(k)) for k in range(w)])
        na, nb = len(a), len(b)

        def side(f: str) -> np.ndarray:
            x, y = getattr(a, f), getattr(b, f)
            return np.concatenate([x.reshape((w, na) + x.shape[1:]), y.reshape((w, nb) + y.shape[1:])],
                                  axis=1).reshape((w * (na + nb),) + x.shape[1:])

        return cls(a.names + b.names, *(side(f) for f in ("kind", "centre", "axes", "half", "radius", "hh")),
                   np.zeros(w * (na + nb), np.int64), np.zeros(w * (na + nb), np.int64), np.zeros((0, 3)),
                   np.zeros(0), windows=w)

    @classmethod
    def join(cls, a: "Obstacles", b: "Obstacles") -> "Obstacles":
        """`a`'s obstacles then `b`'s, one window of each."""
        if not len(b):
            return a
        if not len(a):
            return b
        return cls(a.names + b.names, np.concatenate([a.kind, b.kind]), np.concatenate([a.centre, b.centre]),
                   np.concatenate([a.axes, b.axes]), np.concatenate([a.half, b.half]),
                   np.concatenate([a.radius, b.radius]), np.concatenate([a.hh, b.hh]),
                   np.concatenate([a.chain_start, b.chain_start + len(a.chain_r)]),
                   np.concatenate([a.chain_len, b.chain_len]), np.concatenate([a.chain_centre, b.chain_centre]),
                   np.concatenate([a.chain_r, b.chain_r]))

    @classmethod
    def of_scene(cls, obstacles) -> "Obstacles":
        """From scene obstacles (:class:`ctroad.scene.obstacle.Obstacle`)."""
        rows = []
        for ob in obstacles:
            rot, pos = ob.pose[:3, :3], ob.pose[:3, 3]
            if ob.kind == "box":
                rows.append((ob.name, "box", pos, rot, ob.size / 2, 0.0, 0.0))
            elif ob.kind == "cylinder":
                rows.append((ob.name, "cylinder", pos, rot, np.array([ob.radius, ob.radius, ob.height / 2]),
                             ob.radius, ob.height / 2))
            else:
                lo, hi = ob.vertices.min(axis=0), ob.vertices.max(axis=0)
                rows.append((ob.name, "mesh", pos + rot @ ((lo + hi) / 2), rot, (hi - lo) / 2, 0.0, 0.0))
        return cls._of_rows(rows)

    @classmethod
    def of_shapes(cls, shapes: list[Shape], transforms: list[np.ndarray]) -> "Obstacles":
        """Body shapes as obstacles (self-collision), each at the given (4, 4) transform
        of its own frame."""
        rows = []
        for s, m in zip(shapes, transforms):
            rot, pos = m[:3, :3], m[:3, 3]
            if s.kind == "box":
                rows.append((s.name, "box", pos, rot, np.asarray(s.size, float) / 2, 0.0, 0.0))
            elif s.kind == "capsule":
                rows.append((s.name, "capsule", pos, rot, np.array([s.radius, s.radius, s.length / 2 + s.radius]),
                             s.radius, s.length / 2))
            else:
                rows.append((s.name, "sphere", pos, rot, np.full(3, s.radius), s.radius, 0.0))
        return cls._of_rows(rows)

    @classmethod
    def _of_rows(cls, rows) -> "Obstacles":
        if not rows:
            e3 = np.zeros((0, 3))
            return cls((), np.zeros(0, np.int64), e3, np.zeros((0, 3, 3)), e3, np.zeros(0), np.zeros(0),
                       np.zeros(0, np.int64), np.zeros(0, np.int64), e3, np.zeros(0))
        names, kinds, centre, axes, half, radius, hh = zip(*rows)
        starts, lens, cc, cr = [], [], [], []
        for kind, c, ax, r, h in zip(kinds, centre, axes, radius, hh):
            starts.append(len(cc))
            if kind in ("capsule", "sphere"):
                local, big = capsule_spheres(r, 2 * h) if kind == "capsule" else (np.zeros((1, 3)), r)
                cc += list(c + local @ np.asarray(ax).T)
                cr += [big] * len(local)
            lens.append(len(cc) - starts[-1])
        return cls(tuple(names), np.array([_KIND[k] for k in kinds], np.int64), np.array(centre, float),
                   np.array(axes, float), np.array(half, float), np.array(radius, float), np.array(hh, float),
                   np.array(starts, np.int64), np.array(lens, np.int64), np.array(cc, float).reshape(-1, 3),
                   np.array(cr, float))

    def take(self, index) -> "Obstacles":
        """The obstacles at `index` (indices, in that order), chains included. Kept per
        index (the arrays are never written): every planning call takes the obstacles
        near its group, and in a scene where nothing moves those are the same call after
        call."""
        index = np.asarray(index, np.int64)
        taken = self.__dict__.setdefault("_taken", {})
        key = index.tobytes()
        out = taken.get(key)
        if out is None:
            if len(taken) > 256:   # bounded over a long walk
                taken.clear()
            out = taken[key] = self._take(index)
        return out

    def _take(self, index: np.ndarray) -> "Obstacles":
        starts, lens, cc, cr = [], [], [], []
        for i in index:
            starts.append(len(cc))
            a, n = self.chain_start[i], self.chain_len[i]
            cc += list(self.chain_centre[a:a + n])
            cr += list(self.chain_r[a:a + n])
            lens.append(n)
        return Obstacles(tuple(self.names[i] for i in index), self.kind[index], self.centre[index],
                         self.axes[index], self.half[index], self.radius[index], self.hh[index],
                         np.array(starts, np.int64), np.array(lens, np.int64), np.array(cc, float).reshape(-1, 3),
                         np.array(cr, float))

    def lo_hi(self) -> tuple[np.ndarray, np.ndarray]:
        """World axis-aligned bounds of each obstacle's box form: ((O, 3), (O, 3)),
        made once."""
        bounds = self.__dict__.get("_lo_hi")
        if bounds is None:
            extent = np.einsum("ode,oe->od", np.abs(self.axes), self.half)
            bounds = self.__dict__["_lo_hi"] = (self.centre - extent, self.centre + extent)
        return bounds

    def near(self, lo, hi) -> tuple[int, ...]:
        """Indices (ascending) of the obstacles whose bounds meet the box lo..hi (3
        floats each). Every planning call asks, of a scene of a few obstacles: compared
        as Python floats (a numpy comparison of so few is a dozen calls of fixed cost,
        some 40 us of a median call); of many, as one comparison of (O, 6)."""
        if len(self.names) > _NEAR_IN_PYTHON:
            bounds = self.__dict__.get("_lo_neg_hi")
            if bounds is None:
                olo, ohi = self.lo_hi()
                bounds = self.__dict__["_lo_neg_hi"] = np.hstack([olo, -ohi])
            box = np.array([*hi, *(-float(v) for v in lo)])
            return tuple(np.flatnonzero((bounds <= box).all(axis=1)).tolist())
        rows = self.__dict__.get("_bound_rows")
        if rows is None:
            olo, ohi = self.lo_hi()
            rows = self.__dict__["_bound_rows"] = [(*a, *b) for a, b in zip(olo.tolist(), ohi.tolist())]
        l0, l1, l2 = lo
        h0, h1, h2 = hi
        return tuple(i for i, (a0, a1, a2, b0, b1, b2) in enumerate(rows)
                     if a0 <= h0 and a1 <= h1 and a2 <= h2 and b0 >= l0 and b1 >= l1 and b2 >= l2)

    def kept(self, key, make):
        """``make()``, made once per `key` for these obstacles (bounded over a long walk):
        what a caller derives from a subset of them, e.g. the subset near a region."""
        table = self.__dict__.setdefault("_kept", {})
        got = table.get(key)
        if got is None:
            if len(table) > 256:
                table.clear()
            got = table[key] = make()
        return got


@dataclass
class Bounds:
    """Lower bounds for N configurations of a body against O obstacles.

    pair (N, S, O): per shape and obstacle; least (N,): each configuration's smallest
    (inf without obstacles); coal (N, S, O): the pairs below the `exact_below` asked for
    that the kernel could not make exact (:func:`kernels.group_bounds`), those a caller
    asks coal for; near: how many.
    With units: unit_d (N, U), unit_n (N, U, 3) per unit, the cover spheres' then the
    body boxes' (:meth:`Body.unit_pairs`' order). Directions point from the obstacle to
    the body part; zero: none known."""

    pair: np.ndarray
    least: np.ndarray
    near: int
    coal: np.ndarray
    unit_d: np.ndarray | None = None
    unit_n: np.ndarray | None = None


#: Pairs whose enclosing-sphere bound is at least this far are not bounded more finely (m).
FINE_BELOW = 0.1


def kernel_windows(window: np.ndarray | None) -> np.ndarray:
    """A query's windows as the kernels take them (None: every configuration in the first)."""
    return _FIRST_WINDOW if window is None else np.ascontiguousarray(window, np.int64)


#: Every configuration against the first window (the kernels read an empty list so).
_FIRST_WINDOW = np.zeros(0, np.int64)


def bounds(body: Body, world: np.ndarray, obs: Obstacles, *, window: np.ndarray | None = None, units: bool = False,
           fine_below: float = FINE_BELOW, exact_below: float = 0.0, far: float = np.inf) -> Bounds:
    """Lower bounds of the distances of N configurations' shapes (world: (N, S, 4, 4),
    :attr:`Body.names` order) from each obstacle, configuration i against window
    window[i] of `obs` (None: the first). A pair whose shape's enclosing sphere is
    `fine_below` or more from the obstacle keeps that (looser) bound. The pairs below
    `exact_below` are made exact, or marked for coal (see :class:`Bounds`). Without
    units, a pair whose obstacle is `far` or more from all the configuration's shapes
    is bounded by `far` (:func:`kernels.group_bounds`): for a caller that reads no
    bound beyond it."""
    n, o = world.shape[0], len(obs)
    pair = np.empty((n, body.n_shapes, o))
    ud, un = body.unit_arrays(n, o, units)
    least = np.empty(n)
    coal = np.empty(pair.shape, np.bool_)
    near = kernels.group_bounds(np.ascontiguousarray(world), body.struct, obs.struct, kernel_windows(window),
                                float(fine_below), units, pair, ud, un, least, float(exact_below), coal, float(far))
    return Bounds(pair, least, near, coal, *((ud, un) if units else ()))
