"""The batched collision kernels, compiled: distance lower bounds of a body's
primitives against obstacles for N configurations, and the motion checks built on
them.

Why compiled: on the 2-core machine ctroad is measured on, a numpy ufunc call costs
~5 us and ~10 ns per element, so the same branch-free formulas written with numpy
arrays took longer than the exact coal path they were to replace; as loops compiled by
numba they take a few us. Their loops are compiled without numba's reference counting
(see ``_CORE``). The formulas are the branch-free ones of VAMP (per axis
``max(|dot(axis, p - c)| - half, 0)``, squared and summed), with the separating
direction kept for the exact motion check.

A kernel takes a few records (:mod:`ctroad.collision.structs`: a body, an obstacle set,
an arm's own body; :class:`ctroad.avatar.chain.FkArrays`: a chain of joints) and the
arrays of the query itself; nothing outside ``ctroad.collision`` calls one (the
collision checker does, :class:`ctroad.collision.checker.CollisionChecker`).

Conventions: a box's axes are the columns of its (3, 3) rotation; a cylinder's and
a capsule's axis is their frame's z; every direction points from the obstacle to the
body part and is zero where none is known (a bound <= 0, or a pair without a plane).
Obstacle kinds: :data:`BOX`, :data:`CYLINDER`, :data:`CAPSULE`, :data:`SPHERE`,
:data:`MESH` (bounded by its box form; the exact distance is coal's). Obstacle ``o``
of a query is row ``w * n + o`` of its set, ``w`` the configuration's window
(``window``, (N,) int64; empty: every configuration in window 0).
"""
from __future__ import annotations

import numpy as np
from numba import njit

from ctroad.avatar.chain import fk_core, fk_of, fk_scratch
from ctroad.collision.structs import body_of, obstacles_of, own_of

BOX, CYLINDER, CAPSULE, SPHERE, MESH = 0, 1, 2, 3, 4

_OPTS = dict(cache=True, nogil=True, error_model="numpy")
_INLINE = dict(_OPTS, inline="always")
#: The kernels' cores: compiled without numba's reference counting. With it, every array
#: an inlined helper is given, and every view taken in a loop, is counted up and down
#: with atomic operations where numba cannot prove the pair useless (a branch between
#: them is enough): the point query with a direction takes a fifth of the time without
#: the counts, and the bounds three times less (the same outputs, bit for bit). A core
#: allocates nothing (without the counts it cannot): the public kernel around it makes
#: its scratch arrays and passes them in, and reads the records' fields into tuples.
_CORE = dict(_OPTS, _nrt=False)


@njit(**_INLINE)
def _mul(a, b, out):
    """out = a b, full (4, 4) products."""
    for i in range(4):
        for j in range(4):
            out[i, j] = a[i, 0] * b[0, j] + a[i, 1] * b[1, j] + a[i, 2] * b[2, j] + a[i, 3] * b[3, j]


@njit(**_INLINE)
def _row0(window, c, n):
    """The first row of configuration c's window in a set of n obstacles a window."""
    return window[c] * n if window.shape[0] else 0


# -- point queries ----------------------------------------------------------------------------

@njit(**_INLINE)
def _point_obstacle(px, py, pz, o, ob, n_out):
    """Distance from a point to obstacle o (signed: minus the depth inside), and the
    unit direction from the obstacle to the point in n_out (zero inside)."""
    dx, dy, dz = px - ob.centre[o, 0], py - ob.centre[o, 1], pz - ob.centre[o, 2]
    lx = dx * ob.axes[o, 0, 0] + dy * ob.axes[o, 1, 0] + dz * ob.axes[o, 2, 0]
    ly = dx * ob.axes[o, 0, 1] + dy * ob.axes[o, 1, 1] + dz * ob.axes[o, 2, 1]
    lz = dx * ob.axes[o, 0, 2] + dy * ob.axes[o, 1, 2] + dz * ob.axes[o, 2, 2]
    k = ob.kind[o]
    ox = oy = oz = 0.0
    if k == BOX or k == MESH:
        qx, qy, qz = abs(lx) - ob.half[o, 0], abs(ly) - ob.half[o, 1], abs(lz) - ob.half[o, 2]
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        if lx < 0:
            ox = -ox
        if ly < 0:
            oy = -oy
        if lz < 0:
            oz = -oz
        length = np.sqrt(ox * ox + oy * oy + oz * oz)
        dist = length + min(max(qx, max(qy, qz)), 0.0)
    elif k == CYLINDER:
        radial = np.sqrt(lx * lx + ly * ly)
        qr, qz = radial - ob.radius[o], abs(lz) - ob.hh[o]
        orr, oz = max(qr, 0.0), max(qz, 0.0)
        if lz < 0:
            oz = -oz
        length = np.sqrt(orr * orr + oz * oz)
        dist = length + min(max(qr, qz), 0.0)
        if radial > 1e-12:
            ox, oy = lx / radial * orr, ly / radial * orr
    else:  # CAPSULE (a segment on the local z axis) or SPHERE (hh = 0)
        t = min(max(lz, -ob.hh[o]), ob.hh[o])
        ox, oy, oz = lx, ly, lz - t
        length = np.sqrt(ox * ox + oy * oy + oz * oz)
        dist = length - ob.radius[o]
    if length > 1e-12 and dist > 0.0:
        ox, oy, oz = ox / length, oy / length, oz / length
        n_out[0] = ob.axes[o, 0, 0] * ox + ob.axes[o, 0, 1] * oy + ob.axes[o, 0, 2] * oz
        n_out[1] = ob.axes[o, 1, 0] * ox + ob.axes[o, 1, 1] * oy + ob.axes[o, 1, 2] * oz
        n_out[2] = ob.axes[o, 2, 0] * ox + ob.axes[o, 2, 1] * oy + ob.axes[o, 2, 2] * oz
    else:
        n_out[0] = n_out[1] = n_out[2] = 0.0
    return dist


@njit(**_INLINE)
def _point_box(px, py, pz, o, ob):
    """Distance from a point to obstacle o's box form."""
    dx, dy, dz = px - ob.centre[o, 0], py - ob.centre[o, 1], pz - ob.centre[o, 2]
    qx = abs(dx * ob.axes[o, 0, 0] + dy * ob.axes[o, 1, 0] + dz * ob.axes[o, 2, 0]) - ob.half[o, 0]
    qy = abs(dx * ob.axes[o, 0, 1] + dy * ob.axes[o, 1, 1] + dz * ob.axes[o, 2, 1]) - ob.half[o, 1]
    qz = abs(dx * ob.axes[o, 0, 2] + dy * ob.axes[o, 1, 2] + dz * ob.axes[o, 2, 2]) - ob.half[o, 2]
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return np.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)


