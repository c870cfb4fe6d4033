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
over the whole motion. If it is not, shorter steps along F, then the pure repulsion,
then holding still are tried; when none is free the call fails honestly at that key
frame (a reactive limb has no way back).

Every query goes through the segment's :class:`~ctroad.planning.context.SegmentContext`,
the compiled batched checker (and its cache across calls) the C-T roadmap search uses,
a batch at a time: a key frame's clearances over its sight in one
:meth:`~ctroad.planning.context.SegmentContext.clearance_many` call, the gradient's
probes of both kinds in one, the best step alone (it is nearly always free), and the
other steps at once when it is not (one call for their key frames, one
:meth:`~ctroad.planning.context.SegmentContext.motions_free` for their motions).

Anytime: when the work budget runs out (or the deadline passes, once it has a key
frame) it answers the key frames it has walked, a prefix (``PlanResult.partial``):
each was checked, motion included, before the next was taken.
"""
from __future__ import annotations

import time

import numpy as np

from ctroad.planning.base import Budget, LocalProblem, PlannerSpecs, PlanResult, PlanStats


class PotentialFieldPlanner:
    name = "potential-field"
    def __init__(self, *, k_att: float = 1.0, k_rep: float = 0.002, influence_m: float = 0.25,
                 influence_self_m: float = 0.03, sight_frames: int = 2, fd_step_rad: float = 0.02,
                 speed_fraction: float = 0.95, motion_max_depth: int = 6, lookahead_frames: int = 2,
                 adaptive_lookahead: int = 0):
        # The key frames beyond the queue are its sight: what the push sees coming (only
        # what fits in the queue is committed; a longer horizon only gives a reactive limb
        # more key frames to fail in: on A-D it failed as often, its calls twice as long).
        # The same checker and its cache across calls; a prefix when the budget runs out.
        self.specs = PlannerSpecs(lookahead_frames=int(lookahead_frames), adaptive_lookahead=int(adaptive_lookahead),
                                  memoize=True, anytime=True, exact_motions=True)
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
        env, own = ctx.clearance_many(depths, np.repeat(q[None, :], len(depths), axis=0))
        worst = int(np.argmin(env))
        near = [(kind, float(c), int(depth), c0) for kind, c, depth, c0 in
                (("env", env[worst], depths[worst], self.influence_m), ("self", own[0], d, self.influence_self_m))
                if c < c0]
        force = np.zeros_like(q)
        if not near:
            return force
        h, dof = self.fd_step_rad, q.size
        probes = np.clip(np.concatenate([q + h * np.eye(dof), q - h * np.eye(dof)]), p.lower, p.upper)
        span = probes[:dof].diagonal() - probes[dof:].diagonal()
        # Both kinds' probes in one batch, each at its own key frame.
        pe, po = ctx.clearance_many(np.concatenate([np.full(2 * dof, depth) for _, _, depth, _ in near]),
                                    np.concatenate([probes] * len(near)))
        for i, (kind, c, _, c0) in enumerate(near):
            values = (pe if kind == "env" else po)[2 * dof * i:2 * dof * (i + 1)]
            grad = (values[:dof] - values[dof:]) / np.where(span > 0, span, 1.0)
            ck = max(c, 1e-3)  # in contact: push as hard as at 1 mm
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
        frames: list[np.ndarray] = []
        for d in range(1, p.n + 1):
            # The work budget is spent; or the deadline has passed and there is a key
            # frame to answer with.
            if used() >= budget.checks or (budget.out_of_time() and frames):
                stats.budget_exhausted = True
                return self._prefix(frames, "budget exhausted")
            stats.expanded += 1
            push = self.repulsion(p, d, q)
            step = self.k_att * (p.goals[d] - q) + push
            found = self._step(p, d, q, c, self._candidates(q, step, push, vmax, p))
            if found is None:
                return PlanResult(False, None, reason=f"no free step at key frame {d}")
            q, c = found
            frames.append(q)
        return PlanResult(True, np.array(frames))

    def _step(self, p: LocalProblem, d: int, q: np.ndarray, c: tuple[float, float],
              candidates: list[np.ndarray]) -> tuple[np.ndarray, tuple[float, float]] | None:
        """The first of `candidates` (best first) free at key frame d with a free motion
        from q: the best alone, then the others in one batch."""
        ctx = p.context
        for batch in (candidates[:1], candidates[1:]):
            env, own = ctx.clearance(d, np.array(batch))
            free = [(cand, (float(e), float(o))) for cand, e, o in zip(batch, env, own) if min(e, o) > p.margin]
            ok = ctx.motions_free([(d, q, cand, c, cc) for cand, cc in free], self.motion_max_depth) if free else []
            for (cand, cc), fine in zip(free, ok):
                if fine:
                    return cand, cc
        return None

    @staticmethod
    def _prefix(frames: list[np.ndarray], reason: str) -> PlanResult:
        """The key frames walked so far as an anytime answer, else a failure."""
        if not frames:
            return PlanResult(False, None, reason=reason)
        return PlanResult(True, np.array(frames), reason=f"{reason}: a prefix of {len(frames)}", partial=True)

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
