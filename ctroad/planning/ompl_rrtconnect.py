"""OMPL's RRT-Connect in the group's C-T space (configuration × key frame).

A state is ``(delta_1 … delta_dof, k)``: ``k`` in 0..n is a key frame (OMPL's
``DiscreteStateSpace``, weighted by ``time_weight * r`` in the metric RRT-Connect picks
nearest neighbours by, so a key frame of time weighs a twentieth of the largest allowed
step) and ``delta`` an offset from the goal function there: the configuration is
``q = GF(k) + delta`` with ``follow_goal`` (default), so RRT-Connect's straight segments
follow the natural swing instead of cutting across it; without it ``delta`` is ``q``.

Every check goes through the segment's :class:`~ctroad.planning.context.SegmentContext`,
the compiled batched checker (and its cache across calls) the C-T roadmap search uses:

* a state is valid when its configuration is within the joint limits and clear of
  everything by more than ``problem.margin`` at key frame ``k``
  (:meth:`~ctroad.planning.context.SegmentContext.clearance`);
* a motion from ``(delta_a, k_a)`` to ``(delta_b, k_b)`` is valid when time goes forward
  (``k_b > k_a``) and the key frames between, ``delta`` linear in ``k``, are what
  playback may show: each within the limits and the speed limit (``speed_fraction * r``
  per key frame, so consecutive key frames are closer than ``r``, the CTN rule), all of
  them free (one :meth:`~ctroad.planning.context.SegmentContext.clearance_many` call)
  and every motion between them free at every instant (one
  :meth:`~ctroad.planning.context.SegmentContext.motions_free` call: the exact check).
  RRT-Connect checks the goal tree's motions in time order too.

So a path of the trees is, key frame by key frame, an answer checked exactly as the
default search checks its own; it is checked once more, whole, before it is returned.
The goal is a set of states at ``k = n``: the goal function's configuration and, when it
collides there, free configurations sampled around it (in batches).

The OMPL problem (space, validity checker, motion validator, RRT-Connect) is built on
the first call and kept: a call only sets the bounds, the start and the goal states,
and clears the trees. OMPL's random generator is seeded from ``problem.rng``, so a
call is deterministic (unless the wall-clock safety net ``time_limit_s`` ends it).

Anytime: when the work budget or the deadline ends a call without a path to the goal,
the answer is the start tree's path to its latest key frame (every motion of it was
checked): a prefix (``PlanResult.partial``), or the whole when that key frame is the
last (any free state there ends a path, not only the goal states); at the deadline the
search goes on until the start tree has a key frame beyond the start, unless the work
budget ends first.
"""
from __future__ import annotations

import time

import numpy as np

from ctroad.planning.base import Budget, LocalProblem, PlannerSpecs, PlanResult, PlanStats
from ctroad.planning.registry import PlannerUnavailableError, _REQUIRES

INSTALL_HINT = _REQUIRES["ompl-rrtconnect"][1]
#: OMPL's PlannerData tags RRT-Connect's start tree 1 (its goal tree 2).
START_TREE = 1


def _ompl():
    try:
        from ompl import base as ob, geometric as og, util as ou
    except ImportError as exc:
        raise PlannerUnavailableError(f"planner 'ompl-rrtconnect' needs OMPL's Python wheel: {INSTALL_HINT}") from exc
    return ob, og, ou


class OMPLRRTConnect:
    """RRT-Connect over (q, key frame). Options: see the module docstring; `time_limit_s`
    is a wall-clock safety net per call (the check budget, or the deadline of a
    wall-clock run, is what normally ends a call)."""

    name = "ompl-rrtconnect"

    def __init__(self, *, speed_fraction: float = 0.95, time_weight: float = 0.05, range_rad: float = 0.6,
                 goal_samples: int = 6, attempts: int = 3, time_limit_s: float = 2.0, motion_max_depth: int = 6,
                 follow_goal: bool = True, lookahead_frames: int = 5, adaptive_lookahead: int = 6):
        self._ob, self._og, self._ou = _ompl()  # fail at creation, with the install command
        # The improved C-T roadmap search's horizon and its boost after a failure, so both
        # see obstacles as early; the same checker and its cache across calls; a prefix
        # when the budget runs out.
        self.specs = PlannerSpecs(lookahead_frames=int(lookahead_frames), adaptive_lookahead=int(adaptive_lookahead),
                                  memoize=True, anytime=True, exact_motions=True)
        self._ou.setLogLevel(self._ou.LOG_NONE)
        self.speed_fraction = float(speed_fraction)
        self.time_weight = float(time_weight)
        self.range_rad = float(range_rad)
        self.goal_samples = int(goal_samples)
        self.attempts = int(attempts)
        self.time_limit_s = float(time_limit_s)
        self.motion_max_depth = int(motion_max_depth)
        self.follow_goal = bool(follow_goal)
        self._problem: _Problem | None = None   # built on the first call, for its group's DOFs

    def solve(self, problem: LocalProblem, budget: Budget | int) -> PlanResult:
        budget = Budget.of(budget)
        t0 = time.perf_counter()
        checker = problem.context.checker
        checks0 = checker.checks[problem.group]
        if self._problem is None or self._problem.dof != problem.start.size:
            self._problem = _Problem(self, problem.start.size)
        stats = PlanStats()
        call = _Call(self, problem, budget, t0)
        result = self._problem.run(call, stats)
        stats.checks = checker.checks[problem.group] - checks0
        stats.elapsed_s = time.perf_counter() - t0
        stats.reached = result.keyframes.shape[0] if result.success else call.deepest
        result.stats = stats
        return result