@njit(**_INLINE)
def _point_distance(px, py, pz, o, ob):
    """:func:`_point_obstacle`'s distance alone, bit for bit (the same operations in the
    same order; a sign flip leaves a square as it is), for the queries that keep no
    direction: most of a clearance query's work is these distances, and the direction's
    square root, division and rotation back were a third of each."""
    k = ob.kind[o]
    if k == BOX or k == MESH:
        return _point_box(px, py, pz, o, ob)
    dx, dy, dz = px - ob.centre[o, 0], py - ob.centre[o, 1], pz - ob.centre[o, 2]
    lx = dx * ob.axes[o, 0, 0] + dy * ob.axes[o, 1, 0] + dz * ob.axes[o, 2, 0]
    ly = dx * ob.axes[o, 0, 1] + dy * ob.axes[o, 1, 1] + dz * ob.axes[o, 2, 1]
    lz = dx * ob.axes[o, 0, 2] + dy * ob.axes[o, 1, 2] + dz * ob.axes[o, 2, 2]
    if k == CYLINDER:
        radial = np.sqrt(lx * lx + ly * ly)
        qr, qz = radial - ob.radius[o], abs(lz) - ob.hh[o]
        orr, oz = max(qr, 0.0), max(qz, 0.0)
        return np.sqrt(orr * orr + oz * oz) + min(max(qr, qz), 0.0)
    t = min(max(lz, -ob.hh[o]), ob.hh[o])
    oz = lz - t
    return np.sqrt(lx * lx + ly * ly + oz * oz) - ob.radius[o]


@njit(**_INLINE)
def _point_box_frame(px, py, pz, m, hx, hy, hz):
    """Distance from a point to the box of half extents h in frame m (4, 4)."""
    dx, dy, dz = px - m[0, 3], py - m[1, 3], pz - m[2, 3]
    qx = abs(dx * m[0, 0] + dy * m[1, 0] + dz * m[2, 0]) - hx
    qy = abs(dx * m[0, 1] + dy * m[1, 1] + dz * m[2, 1]) - hy
    qz = abs(dx * m[0, 2] + dy * m[1, 2] + dz * m[2, 2]) - hz
    ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
    return np.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0)


@njit(**_INLINE)
def _box_box(m, hax, hay, haz, o, ob, cm, t, n_out):
    """Separation of a body box (transform m (4, 4), half extents ha) and obstacle o's
    box form along their best of 15 separating axes (a lower bound of their distance),
    with that axis pointing from the obstacle to the body box in n_out. cm (3, 3) and
    t (3,) are scratch."""
    # the obstacle's axes (columns of cm) and the centre offset, in the body box's frame
    for i in range(3):
        for j in range(3):
            cm[i, j] = m[0, i] * ob.axes[o, 0, j] + m[1, i] * ob.axes[o, 1, j] + m[2, i] * ob.axes[o, 2, j]
    tx, ty, tz = m[0, 3] - ob.centre[o, 0], m[1, 3] - ob.centre[o, 1], m[2, 3] - ob.centre[o, 2]
    for i in range(3):
        t[i] = m[0, i] * tx + m[1, i] * ty + m[2, i] * tz
    hb0, hb1, hb2 = ob.half[o, 0], ob.half[o, 1], ob.half[o, 2]
    best, bx, by, bz = -np.inf, 0.0, 0.0, 0.0
    for k in range(15):
        if k < 3:
            a0, a1, a2 = (1.0 if k == 0 else 0.0), (1.0 if k == 1 else 0.0), (1.0 if k == 2 else 0.0)
        elif k < 6:
            a0, a1, a2 = cm[0, k - 3], cm[1, k - 3], cm[2, k - 3]
        else:
            i, j = (k - 6) // 3, (k - 6) % 3
            b0, b1, b2 = cm[0, j], cm[1, j], cm[2, j]   # e_i x B_j
            if i == 0:
                a0, a1, a2 = 0.0, -b2, b1
            elif i == 1:
                a0, a1, a2 = b2, 0.0, -b0
            else:
                a0, a1, a2 = -b1, b0, 0.0
            norm = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            if norm < 1e-6:
                continue  # parallel edges: the face axes cover them
            a0, a1, a2 = a0 / norm, a1 / norm, a2 / norm
        along = a0 * t[0] + a1 * t[1] + a2 * t[2]
        reach = (abs(a0) * hax + abs(a1) * hay + abs(a2) * haz
                 + abs(a0 * cm[0, 0] + a1 * cm[1, 0] + a2 * cm[2, 0]) * hb0
                 + abs(a0 * cm[0, 1] + a1 * cm[1, 1] + a2 * cm[2, 1]) * hb1
                 + abs(a0 * cm[0, 2] + a1 * cm[1, 2] + a2 * cm[2, 2]) * hb2)
        sep = abs(along) - reach
        if sep > best:
            if along >= 0:
                best, bx, by, bz = sep, a0, a1, a2
            else:
                best, bx, by, bz = sep, -a0, -a1, -a2
    if best > 0.0:
        for i in range(3):
            n_out[i] = m[i, 0] * bx + m[i, 1] * by + m[i, 2] * bz
    else:
        n_out[0] = n_out[1] = n_out[2] = 0.0
    return best


@njit(**_INLINE)
def _segment_distance(p1x, p1y, p1z, d1x, d1y, d1z, p2x, p2y, p2z, d2x, d2y, d2z):
    """Distance between the segments p1 + s d1 and p2 + t d2, s, t in [0, 1] (the
    closest points' parameters found in closed form, then clamped: Ericson, Real-Time
    Collision Detection, 5.1.9). Both extents nonzero."""
    rx, ry, rz = p1x - p2x, p1y - p2y, p1z - p2z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denom = a * e - b * b
    s = min(max((b * f - c * e) / denom, 0.0), 1.0) if denom > 0.0 else 0.0
    t = (b * s + f) / e
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0)
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0)
    x = rx + d1x * s - d2x * t
    y = ry + d1y * s - d2y * t
    z = rz + d1z * s - d2z * t
    return np.sqrt(x * x + y * y + z * z)


