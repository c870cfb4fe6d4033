"""The C-T space roadmap search of the paper's figure 6, and its improvements.

Depth-first over (activity-graph vertex, key-frame depth): the successors of (q, d) are
q and its graph neighbours, nearest-to-the-goal first, each free at its key frame's
time; when all collide, one random neighbour within ``r`` is tried and added (Enhance);
a path to depth n is a success. :func:`paper_faithful` is that pseudocode as written
(with the work budget); :func:`improved` switches on what it lacks, each a field of
:class:`SearchOptions`. docs/search.md says what each does and why it is there.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple, Union

import numpy as np

from ctroad import CtroadError
from ctroad.overrides import Options, flag, number
from ctroad.planning.base import Budget, LocalProblem, PlannerSpecs, PlanResult, PlanStats


#: A key frame kept without an anticipated target (its goal's nearest vertex is free,
#: or no free one was found).
_NO_TARGET = -1

#: Candidates a round of anticipation checks at each key frame that needs a target.
_ROUND = 8

#: A step toward the goal on a reused path, as a share of the graph's r (an edge is
#: shorter than r: the margin keeps a step one whatever the rounding).
_REUSE_STEP = 0.9


class SearchOptionsError(CtroadError, ValueError):
    """A search option that is not one, or a value out of its range."""


@dataclass(frozen=True)
class SearchOptions(Options):
    """What the search switches on beyond the paper's pseudocode (docs/search.md: each
    option, what it does and why). The defaults are ``ctroadmap``'s; :meth:`paper` gives
    ``ctroadmap-paper``'s."""

    visited: bool = flag(True)                         # a (vertex, depth) expanded once per call
    motion_check: bool = flag(True)                    # motions between key frames free at every instant
    expand_tries: int = number(4, ge=1, le=1000)       # random new neighbours tried per dead end
    motion_max_depth: int = number(6, ge=0, le=30)     # bisection depth of the motion check
    lookahead_frames: int = number(5, ge=0, le=1000)   # key frames searched beyond the queue's free slots
    adaptive_lookahead: int = number(6, ge=0, le=1000)  # and added after a failed call
    anticipate: bool = flag(True)                      # successors ordered towards where a coming obstacle needs the limb
    hold_targets: bool = flag(True)                    # targets the limb can hold through the frames beside the collision
    anticipated_path: bool = flag(True)                # the path towards the targets tried whole first
    restart_after: int = number(40, ge=0)              # expansions before starting over with earlier targets (0: never)
    waist_lead: int = number(2, ge=1, le=1000)         # key frames of lead for the waist's targets
    goal_node: bool = flag(True)                       # the goal configuration a successor when within r
    memoize: bool = flag(True)                         # collision results kept across calls
    min_spacing: float = number(0.25, ge=0, le=1)      # share of r within which a new neighbour is not added
    max_expansions: int = number(2000, ge=1)           # expansions per call (memoised checks cost none)
    anytime: bool = flag(True)                         # the longest free prefix answers when the budget ends
    reuse: bool = flag(True)                           # the last answer carried on before any search

    WHAT = "search option"
    ERROR = SearchOptionsError

    @classmethod
    def paper(cls) -> "SearchOptions":
        """The paper's figure 6 as written: every improvement off."""
        return cls(visited=False, motion_check=False, expand_tries=1, lookahead_frames=0, adaptive_lookahead=0,
                   anticipate=False, hold_targets=False, anticipated_path=False, restart_after=0, waist_lead=1,
                   goal_node=False, memoize=False, min_spacing=0.0, anytime=False, reuse=False)

    def specs(self) -> PlannerSpecs:
        """What a search with these options declares to playback and the group planner."""
        return PlannerSpecs(lookahead_frames=self.lookahead_frames, adaptive_lookahead=self.adaptive_lookahead,
                            memoize=self.memoize, anytime=self.anytime, exact_motions=self.motion_check)


class CTRoadmapSearch:
    """The search with its options (a planner: ``solve`` one group's segment)."""

    def __init__(self, options: SearchOptions = SearchOptions(), *, name: str = "ctroadmap"):
        self.name = name
        self.options = options
        self.specs = options.specs()

    def solve(self, p: LocalProblem, budget: Budget | int) -> PlanResult:
        return _Search(self.options, p, Budget.of(budget)).run()


def improved(**options) -> CTRoadmapSearch:
    """``ctroadmap``: the defaults of :class:`SearchOptions`, with `options` (values or
    their text) over them. Raises SearchOptionsError."""
    return CTRoadmapSearch(SearchOptions().with_overrides(options), name="ctroadmap")


