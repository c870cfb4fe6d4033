"""OMPL's RRT-Connect in the group's C-T space (configuration × time).

The state is ``(delta_1 … delta_dof, tau)`` with ``tau = s * r``: ``s`` in [0, n]
is the position in key frames and ``r`` the activity graph's edge radius (the
limb-speed limit per key frame), so one key frame of time weighs as much as the
largest allowed step in the metric RRT-Connect uses to pick nearest neighbours.
With ``follow_goal`` (default) the configuration is ``q = GF(s) + delta``, the goal
function (interpolated between key frames as playback does) plus an offset: the
same C-T space in coordinates that move with the goal, so RRT-Connect's straight
segments follow the natural swing instead of cutting across it. Without it,
``delta`` is ``q`` itself.

* A state is valid when the group's configuration is collision-free at that time
  (parents interpolated between key frames: :meth:`SegmentContext.clearance_at`)
  with more than ``problem.margin`` of clearance.
* A motion is valid when time increases, the limb moves at most
  ``speed_fraction * r`` per key frame (so the key frames resampled from the path
  are closer than ``r``, the CTN rule, by the triangle inequality), and it is
  collision-free at every instant: the clearance bound of
  :mod:`ctroad.planning.context` applied to each piece of the motion inside one
  key-frame interval, bisected where the bound is not enough (far fewer checks
  than OMPL's sampled check, and exact). RRT-Connect checks the goal tree's motions in time order.
* The goal is a set of states at ``s = n``: the goal function's configuration and,
  when it collides there, free configurations sampled around it.

The path is resampled at the key-frame times and the result is re-validated
exactly (:meth:`SegmentContext.motion_free`), so what it returns is collision-free
at every instant playback shows; a path that fails this is discarded and the
search runs again with what is left of the budget. OMPL's random generator is
seeded from ``problem.rng``, so a call is deterministic.
"""
from __future__ import annotations

import math
import time

import numpy as np

from ctroad.planning.base import Budget, LocalProblem, PlannerSpecs, PlanResult, PlanStats
from ctroad.planning.registry import PlannerUnavailableError, _REQUIRES

INSTALL_HINT = _REQUIRES["ompl-rrtconnect"][1]


def _ompl():
    try:
        from ompl import base as ob, geometric as og, util as ou
    except ImportError as exc:
        raise PlannerUnavailableError(f"planner 'ompl-rrtconnect' needs OMPL's Python wheel: {INSTALL_HINT}") from exc
    return ob, og, ou


class OMPLRRTConnect:
    """RRT-Connect over (q, t). Options: see the module docstring; `time_limit_s` is a
    wall-clock safety net per call (the check budget is what normally ends a call)."""

    name = "ompl-rrtconnect"
    # Same horizon as the improved C-T roadmap search, so both see obstacles as early.
    specs = PlannerSpecs(lookahead_frames=3, exact_motions=True)

    def __init__(self, *, speed_fraction: float = 0.95,
                 time_weight: float = 0.05, range_rad: float = 0.6, goal_samples: int = 6, attempts: int = 3,
                 time_limit_s: float = 2.0, motion_max_depth: int = 6, follow_goal: bool = True):
        self._ob, self._og, self._ou = _ompl()  # fail at creation, with the install command
        self._ou.setLogLevel(self._ou.LOG_NONE)
        self.speed_fraction = float(speed_fraction)
        self.time_weight = float(time_weight)
        self.range_rad = float(range_rad)
        self.goal_samples = int(goal_samples)
        self.attempts = int(attempts)
        self.time_limit_s = float(time_limit_s)
        self.motion_max_depth = int(motion_max_depth)
        self.follow_goal = bool(follow_goal)

    def solve(self, problem: LocalProblem, budget: Budget | int) -> PlanResult:
        budget = Budget.of(budget)
        t0 = time.perf_counter()
        checker = problem.context.checker
        checks0 = checker.checks[problem.group]
        stats = PlanStats()
        result = _Call(self, problem, budget, t0).run(stats)
        stats.checks = checker.checks[problem.group] - checks0
        stats.elapsed_s = time.perf_counter() - t0
        result.stats = stats
        return result