@njit(**_CORE)
def box_distance(m, hax, hay, haz, o, ob, apart):
    """The distance between a body box (frame m (4, 4), half extents ha) and obstacle o's
    box, which the separating-axis test found `apart` (> 0, a lower bound of it): two
    disjoint polytopes are nearest at a vertex of one or at an edge of each, so it is the
    least of each box's corners' distances from the other box (where that meets `apart`,
    a corner against a face, it is the distance) and of the edges' pairwise distances.
    Exact to rounding; never less than `apart`."""
    ha = (hax, hay, haz)
    hb = (ob.half[o, 0], ob.half[o, 1], ob.half[o, 2])
    least = np.inf
    for k in range(8):
        sx = ha[0] if k & 1 else -ha[0]
        sy = ha[1] if k & 2 else -ha[1]
        sz = ha[2] if k & 4 else -ha[2]
        px = m[0, 0] * sx + m[0, 1] * sy + m[0, 2] * sz + m[0, 3]
        py = m[1, 0] * sx + m[1, 1] * sy + m[1, 2] * sz + m[1, 3]
        pz = m[2, 0] * sx + m[2, 1] * sy + m[2, 2] * sz + m[2, 3]
        least = min(least, _point_box(px, py, pz, o, ob))
        sx = hb[0] if k & 1 else -hb[0]
        sy = hb[1] if k & 2 else -hb[1]
        sz = hb[2] if k & 4 else -hb[2]
        px = ob.axes[o, 0, 0] * sx + ob.axes[o, 0, 1] * sy + ob.axes[o, 0, 2] * sz + ob.centre[o, 0]
        py = ob.axes[o, 1, 0] * sx + ob.axes[o, 1, 1] * sy + ob.axes[o, 1, 2] * sz + ob.centre[o, 1]
        pz = ob.axes[o, 2, 0] * sx + ob.axes[o, 2, 1] * sy + ob.axes[o, 2, 2] * sz + ob.centre[o, 2]
        least = min(least, _point_box_frame(px, py, pz, m, hax, hay, haz))
    if least - apart <= 1e-12:
        return max(least, apart)
    # the edges: along each axis of each box, four of them (their start, their extent)
    for i in range(3):
        j, k2 = (i + 1) % 3, (i + 2) % 3
        for ea in range(4):
            cj = ha[j] if ea & 1 else -ha[j]
            ck = ha[k2] if ea & 2 else -ha[k2]
            p1x = m[0, 3] - m[0, i] * ha[i] + m[0, j] * cj + m[0, k2] * ck
            p1y = m[1, 3] - m[1, i] * ha[i] + m[1, j] * cj + m[1, k2] * ck
            p1z = m[2, 3] - m[2, i] * ha[i] + m[2, j] * cj + m[2, k2] * ck
            d1x, d1y, d1z = 2.0 * ha[i] * m[0, i], 2.0 * ha[i] * m[1, i], 2.0 * ha[i] * m[2, i]
            for u in range(3):
                v, w = (u + 1) % 3, (u + 2) % 3
                for eb in range(4):
                    cv = hb[v] if eb & 1 else -hb[v]
                    cw = hb[w] if eb & 2 else -hb[w]
                    p2x = ob.centre[o, 0] - ob.axes[o, 0, u] * hb[u] + ob.axes[o, 0, v] * cv + ob.axes[o, 0, w] * cw
                    p2y = ob.centre[o, 1] - ob.axes[o, 1, u] * hb[u] + ob.axes[o, 1, v] * cv + ob.axes[o, 1, w] * cw
                    p2z = ob.centre[o, 2] - ob.axes[o, 2, u] * hb[u] + ob.axes[o, 2, v] * cv + ob.axes[o, 2, w] * cw
                    least = min(least, _segment_distance(
                        p1x, p1y, p1z, d1x, d1y, d1z, p2x, p2y, p2z,
                        2.0 * hb[u] * ob.axes[o, 0, u], 2.0 * hb[u] * ob.axes[o, 1, u], 2.0 * hb[u] * ob.axes[o, 2, u]))
    return max(least, apart)


@njit(**_CORE)
def capsule_gap(m, z0, z1, r, o, ob, n_out):
    """A lower bound of the distance between a capsule (the segment z0..z1 on the z axis
    of frame m (4, 4), radius r) and obstacle o, exact to ~1e-8 m where the two are apart:
    the gap between them along one direction, written to n_out (from the obstacle to the
    capsule). The direction is the one from the obstacle to the capsule's axis where the
    axis is nearest it (the distance to a convex set is convex along a segment: a golden
    section search finds that point); the gap along a direction (the capsule's least
    extent along it less the obstacle's greatest) is a lower bound of the distance
    whatever the direction, so the answer is one even where the search is off. A mesh
    counts as its box form, which holds it. Not apart along that direction: -inf."""
    ax, ay, az = m[0, 2] * z0 + m[0, 3], m[1, 2] * z0 + m[1, 3], m[2, 2] * z0 + m[2, 3]
    ex, ey, ez = m[0, 2] * (z1 - z0), m[1, 2] * (z1 - z0), m[2, 2] * (z1 - z0)
    lo, hi = 0.0, 1.0
    g = 0.6180339887498949
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    # the search needs distances alone (_point_distance's are _point_obstacle's, bit for bit)
    fc = _point_distance(ax + c * ex, ay + c * ey, az + c * ez, o, ob)
    fd = _point_distance(ax + d * ex, ay + d * ey, az + d * ez, o, ob)
    for _ in range(40):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = _point_distance(ax + c * ex, ay + c * ey, az + c * ez, o, ob)
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = _point_distance(ax + d * ex, ay + d * ey, az + d * ez, o, ob)
    t = 0.5 * (lo + hi)
    _point_obstacle(ax + t * ex, ay + t * ey, az + t * ez, o, ob, n_out)
    nx, ny, nz = n_out[0], n_out[1], n_out[2]
    if nx == 0.0 and ny == 0.0 and nz == 0.0:   # the axis is inside the obstacle there
        return -np.inf
    gap = _gap_along(nx, ny, nz, ax, ay, az, ex, ey, ez, r, o, ob)
    k = ob.kind[o]
    if k == BOX or k == MESH:
        # Where the axis runs along a face (an arm hanging by the torso), the search may
        # stop by the face's edge, where the direction leans off the face's normal by a
        # hair and the gap falls short by up to ~1e-9 m: at a clearance designed to be the
        # margin, that is a collision. The face's normal, where the direction is that
        # within 1e-6 of it, is another lower bound, exact there: the larger is kept.
        l0 = ob.axes[o, 0, 0] * nx + ob.axes[o, 1, 0] * ny + ob.axes[o, 2, 0] * nz
        l1 = ob.axes[o, 0, 1] * nx + ob.axes[o, 1, 1] * ny + ob.axes[o, 2, 1] * nz
        l2 = ob.axes[o, 0, 2] * nx + ob.axes[o, 1, 2] * ny + ob.axes[o, 2, 2] * nz
        i = 0 if abs(l0) >= abs(l1) and abs(l0) >= abs(l2) else (1 if abs(l1) >= abs(l2) else 2)
        li = l0 if i == 0 else (l1 if i == 1 else l2)
        if 1.0 - abs(li) < 1e-12:   # cos of ~1e-6 rad
            sx, sy, sz = ob.axes[o, 0, i], ob.axes[o, 1, i], ob.axes[o, 2, i]
            if li < 0:
                sx, sy, sz = -sx, -sy, -sz
            face = _gap_along(sx, sy, sz, ax, ay, az, ex, ey, ez, r, o, ob)
            if face > gap:
                gap = face
                n_out[0], n_out[1], n_out[2] = sx, sy, sz
    return gap


