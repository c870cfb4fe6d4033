"""Compiled kernels for other avatars' bodies as moving obstacles
(:mod:`ctroad.collision.swept`): a track's body parts swept over intervals of time
into boxes, and the boxes of the intervals a window of time meets merged into one box
per part.

A box is (centre (3,), axes (3, 3): its columns, half (3,)), as the bounds kernels take
an obstacle's box form (:mod:`ctroad.collision.kernels`).
"""
from __future__ import annotations

import numpy as np
from numba import njit

_OPTS = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_OPTS)
def sweep_intervals(poses, half, subs, centre, axes, out_half):
    """Boxes that hold each part over each sub-interval of each interval.

    poses (I, S+1, P, 4, 4): each interval's S+1 evenly spaced instants (both ends
    included) of each part's pose; half (P, 3): the parts' half extents; `subs`
    sub-intervals an interval (S a multiple of it). Writes, for sub-interval u of
    interval i (row i * subs + u), each part's box: in the axes of its pose at the
    sub-interval's middle instant, the box around its corners at every instant of the
    sub-interval, grown by the most a corner strays from the chord between two
    instants (``rho (1 - cos(dtheta / 2))`` for a turn of dtheta, rho the corners'
    radius): centre (I subs, P, 3), axes (I subs, P, 3, 3), out_half (I subs, P, 3)."""
    n_int, n_inst, n_part = poses.shape[0], poses.shape[1], poses.shape[2]
    steps = (n_inst - 1) // subs
    for i in range(n_int):
        for u in range(subs):
            k0 = u * steps
            mid = k0 + steps // 2
            row = i * subs + u
            for p in range(n_part):
                m = poses[i, mid, p]
                hx, hy, hz = half[p, 0], half[p, 1], half[p, 2]
                rho = np.sqrt(hx * hx + hy * hy + hz * hz)
                lo0 = lo1 = lo2 = np.inf
                hi0 = hi1 = hi2 = -np.inf
                turn = 0.0
                for k in range(k0, k0 + steps + 1):
                    a = poses[i, k, p]
                    # the pose's origin and axes in the middle pose's frame
                    dx, dy, dz = a[0, 3] - m[0, 3], a[1, 3] - m[1, 3], a[2, 3] - m[2, 3]
                    for c in range(8):
                        sx = hx if c & 1 else -hx
                        sy = hy if c & 2 else -hy
                        sz = hz if c & 4 else -hz
                        wx = a[0, 0] * sx + a[0, 1] * sy + a[0, 2] * sz + dx
                        wy = a[1, 0] * sx + a[1, 1] * sy + a[1, 2] * sz + dy
                        wz = a[2, 0] * sx + a[2, 1] * sy + a[2, 2] * sz + dz
                        l0 = m[0, 0] * wx + m[1, 0] * wy + m[2, 0] * wz
                        l1 = m[0, 1] * wx + m[1, 1] * wy + m[2, 1] * wz
                        l2 = m[0, 2] * wx + m[1, 2] * wy + m[2, 2] * wz
                        lo0, hi0 = min(lo0, l0), max(hi0, l0)
                        lo1, hi1 = min(lo1, l1), max(hi1, l1)
                        lo2, hi2 = min(lo2, l2), max(hi2, l2)
                    if k > k0:
                        b = poses[i, k - 1, p]
                        tr = 0.0
                        for r in range(3):
                            for s in range(3):
                                tr += b[s, r] * a[s, r]
                        cos_turn = min(max(0.5 * (tr - 1.0), -1.0), 1.0)
                        # 1 - cos(theta / 2), with cos(theta / 2) = sqrt((1 + cos theta) / 2)
                        turn = max(turn, 1.0 - np.sqrt(0.5 * (1.0 + cos_turn)))
                stray = rho * turn
                cx, cy, cz = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)
                for r in range(3):
                    centre[row, p, r] = m[r, 3] + m[r, 0] * cx + m[r, 1] * cy + m[r, 2] * cz
                    for s in range(3):
                        axes[row, p, r, s] = m[r, s]
                out_half[row, p, 0] = max(0.5 * (hi0 - lo0), hx) + stray
                out_half[row, p, 1] = max(0.5 * (hi1 - lo1), hy) + stray
                out_half[row, p, 2] = max(0.5 * (hi2 - lo2), hz) + stray


