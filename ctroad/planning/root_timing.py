"""The root's path timed at walking speed, compiled.

A root plan turns the lateral profile it chose (one offset per station along the lane)
into poses at the key frames' arc lengths: the path's length piece by piece, the poses
interpolated at the arcs walked, and the heading along the path smoothed over about
half a metre. In numpy that was some twenty calls on arrays of ~30 elements, ~0.2 ms
of every planning call (a fifth of the root's time); compiled, a few microseconds.
"""
from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def _interp(x, xp, fp):
    """np.interp for one x (xp increasing): clamped at both ends, linear between."""
    n = xp.shape[0]
    if x <= xp[0]:
        return fp[0]
    if x >= xp[n - 1]:
        return fp[n - 1]
    lo, hi = 0, n - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    return fp[lo] + (fp[hi] - fp[lo]) / (xp[hi] - xp[lo]) * (x - xp[lo])


@njit(cache=True, nogil=True, error_model="numpy")
def time_profile(pts, profile, along, lane_yaw, arc, sign, width, facing, start, poses):
    """pts (m, 2) the path's points at stations `along` (m,) (the start's first), their
    lateral offsets `profile` (m,) and the lane's headings there `lane_yaw` (m,); arc
    (n,) the arc lengths walked at the key frames; width: the heading's smoothing
    half-width in stations; facing: how far the root turns from the lane's heading to
    the path's (1: all the way, 0: it faces along the lane). Writes poses (n, 3) (x, z, yaw; the first is `start`) and
    returns False where the path is shorter than the last arc."""
    m = pts.shape[0]
    s = np.empty(m)
    s[0] = 0.0
    for i in range(1, m):
        dx, dz = pts[i, 0] - pts[i - 1, 0], pts[i, 1] - pts[i - 1, 1]
        s[i] = s[i - 1] + np.sqrt(dx * dx + dz * dz)
    if arc[arc.shape[0] - 1] > s[m - 1] + 1e-9:
        return False
    # the lateral slope along the lane (np.gradient's: central differences inside,
    # one-sided at the ends), by station distance from the start
    x = np.empty(m)
    for i in range(m):
        x[i] = abs(along[i] - along[0])
    slope = np.empty(m)
    for i in range(1, m - 1):
        h1, h2 = x[i] - x[i - 1], x[i + 1] - x[i]
        slope[i] = (-h2 / (h1 * (h1 + h2)) * profile[i - 1] + (h2 - h1) / (h1 * h2) * profile[i]
                    + h1 / (h2 * (h1 + h2)) * profile[i + 1])
    slope[0] = (profile[1] - profile[0]) / (x[1] - x[0])
    slope[m - 1] = (profile[m - 1] - profile[m - 2]) / (x[m - 1] - x[m - 2])
    # smoothed by a moving average over 2 * width + 1 stations, the ends held
    yaw_path = np.empty(m)
    k = 2 * width + 1
    for i in range(m):
        total = 0.0
        for j in range(i - width, i + width + 1):
            total += slope[min(max(j, 0), m - 1)]
        yaw_path[i] = lane_yaw[i] + facing * sign * np.arctan(total / k)
    px, pz = pts[:, 0].copy(), pts[:, 1].copy()
    for i in range(arc.shape[0]):
        poses[i, 0] = _interp(arc[i], s, px)
        poses[i, 1] = _interp(arc[i], s, pz)
        poses[i, 2] = _interp(arc[i], s, yaw_path)
    poses[0, 0], poses[0, 1], poses[0, 2] = start[0], start[1], start[2]
    return True