@njit(**_INLINE)
def _gap_along(nx, ny, nz, ax, ay, az, ex, ey, ez, r, o, ob):
    """The gap along unit direction n between the capsule of :func:`capsule_gap` (its axis
    from a, e its extent, radius r) and obstacle o: the capsule's least extent along n
    less the obstacle's greatest. A lower bound of their distance, whatever n."""
    pa = ax * nx + ay * ny + az * nz
    pb = pa + ex * nx + ey * ny + ez * nz
    body = min(pa, pb) - r
    # the obstacle's greatest extent along n
    top = ob.centre[o, 0] * nx + ob.centre[o, 1] * ny + ob.centre[o, 2] * nz
    k = ob.kind[o]
    if k == BOX or k == MESH:
        for i in range(3):
            top += ob.half[o, i] * abs(ob.axes[o, 0, i] * nx + ob.axes[o, 1, i] * ny + ob.axes[o, 2, i] * nz)
    else:
        zn = ob.axes[o, 0, 2] * nx + ob.axes[o, 1, 2] * ny + ob.axes[o, 2, 2] * nz
        top += ob.hh[o] * abs(zn)
        if k == CYLINDER:
            top += ob.radius[o] * np.sqrt(max(0.0, 1.0 - zn * zn))
        else:   # CAPSULE, SPHERE
            top += ob.radius[o]
    return body - top


# -- a group against obstacles ----------------------------------------------------------------

@njit(**_INLINE)
def _beyond(shapes, shape_reach, ob, row0, far, out):
    """Which obstacles of a window (its rows from row0) one configuration's shapes
    (S, 4, 4) are all `far` or more from (out (n,)): those whose spheres (about each
    centre, ob.reach) are that far from a sphere holding the shapes' covers, about the
    middle of their origins' box. One distance per obstacle instead of one per shape,
    and the bound `far` is a true lower bound of each of their pairs."""
    ns = shapes.shape[0]
    lx = hx = shapes[0, 0, 3]
    ly = hy = shapes[0, 1, 3]
    lz = hz = shapes[0, 2, 3]
    for s in range(1, ns):
        x, y, z = shapes[s, 0, 3], shapes[s, 1, 3], shapes[s, 2, 3]
        lx, hx, ly, hy, lz, hz = min(lx, x), max(hx, x), min(ly, y), max(hy, y), min(lz, z), max(hz, z)
    gx, gy, gz = 0.5 * (lx + hx), 0.5 * (ly + hy), 0.5 * (lz + hz)
    reach = 0.0
    for s in range(ns):
        dx, dy, dz = shapes[s, 0, 3] - gx, shapes[s, 1, 3] - gy, shapes[s, 2, 3] - gz
        reach = max(reach, np.sqrt(dx * dx + dy * dy + dz * dz) + shape_reach[s])
    for o in range(ob.n):
        r = row0 + o
        dx, dy, dz = gx - ob.centre[r, 0], gy - ob.centre[r, 1], gz - ob.centre[r, 2]
        lim = far + reach + ob.reach[r]
        out[o] = dx * dx + dy * dy + dz * dz >= lim * lim


@njit(**_INLINE)
def _bounds_scratch(no):
    """:func:`_bounds`' scratch against no obstacles a window: a direction, a box test's
    rotation and translation, which obstacles are beyond `far`; a mask of none."""
    return np.empty(3), np.empty((3, 3)), np.empty(3), np.zeros(no, np.bool_), np.zeros((0, 0), np.bool_)


@njit(**_CORE)
def _bounds(world, cover, ob, window, fine_below, want_units, pair, unit_d, unit_n, masked, mask, least, exact_below,
            coal, far, scratch):
    """:func:`group_bounds` (cover: the body's :data:`~ctroad.collision.structs.Cover`,
    ob: the obstacles' rows); with `masked`, only the pairs mask (S, n) holds are bounded
    (the others are inf, their units left as they are). scratch: :func:`_bounds_scratch`."""
    n, ns, no = world.shape[0], world.shape[1], ob.n
    shape_reach, sph_start, sph_count, sph_local = cover.shape_reach, cover.sph_start, cover.sph_count, cover.sph_local
    sph_r, shape_box, box_half = cover.sph_r, cover.shape_box, cover.box_half
    nko = sph_local.shape[0] * no   # the boxes' units follow the spheres'

    nrm, cm, t, beyond, _ = scratch
    near = 0
    cull = far < np.inf and not want_units and not masked
    for c in range(n):
        row0 = _row0(window, c, no)
        low = np.inf
        if cull:
            _beyond(world[c], shape_reach, ob, row0, far, beyond)
        for s in range(ns):
            m = world[c, s]
            b = shape_box[s]
            for o in range(no):
                if masked and not mask[s, o]:
                    pair[c, s, o] = np.inf   # a pair never checked
                    coal[c, s, o] = False
                    continue
                if cull and beyond[o]:
                    pair[c, s, o] = far
                    low = min(low, far)
                    coal[c, s, o] = False
                    continue
                r = row0 + o
                if want_units:
                    coarse = _point_obstacle(m[0, 3], m[1, 3], m[2, 3], r, ob, nrm) - shape_reach[s]
                else:
                    coarse = _point_distance(m[0, 3], m[1, 3], m[2, 3], r, ob) - shape_reach[s]
                if coarse >= fine_below:
                    pair[c, s, o] = coarse
                    low = min(low, coarse)
                    ask = coarse < exact_below
                    coal[c, s, o] = ask
                    near += ask
                    if want_units:
                        for k in range(sph_start[s], sph_start[s] + sph_count[s]):
                            u = k * no + o
                            unit_d[c, u] = coarse
                            unit_n[c, u, 0], unit_n[c, u, 1], unit_n[c, u, 2] = nrm[0], nrm[1], nrm[2]
                        if b >= 0:
                            u = nko + b * no + o
                            unit_d[c, u] = coarse
                            unit_n[c, u, 0], unit_n[c, u, 1], unit_n[c, u, 2] = nrm[0], nrm[1], nrm[2]
                    continue
                best = np.inf
                exact = False   # a box's distance made exact below
                for k in range(sph_start[s], sph_start[s] + sph_count[s]):
                    lx, ly, lz = sph_local[k, 0], sph_local[k, 1], sph_local[k, 2]
                    px = m[0, 0] * lx + m[0, 1] * ly + m[0, 2] * lz + m[0, 3]
                    py = m[1, 0] * lx + m[1, 1] * ly + m[1, 2] * lz + m[1, 3]
                    pz = m[2, 0] * lx + m[2, 1] * ly + m[2, 2] * lz + m[2, 3]
                    if not want_units:
                        best = min(best, _point_distance(px, py, pz, r, ob) - sph_r[k])
                        continue
                    d = _point_obstacle(px, py, pz, r, ob, nrm) - sph_r[k]
                    best = min(best, d)
                    u = k * no + o
                    unit_d[c, u] = d
                    if d > 0.0:
                        unit_n[c, u, 0], unit_n[c, u, 1], unit_n[c, u, 2] = nrm[0], nrm[1], nrm[2]
                    else:
                        unit_n[c, u, 0] = unit_n[c, u, 1] = unit_n[c, u, 2] = 0.0
                if b >= 0:
                    hax, hay, haz = box_half[b, 0], box_half[b, 1], box_half[b, 2]
                    if ob.kind[r] == CAPSULE or ob.kind[r] == SPHERE:
                        # the obstacle's chain of spheres against the box, roles reversed;
                        # one sphere's plane does not separate the others: no direction
                        d = np.inf
                        for e in range(ob.chain_start[r], ob.chain_start[r] + ob.chain_len[r]):
                            d = min(d, _point_box_frame(ob.chain_centre[e, 0], ob.chain_centre[e, 1],
                                                        ob.chain_centre[e, 2], m, hax, hay, haz) - ob.chain_r[e])
                        nrm[0] = nrm[1] = nrm[2] = 0.0
                    else:
                        d = _box_box(m, hax, hay, haz, r, ob, cm, t, nrm)
                        if not want_units and ob.kind[r] == BOX and d < exact_below:
                            # Near contact: apart, the exact distance; else the two overlap
                            # (the test is exact for two boxes), a collision however deep.
                            # Either way coal is not asked.
                            if d > 0.0:
                                d = box_distance(m, hax, hay, haz, r, ob, d)
                            exact = True
                    best = min(best, d)
                    if want_units:
                        u = nko + b * no + o
                        unit_d[c, u] = d
                        unit_n[c, u, 0], unit_n[c, u, 1], unit_n[c, u, 2] = nrm[0], nrm[1], nrm[2]
                ask = best < exact_below and not exact
                if ask and b < 0 and not want_units and ob.kind[r] != MESH:
                    # A capsule (or sphere) near contact: its gap, exact to ~1e-8 m where
                    # the two are apart, is its distance; where it finds them not apart,
                    # they touch or overlap, a collision however deep. Either way coal is
                    # not asked (a query that keeps directions takes coal's, with its
                    # normal).
                    k0 = sph_start[s]
                    gap = capsule_gap(m, sph_local[k0, 2], sph_local[k0 + sph_count[s] - 1, 2], cover.sph_inner[k0],
                                      r, ob, nrm)
                    best = max(best, gap)
                    ask = False
                pair[c, s, o] = best
                low = min(low, best)
                coal[c, s, o] = ask
                near += ask
        least[c] = low
    return near