class _Call:
    """One call's problem seen in the state space: configurations, checks, the budget."""

    def __init__(self, o: OMPLRRTConnect, p: LocalProblem, budget: Budget, t0: float):
        self.o, self.p, self.budget, self.t0 = o, p, budget, t0
        self.dof = p.start.size
        self.r = p.graph.r
        self.vmax = o.speed_fraction * self.r  # rad per key frame
        self.ctx = p.context
        self._checks0 = self.ctx.checker.checks[p.group]
        self.origin = np.asarray(p.goals, float) if o.follow_goal else np.zeros((p.n + 1, self.dof))
        self.start_delta = p.start - self.origin[0]
        # What the start tree holds, as (k, delta bytes): RRT-Connect adds a state to a
        # tree right after the motion to it from the tree's node was found valid.
        self._tree = {(0, self.start_delta.tobytes())}
        self.deepest = 0            # the latest key frame the start tree reached

    # -- budget ----------------------------------------------------------------------------
    def used(self) -> int:
        return self.ctx.checker.checks[self.p.group] - self._checks0

    def out_of_budget(self) -> bool:
        """The work budget or the safety net is spent, or the deadline has passed and the
        start tree has a key frame to answer with."""
        if self.used() >= self.budget.checks or time.perf_counter() - self.t0 > self.o.time_limit_s:
            return True
        return self.budget.out_of_time() and self.deepest > 0

    # -- checks ----------------------------------------------------------------------------
    def within_limits(self, qs: np.ndarray) -> bool:
        return bool(np.all(qs >= self.p.lower - 1e-12) and np.all(qs <= self.p.upper + 1e-12))

    def state_valid(self, k: int, delta: np.ndarray) -> bool:
        if self.out_of_budget():
            return False  # end the search: OMPL sees only invalid states from here on
        if k == 0:   # at key frame 0 the limb is where it is
            return np.array_equal(delta, self.start_delta) and self._free(0, self.p.start)
        q = self.origin[k] + delta
        if not self.within_limits(q):
            return False
        return self._free(k, q)

    def _free(self, k: int, q: np.ndarray) -> bool:
        env, own = self.ctx.clearance(k, q[None, :])
        return min(float(env[0]), float(own[0])) > self.p.margin

    def frames_between(self, ka: int, da: np.ndarray, kb: int, db: np.ndarray) -> np.ndarray:
        """(kb - ka + 1, dof) the key frames ka..kb of the motion, delta linear in k
        (key frame 0, the start, as it is: not rounded through an offset)."""
        f = (np.arange(ka, kb + 1) - ka)[:, None] / (kb - ka)
        qs = self.origin[ka:kb + 1] + da + f * (db - da)
        if ka == 0:
            qs[0] = self.p.start
        return qs

    def motion_valid(self, ka: int, da: np.ndarray, kb: int, db: np.ndarray) -> bool:
        if kb <= ka or self.out_of_budget():
            return False
        qs = self.frames_between(ka, da, kb, db)
        if np.any(np.linalg.norm(np.diff(qs, axis=0), axis=1) > self.vmax) or not self.within_limits(qs):
            return False
        if not self.path_free(np.arange(ka, kb + 1), qs):
            return False
        if (ka, da.tobytes()) in self._tree:
            self._tree.add((kb, db.tobytes()))
            self.deepest = max(self.deepest, kb)
        return True

    def path_free(self, ks: np.ndarray, qs: np.ndarray) -> bool:
        """Are the key frames qs (m, dof) at ks (m,) (consecutive) free, and every motion
        between them free at every instant? One batch of clearances, one of motions."""
        env, own = self.ctx.clearance_many(ks, qs)
        c = list(zip(env.tolist(), own.tolist()))
        if min(min(e, o) for e, o in c) <= self.p.margin:
            return False
        motions = [(int(ks[i]), qs[i - 1], qs[i], c[i - 1], c[i]) for i in range(1, len(ks))]
        return all(self.ctx.motions_free(motions, self.o.motion_max_depth))

    # -- the goal ----------------------------------------------------------------------------
    def goal_configs(self) -> list[np.ndarray]:
        """Free configurations at k = n reachable at the speed limit: the goal function's
        own, else samples around it (a batch of `goal_samples` at a time, farther out as
        the nearer ones collide, until that many are free)."""
        p, n = self.p, self.p.n
        goal = np.clip(p.goals[n], p.lower, p.upper)
        out = self._free_goals(goal[None, :])
        if out:
            return out
        for ring in range(12):
            if len(out) >= self.o.goal_samples or self.out_of_budget():
                break
            direction = p.rng.normal(size=(self.o.goal_samples, self.dof))
            direction /= np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-12)
            radius = self.r * (0.5 + ring) * p.rng.uniform(size=(len(direction), 1))
            out += self._free_goals(np.clip(goal + radius * direction, p.lower, p.upper))
        return out

    def _free_goals(self, qs: np.ndarray) -> list[np.ndarray]:
        """Of configurations (m, dof) at k = n, those within reach of the start at the
        speed limit and free (one batch)."""
        p = self.p
        qs = qs[np.linalg.norm(qs - p.start, axis=1) <= self.vmax * p.n]
        if not len(qs):
            return []
        env, own = self.ctx.clearance(p.n, qs)
        return [q for q, e, o in zip(qs, env, own) if min(e, o) > p.margin]