def paper_faithful(**options) -> CTRoadmapSearch:
    """``ctroadmap-paper``: :meth:`SearchOptions.paper`, with `options` over it. Raises
    SearchOptionsError."""
    return CTRoadmapSearch(SearchOptions.paper().with_overrides(options), name="ctroadmap-paper")


# -- the search's state, named -------------------------------------------------------------

class Extra(NamedTuple):
    """A configuration the search uses that is not a vertex of the activity graph.

    kind: "start" (the group's configuration at key frame 0, when it is no vertex),
    "goal" (the goal function's value at key frame `index`: one node per key frame,
    shared by every parent that reaches it), "reuse" (key frame `index` of the path
    made from the last answer, see ``reuse``), "desire" (key frame `index` of the path
    toward the anticipated targets, see ``anticipated_path``) or "sample" (a random new
    neighbour too close to a vertex to be worth adding to the graph: used in this call
    only; `index` numbers them).
    """

    kind: str
    index: int


#: A node's configuration: an activity-graph vertex id, or an Extra.
Vertex = Union[int, Extra]


#: _path_ids' answers (a call's whole-path nodes are the same few every call).
_PATH_IDS: dict[tuple[str, int], tuple[Extra, ...]] = {}


def _path_ids(kind: str, n: int) -> tuple[Extra, ...]:
    """The nodes Extra(kind, 1..n) of a whole path's key frames (immutable, so shared)."""
    got = _PATH_IDS.get((kind, n))
    if got is None:
        got = _PATH_IDS[(kind, n)] = tuple(Extra(kind, d) for d in range(1, n + 1))
    return got


@dataclass(slots=True)
class Family:
    """The free successors of one expanded node, pushed together.

    A successor is free at its key frame, but the motion into it is checked only on
    whole candidate paths: when those checks have refused every successor of the
    family (and none was skipped for a subtree already known to fail), the paper's
    random expansion runs at the parent."""

    parent: Vertex
    depth: int            # the parent's key frame
    alive: int            # successors whose motion from the parent is not known to collide
    dead: int = 0         # skipped: their subtree already failed in this call


class Candidate(NamedTuple):
    """A stack entry: `vertex` at key frame `depth`, found free there with `clearance`
    (env, self); one of `family`'s successors (None: a random new neighbour)."""

    vertex: Vertex
    depth: int
    clearance: tuple[float, float]
    family: Family | None


class Step(NamedTuple):
    """A node of the current path: its vertex, configuration and clearances (env, self),
    and the family it came from."""

    vertex: Vertex
    q: np.ndarray
    clearance: tuple[float, float]
    family: Family | None