@njit(**_OPTS)
def group_bounds(world, body, obstacles, window, fine_below, want_units, pair, unit_d, unit_n, least, exact_below,
                 coal, far):
    """Lower bounds of the distances of N configurations' shapes from n obstacles.

    world (N, S, 4, 4): the shapes of `body` (a
    :class:`~ctroad.collision.structs.BodyArrays`) posed; `obstacles` an
    :class:`~ctroad.collision.structs.ObstacleArrays`, configuration c against its
    window window[c] (empty: window 0).

    Each pair is first bounded with the shape's enclosing sphere; only a pair nearer
    than `fine_below` is bounded with the cover (or the separating-axis test of a box).
    Writes pair (N, S, n) and, with want_units, each unit's bound and direction, unit_d
    (N, U) and unit_n (N, U, 3), U = (K + B) n: cover sphere k against obstacle o at
    k n + o, then body box b at K n + b n + o (:meth:`Body.unit_pairs`' order; a pair
    left at its coarse bound gives that bound to each of its units: the enclosing
    sphere's plane separates every part of the shape). least (N,): each configuration's least
    pair. Without units, a pair below `exact_below` is made exact here where it can be:
    a capsule's or sphere's by its gap (:func:`capsule_gap`), a box's against a box by
    :func:`box_distance`; where these find the two touching or overlapping, it is a
    collision, whatever its depth. The others (a box against a cylinder or capsule, a
    mesh, and every near pair where units are asked for) are coal's: coal (N, S, n)
    holds those a caller asks coal for. Returns how many they are: none, and the least
    are the clearances, with no pass over the pairs in numpy.

    far (inf: none): without units, a bound the caller reads no further than (the
    checker's cap). Every pair with an obstacle whose enclosing sphere is `far` or more
    from a sphere holding all of a configuration's shapes is bounded by `far` alone, one
    distance for all the shapes (:func:`_beyond`): a query over a whole scene bounds
    most pairs so."""
    ob = obstacles_of(obstacles)
    scratch = _bounds_scratch(ob.n)
    return _bounds(world, body_of(body)[1], ob, window, fine_below, want_units, pair, unit_d, unit_n, False,
                   scratch[4], least, exact_below, coal, far, scratch)


@njit(**_OPTS)
def env_bounds(q, base, body, obstacles, window, fine_below, want_units, world, pair, unit_d, unit_n, least,
               exact_below, coal, far):
    """The body posed (:func:`ctroad.avatar.chain.fk_core`) then :func:`group_bounds` in
    one call, a query's: N configurations q (N, D) on base frames (N, 4, 4) -> their
    shapes' transforms world (N, S, 4, 4), the pairs' bounds pair (N, S, n), with
    want_units the units' (unit_d, unit_n as group_bounds writes them), and each
    configuration's least (N,). Returns how many pairs coal is asked for (marked in coal
    (N, S, n))."""
    fk, cover = body_of(body)
    fk_core(q, base, fk, world, fk_scratch(fk.parent.shape[0]))
    ob = obstacles_of(obstacles)
    scratch = _bounds_scratch(ob.n)
    return _bounds(world, cover, ob, window, fine_below, want_units, pair, unit_d, unit_n, False, scratch[4], least,
                   exact_below, coal, far, scratch)


@njit(**_INLINE)
def _interval_safe(da, na, db, nb, tx, ty, tz, rot, scale, unit_pair, fa, fb):
    """One interval of :func:`intervals_safe`: rows da, db (U,) and na, nb (U, 3) of
    its ends, the whole motion's translation t and rotation bounds rot (U,), `scale` the
    interval's share of the motion. fa, fb (n_pairs,) scratch."""
    tx, ty, tz = tx * scale, ty * scale, tz * scale
    shift = np.sqrt(tx * tx + ty * ty + tz * tz)
    fa[:] = np.inf
    fb[:] = np.inf
    for k in range(da.shape[0]):
        p = unit_pair[k]
        r = rot[k] * scale
        for side in range(2):
            if side == 0:
                d, x, y, z, sgn = da[k], na[k, 0], na[k, 1], na[k, 2], 1.0
            else:
                d, x, y, z, sgn = db[k], nb[k, 0], nb[k, 1], nb[k, 2], -1.0
            if d <= 0.0:
                return False
            if x == 0.0 and y == 0.0 and z == 0.0:
                kk = r + shift
            else:
                kk = r - sgn * (tx * x + ty * y + tz * z)
            if kk > 0.0:
                f = d / kk
                if side == 0:
                    if f < fa[p]:
                        fa[p] = f
                elif f < fb[p]:
                    fb[p] = f
    for p in range(fa.shape[0]):
        if fa[p] + fb[p] <= 1.0:
            return False
    return True


@njit(**_OPTS)
def intervals_safe(da, na, db, nb, tx, ty, tz, rot, unit_pair, n_pairs, out):
    """For M motions between two ends a and b (every point of the body moving by t plus
    at most `rot` of rotation): can no (shape, obstacle) pair meet?

    da, db (M, U): each end's unit bounds; na, nb (M, U, 3): their directions (from
    the obstacle to the body part; zero: none); rot (M, U): how far the rotations move
    each unit's points at most; unit_pair (U,) in 0..n_pairs. Seen from end a a pair
    is certainly apart for the fraction min over its units of d / k of the motion,
    k = rot - t·n (rot + |t| without a direction); from end b, k = rot + t·n; the two
    fractions must add up to more than 1. out (M,) bool."""
    _intervals_safe(da, na, db, nb, tx, ty, tz, rot, unit_pair, out, np.empty(n_pairs), np.empty(n_pairs))