class _Hooks:
    """What OMPL calls back (state validity, motion validity, termination), answered by
    the current call. It holds no OMPL object: a callback that held its own setup would
    make a reference cycle through C++, which no collector sees."""

    def __init__(self, dof: int):
        self.dof = dof
        self.call: _Call | None = None

    def split(self, state) -> tuple[int, np.ndarray]:
        """An OMPL state -> (key frame, offsets (dof,))."""
        offsets = state[0]
        return state[1].value, np.array([offsets[i] for i in range(self.dof)])

    def state_valid(self, state) -> bool:
        k, delta = self.split(state)
        return self.call.state_valid(k, delta)

    def motion_valid(self, a, b) -> bool:
        ka, da = self.split(a)
        kb, db = self.split(b)
        return self.call.motion_valid(ka, da, kb, db)

    def stop(self) -> bool:
        return self.call.out_of_budget()


class _Problem:
    """OMPL's side, built once per group: the C-T space, the validity checker and the
    motion validator (which ask the current call, through :class:`_Hooks`), and
    RRT-Connect itself."""

    def __init__(self, o: OMPLRRTConnect, dof: int):
        ob, og = o._ob, o._og
        self.o, self.dof = o, dof
        self.hooks = _Hooks(dof)
        self.space = ob.CompoundStateSpace()
        self.offsets = ob.RealVectorStateSpace(dof)
        self.frames = ob.DiscreteStateSpace(0, 1)
        self.space.addSubspace(self.offsets, 1.0)
        self.space.addSubspace(self.frames, 1.0)   # weighted per call: time_weight * r
        self._bounds = ob.RealVectorBounds(dof)
        self._bounds.setLow(-1.0)
        self._bounds.setHigh(1.0)
        self.offsets.setBounds(self._bounds)
        self.ss = og.SimpleSetup(self.space)
        self.si = self.ss.getSpaceInformation()
        self.ss.setStateValidityChecker(self.hooks.state_valid)
        self.si.setMotionValidator(_MotionValidator(self.si, self.hooks))
        self.planner = og.RRTConnect(self.si)
        self.planner.setRange(o.range_rad)
        self.ss.setPlanner(self.planner)
        self.ptc = ob.PlannerTerminationCondition(self.hooks.stop)
        self._split = self.hooks.split

    # -- one call ------------------------------------------------------------------------
    def _state(self, k: int, delta: np.ndarray):
        st = self.space.allocState()
        offsets = st[0]
        for i, v in enumerate(delta.tolist()):
            offsets[i] = v
        st[1].value = int(k)
        return st

    def _aim(self, call: _Call) -> None:
        """This call's bounds: offsets that reach every configuration within the joint
        limits at every key frame, key frames 0..n."""
        p = call.p
        low = p.lower - call.origin.max(axis=0)
        high = p.upper - call.origin.min(axis=0)
        for i in range(self.dof):
            self._bounds.setLow(i, float(low[i]))
            self._bounds.setHigh(i, float(high[i]))
        self.offsets.setBounds(self._bounds)
        self.frames.setBounds(0, p.n)
        self.space.setSubspaceWeight(1, self.o.time_weight * call.r)
        self.space.setup()

    def run(self, call: _Call, stats: PlanStats) -> PlanResult:
        ob, og, ou = self.o._ob, self.o._og, self.o._ou
        p, n = call.p, call.p.n
        self.hooks.call = call
        try:
            if not call._free(0, p.start):
                return PlanResult(False, None, reason="start collides")
            goals = call.goal_configs()
            if not goals:
                stats.budget_exhausted = call.out_of_budget()
                return PlanResult(False, None, reason="no free goal state at the last key frame")
            self._aim(call)
            # OMPL draws every generator's seed from one global seed: set it before the
            # samplers are made (clear() drops the planner's), from the call's generator.
            ou.RNG.setSeed(int(p.rng.integers(1, 2**31 - 1)))
            self.ss.clear()
            self.ss.setStartState(self._state(0, call.start_delta))
            goal = ob.GoalStates(self.si)
            for q in goals:
                goal.addState(self._state(n, q - call.origin[n]))
            self.ss.setGoal(goal)
            self.ss.setup()
            reason = "no path within the budget"
            for _ in range(max(1, self.o.attempts)):
                if call.out_of_budget():
                    break
                self.ss.solve(self.ptc)
                stats.expanded += 1
                if not self.ss.haveExactSolutionPath():
                    break
                path = self.ss.getSolutionPath()
                # Shortcuts (through our motion validator: still forward in time, speed
                # limited and checked) pull the path back to the goal function.
                og.PathSimplifier(self.si).reduceVertices(path, max(2, path.getStateCount()) * 2)
                frames = self._key_frames([self._split(path.getState(i)) for i in range(path.getStateCount())])
                if frames is not None and len(frames) == n + 1 and call.path_free(np.arange(n + 1), frames):
                    return PlanResult(True, frames[1:])
                reason = "the path's key frames failed the exact check"
                self.ss.clear()   # drop the trees; the next solve starts afresh (the RNG goes on)
            stats.budget_exhausted = call.out_of_budget()
            if stats.budget_exhausted:
                return self._prefix(call, reason)
            return PlanResult(False, None, reason=reason)
        finally:
            self.hooks.call = None

    def _key_frames(self, vertices: list[tuple[int, np.ndarray]]) -> np.ndarray | None:
        """(k_last + 1, dof) the key frames of a path of states (k, delta), delta linear
        in k between them, as its motions were checked."""
        call = self.hooks.call
        if vertices[0][0] != 0 or any(kb <= ka for (ka, _), (kb, _) in zip(vertices, vertices[1:])):
            return None   # cannot happen with our motion validator; refuse rather than guess
        parts = [call.frames_between(ka, da, kb, db)[1:] for (ka, da), (kb, db) in zip(vertices, vertices[1:])]
        return np.concatenate([call.p.start[None, :], *parts])

    def _prefix(self, call: _Call, reason: str) -> PlanResult:
        """The start tree's path to its latest key frame (anytime), else a failure."""
        data = self.o._ob.PlannerData(self.si)
        self.planner.getPlannerData(data)
        best, best_k, best_off = None, 0, np.inf
        for i in range(data.numVertices()):
            vertex = data.getVertex(i)
            if vertex.getTag() != START_TREE:
                continue
            k, delta = self._split(vertex.getState())
            off = float(np.linalg.norm(delta))
            if k > best_k or (k == best_k and off < best_off):
                best, best_k, best_off = i, k, off
        if best is None:
            return PlanResult(False, None, reason=reason)
        chain = [best]
        while not data.isStartVertex(chain[-1]):
            parents = data.getIncomingEdges(chain[-1])
            if not parents:
                return PlanResult(False, None, reason=reason)
            chain.append(parents[0])
        vertices = [self._split(data.getVertex(i).getState()) for i in reversed(chain)]
        frames = self._key_frames(vertices)
        if frames is None or len(frames) < 2 or not call.path_free(np.arange(len(frames)), frames):
            return PlanResult(False, None, reason=reason)
        m = len(frames) - 1
        if m == call.p.n:   # the start tree got to the last key frame: any free state there ends a path
            return PlanResult(True, frames[1:])
        return PlanResult(True, frames[1:], reason=f"{reason}: a prefix of {m}", partial=True)


def _validator_class():
    ob, _, _ = _ompl()

    class MotionValidator(ob.MotionValidator):
        """Forward in time, speed-limited, checked exactly (see the module)."""

        def __init__(self, si, hooks: _Hooks):
            super().__init__(si)
            self.hooks = hooks

        def checkMotion(self, a, b, *last_valid):
            return bool(self.hooks.motion_valid(a, b))

    return MotionValidator


def _MotionValidator(si, hooks: _Hooks):
    global _VALIDATOR
    if _VALIDATOR is None:
        _VALIDATOR = _validator_class()
    return _VALIDATOR(si, hooks)


_VALIDATOR = None
