"""A reactive limb: pulled towards the goal function, pushed away from obstacles.

The virtual-force-field idea of the paper's related work, one step per key frame
and no search: at key frame ``d`` the limb at ``q`` moves by

    F = k_att * (GF(t_d) - q) + k_rep * sum over env/self of  (1/c - 1/c0) / c^2 * grad c

where ``c`` is the clearance (m) of ``q``: from the scene, the smallest over key
frames ``d … d + sight_frames`` (the root walks on, so an obstacle ahead comes
closer: a push that waits for it to be near is too late for a limb limited to
``r`` per key frame); from the avatar's own body, at ``d``. ``grad c`` is its
gradient over the group's DOFs by central finite differences (``2 * dof``
checks), each term only when nearer than its influence distance ``c0``
(``influence_m``, ``influence_self_m``: the natural swing passes the torso a few
cm away, and must not be pushed off for that). The step is clipped to ``speed_fraction * r`` (the limb-speed limit) and
to the joint limits, and must be free at the key frame (clearance > margin) and
over the whole motion (:meth:`SegmentContext.motion_free`). If it is not, shorter
steps along F, then the pure repulsion, then holding still are tried; when none
is free the call fails honestly at that key frame (a reactive limb has no way
back).
"""
from __future__ import annotations

import time

import numpy as np

from ctroad.planning.base import Budget, LocalProblem, PlannerSpecs, PlanResult, PlanStats


class PotentialFieldPlanner:
    name = "potential-field"
    # The key frames beyond the queue are its sight: what the push sees coming (only
    # what fits in the queue is committed).
    specs = PlannerSpecs(lookahead_frames=2, exact_motions=True)

    def __init__(self, *, k_att: float = 1.0, k_rep: float = 0.002, influence_m: float = 0.25,
                 influence_self_m: float = 0.03, sight_frames: int = 2, fd_step_rad: float = 0.02,
                 speed_fraction: float = 0.95, motion_max_depth: int = 6):
        self.k_att = float(k_att)
        self.k_rep = float(k_rep)
        self.influence_m = float(influence_m)
        self.influence_self_m = float(influence_self_m)
        self.sight_frames = int(sight_frames)
        self.fd_step_rad = float(fd_step_rad)
        self.speed_fraction = float(speed_fraction)
        self.motion_max_depth = int(motion_max_depth)

    def solve(self, problem: LocalProblem, budget: Budget | int) -> PlanResult:
        budget = Budget.of(budget)
        t0 = time.perf_counter()
        ctx = problem.context
        checks0 = ctx.checker.checks[problem.group]
        stats = PlanStats()
        result = self._run(problem, budget, stats, lambda: ctx.checker.checks[problem.group] - checks0)
        stats.checks = ctx.checker.checks[problem.group] - checks0
        stats.elapsed_s = time.perf_counter() - t0
        result.stats = stats
        return result

    # -- forces ------------------------------------------------------------------------------
    def repulsion(self, p: LocalProblem, d: int, q: np.ndarray) -> np.ndarray:
        """(dof,) the push away from what is near q now or within `sight_frames` (the
        nearest such obstacle: the root walks on, so what is ahead comes closer)."""
        ctx = p.context
        depths = np.arange(d, min(d + self.sight_frames, p.n) + 1)
        env = np.array([ctx.clearance(int(e), q[None, :])[0][0] for e in depths])
        own = float(ctx.clearance(d, q[None, :])[1][0])
        force = np.zeros_like(q)
        worst = int(np.argmin(env))
        for kind, c, depth, c0 in (("env", env[worst], int(depths[worst]), self.influence_m),
                                   ("self", own, d, self.influence_self_m)):
            if c >= c0:
                continue
            h = self.fd_step_rad
            probes = np.clip(np.concatenate([q + h * np.eye(q.size), q - h * np.eye(q.size)]), p.lower, p.upper)
            pe, po = ctx.clearance(depth, probes)
            values = pe if kind == "env" else po
            span = probes[:q.size].diagonal() - probes[q.size:].diagonal()
            grad = (values[:q.size] - values[q.size:]) / np.where(span > 0, span, 1.0)
            ck = max(float(c), 1e-3)  # in contact: push as hard as at 1 mm
            force += (1.0 / ck - 1.0 / c0) / ck ** 2 * grad
        return self.k_rep * force

    # -- the walk ----------------------------------------------------------------------------
    def _run(self, p: LocalProblem, budget: Budget, stats: PlanStats, used) -> PlanResult:
        ctx, vmax = p.context, self.speed_fraction * p.graph.r
        q = np.asarray(p.start, float)
        env, own = ctx.clearance(0, q[None, :])
        c = (float(env[0]), float(own[0]))
        if min(c) <= p.margin:
            return PlanResult(False, None, reason="start collides")
        frames = []
        for d in range(1, p.n + 1):
            if budget.spent(used()):
                stats.budget_exhausted = True
                return PlanResult(False, None, reason="budget exhausted")
            stats.expanded += 1
            push = self.repulsion(p, d, q)
            step = self.k_att * (p.goals[d] - q) + push
            found = None
            for cand in self._candidates(q, step, push, vmax, p):
                ce, co = ctx.clearance(d, cand[None, :])
                cc = (float(ce[0]), float(co[0]))
                if min(cc) > p.margin and ctx.motion_free(d, q, cand, c, cc, self.motion_max_depth):
                    found = (cand, cc)
                    break
            if found is None:
                return PlanResult(False, None, reason=f"no free step at key frame {d}")
            q, c = found
            frames.append(q)
        return PlanResult(True, np.array(frames))

    @staticmethod
    def _candidates(q, step, push, vmax, p):
        """Steps to try, best first: along F (full, half, quarter), the pure push, stay."""
        def limited(v):
            norm = float(np.linalg.norm(v))
            v = v if norm <= vmax else v * (vmax / norm)
            return np.clip(q + v, p.lower, p.upper)

        out = [limited(step), limited(step / 2), limited(step / 4)]
        if np.any(push):
            out.append(limited(push))
        out.append(q.copy())
        return out