@njit(**_CORE)
def _intervals_safe(da, na, db, nb, tx, ty, tz, rot, unit_pair, out, fa, fb):
    """:func:`intervals_safe` (fa, fb (n_pairs,) scratch)."""
    for i in range(da.shape[0]):
        out[i] = _interval_safe(da[i], na[i], db[i], nb[i], tx[i], ty[i], tz[i], rot[i], 1.0, unit_pair, fa, fb)


# -- the motion check's bisection, whole ------------------------------------------------------

CERTIFIED, REFUSED, UNDECIDED, COLLIDES = 1, 0, 2, 3


@njit(**_INLINE)
def _copy_units(d, n, d_out, n_out):
    """A row of units' bounds d (U,) and directions n (U, 3) into d_out, n_out, element by
    element (an array assigned whole is copied through a temporary, which a core cannot
    allocate)."""
    for k in range(d.shape[0]):
        d_out[k] = d[k]
        n_out[k, 0], n_out[k, 1], n_out[k, 2] = n[k, 0], n[k, 1], n[k, 2]


@njit(**_INLINE)
def _copy_frame(a, out):
    """A (4, 4) transform into out, element by element (as :func:`_copy_units`)."""
    for i in range(4):
        for j in range(4):
            out[i, j] = a[i, j]


@njit(**_OPTS)
def certify_motions(qa, qb, depth, window, parents, tx, ty, tz, rot, da, na, db, nb, unit_pair, n_pairs, max_depth,
                    chain, has_chain, body, obstacles, fine_below, status, midpoints, gapped):
    """The exact motion check of :class:`ctroad.planning.context.SegmentContext` for M
    motions of a group, bisection and all, with the kernels' bounds at the midpoints (no
    coal).

    Motion i goes from the group's values qa[i] at key frame depth[i]-1 to qb[i] at
    depth[i], the frames above the group interpolated linearly between rows of
    `parents` (n+1, D) as playback does; its midpoints are bounded against window
    window[i] of `obstacles` (empty: window 0; where obstacles move, the window of the
    key frame the motion goes into); t (the root's translation) and rot (M, U) (each
    unit's rotation bound) as :func:`intervals_safe` takes them; da, na, db, nb the
    ends' units. Each interval not certified is halved, its midpoint's units bounded
    (:func:`group_bounds`), down to `max_depth` levels. chain: the joints to the group's
    base (an :class:`~ctroad.avatar.chain.FkArrays`; has_chain False: the base is the
    world); body: the group's (:class:`~ctroad.collision.structs.BodyArrays`).

    status (M,): CERTIFIED; REFUSED where an interval is still open at `max_depth`;
    COLLIDES where a midpoint certainly collides (the inner sphere of a capsule's cover
    sphere inside an obstacle other than a mesh, or a body box meeting a box: exact
    tests); UNDECIDED where a midpoint's bound is <= 0 without a certain collision: the
    caller asks coal (a capsule whose cover spheres the bounds put at <= 0 from an
    obstacle is first bounded by its gap from it, :func:`capsule_gap`).
    midpoints (M,): the configurations bounded (collision checks); gapped (M,): the
    (midpoint, shape, obstacle) pairs so bounded."""
    c_fk = fk_of(chain)
    b_fk, cover = body_of(body)
    ob = obstacles_of(obstacles)
    ns, no, u = b_fk.out_joint.shape[0], ob.n, da.shape[1]
    cap = max_depth + 3
    scratch = (np.empty((cap, u)), np.empty((cap, u, 3)), np.empty(cap), np.empty(cap), np.empty(cap, np.int64),
               np.empty(cap, np.int64), np.empty(cap, np.int64), np.empty(n_pairs), np.empty(n_pairs),
               np.empty((1, parents.shape[1])), np.empty((1, qa.shape[1])), np.empty((1, 4, 4)), np.empty((1, 4, 4)),
               np.empty((1, 1, 4, 4)), np.empty((1, ns, 4, 4)), np.empty((1, ns, no)), np.empty((1, ns, no), np.bool_),
               np.empty((1, u)), np.empty((1, u, 3)), np.empty(1), np.empty(3), fk_scratch(c_fk.parent.shape[0]),
               fk_scratch(b_fk.parent.shape[0]), _bounds_scratch(no), np.empty(1, np.int64))
    _certify_motions(qa, qb, depth, window, parents, tx, ty, tz, rot, da, na, db, nb, unit_pair, max_depth, c_fk,
                     has_chain, b_fk, cover, ob, fine_below, status, midpoints, gapped, scratch)