class _Call:
    """One call: the space, the validity and motion checks, the goal states."""

    def __init__(self, o: OMPLRRTConnect, p: LocalProblem, budget: Budget, t0: float):
        self.o, self.p, self.budget, self.t0 = o, p, budget, t0
        self.dof = p.start.size
        self.r = p.graph.r
        self.vmax = o.speed_fraction * self.r  # rad per key frame
        self.w = o.time_weight * self.r  # metric length of one key frame of time
        self.ctx = p.context
        self._checks0 = self.ctx.checker.checks[p.group]
        self.ks = np.arange(p.n + 1, dtype=float)
        self.origin = np.asarray(p.goals, float) if o.follow_goal else np.zeros((p.n + 1, self.dof))
        self._seen: dict[tuple[float, bytes], tuple[float, float]] = {}

    # -- budget ----------------------------------------------------------------------------
    def used(self) -> int:
        return self.ctx.checker.checks[self.p.group] - self._checks0

    def out_of_budget(self) -> bool:
        return self.budget.spent(self.used()) or time.perf_counter() - self.t0 > self.o.time_limit_s

    # -- checks ----------------------------------------------------------------------------
    def clearances(self, s: float, q: np.ndarray) -> tuple[float, float]:
        """(env, self) clearances (m) of q at s, kept for the call (tree nodes are asked
        again each time a motion from them is checked)."""
        key = (s, q.tobytes())
        c = self._seen.get(key)
        if c is None:
            env, own = self.ctx.clearance_at(s, q[None, :])
            c = self._seen[key] = (float(env[0]), float(own[0]))
        return c

    def free_at(self, s: float, q: np.ndarray) -> bool:
        return min(self.clearances(s, q)) > self.p.margin

    def origin_at(self, s: float) -> np.ndarray:
        """(dof,) the coordinates' origin at s: the goal function, linear between key frames."""
        return np.array([np.interp(s, self.ks, self.origin[:, j]) for j in range(self.dof)])

    def split(self, state) -> tuple[np.ndarray, float]:
        """An OMPL state -> (offset (dof,), s)."""
        return np.array([state[i] for i in range(self.dof)]), state[self.dof] / self.w

    def config(self, delta: np.ndarray, s: float) -> np.ndarray:
        return self.origin_at(s) + delta

    def within_limits(self, q: np.ndarray) -> bool:
        return bool(np.all(q >= self.p.lower - 1e-12) and np.all(q <= self.p.upper + 1e-12))

    def state_valid(self, state) -> bool:
        delta, s = self.split(state)
        if self.out_of_budget():
            return False  # end the search: OMPL sees only invalid states from here on
        q = self.config(delta, s)
        return self.within_limits(q) and self.free_at(s, q)

    def motion_valid(self, a, b) -> bool:
        da, sa = self.split(a)
        db, sb = self.split(b)
        ds = sb - sa
        if ds <= 1e-9:
            return False
        # The motion shown is piecewise linear in s, with kinks at key frames: the speed
        # limit holds on each piece.
        cuts = [sa] + [float(k) for k in range(math.floor(sa) + 1, math.ceil(sb)) if k < sb] + [sb]
        qs = [self.config(da + (c - sa) / ds * (db - da), c) for c in cuts]
        for c0, c1, q0, q1 in zip(cuts, cuts[1:], qs, qs[1:]):
            if np.linalg.norm(q1 - q0) > self.vmax * (c1 - c0):
                return False
        for c0, c1, q0, q1 in zip(cuts, cuts[1:], qs, qs[1:]):
            if not (self.within_limits(q1) and self.free_at(c1, q1)):
                return False
            if not self._piece_free(c0, q0, c1, q1, self.o.motion_max_depth):
                return False
        return True

    def _piece_free(self, s0: float, q0: np.ndarray, s1: float, q1: np.ndarray, levels: int) -> bool:
        """Is the linear motion (q0, s0) -> (q1, s1), inside one key-frame interval, free at
        every instant? The exact check of :mod:`ctroad.planning.context` on part of an
        interval: the parents move (s1 - s0) of their whole-interval displacement, the
        group its own; clearances at the ends that add up to more than that bound
        certify it, otherwise bisect (up to `levels` times)."""
        if self.out_of_budget():
            return False
        d = min(max(math.ceil(s0 + 1e-12), 1), self.p.n)
        ca, cb = self.clearances(s0, q0), self.clearances(s1, q1)
        parents_env = self.ctx.motion_bounds(d, q0, q0)[0]  # group still: the parents' share
        b_env, b_self = self.ctx.motion_bounds(d, q0, q1)
        b_env = (s1 - s0) * parents_env + (b_env - parents_env)
        if ca[0] + cb[0] > b_env and ca[1] + cb[1] > b_self:
            return True
        if levels == 0:
            return False
        sm, qm = (s0 + s1) / 2, (q0 + q1) / 2
        return (self.free_at(sm, qm) and self._piece_free(s0, q0, sm, qm, levels - 1)
                and self._piece_free(sm, qm, s1, q1, levels - 1))

    # -- the goal ----------------------------------------------------------------------------
    def goal_configs(self) -> list[np.ndarray]:
        """Free configurations at s = n reachable at the speed limit, the goal function's
        own first, then samples around it (farther out as the nearer ones collide)."""
        p, n = self.p, self.p.n
        reach = self.vmax * n
        out = []

        def take(q):
            if np.linalg.norm(q - p.start) <= reach and self.free_at(float(n), q):
                out.append(q)

        take(np.clip(p.goals[n], p.lower, p.upper))  # delta = 0 with follow_goal
        tries = 0
        while len(out) < (1 if out else self.o.goal_samples) and tries < 12 * self.o.goal_samples:
            if self.out_of_budget():
                break
            radius = self.r * (0.5 + tries / self.o.goal_samples)
            direction = p.rng.normal(size=self.dof)
            direction /= np.linalg.norm(direction) or 1.0
            q = np.clip(p.goals[n] + radius * p.rng.uniform() * direction, p.lower, p.upper)
            take(q)
            tries += 1
        return out

    # -- the call ----------------------------------------------------------------------------
    def run(self, stats: PlanStats) -> PlanResult:
        ob, og, ou = self.o._ob, self.o._og, self.o._ou
        p, n = self.p, self.p.n
        if not self.free_at(0.0, p.start):
            return PlanResult(False, None, reason="start collides")
        goals = self.goal_configs()
        if not goals:
            stats.budget_exhausted = self.out_of_budget()
            return PlanResult(False, None, reason="no free goal state at the last key frame")
        # OMPL draws every generator's seed from one global seed: set it before the
        # planner and its samplers are made, from the call's own generator.
        ou.RNG.setSeed(int(p.rng.integers(1, 2**31 - 1)))
        space = ob.RealVectorStateSpace(self.dof + 1)
        bounds = ob.RealVectorBounds(self.dof + 1)
        # Offsets that can reach every configuration within the joint limits at every s.
        low = p.lower - self.origin.max(axis=0)
        high = p.upper - self.origin.min(axis=0)
        for i in range(self.dof):
            bounds.setLow(i, float(low[i]))
            bounds.setHigh(i, float(high[i]))
        bounds.setLow(self.dof, 0.0)
        bounds.setHigh(self.dof, n * self.w)
        space.setBounds(bounds)
        ss = og.SimpleSetup(space)
        si = ss.getSpaceInformation()
        ss.setStateValidityChecker(self.state_valid)
        validator = _MotionValidator(si, self)
        si.setMotionValidator(validator)
        start = self._state(space, p.start - self.origin[0], 0.0)
        goal = ob.GoalStates(si)
        for q in goals:
            goal.addState(self._state(space, q - self.origin[n], float(n)))
        ss.setStartState(start)
        ss.setGoal(goal)
        planner = og.RRTConnect(si)
        planner.setRange(self.o.range_rad)
        ss.setPlanner(planner)
        ss.setup()
        ptc = ob.PlannerTerminationCondition(self.out_of_budget)
        reason = "no path within the budget"
        for _ in range(max(1, self.o.attempts)):
            if self.out_of_budget():
                break
            ss.solve(ptc)
            if not ss.haveExactSolutionPath():
                break
            path = ss.getSolutionPath()
            # Shortcuts (through our motion validator, so still monotonic and
            # speed-limited) pull the path back to the goal function's coordinates.
            og.PathSimplifier(si).reduceVertices(path, max(2, path.getStateCount()) * 2)
            frames = self._resample(path)
            stats.expanded += 1
            if frames is not None and self._certified(frames):
                return PlanResult(True, frames[1:])
            reason = "resampled key frames failed the exact motion check"
            ss.clear()  # drop the trees; the next solve starts afresh (the RNG goes on)
        stats.budget_exhausted = self.out_of_budget()
        return PlanResult(False, None, reason=reason)

    def _state(self, space, q: np.ndarray, s: float):
        st = space.allocState()
        for i, v in enumerate(q):
            st[i] = float(v)
        st[self.dof] = s * self.w
        return st

    def _resample(self, path) -> np.ndarray | None:
        """(n+1, dof) key frames: the piecewise-linear path read at s = 0..n."""
        pts = np.array([[path.getState(i)[j] for j in range(self.dof + 1)] for i in range(path.getStateCount())])
        s = pts[:, -1] / self.w
        if np.any(np.diff(s) <= 0):
            return None  # cannot happen with our motion validator; refuse rather than guess
        frames = np.stack([np.interp(self.ks, s, pts[:, j]) for j in range(self.dof)], axis=1) + self.origin
        frames[0] = self.p.start
        return frames

    def _certified(self, frames: np.ndarray) -> bool:
        """Every key frame free and every motion between them free at every instant, and
        each step within the speed limit (strictly less than r)."""
        steps = np.linalg.norm(np.diff(frames, axis=0), axis=1)
        if np.any(steps >= self.r):
            return False
        prev = None
        for d in range(self.p.n + 1):
            env, own = self.ctx.clearance(d, frames[d][None, :])
            c = (float(env[0]), float(own[0]))
            if min(c) <= self.p.margin:
                return False
            if prev is not None and not self.ctx.motion_free(d, frames[d - 1], frames[d], prev, c,
                                                             self.o.motion_max_depth):
                return False
            prev = c
        return True


def _validator_class():
    ob, _, _ = _ompl()

    class MotionValidator(ob.MotionValidator):
        """Time monotonic, speed-limited, sampled collision check (see the module)."""

        def __init__(self, si, call: _Call):
            super().__init__(si)
            self.call = call

        def checkMotion(self, a, b, *last_valid):
            return self.call.motion_valid(a, b)

    return MotionValidator


def _MotionValidator(si, call: _Call):
    global _VALIDATOR
    if _VALIDATOR is None:
        _VALIDATOR = _validator_class()
    return _VALIDATOR(si, call)


_VALIDATOR = None