@njit(**_OPTS)
def merge_windows(t0, t1, centre, axes, half, windows, out_centre, out_axes, out_half, out_lohi):
    """Each window's box per part: the box, in the axes of the sub-interval the window's
    middle falls in, around the boxes of every sub-interval the window meets.

    t0, t1 (R,): the sub-intervals' times (the first may start at -inf, the last end at
    inf: the track holds its first and last poses there), increasing and contiguous;
    centre (R, P, 3), axes (R, P, 3, 3), half (R, P, 3): their boxes; windows (W, 2):
    [a, b] each (a == b: an instant). Writes out_centre (W, P, 3), out_axes (W, P, 3, 3),
    out_half (W, P, 3), and out_lohi (W, 2, 3): the axis-aligned box around all of a
    window's parts."""
    n_rows, n_part = t0.shape[0], centre.shape[1]
    for w in range(windows.shape[0]):
        a, b = windows[w, 0], windows[w, 1]
        first, last = -1, -1
        for r in range(n_rows):
            meets = (t0[r] < b and t1[r] > a) if b > a else (t0[r] <= a <= t1[r])
            if meets:
                if first < 0:
                    first = r
                last = r
        if first < 0:   # (cannot happen with holds at both ends; the nearest end, then)
            first = last = 0 if a < t0[0] else n_rows - 1
        mid = 0.5 * (a + b)
        ref = first
        for r in range(first, last + 1):
            if t0[r] <= mid <= t1[r]:
                ref = r
                break
        lx = ly = lz = np.inf
        ux = uy = uz = -np.inf
        for p in range(n_part):
            m = axes[ref, p]
            ox, oy, oz = centre[ref, p, 0], centre[ref, p, 1], centre[ref, p, 2]
            if first == last:
                for r in range(3):
                    out_centre[w, p, r] = centre[first, p, r]
                    out_half[w, p, r] = half[first, p, r]
                    for s in range(3):
                        out_axes[w, p, r, s] = axes[first, p, r, s]
            else:
                lo0 = lo1 = lo2 = np.inf
                hi0 = hi1 = hi2 = -np.inf
                for r in range(first, last + 1):
                    e = axes[r, p]
                    hx, hy, hz = half[r, p, 0], half[r, p, 1], half[r, p, 2]
                    dx, dy, dz = centre[r, p, 0] - ox, centre[r, p, 1] - oy, centre[r, p, 2] - oz
                    # the box's centre and its extent along each reference axis
                    for k in range(3):
                        along = m[0, k] * dx + m[1, k] * dy + m[2, k] * dz
                        reach = (abs(m[0, k] * e[0, 0] + m[1, k] * e[1, 0] + m[2, k] * e[2, 0]) * hx
                                 + abs(m[0, k] * e[0, 1] + m[1, k] * e[1, 1] + m[2, k] * e[2, 1]) * hy
                                 + abs(m[0, k] * e[0, 2] + m[1, k] * e[1, 2] + m[2, k] * e[2, 2]) * hz)
                        if k == 0:
                            lo0, hi0 = min(lo0, along - reach), max(hi0, along + reach)
                        elif k == 1:
                            lo1, hi1 = min(lo1, along - reach), max(hi1, along + reach)
                        else:
                            lo2, hi2 = min(lo2, along - reach), max(hi2, along + reach)
                cx, cy, cz = 0.5 * (lo0 + hi0), 0.5 * (lo1 + hi1), 0.5 * (lo2 + hi2)
                for r in range(3):
                    out_centre[w, p, r] = centre[ref, p, r] + m[r, 0] * cx + m[r, 1] * cy + m[r, 2] * cz
                    for s in range(3):
                        out_axes[w, p, r, s] = m[r, s]
                out_half[w, p, 0] = 0.5 * (hi0 - lo0)
                out_half[w, p, 1] = 0.5 * (hi1 - lo1)
                out_half[w, p, 2] = 0.5 * (hi2 - lo2)
            # the part's axis-aligned extent
            for r in range(3):
                ext = (abs(out_axes[w, p, r, 0]) * out_half[w, p, 0] + abs(out_axes[w, p, r, 1]) * out_half[w, p, 1]
                       + abs(out_axes[w, p, r, 2]) * out_half[w, p, 2])
                c = out_centre[w, p, r]
                if r == 0:
                    lx, ux = min(lx, c - ext), max(ux, c + ext)
                elif r == 1:
                    ly, uy = min(ly, c - ext), max(uy, c + ext)
                else:
                    lz, uz = min(lz, c - ext), max(uz, c + ext)
        out_lohi[w, 0, 0], out_lohi[w, 0, 1], out_lohi[w, 0, 2] = lx, ly, lz
        out_lohi[w, 1, 0], out_lohi[w, 1, 1], out_lohi[w, 1, 2] = ux, uy, uz