@njit(**_CORE)
def _certify_motions(qa, qb, depth, window, parents, tx, ty, tz, rot, da, na, db, nb, unit_pair, max_depth, c_fk,
                     has_chain, b_fk, cover, ob, fine_below, status, midpoints, gapped, scratch):
    """:func:`certify_motions`, its records read and its scratch arrays made there."""
    m = da.shape[0]
    ns, no = b_fk.out_joint.shape[0], ob.n
    sph_start, sph_count, sph_local, sph_inner = cover.sph_start, cover.sph_count, cover.sph_local, cover.sph_inner
    nk, nb_ = sph_local.shape[0], cover.box_half.shape[0]
    # Units rows: the motion's two ends, then one midpoint per level. Depth first, an
    # interval's right half is taken only once its left half's whole subtree is done, so
    # a new midpoint of level l may take the row of the last one of that level.
    (rows_d, rows_n, st_s0, st_s1, st_lv, st_a, st_b, fa, fb, pq, gq, ident, base, chain_out, world, pair, no_coal, ud,
     un, low, nrm, c_scratch, b_scratch, o_scratch, one) = scratch
    for a in range(4):
        for b in range(4):
            ident[0, a, b] = 1.0 if a == b else 0.0
    for i in range(m):
        d = depth[i]
        one[0] = window[i] if window.shape[0] else 0
        row0 = one[0] * no
        _copy_units(da[i], na[i], rows_d[0], rows_n[0])
        _copy_units(db[i], nb[i], rows_d[1], rows_n[1])
        st_s0[0], st_s1[0], st_lv[0], st_a[0], st_b[0] = 0.0, 1.0, 0, 0, 1
        top = 1
        verdict = CERTIFIED
        count = 0
        gaps = 0
        while top > 0 and verdict == CERTIFIED:
            top -= 1
            s0, s1, lv, ia, ib = st_s0[top], st_s1[top], st_lv[top], st_a[top], st_b[top]
            if _interval_safe(rows_d[ia], rows_n[ia], rows_d[ib], rows_n[ib], tx[i], ty[i], tz[i], rot[i],
                              s1 - s0, unit_pair, fa, fb):
                continue
            if lv == max_depth:
                verdict = REFUSED
                break
            sm = 0.5 * (s0 + s1)
            # the midpoint: the frames above the group, the group's values, its units
            for j in range(parents.shape[1]):
                pq[0, j] = (1.0 - sm) * parents[d - 1, j] + sm * parents[d, j]
            for j in range(qa.shape[1]):
                gq[0, j] = (1.0 - sm) * qa[i, j] + sm * qb[i, j]
            if has_chain:
                fk_core(pq, ident, c_fk, chain_out, c_scratch)
                _copy_frame(chain_out[0, 0], base[0])
            else:
                _copy_frame(ident[0], base[0])
            fk_core(gq, base, b_fk, world, b_scratch)
            _bounds(world, cover, ob, one, fine_below, True, pair, ud, un, False, o_scratch[4], low, 0.0, no_coal,
                    np.inf, o_scratch)
            count += 1
            lowest = low[0]
            if lowest <= 0.0:
                # A capsule's cover spheres reach past it: a pair they bound at <= 0 may
                # still be apart. Its exact gap (capsule_gap) then bounds all its units,
                # along one separating direction; only what is still <= 0 goes to coal.
                lowest = np.inf
                for s in range(ns):
                    for o in range(no):
                        p = pair[0, s, o]
                        if p <= 0.0 and cover.shape_box[s] < 0 and sph_count[s] > 0:
                            k0, k1 = sph_start[s], sph_start[s] + sph_count[s] - 1
                            gap = capsule_gap(world[0, s], sph_local[k0, 2], sph_local[k1, 2], sph_inner[k0],
                                              row0 + o, ob, nrm)
                            if gap > 0.0:
                                p = pair[0, s, o] = gap
                                gaps += 1
                                for k in range(k0, k1 + 1):
                                    c = k * no + o
                                    ud[0, c] = gap
                                    un[0, c, 0], un[0, c, 1], un[0, c, 2] = nrm[0], nrm[1], nrm[2]
                        lowest = min(lowest, p)
            if lowest <= 0.0:
                verdict = UNDECIDED
                for k in range(nk):
                    w = world[0, cover.sph_shape[k]]
                    lx, ly, lz = sph_local[k, 0], sph_local[k, 1], sph_local[k, 2]
                    px = w[0, 0] * lx + w[0, 1] * ly + w[0, 2] * lz + w[0, 3]
                    py = w[1, 0] * lx + w[1, 1] * ly + w[1, 2] * lz + w[1, 3]
                    pz = w[2, 0] * lx + w[2, 1] * ly + w[2, 2] * lz + w[2, 3]
                    for o in range(no):
                        if ob.kind[row0 + o] != MESH and _point_obstacle(px, py, pz, row0 + o, ob,
                                                                         nrm) - sph_inner[k] <= 0.0:
                            verdict = COLLIDES
                for b in range(nb_):
                    for o in range(no):
                        if ob.kind[row0 + o] == BOX and ud[0, nk * no + b * no + o] <= 0.0:
                            verdict = COLLIDES
                break
            r = 2 + lv
            _copy_units(ud[0], un[0], rows_d[r], rows_n[r])
            # both halves (the right one first, so the left is taken first: the order the
            # motion goes)
            st_s0[top], st_s1[top], st_lv[top], st_a[top], st_b[top] = sm, s1, lv + 1, r, ib
            top += 1
            st_s0[top], st_s1[top], st_lv[top], st_a[top], st_b[top] = s0, sm, lv + 1, ia, r
            top += 1
        status[i] = verdict
        midpoints[i] = count
        gapped[i] = gaps


# -- an arm against the avatar's own body -----------------------------------------------------

#: An empty window list: every configuration against window 0.
_WINDOW_0 = np.zeros(0, np.int64)


@njit(**_OPTS)
def own_bounds(q, w, chain, body, own, has_root, fine_below, exact_below, local, root, s_pair, r_pair, s_least,
               r_least, s_coal, r_coal):
    """An arm's N configurations against the avatar's own body, both checks in one call
    (a clearance query's, and each midpoint's of :func:`certify_self_motions`): the arm's
    shapes in its base's frame (local (N, S, 4, 4)) bounded against the torso, shoulders,
    neck and head (s_pair (N, S, T), inf where own.torso_mask leaves a pair out) and,
    with has_root, in the root joint's frame for the waist's values w (N, len(waist_cols))
    (root (N, S, 4, 4)) against the pelvis and the legs' boxes (r_pair (N, S, H),
    own.hips_mask). chain: the joints to the arm's base; body: the arm's; own: an
    :class:`~ctroad.collision.structs.OwnArrays`. s_least, r_least (N,): each
    configuration's least pair of each; s_coal, r_coal (as s_pair, r_pair): the pairs for
    coal (see :func:`group_bounds`). Returns how many they are. In numpy and Python, the
    two checks and the frames between cost ~0.1 ms of fixed cost a query."""
    c_fk = fk_of(chain)
    b_fk, cover = body_of(body)
    ow = own_of(own)
    return _own_bounds(q, w, c_fk, b_fk, cover, ow, has_root, fine_below, exact_below, local, root, s_pair, r_pair,
                       s_least, r_least, s_coal, r_coal,
                       _own_scratch(q.shape[0], ow.n_full, c_fk.parent.shape[0], b_fk.parent.shape[0], ow.torso.n,
                                    ow.hips.n))


@njit(**_INLINE)
def _own_scratch(n, n_full, n_chain, n_body, n_self, n_root):
    """:func:`_own_bounds`' scratch for n configurations: identities and base frames (n,
    4, 4), no units, a full configuration of zeros, the chain's frame, fk's for the
    chain and the arm, the bounds' against the own body's and the root's shapes."""
    return (np.empty((n, 4, 4)), np.empty((n, 4, 4)), np.empty((0, 0)), np.empty((0, 0, 3)), np.empty((1, n_full)),
            np.empty((1, 1, 4, 4)), fk_scratch(n_chain), fk_scratch(n_body), _bounds_scratch(n_self),
            _bounds_scratch(n_root))


@njit(**_CORE)
def _own_bounds(q, w, c_fk, b_fk, cover, own, has_root, fine_below, exact_below, local, root, s_pair, r_pair,
                s_least, r_least, s_coal, r_coal, scratch):
    """:func:`own_bounds` (scratch: :func:`_own_scratch` for at least q's configurations)."""
    n = q.shape[0]
    ident, base, e_d, e_n, pq, chain_out, c_scratch, b_scratch, s_scratch, r_scratch = scratch
    for c in range(n):
        for a in range(4):
            for b in range(4):
                ident[c, a, b] = 1.0 if a == b else 0.0
    fk_core(q, ident, b_fk, local, b_scratch)
    near = _bounds(local, cover, own.torso, _WINDOW_0, fine_below, False, s_pair, e_d, e_n, True, own.torso_mask,
                   s_least, exact_below, s_coal, np.inf, s_scratch)
    if not has_root:
        return near
    waist_cols = own.waist_cols
    for j in range(own.n_full):
        pq[0, j] = 0.0   # the root's own DOFs and the arms' at zero
    for c in range(n):
        for j in range(waist_cols.shape[0]):
            pq[0, waist_cols[j]] = w[c, j]
        fk_core(pq, ident[:1], c_fk, chain_out, c_scratch)
        _mul(own.inv_root, chain_out[0, 0], base[c])
    fk_core(q, base[:n], b_fk, root, b_scratch)
    return near + _bounds(root, cover, own.hips, _WINDOW_0, fine_below, False, r_pair, e_d, e_n, True, own.hips_mask,
                          r_least, exact_below, r_coal, np.inf, r_scratch)


