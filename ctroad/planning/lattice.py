"""The global planner's lattice, compiled: the cheapest lateral profile along the lane
by dynamic programming, station by station (:meth:`GlobalPlanner._lane`).

A cell is a lateral offset at a station; the root may move at most `step` cells
sideways from one station to the next, each cell sideways costing `dl`, and every
cell costs its distance from the offset the lane's cost is least at (`keep`) times
`ds`. The same operations in the same order as numpy's rolls and masks gave (the
same plans, bit for bit), without numpy's per-call cost: ~60 calls a station, a
few hundred stations a call where things move.
"""
from __future__ import annotations

import numpy as np
from numba import njit

_OPTS = dict(cache=True, nogil=True, error_model="numpy")


@njit(**_OPTS)
def first_row(free, lateral, l0, keep, ds, max_slope, out):
    """The first station's costs (L,): the cells within one step of l0 that are free,
    at their distance from `keep` times ds plus their distance from l0."""
    reach = max_slope * ds + 1e-9
    for j in range(lateral.shape[0]):
        cost = 0.0 if abs(lateral[j] - l0) <= reach else np.inf
        out[j] = cost + abs(lateral[j] - keep) * ds + abs(lateral[j] - l0) if free[j] else np.inf


@njit(**_OPTS)
def next_row(cost, free, lateral, keep, ds, dl, step, out, arg):
    """One station's costs (out (L,)) from the station before's (cost (L,)): each free
    cell's cheapest way from a cell within `step` of it, and that cell (arg (L,); 0 where
    none is finite)."""
    n = lateral.shape[0]
    for j in range(n):
        best = np.inf
        came = 0
        for shift in range(-step, step + 1):
            i = j - shift
            prev = cost[i] if 0 <= i < n else np.inf
            cand = prev + abs(shift) * dl
            if cand < best:
                best = cand
                came = i
        arg[j] = came
        out[j] = best + abs(lateral[j] - keep) * ds if free[j] else np.inf


@njit(**_OPTS)
def whole_lattice(rows, lateral, l0, keep, ds, dl, max_slope, step, back, cost):
    """Every station of a lattice whose free cells are all known (rows (S, L)): back
    (S, L) each cell's way in, cost (L,) the last station's costs. Returns the number of
    stations reached (S, or k-1 where station k had no free way in)."""
    n_st, n = rows.shape[0], lateral.shape[0]
    new = np.empty(n)
    arg = np.empty(n, np.int64)
    for k in range(n_st):
        if k == 0:
            first_row(rows[0], lateral, l0, keep, ds, max_slope, new)
            for j in range(n):
                back[0, j] = -1
        else:
            next_row(cost, rows[k], lateral, keep, ds, dl, step, new, arg)
            for j in range(n):
                back[k, j] = arg[j]
        finite = False
        for j in range(n):
            if new[j] < np.inf:
                finite = True
        if not finite:
            return k
        for j in range(n):
            cost[j] = new[j]
    return n_st