class _Search:
    """One call's state."""

    def __init__(self, options: SearchOptions, p: LocalProblem, budget: Budget):
        self.opts = options
        self.p = p
        self.budget = budget
        self.graph = p.graph
        self.graph.settle()
        self.stats = PlanStats()
        self.checker = p.context.checker
        self._checks0 = self.checker.checks[p.group]
        # Results of this call, kept when nodes are visited once (the improved search);
        # the paper's pseudocode tests every successor anew at every expansion.
        self._memo = options.visited
        # per key frame: vertices found free there (with their clearances), found colliding
        self._free: list[dict[Vertex, tuple[float, float]]] = [{} for _ in range(p.n + 1)]
        self._colliding: list[set[Vertex]] = [set() for _ in range(p.n + 1)]
        self._extra: dict[Extra, np.ndarray] = {}
        self._samples = 0
        self._r2 = self.graph.r ** 2
        # configurations the conflict forbids, per key frame (another group's needs)
        self._forbidden = {d: np.atleast_2d(np.asarray(q, float)) for d, q in (p.conflict or {}).items()
                           if 0 < d <= p.n}
        near, dist = self.graph.nearest(p.start)
        if dist < 1e-9:
            self.start: Vertex = near
        else:
            self.start = Extra("start", 0)
            self._extra[self.start] = np.asarray(p.start, dtype=float)
        self.best: list[Step] = []   # the deepest path reached, for an anytime answer
        # The deepest key frame a path of full depth was free up to, its motions checked:
        # where the group got stuck when every such path had a colliding motion.
        self.certified = 0
        self._searching = False   # the depth-first search's state made (_begin_search)
        self._edges: dict[tuple[Vertex, Vertex, int], bool] = {}
        # Motions are checked when a path reaches full depth, all in one batch; once one
        # into key frame k was refused, motions into frames up to k are checked as the
        # search steps into them, so it no longer builds whole subtrees under a motion
        # it is about to refuse again (each refusal let the nodes below be re-expanded).
        self._check_upto = 0

    def _begin_search(self) -> None:
        """The depth-first search's own state, made when it first starts (most calls end
        on a whole path before it). Plain attributes: the search reads them at every
        step, and a cached property's value is found more slowly than an attribute's."""
        # Nodes whose whole subtree was searched and failed: dead for the rest of the call,
        # whatever path reaches them (a subtree's motions depend on its own nodes only).
        # `expanded` also holds nodes whose subtree was cut off when a motion above them
        # was refused, so a refusal clears it below; `dead` it keeps. Without it, a dead
        # end beyond the queue (one free vertex at a key frame, every motion out of it
        # refused) was searched again through every path that reached it.
        self.dead: list[set[Vertex]] = [set() for _ in range(self.p.n + 1)]
        self._forget_the_search()   # the stack, the path, what was expanded: made as a restart makes them
        self._searching = True

    # -- helpers -------------------------------------------------------------------------
    def used(self) -> int:
        return self.checker.checks[self.p.group] - self._checks0

    def cfg(self, v: Vertex) -> np.ndarray:
        return self._extra[v] if type(v) is Extra else self.graph.vertex(v)

    def cfgs(self, vs: list[Vertex]) -> np.ndarray:
        extras = [i for i, v in enumerate(vs) if type(v) is Extra]
        if not extras:
            return self.graph.vertex_rows(vs)
        # the vertices' rows in one take, the few extras (the goal's, a sample) put in
        rows = self.graph.vertex_rows([0 if type(v) is Extra else v for v in vs])
        for i in extras:
            rows[i] = self._extra[vs[i]]
        return rows

    def successors(self, v: Vertex, d: int) -> list[Vertex]:
        """CTN of (v, d): v itself and its graph neighbours (and, with ``goal_node``,
        the goal configuration of key frame d+1 when it is within r)."""
        q = self.cfg(v)
        out: list[Vertex] = [v]
        out += self.graph.within(q).tolist() if type(v) is Extra else self.graph.neighbors(v)
        if self.opts.goal_node:
            goal_id = Extra("goal", d + 1)
            goal = self.p.goals[d + 1]
            diff = goal - q
            if goal_id != v and float(diff @ diff) < self._r2:
                self._extra[goal_id] = goal
                out.append(goal_id)
        return out

    def node_free(self, c: tuple[float, float]) -> bool:
        return min(c) > self.p.margin

    def check(self, vs: list[Vertex], d: int) -> list[tuple[float, float] | None]:
        """Clearances of vertices at key frame d, known or checked in one batch; None
        where one collides (within the margin)."""
        if not self._memo:
            self._free[d].clear()
            self._colliding[d].clear()
        self._check_pairs([(v, d) for v in vs])
        free = self._free[d]
        return [free.get(v) for v in vs]

    def _check_pairs(self, pairs: list[tuple[Vertex, int]]) -> None:
        """Vertices each at its own key frame, (v, d) pairs, not known yet, checked in one
        batch: each free one kept in ``_free[d]`` with its clearances, the others (and
        those the conflict forbids) in ``_colliding[d]``."""
        todo = [(v, d) for v, d in pairs if v not in self._free[d] and v not in self._colliding[d]]
        if not todo:
            return
        qs = self.cfgs([v for v, _ in todo])
        depths = np.array([d for _, d in todo], np.int64)
        env, own = self.p.context.clearance_many(depths, qs)
        self._record(todo, env.tolist(), own.tolist(), qs)

    def _record(self, pairs: list[tuple[Vertex, int]], env: list[float], own: list[float], qs) -> None:
        """Keep what checks found of vertices at key frames, (v, d) pairs with their
        clearances and configurations qs: free (with its clearances) or colliding (also
        where the conflict forbids it), a batch in one loop."""
        margin, free, colliding, forbidden = self.p.margin, self._free, self._colliding, self._forbidden
        for i, ((v, d), e, o) in enumerate(zip(pairs, env, own)):
            if min(e, o) > margin and not (forbidden and self._is_forbidden(qs[i], d)):
                free[d][v] = (e, o)
            else:
                colliding[d].add(v)

    def _is_forbidden(self, q: np.ndarray, d: int) -> bool:
        if d not in self._forbidden:
            return False
        diff = self._forbidden[d] - q
        return bool(np.any((diff * diff).sum(axis=1) < 1e-12))

    # -- the search ----------------------------------------------------------------------
    def run(self) -> PlanResult:
        t0 = time.perf_counter()
        result = self._run()
        if result.success and not result.partial:
            self.stats.reached = self.p.n
        else:
            deepest = max(len(self.best) - 1, 0)
            self.stats.reached = self.certified if deepest == self.p.n else deepest
        self.stats.checks = self.used()
        self.stats.elapsed_s = time.perf_counter() - t0
        result.stats = self.stats
        return result

    def _out_of_budget(self) -> bool:
        """The work budget is spent, or the deadline has passed and there is a prefix to
        answer with (an anytime search keeps going until it has one key frame, unless
        its work budget runs out first)."""
        if self.used() >= self.budget.checks or self.stats.expanded >= self.opts.max_expansions:
            return True
        return self.budget.out_of_time() and (len(self.best) >= 2 or not self.opts.anytime)

    def _goal_path(self) -> PlanResult | None:
        """The goal function itself, when it is a path the search would take first: every
        goal configuration within r of the one before (the start first), free, and the
        motions between them free. Checked as two batches (the configurations, then the
        motions) instead of expanding node by node; None when it is not such a path."""
        return self._whole_path("goal", self.p.goals[1:], remember=True)

    def _reuse_path(self) -> PlanResult | None:
        """The last answer carried on (``reuse``): its key frames at this call's times,
        then steps of at most 0.9 r toward the goal; checked as :meth:`_goal_path` is.
        None when there is no last answer at this call's first key frame, or the path it
        makes is not free."""
        p = self.p
        if p.previous is None or self._forbidden:
            return None
        known = p.previous.at(p.times_s[1:])
        if known[0] is None:
            return None
        path, q = [], self.cfg(self.start)
        for d, kept in enumerate(known, 1):
            q = self._step_toward(q, p.goals[d]) if kept is None else kept
            path.append(q)
        return self._whole_path("reuse", np.array(path), remember=False)

    def _desire_path(self) -> PlanResult | None:
        """Steps of at most 0.9 r from the start toward the anticipated desire of each key
        frame, if that is a path (checked as :meth:`_goal_path` is)."""
        path, q = [], self.cfg(self.start)
        for d in range(1, self.p.n + 1):
            q = self._step_toward(q, self.desire[d])
            path.append(q)
        return self._whole_path("desire", np.array(path), remember=False)

    def _step_toward(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """q moved toward target by at most 0.9 r (all the way when nearer)."""
        step_max = _REUSE_STEP * self.graph.r
        toward = target - q
        length = math.sqrt(toward.dot(toward))   # np.linalg.norm's sum, without its dispatch (a call makes many)
        return target if length <= step_max else np.clip(q + toward * (step_max / length), self.p.lower, self.p.upper)

    def _whole_path(self, kind: str, configs: np.ndarray, *, remember: bool) -> PlanResult | None:
        """configs (n, dof) as key frames 1..n, if they are a path: each within r of the
        one before (the start first), free, and the motions between them free; checked
        as two batches (the configurations, then the motions). Its configurations are
        the call's nodes Extra(kind, d); with `remember`, which of them are free is kept
        for the search (the goal's nodes are successors the search meets again; a
        reused path's are not, and a free node it never expands would keep
        :meth:`_all_dead` from seeing a dead end)."""
        p = self.p
        prev = np.concatenate((self.cfg(self.start)[None, :], configs[:-1]))
        step = configs - prev
        if (step * step).sum(axis=1).max() >= self._r2:
            return None
        ids = _path_ids(kind, p.n)
        for v, g in zip(ids, configs):
            self._extra[v] = g
        # the start (where not known yet) in the same batch: a query's fixed cost is most
        # of what one configuration costs
        if self.start in self._free[0] or self.start in self._colliding[0]:
            env, own = p.context.clearance_many(np.arange(1, p.n + 1), configs)
        else:
            q0 = self.cfg(self.start)
            env, own = p.context.clearance_many(np.arange(p.n + 1), np.vstack([q0[None, :], configs]))
            self._record([(self.start, 0)], [float(env[0])], [float(own[0])], [q0])
            env, own = env[1:], own[1:]
        start_c = self._free[0].get(self.start)
        if start_c is None or self._forbidden or not (np.minimum(env, own) > p.margin).all():
            if remember:
                for d, e, o in zip(range(1, p.n + 1), env.tolist(), own.tolist()):
                    if min(e, o) > p.margin:
                        self._free[d][ids[d - 1]] = (e, o)
                    else:
                        self._colliding[d].add(ids[d - 1])
            return None
        path = [Step(self.start, self.cfg(self.start), start_c, None)]
        path += [Step(v, g, (e, o), None) for v, g, e, o in zip(ids, configs, env.tolist(), own.tolist())]
        if remember:
            for d, step in enumerate(path[1:], 1):
                self._free[d][step.vertex] = step.clearance
        if self._first_bad_edge(path) is not None:
            return None
        return PlanResult(True, configs.copy())

    def _run(self) -> PlanResult:
        p, opts = self.p, self.opts
        if opts.goal_node and opts.motion_check and opts.visited:
            found = self._goal_path()
            if found is not None:
                return found
        if opts.reuse and opts.motion_check and opts.visited:
            found = self._reuse_path()
            if found is not None:
                return found
        targets = self._anticipated_targets() if opts.anticipate else {}
        lead = self.opts.waist_lead if p.group == "waist" else 1
        self.desire = self._desire(targets, lead)
        if opts.anticipate and opts.anticipated_path and opts.motion_check and opts.visited:
            found = self._desire_path()
            if found is not None:
                return found
        if opts.motion_check:
            start_c = self.check([self.start], 0)[0]
            if start_c is None:   # the start itself collides: nothing to plan from
                env, own = p.context.clearance(0, self.cfg(self.start)[None, :])
                start_c = (float(env[0]), float(own[0]))
        else:
            start_c = (np.inf, np.inf)
        if targets and opts.restart_after and opts.visited:
            found = self._depth_first(start_c, self.stats.expanded + opts.restart_after)
            if found is not None:
                return found
            self._forget_the_search()
            self.desire = self._desire(targets, lead + 1)
        return self._depth_first(start_c)

    def _forget_the_search(self) -> None:
        """The search's stack, path and what it expanded, made anew (at its start, and
        before a restart); what was checked (configurations, motions), the nodes proved
        dead, the deepest path found and the graph's new vertices stay."""
        n = self.p.n
        self.stack: list[Candidate] = []
        self.path: list[Step | None] = [None] * (n + 1)
        self.expanded: list[set[Vertex]] = [set() for _ in range(n + 1)]   # per key frame
        self.open: list[Vertex | None] = [None] * (n + 1)   # the path's expanded nodes still searched
        self.mark = [0] * (n + 1)  # stack length when path[d]'s successors were pushed

    def _depth_first(self, start_c: tuple[float, float], limit: int | None = None) -> PlanResult | None:
        """The depth-first search from the start (clearances start_c); None when it has
        expanded `limit` nodes in all without an answer."""
        p, opts = self.p, self.opts
        if not self._searching:
            self._begin_search()
        self.path[0] = Step(self.start, self.cfg(self.start), start_c, None)
        self._expand(self.start, 0)
        while self.stack:
            if limit is not None and self.stats.expanded >= limit:
                return None
            if self._out_of_budget():
                self.stats.budget_exhausted = True
                return self._anytime("budget exhausted")
            v, d, c, family = self.stack.pop()
            if opts.visited:
                dead_end = self._finished_from(d)
                if dead_end is not None:
                    return PlanResult(False, None, reason=f"no way on past key frame {dead_end}")
            if opts.visited and d < p.n and (v in self.expanded[d] or v in self.dead[d]):
                if family is not None:
                    family.dead += 1
                continue
            self.path[d] = Step(v, self.cfg(v), c, family)
            if 0 < d <= self._check_upto and d < p.n:
                self._siblings_motions(d, family)
                bad = self._first_bad_edge(self.path[:d + 1])
                if bad is not None:
                    self._refused(bad, d)
                    continue
            if d >= len(self.best):
                self.best = self.path[:d + 1]
            if d == p.n:
                bad = self._first_bad_edge(self.path) if opts.motion_check else None
                if bad is None:
                    return PlanResult(True, np.array([step.q for step in self.path[1:]]))
                self.certified = max(self.certified, bad - 1)
                self._check_upto = max(self._check_upto, bad)
                self._drop_below(bad)
                continue
            self._expand(v, d)
        # Every path of full depth was tried: that is an answer (a prefix would walk
        # into the dead end), not a budget running out.
        return PlanResult(False, None, reason="no path of full depth")

    def _anytime(self, reason: str) -> PlanResult:
        """The longest free prefix of the deepest path found (anytime), else a failure."""
        if not self.opts.anytime or len(self.best) < 2:
            return PlanResult(False, None, reason=reason)
        path = self.best
        bad = self._first_bad_edge(path) if self.opts.motion_check else None
        m = len(path) - 1 if bad is None else bad - 1
        if m < 1:
            return PlanResult(False, None, reason=reason)
        return PlanResult(True, np.array([step.q for step in path[1:m + 1]]), reason=f"{reason}: a prefix of {m}",
                          partial=True)

    def _anticipated_targets(self) -> dict[int, np.ndarray]:
        """Collisions foreseen: where the goal collides at a key frame, the free vertex
        nearest it there (one the limb can hold, see ``hold_targets``) is that key
        frame's target, {key frame: configuration}."""
        p = self.p
        idx, verts = self.graph.vertices()
        targets: dict[int, Vertex] = {}
        # A key frame's target is kept across calls (the next call asks again for the
        # frames this one planned) under what decides it: the frames beside it, the
        # goal there and the graph's vertices. Not where a conflict forbids some.
        kept = p.context.cache.targets if p.context.cache.memoize_env and not self._forbidden else None
        keys = {d: self._target_key(d) for d in range(1, p.n + 1)} if kept is not None else {}
        known = {d: kept[k] for d, k in keys.items() if k in kept} if kept is not None else {}
        orders = {}
        firsts = {}
        for d in range(1, p.n + 1):
            if d in known:
                continue
            diff = verts - p.goals[d]
            orders[d] = np.argsort((diff * diff).sum(axis=1), kind="stable")
            firsts[d] = int(idx[orders[d][0]])
        # the vertex nearest the goal, at every key frame, in one batch
        self._check_pairs([(v, d) for d, v in firsts.items()])
        todo = [d for d in firsts if firsts[d] not in self._free[d]]
        targets.update({d: v for d, v in known.items() if v != _NO_TARGET})
        # Where it collides: the free vertex nearest the goal there that the limb can
        # hold through the frames beside it (failing that, the nearest free one). Looked
        # for in rounds, each the next 8 nearest at every such frame in one batch, the
        # free ones at the frames beside in another, and the hold motions of one
        # candidate a frame in a third (one call for all the frames, not one a frame).
        nearest: dict[int, Vertex] = {}
        held: dict[int, Vertex] = {}
        start = 1
        while todo:
            batches = {d: [int(idx[k]) for k in orders[d][start:start + _ROUND]] for d in todo}
            self._check_pairs([(j, d) for d in todo for j in batches[d]])
            free = {d: [j for j in batches[d] if j in self._free[d]] for d in todo}
            for d in todo:
                if d not in nearest and free[d]:
                    nearest[d] = free[d][0]
            if self.opts.hold_targets:
                self._check_pairs([(j, k) for d in todo for k in (d - 1, d + 1) if k <= p.n for j in free[d]])
                found = self._first_held(free)
            else:
                found = {d: free[d][0] if free[d] else None for d in todo}
            held.update({d: v for d, v in found.items() if v is not None})
            start += _ROUND
            if self._half_spent():   # cut short: nothing kept
                kept = None
                break
            todo = [d for d in todo if d not in held and start < len(orders[d])]
        for d in sorted(set(nearest) | set(held)):
            targets[d] = held.get(d, nearest.get(d))
        if kept is not None:
            for d in orders:   # every frame looked at here, with its target or none
                kept[keys[d]] = targets.get(d, _NO_TARGET)
        return {d: self.cfg(v) for d, v in sorted(targets.items())}

    def _first_held(self, free: dict[int, list[Vertex]]) -> dict[int, Vertex | None]:
        """At each key frame d, the first of free[d] (free at d, in that order) that the
        group can hold from key frame d-1 to d+1: free at both (checked already), and
        the motions between them free. A target free at d that the limb would sweep
        through the obstacle to reach or to leave (a thin post between two key frames)
        is no target: the search aimed at it, and every motion into it was refused, one
        sibling after another. The motions of one candidate a frame are one batch."""
        n = self.p.n
        frames = {d: range(max(d - 1, 0), min(d + 1, n) + 1) for d in free}
        pos = dict.fromkeys(free, 0)
        out: dict[int, Vertex | None] = {}
        while True:
            ask: dict[int, Vertex] = {}
            for d, cands in free.items():
                if d in out:
                    continue
                while pos[d] < len(cands) and not all(cands[pos[d]] in self._free[k] for k in frames[d]):
                    pos[d] += 1
                if pos[d] == len(cands):
                    out[d] = None
                else:
                    ask[d] = cands[pos[d]]
            if not ask:
                return out
            todo = list(dict.fromkeys((v, k) for d, v in ask.items() for k in frames[d][1:]
                                      if (v, v, k) not in self._edges))
            if todo:
                motions = [(k, self.cfg(v), self.cfg(v), self._free[k - 1][v], self._free[k][v]) for v, k in todo]
                for (v, k), ok in zip(todo, self.p.context.motions_free(motions, self.opts.motion_max_depth)):
                    self._edges[(v, v, k)] = ok
            for d, v in ask.items():
                if all(self._edges[(v, v, k)] for k in frames[d][1:]):
                    out[d] = v
                else:
                    pos[d] += 1

    def _target_key(self, d: int) -> tuple:
        """What decides key frame d's anticipated target: the key frames it is held
        over (which of d-1, d+1 there are, and what each one's clearances depend on),
        the goal at d and the graph's vertices (they change only when one is added)."""
        p = self.p
        frames = range(max(d - 1, 0), min(d + 1, p.n) + 1)
        return (d - frames[0], frames[-1] - d, tuple(p.context.frame_key(k) for k in frames), p.goals[d].tobytes(),
                self.graph.total_added)

    def _desire(self, targets: dict[int, np.ndarray], lead: int = 1) -> np.ndarray:
        """The goals, each target given to its key frame and the frames before it (so
        the limb starts moving out of the way in time): as many as it is steps of r from
        the goal there, and `lead` more. From the last obstacle back to the first, so
        that earlier ones win where the frames they need overlap."""
        desire = self.p.goals.copy()
        for d in sorted(targets, reverse=True):
            gap = targets[d] - self.p.goals[d]
            frames = math.ceil(math.sqrt(gap.dot(gap)) / self.graph.r) + lead
            desire[max(1, d - frames):d + 1] = targets[d]
        return desire

    def _half_spent(self) -> bool:
        """Has the anticipation spent what it may: half the work budget, or the time?"""
        return self.used() >= self.budget.checks // 2 or self.budget.out_of_time()

    # -- deferred motion checks ------------------------------------------------------------
    def _siblings_motions(self, d: int, family: Family | None) -> None:
        """Stepping into key frame d where motions are checked on the way (see
        ``_check_upto``): the motions from path[d-1] into path[d] and into its siblings
        still on the stack (popped next if this one is refused), in one batch."""
        if family is None:
            return
        parent = self.path[d - 1]
        todo = [(self.path[d].vertex, self.path[d].q, self.path[d].clearance)]
        for cand in reversed(self.stack):
            if cand.family is not family:
                break
            todo.append((cand.vertex, None, cand.clearance))
        todo = [(v, q, c) for v, q, c in todo if (parent.vertex, v, d) not in self._edges]
        if len(todo) < 2:
            return
        motions = [(d, parent.q, self.cfg(v) if q is None else q, parent.clearance, c) for v, q, c in todo]
        for (v, _, _), ok in zip(todo, self.p.context.motions_free(motions, self.opts.motion_max_depth)):
            self._edges[(parent.vertex, v, d)] = ok

    def _first_bad_edge(self, path: list[Step]) -> int | None:
        """Check the motions along `path` (the unchecked ones in one batch); the depth
        of the first colliding one."""
        todo = [k for k in range(1, len(path)) if (path[k - 1].vertex, path[k].vertex, k) not in self._edges]
        if todo:
            motions = [(k, path[k - 1].q, path[k].q, path[k - 1].clearance, path[k].clearance) for k in todo]
            for k, ok in zip(todo, self.p.context.motions_free(motions, self.opts.motion_max_depth)):
                self._edges[(path[k - 1].vertex, path[k].vertex, k)] = ok
        for k in range(1, len(path)):
            if not self._edges[(path[k - 1].vertex, path[k].vertex, k)]:
                return k
        return None

    def _finished_from(self, d: int) -> int | None:
        """A candidate at key frame d was popped: everything pushed after it was searched,
        so the path's expanded nodes at d and below have failed. Returns a key frame
        where every free node is now dead (no path gets past it), if there is one."""
        for j in range(d, self.p.n):
            if self.open[j] is not None:
                self.dead[j].add(self.open[j])
                self.open[j] = None
                if self._all_dead(j):
                    return j
        return None

    def _all_dead(self, d: int) -> bool:
        """Is every configuration free at key frame d dead (the graph's vertices, checked
        in one batch where not yet known, the goal's and the samples tried there)? Then
        no path gets past d and the call can end: without this, a dead end beyond the
        queue was proved by searching every node before it."""
        free, dead = self._free[d], self.dead[d]
        if any(v not in dead for v in free):
            return False
        idx, _ = self.graph.vertices()
        unknown: list[Vertex] = [v for v in idx.tolist() if v not in free and v not in self._colliding[d]]
        if self.opts.goal_node:
            goal = Extra("goal", d)
            if goal not in free and goal not in self._colliding[d]:
                self._extra[goal] = self.p.goals[d]
                unknown.append(goal)
        return not (unknown and any(c is not None for c in self.check(unknown, d)))

    def _refused(self, k: int, d: int) -> None:
        """The motion into path[k] collides, found on stepping into path[d] (k <= d): as
        :meth:`_drop_below`, except that path[d] itself has pushed nothing yet."""
        if k < d:
            self._drop_below(k)
            return
        family = self.path[d].family
        if family is not None:
            family.alive -= 1
            if family.alive == 0 and family.dead == 0:
                self._random_expand(family.parent, family.depth)

    def _drop_below(self, k: int) -> None:
        """The motion into path[k] collides: forget what was pushed under it, let the
        nodes of this path be expanded again through other parents, and count path[k]
        out of its family (the last one out triggers the random expansion)."""
        if k < self.p.n:
            del self.stack[self.mark[k]:]
        for j in range(k, self.p.n):
            self.expanded[j].discard(self.path[j].vertex)
            self.open[j] = None      # cut off, not searched through: not dead
        family = self.path[k].family
        if family is not None:
            family.alive -= 1
            if family.alive == 0 and family.dead == 0:
                self._random_expand(family.parent, family.depth)

    def _expand(self, v: Vertex, d: int) -> None:
        """Check every successor of (v, d) in one batch; push the free ones, farthest
        from the goal first (the nearest is popped first)."""
        opts = self.opts
        self.mark[d] = len(self.stack)
        if opts.visited:
            self.expanded[d].add(v)
            self.open[d] = v
        self.stats.expanded += 1
        succ = self.successors(v, d)
        dead = 0
        if opts.visited and (self.expanded[d + 1] or self.dead[d + 1]):
            # Skip what this call already expanded at d+1 (its subtree failed).
            done, failed = self.expanded[d + 1], self.dead[d + 1]
            kept = [j for j in succ if j not in done and j not in failed]
            dead = len(succ) - len(kept)
            succ = kept
        free = [(j, c) for j, c in zip(succ, self.check(succ, d + 1)) if c is not None]
        if not free:
            if not dead:  # every successor collides (a dead subtree is no reason to expand)
                self._random_expand(v, d)
            return
        if len(free) > 1:
            diff = self.cfgs([j for j, _ in free]) - self.desire[d + 1]
            order = np.argsort(-(diff * diff).sum(axis=1), kind="stable")
            free = [free[k] for k in order]
        family = Family(v, d, alive=len(free), dead=dead) if opts.motion_check else None
        self.stack.extend(Candidate(j, d + 1, c, family) for j, c in free)

    def _random_expand(self, v: Vertex, d: int) -> None:
        """Search_New_Neighbor + Enhance at (v, d): random configurations within r of v
        (``expand_tries`` of them, checked at key frame d+1 in one batch), the free one
        nearest the goal pushed and added to the graph."""
        p = self.p
        q0 = self.cfg(v)
        tries = []
        for _ in range(self.opts.expand_tries):
            direction = p.rng.normal(size=q0.shape)
            direction /= math.sqrt(direction.dot(direction)) or 1.0   # (np.linalg.norm's sum, undispatched)
            radius = self.graph.r * p.rng.uniform() ** (1.0 / q0.size)
            q = np.clip(q0 + radius * direction, p.lower, p.upper)
            step = q - q0
            if math.sqrt(step.dot(step)) < self.graph.r:
                tries.append(q)
        if not tries:
            return
        env, own = p.context.clearance(d + 1, np.array(tries))
        best, best_c, best_dist = None, None, np.inf
        for q, e, o in zip(tries, env.tolist(), own.tolist()):
            if self.node_free((e, o)):
                gap = q - self.desire[d + 1]
                dist = math.sqrt(gap.dot(gap))
                if dist < best_dist:
                    best, best_c, best_dist = q, (e, o), dist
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
        self._free[d + 1][j] = best_c
        self.stack.append(Candidate(j, d + 1, best_c, None))
