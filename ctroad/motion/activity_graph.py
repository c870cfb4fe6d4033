"""Activity graphs (the paper's section 4.1), with Enhance and a bounded size.

``G_x = (V_x, E_x)``: the vertices are configurations interpolated from clips
(``k`` per clip, pooled when several clips are merged), and an edge joins every
pair closer than ``r`` (Euclidean distance over the group's DOFs, radians).

The search adds vertices at run time (the paper's *Enhance*). The paper lets the
graph grow for ever; here vertices added at run time are kept up to
``max_added``, then the oldest added one is forgotten (the clip vertices never
are), so memory and neighbour counts stay bounded over a long walk.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from ctroad.motion.clips import Clip


class ActivityGraph:
    def __init__(self, configs: np.ndarray, r: float, *, max_added: int = 400):
        configs = np.atleast_2d(np.asarray(configs, dtype=float))
        # Pool identical configurations (clips often share their first key).
        _, first = np.unique(np.round(configs, 9), axis=0, return_index=True)
        configs = configs[np.sort(first)]
        self.r = float(r)
        self.max_added = int(max_added)
        self.dof = configs.shape[1]
        self.n_base = len(configs)
        self._v = configs.copy()
        self._alive = np.ones(len(configs), bool)
        d = np.linalg.norm(configs[:, None, :] - configs[None, :, :], axis=-1)
        close = (d < self.r) & ~np.eye(len(configs), dtype=bool)
        self._adj: list[set[int]] = [set(np.nonzero(row)[0].tolist()) for row in close]
        self._sorted: dict[int, list[int]] = {}   # neighbours in order, kept until they change
        self._added: deque[int] = deque()
        self._free: list[int] = []
        # Slots forgotten during a search call are reused only after it (settle()),
        # so a vertex id the caller still holds never changes meaning mid-call.
        self._pending_free: list[int] = []
        self.total_added = 0
        self.total_forgotten = 0
        # The live vertices by value: a call's start is most often one of them (the last
        # answer's key frame), found so without a distance to every vertex.
        self._by_value: dict[bytes, set[int]] = {}
        for i, q in enumerate(self._v):
            self._by_value.setdefault(_value_key(q), set()).add(i)

    @classmethod
    def from_clips(cls, clips: list[Clip], k: int, r: float, **kw) -> "ActivityGraph":
        if not clips:
            raise ValueError("an activity graph needs at least one clip")
        return cls(np.concatenate([c.interpolate(k) for c in clips]), r, **kw)

    # -- read ------------------------------------------------------------------------
    @property
    def size(self) -> int:
        return int(self._alive.sum())

    @property
    def n_edges(self) -> int:
        return sum(len(a) for i, a in enumerate(self._adj) if self._alive[i]) // 2

    def vertex(self, i: int) -> np.ndarray:
        return self._v[i]

    def vertex_rows(self, ids: list[int]) -> np.ndarray:
        """The configurations of vertices `ids`: (len(ids), dof), a copy."""
        return self._v[ids]

    def vertices(self) -> tuple[np.ndarray, np.ndarray]:
        """(indices (m,), configs (m, dof)) of the live vertices."""
        idx = np.nonzero(self._alive)[0]
        return idx, self._v[idx]

    def neighbors(self, i: int) -> list[int]:
        """Vertex i's neighbours, in increasing order (do not modify the list)."""
        got = self._sorted.get(i)
        if got is None:
            got = self._sorted[i] = sorted(self._adj[i])
        return got

    def within(self, q: np.ndarray, radius: float | None = None) -> np.ndarray:
        """Indices of live vertices closer than `radius` (default r) to q, nearest first."""
        radius = self.r if radius is None else radius
        d = np.linalg.norm(self._v - q, axis=1)
        d[~self._alive] = np.inf
        idx = np.nonzero(d < radius)[0]
        return idx[np.argsort(d[idx], kind="stable")]

    def nearest(self, q: np.ndarray) -> tuple[int, float]:
        """The live vertex nearest q and its distance (the first of those as near)."""
        same = self._by_value.get(_value_key(np.asarray(q, dtype=float)))
        if same:   # at distance 0, and the lowest index of those is the one argmin finds
            return min(same), 0.0
        d = np.linalg.norm(self._v - q, axis=1)
        d[~self._alive] = np.inf
        i = int(np.argmin(d))
        return i, float(d[i])

    # -- write (Enhance) ---------------------------------------------------------------
    def settle(self) -> None:
        """Make slots forgotten since the last call reusable. Call between searches."""
        self._free.extend(self._pending_free)
        self._pending_free.clear()

    def add(self, q: np.ndarray) -> int:
        """Enhance: add q as a vertex linked to every live vertex closer than r."""
        q = np.asarray(q, dtype=float)
        if len(self._added) >= self.max_added:
            self._forget(self._added.popleft())
        links = self.within(q)
        if self._free:
            i = self._free.pop()
            self._v[i] = q
            self._alive[i] = True
        else:
            i = len(self._v)
            self._v = np.vstack([self._v, q])
            self._alive = np.append(self._alive, True)
            self._adj.append(set())
        self._adj[i] = set(links.tolist())
        self._by_value.setdefault(_value_key(q), set()).add(i)
        self._sorted.pop(i, None)
        for j in links.tolist():
            self._adj[j].add(i)
            self._sorted.pop(j, None)
        self._added.append(i)
        self.total_added += 1
        return i

    def _forget(self, i: int) -> None:
        for j in self._adj[i]:
            self._adj[j].discard(i)
            self._sorted.pop(j, None)
        self._adj[i] = set()
        self._sorted.pop(i, None)
        key = _value_key(self._v[i])
        self._by_value[key].discard(i)
        if not self._by_value[key]:
            del self._by_value[key]
        self._alive[i] = False
        self._pending_free.append(i)
        self.total_forgotten += 1


def _value_key(q: np.ndarray) -> bytes:
    """A configuration's key by value: its bytes with -0.0 made 0.0, so that two
    configurations at distance 0 have the same key."""
    return (q + 0.0).tobytes()