@njit(**_INLINE)
def _own_least(s_pair, r_pair, has_root, out):
    """Per shape of one configuration's own-body bounds (s_pair, r_pair (1, S, O)): its
    least against the torso, shoulders, neck and head into out[0], against the pelvis
    and legs into out[1] (inf without)."""
    for s in range(s_pair.shape[1]):
        low = np.inf
        for o in range(s_pair.shape[2]):
            low = min(low, s_pair[0, s, o])
        out[0, s] = low
        low = np.inf
        if has_root:
            for o in range(r_pair.shape[2]):
                low = min(low, r_pair[0, s, o])
        out[1, s] = low


@njit(**_OPTS)
def certify_self_motions(qa, qb, wa, wb, ca, cb, bound, max_depth, chain, body, own, has_root, fine_below,
                         exact_below, status, midpoints):
    """The motion check of an arm against the avatar's own body, bisection and all
    (:meth:`ctroad.planning.context.SegmentContext._certify_self`), with the kernels'
    bounds at the midpoints (:func:`own_bounds`, whose records it takes).

    Motion i: the arm from qa[i] to qb[i] while the waist goes from wa[i] to wb[i]; the
    ends' clearances ca, cb (the least of all pairs). bound (M, 2, S): how far each of
    the arm's shapes moves over the whole motion relative to the torso, shoulders, neck
    and head ([i, 0]: by the arm's own DOFs) and relative to the pelvis and legs ([i, 1]:
    by the waist's too). Each shape is certified on its own, by its own clearances and
    its own bound: an upper arm by the torso moves a third as far as the hand, and the
    torso not at all when the waist turns. An interval is certified when, for every
    shape and both parts of the body, its ends' clearances add up to more than the
    interval's share of the bound (at the motion's ends, the end's clearance stands for
    every shape's); else it is halved, down to `max_depth` levels. A midpoint's
    clearances: the arm against the torso, shoulders, neck and head in its base's frame,
    and, with has_root, against the pelvis and the legs' boxes in the root joint's frame;
    pairs below `exact_below` exact where the kernels make them so.

    status (M,): CERTIFIED, or UNDECIDED where a midpoint's bound is <= 0 or an interval
    is open at `max_depth` (the caller decides those with coal). midpoints (M,): the
    configurations bounded."""
    c_fk = fk_of(chain)
    b_fk, cover = body_of(body)
    ow = own_of(own)
    ns, cap = b_fk.out_joint.shape[0], max_depth + 3
    nt, nh = ow.torso.n, ow.hips.n
    # per stacked interval: its two ends' clearances (st_c), per part of the body and shape
    scratch = (np.empty(cap), np.empty(cap), np.empty((cap, 2, 2, ns)), np.empty(cap, np.int64), np.empty((2, ns)),
               np.empty((1, qa.shape[1])), np.empty((1, ow.waist_cols.shape[0])), np.empty((1, ns, 4, 4)),
               np.empty((1, ns, 4, 4)), np.empty((1, ns, nt)), np.empty((1, ns, nh)), np.empty(1), np.empty(1),
               np.empty((1, ns, nt), np.bool_), np.empty((1, ns, nh), np.bool_),
               _own_scratch(1, ow.n_full, c_fk.parent.shape[0], b_fk.parent.shape[0], nt, nh))
    _certify_self_motions(qa, qb, wa, wb, ca, cb, bound, max_depth, c_fk, b_fk, cover, ow, has_root, fine_below,
                          exact_below, status, midpoints, scratch)


@njit(**_CORE)
def _certify_self_motions(qa, qb, wa, wb, ca, cb, bound, max_depth, c_fk, b_fk, cover, own, has_root, fine_below,
                          exact_below, status, midpoints, scratch):
    """:func:`certify_self_motions`, its records read and its scratch arrays made there."""
    m = qa.shape[0]
    ns = b_fk.out_joint.shape[0]
    (st_s0, st_s1, st_c, st_lv, mid, gq, wq, local, root, s_pair, r_pair, s_least, r_least, s_coal, r_coal,
     own_scratch) = scratch
    for i in range(m):
        # the ends: their clearances (the least of all pairs, exact) hold for every shape
        for part in range(2):
            for s in range(ns):
                st_c[0, 0, part, s], st_c[0, 1, part, s] = ca[i], cb[i]
        st_s0[0], st_s1[0], st_lv[0] = 0.0, 1.0, 0
        top = 1
        verdict = CERTIFIED
        count = 0
        while top > 0:
            top -= 1
            s0, s1, lv = st_s0[top], st_s1[top], st_lv[top]
            share = s1 - s0
            open_ = False
            for part in range(2 if has_root else 1):
                for s in range(ns):
                    c0, c1 = st_c[top, 0, part, s], st_c[top, 1, part, s]
                    if not (c0 > 0.0 and c1 > 0.0 and c0 + c1 > bound[i, part, s] * share):
                        open_ = True
            if not open_:
                continue
            if lv == max_depth:
                verdict = UNDECIDED
                break
            sm = 0.5 * (s0 + s1)
            for j in range(qa.shape[1]):
                gq[0, j] = (1.0 - sm) * qa[i, j] + sm * qb[i, j]
            for j in range(own.waist_cols.shape[0]):
                wq[0, j] = (1.0 - sm) * wa[i, j] + sm * wb[i, j]
            # the midpoint against the own body: both checks, as a clearance query makes them
            _own_bounds(gq, wq, c_fk, b_fk, cover, own, has_root, fine_below, exact_below, local, root, s_pair,
                        r_pair, s_least, r_least, s_coal, r_coal, own_scratch)
            cm = min(s_least[0], r_least[0]) if has_root else s_least[0]
            count += 1
            if cm <= 0.0:
                verdict = UNDECIDED
                break
            _own_least(s_pair, r_pair, has_root, mid)
            # both halves, the left one popped first; the stacked ends are copied before
            # this slot (the popped interval's) is written over
            for part in range(2):
                for s in range(ns):
                    a, b = st_c[top, 0, part, s], st_c[top, 1, part, s]
                    st_c[top + 1, 0, part, s], st_c[top + 1, 1, part, s] = a, mid[part, s]
                    st_c[top, 0, part, s], st_c[top, 1, part, s] = mid[part, s], b
            st_s0[top], st_s1[top], st_lv[top] = sm, s1, lv + 1
            st_s0[top + 1], st_s1[top + 1], st_lv[top + 1] = s0, sm, lv + 1
            top += 2
        status[i] = verdict
        midpoints[i] = count
