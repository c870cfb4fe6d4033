"""The C-T space roadmap search of the paper's figure 6, and its improvements.

The search runs depth-first over the DAG whose nodes are (activity-graph vertex,
key-frame depth): from (q, d) the successors are q itself and q's neighbours in
the graph (the CTN rule: a group moves at most one edge per key frame), tried
nearest-to-the-goal first; a successor must be collision-free at its key-frame
time. When every successor of a node collides, one random configuration within
``r`` of it is tried and, if free, pushed and added to the graph (Enhance). A
path to depth n is a success.

``paper_faithful()`` is that pseudocode as written, plus the work budget (so it
always ends; a call that exhausts it is a failure). ``improved()`` switches on
what the pseudocode lacks, each independently:

* ``visited``: a (vertex, depth) is expanded at most once per call (without it
  DFS re-expands the same node through every path that reaches it);
* ``lazy``: successors are checked when popped, not when pushed (DFS usually
  follows the first one, so checking its siblings is wasted work), with each
  (vertex, depth) checked at most once;
* ``motion_check``: the motion between two key frames must be free at every
  instant (see :mod:`ctroad.planning.context`), not only at the key frames;
* ``expand_tries``: several random neighbours per dead end, keeping the free one
  nearest the goal;
* ``lookahead_frames``: the search goes this many key frames deeper than the
  queue's size, and only what fits in the queue is committed. The paper's depth
  is n = |Q|, so a segment committed when an obstacle was just beyond the
  horizon can leave the limb no time to get out of its way (a dead end the next
  call cannot repair); looking further ahead removes most of those.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import NamedTuple, Union

import numpy as np

from ctroad.planning.base import LocalProblem, PlannerSpecs, PlanResult, PlanStats


class CTRoadmapSearch:
    def __init__(self, *, name: str = "ctroadmap", visited: bool = True, lazy: bool = True,
                 motion_check: bool = True, expand_tries: int = 4, motion_max_depth: int = 6,
                 lookahead_frames: int = 3, adaptive_lookahead: int = 6, anticipate: bool = True,
                 goal_node: bool = True, memoize: bool = True, min_spacing: float = 0.25,
                 max_expansions: int = 2000):
        self.name = name
        self.min_spacing = float(min_spacing)
        # With memoized results a call can expand many nodes without a new check; the
        # work budget counts both.
        self.max_expansions = int(max_expansions)
        self.anticipate = anticipate
        self.goal_node = goal_node
        # Key frames searched beyond the queue's free slots (committed: only what fits),
        # and how many more after a failed call, until the avatar is past the failure;
        # collision results kept across calls or not.
        self.specs = PlannerSpecs(lookahead_frames=int(lookahead_frames),
                                  adaptive_lookahead=int(adaptive_lookahead), memoize=bool(memoize),
                                  exact_motions=bool(motion_check))
        self.visited = visited
        self.lazy = lazy
        self.motion_check = motion_check
        self.expand_tries = max(1, int(expand_tries))
        self.motion_max_depth = int(motion_max_depth)

    def options(self) -> dict:
        return dict(visited=self.visited, lazy=self.lazy, motion_check=self.motion_check,
                    expand_tries=self.expand_tries, motion_max_depth=self.motion_max_depth,
                    lookahead_frames=self.specs.lookahead_frames,
                    adaptive_lookahead=self.specs.adaptive_lookahead, anticipate=self.anticipate,
                    goal_node=self.goal_node, memoize=self.specs.memoize, min_spacing=self.min_spacing,
                    max_expansions=self.max_expansions)

    def solve(self, p: LocalProblem, budget: int) -> PlanResult:
        return _Search(self, p, budget).run()


def improved(**options) -> CTRoadmapSearch:
    return CTRoadmapSearch(name="ctroadmap", **options)


def paper_faithful(**options) -> CTRoadmapSearch:
    defaults = dict(visited=False, lazy=False, motion_check=False, expand_tries=1, lookahead_frames=0,
                    adaptive_lookahead=0, anticipate=False, goal_node=False, memoize=False,
                    min_spacing=0.0)
    defaults.update(options)
    return CTRoadmapSearch(name="ctroadmap-paper", **defaults)


# -- the search's state, named -------------------------------------------------------------

@dataclass(frozen=True)
class Extra:
    """A configuration the search uses that is not a vertex of the activity graph.

    kind: "start" (the group's configuration at key frame 0, when it is no vertex),
    "goal" (the goal function's value at key frame `index`: one node per key frame,
    shared by every parent that reaches it) or "sample" (a random new neighbour too
    close to a vertex to be worth adding to the graph: used in this call only;
    `index` numbers them).
    """

    kind: str
    index: int


#: A node's configuration: an activity-graph vertex id, or an Extra.
Vertex = Union[int, Extra]


@dataclass(slots=True)
class Family:
    """The successors of one expanded node, pushed together (lazy search).

    When every one of them has been resolved and none was free (and none was skipped
    for a subtree already known to fail), the paper's random expansion runs at the
    parent."""

    parent: Vertex
    depth: int            # the parent's key frame
    remaining: int        # successors not resolved yet
    valid: int = 0        # found free
    dead: int = 0         # skipped: their subtree already failed in this call


class Candidate(NamedTuple):
    """A stack entry: `vertex` at key frame `depth`, one of `family`'s successors;
    family None: already checked when it was pushed."""

    vertex: Vertex
    depth: int
    family: Family | None


class Step(NamedTuple):
    """A node of the current path: its vertex, configuration and clearances (env,
    self), and the family it was popped from (None: checked when pushed)."""

    vertex: Vertex
    q: np.ndarray
    clearance: tuple[float, float]
    family: Family | None


class _Search:
    """One call's state."""

    def __init__(self, planner: CTRoadmapSearch, p: LocalProblem, budget: int):
        self.opts = planner
        self.p = p
        self.budget = budget
        self.graph = p.graph
        self.graph.settle()
        self.stats = PlanStats()
        self.checker = p.context.checker
        self._checks0 = self.checker.checks[p.group]
        self._cache: dict[tuple[Vertex, int], tuple[float, float]] = {}
        self._extra: dict[Extra, np.ndarray] = {}
        self._samples = 0
        near, dist = self.graph.nearest(p.start)
        if dist < 1e-9:
            self.start: Vertex = near
        else:
            self.start = Extra("start", 0)
            self._extra[self.start] = np.asarray(p.start, dtype=float)
        self.path: list[Step | None] = [None] * (p.n + 1)
        self.stack: list[Candidate] = []
        self.expanded: set[tuple[Vertex, int]] = set()
        self.mark = [0] * (p.n + 1)  # stack length when path[d]'s successors were pushed
        self._edges: dict[tuple[Vertex, Vertex, int], bool] = {}
        # Lazy search defers motion checks to whole candidate paths (LazyPRM-style):
        # most edges are never on a candidate path, so most are never checked.
        self.defer_edges = planner.lazy and planner.motion_check

    # -- helpers -------------------------------------------------------------------------
    def used(self) -> int:
        return self.checker.checks[self.p.group] - self._checks0

    def cfg(self, v: Vertex) -> np.ndarray:
        return self._extra[v] if type(v) is Extra else self.graph.vertex(v)

    def successors(self, v: Vertex, d: int) -> list[Vertex]:
        """CTN of (v, d): v itself and its graph neighbours (and, with ``goal_node``,
        the goal configuration of key frame d+1 when it is within r)."""
        near = self.graph.within(self.cfg(v)).tolist() if type(v) is Extra else self.graph.neighbors(v)
        out: list[Vertex] = [v] + near
        if self.opts.goal_node:
            goal_id = Extra("goal", d + 1)
            goal = self.p.goals[d + 1]
            if goal_id != v and np.linalg.norm(goal - self.cfg(v)) < self.graph.r:
                self._extra[goal_id] = goal
                out.append(goal_id)
        return out

    def clearance(self, v: Vertex, d: int) -> tuple[float, float]:
        key = (v, d)
        if key not in self._cache or not self.opts.lazy:
            env, own = self.p.context.clearance(d, self.cfg(v)[None, :])
            self._cache[key] = (float(env[0]), float(own[0]))
        return self._cache[key]

    def node_free(self, c: tuple[float, float]) -> bool:
        return min(c) > self.p.margin

    def edge_free(self, d: int, parent: Step, qb: np.ndarray, cb: tuple[float, float]) -> bool:
        """Motion check now (eager use); with deferred edges this is done on whole paths."""
        if not self.opts.motion_check or self.defer_edges:
            return True
        return self.p.context.motion_free(d, parent.q, qb, parent.clearance, cb, self.opts.motion_max_depth)

    # -- the search ----------------------------------------------------------------------
    def run(self) -> PlanResult:
        t0 = time.perf_counter()
        result = self._run()
        self.stats.checks = self.used()
        self.stats.elapsed_s = time.perf_counter() - t0
        result.stats = self.stats
        return result

    def _run(self) -> PlanResult:
        p, opts = self.p, self.opts
        self.desire = self._anticipated_desire() if opts.anticipate else p.goals
        start_c = self.clearance(self.start, 0) if opts.motion_check else (np.inf, np.inf)
        self.path[0] = Step(self.start, self.cfg(self.start), start_c, None)
        self._expand(self.start, 0)
        while self.stack:
            if self.used() >= self.budget or self.stats.expanded >= opts.max_expansions:
                self.stats.budget_exhausted = True
                return PlanResult(False, None, reason="budget exhausted")
            v, d, family = self.stack.pop()
            if opts.visited and (v, d) in self.expanded and d < p.n:
                self._sibling_done(family, ok=False, dead=True)
                continue
            q = self.cfg(v)
            if family is None:
                c = self._cache[(v, d)]
            else:
                c = self.clearance(v, d)
                ok = self.node_free(c) and self.edge_free(d, self.path[d - 1], q, c)
                self._sibling_done(family, ok)
                if not ok:
                    continue
            self.path[d] = Step(v, q, c, family)
            if d == p.n:
                bad = self._first_bad_edge() if self.defer_edges else None
                if bad is None:
                    return PlanResult(True, np.array([step.q for step in self.path[1:]]))
                self._drop_below(bad)
                continue
            self._expand(v, d)
        return PlanResult(False, None, reason="no path of full depth")

    def _anticipated_desire(self) -> np.ndarray:
        """Goals with collisions foreseen: see the ``anticipate`` option."""
        p = self.p
        idx, verts = self.graph.vertices()
        desire = p.goals.copy()
        targets: dict[int, np.ndarray] = {}
        for d in range(1, p.n + 1):
            order = np.argsort(np.linalg.norm(verts - p.goals[d], axis=1), kind="stable")
            first = int(idx[order[0]])
            if self.node_free(self.clearance(first, d)):
                continue
            # the free vertex nearest the goal at this key frame, looked for in small batches
            for start in range(1, len(order), 8):
                batch = [int(idx[k]) for k in order[start:start + 8]]
                batch = [j for j in batch if (j, d) not in self._cache]
                if not batch:
                    continue
                env, own = p.context.clearance(d, np.array([self.cfg(j) for j in batch]))
                found = None
                for j, e, o in zip(batch, env, own):
                    self._cache[(j, d)] = (float(e), float(o))
                    if found is None and self.node_free(self._cache[(j, d)]):
                        found = j
                if found is not None:
                    targets[d] = self.cfg(found)
                    break
            if self.used() >= self.budget // 2:
                break
        # From the last obstacle back to the first, so that earlier ones win where
        # the frames they need overlap.
        for d in sorted(targets, reverse=True):
            target = targets[d]
            frames = int(np.ceil(np.linalg.norm(target - p.goals[d]) / self.graph.r)) + 1
            for k in range(max(1, d - frames), d + 1):
                desire[k] = target
        return desire

    # -- deferred motion checks (lazy edges) ----------------------------------------------
    def _first_bad_edge(self) -> int | None:
        """Check the motions of a full-depth path; the depth of the first colliding one."""
        for k in range(1, self.p.n + 1):
            a, b = self.path[k - 1], self.path[k]
            key = (a.vertex, b.vertex, k)
            ok = self._edges.get(key)
            if ok is None:
                ok = self.p.context.motion_free(k, a.q, b.q, a.clearance, b.clearance, self.opts.motion_max_depth)
                self._edges[key] = ok
            if not ok:
                return k
        return None

    def _drop_below(self, k: int) -> None:
        """The motion into path[k] collides: forget what was pushed under it, let the
        nodes of this path be expanded again through other parents, and count path[k]
        as a failed sibling."""
        if k < self.p.n:
            del self.stack[self.mark[k]:]
        for j in range(k, self.p.n):
            self.expanded.discard((self.path[j].vertex, j))
        family = self.path[k].family
        if family is not None:
            family.valid -= 1
            self._sibling_done(family, ok=False, counted=True)

    def _expand(self, v: Vertex, d: int) -> None:
        """Push the successors of (v, d), farthest from the goal first."""
        opts = self.opts
        self.mark[d] = len(self.stack)
        if opts.visited:
            self.expanded.add((v, d))
        self.stats.expanded += 1
        succ = self.successors(v, d)
        dead = 0
        if opts.visited:
            # Skip what this call already knows: expanded (its subtree failed) or colliding.
            cache = self._cache
            kept = [j for j in succ if (j, d + 1) not in cache or self.node_free(cache[(j, d + 1)])]
            succ = [j for j in kept if (j, d + 1) not in self.expanded]
            dead = len(kept) - len(succ)
        if succ:
            qs = np.array([self.cfg(j) for j in succ])
            dist = np.linalg.norm(qs - self.desire[d + 1], axis=1)
            order = np.argsort(-dist, kind="stable")
            succ = [succ[k] for k in order]
        if opts.lazy:
            if not succ:
                if not dead:  # every successor collides (a dead subtree is no reason to expand)
                    self._random_expand(v, d)
                return
            family = Family(v, d, remaining=len(succ), dead=dead)
            self.stack.extend(Candidate(j, d + 1, family) for j in succ)
            return
        # Eager (the paper's): test every successor now, push the free ones.
        count = 0
        if succ:
            env, own = self.p.context.clearance(d + 1, np.array([self.cfg(j) for j in succ]))
            for j, e, o in zip(succ, env, own):
                c = (float(e), float(o))
                if self.node_free(c) and self.edge_free(d + 1, self.path[d], self.cfg(j), c):
                    self._cache[(j, d + 1)] = c
                    self.stack.append(Candidate(j, d + 1, None))
                    count += 1
        if count == 0:
            self._random_expand(v, d)

    def _sibling_done(self, family: Family | None, ok: bool, counted: bool = False, dead: bool = False) -> None:
        """One successor of a family resolved. When all did and every one collided,
        the paper's random expansion runs at the family's parent."""
        if family is None:
            return
        if not counted:
            family.remaining -= 1
            family.valid += int(ok)
            family.dead += int(dead)
        if family.remaining == 0 and family.valid == 0 and family.dead == 0:
            self._random_expand(family.parent, family.depth)

    def _random_expand(self, v: Vertex, d: int) -> None:
        """Search_New_Neighbor + Enhance at (v, d): a random free configuration
        within r of v, at key frame d+1, added to the graph."""
        p = self.p
        q0 = self.cfg(v)
        parent = self.path[d]
        best, best_c, best_dist = None, None, np.inf
        for _ in range(self.opts.expand_tries):
            direction = p.rng.normal(size=q0.shape)
            direction /= np.linalg.norm(direction) or 1.0
            radius = self.graph.r * p.rng.uniform() ** (1.0 / q0.size)
            q = np.clip(q0 + radius * direction, p.lower, p.upper)
            if np.linalg.norm(q - q0) >= self.graph.r:
                continue
            env, own = p.context.clearance(d + 1, q[None, :])
            c = (float(env[0]), float(own[0]))
            if not (self.node_free(c) and self.edge_free(d + 1, parent, q, c)):
                continue
            dist = float(np.linalg.norm(q - self.desire[d + 1]))
            if dist < best_dist:
                best, best_c, best_dist = q, c, dist
        if best is None:
            return
        if self.opts.min_spacing > 0 and self.graph.nearest(best)[1] < self.opts.min_spacing * self.graph.r:
            # Next to an existing vertex it adds nothing to the graph's reach: use it in
            # this call only, so the graph does not fill up with near-duplicates.
            self._samples += 1
            j: Vertex = Extra("sample", self._samples)
            self._extra[j] = best
        else:
            j = self.graph.add(best)
            self.stats.added += 1
        self._cache[(j, d + 1)] = best_c
        self.stack.append(Candidate(j, d + 1, None))
