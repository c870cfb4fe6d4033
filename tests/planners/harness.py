"""The same small problems for every planner, and the checks every answer must pass.

A problem is one local group over ``n`` key frames while the root walks straight
on at walking speed from ``z0`` (m) along the scene's heading, built by
:class:`ctroad.planning.segment.GroupPlanner` exactly as a run builds it.
"""
from __future__ import annotations

import numpy as np

from ctroad.avatar.skeleton import load_skeleton
from ctroad.collision.checker import CollisionChecker
from ctroad.params import Params
from ctroad.planning.base import LocalProblem, PlannerSpecs, PlanResult
from ctroad.planning.segment import GroupPlanner
from ctroad.scene.model import Scene, load_scene
from tests.core.fields import scene_of

PARAMS = Params()
SKELETON = load_skeleton()

# name -> (scene, group, z0 in m, n): where the natural motion meets an obstacle, and
# where it does not, and one that starts in collision.
PROBLEMS = {
    "free": (None, "hr", 0.0, 6),
    "table-left-hand": ("A", "hl", 0.2, 6),
    "post-right-hand": ("A", "hr", 3.2, 6),
    "beam-waist": ("A", "waist", 2.2, 6),
    "starts-in-collision": ("A", "hl", 1.2, 4),
}


class _Capture:
    """Stands in for a planner to take the problem GroupPlanner builds."""

    specs = PlannerSpecs()

    def solve(self, problem, budget):
        self.problem = problem
        return PlanResult(False, None)


def build(name: str) -> LocalProblem:
    """A fresh problem (own checker, graph and seeded generator) for `name`."""
    scene_name, group, z0, n = PROBLEMS[name]
    return build_in(scene_of([]) if scene_name is None else load_scene(scene_name), group, z0, n)


def build_in(scene: Scene, group: str, z0: float, n: int) -> LocalProblem:
    """The problem of `group` over n key frames from z0 (m) in any scene."""
    checker = CollisionChecker(SKELETON, scene)
    cap = _Capture()
    gp = GroupPlanner(group, checker, PARAMS, cap, seed=0)
    times = np.arange(n + 1) * PARAMS.t_interval_s
    dist = z0 + times * PARAMS.walk_speed
    parents = np.zeros((n + 1, len(SKELETON.dof_index)))
    parents[:, SKELETON.group_slice("root")] = scene.start
    parents[:, SKELETON.dof_index["z"]] = scene.start[1] + dist
    start = gp.goal.sample(times[:1], dist[:1])[0]
    gp.plan(0, parents, start, times, dist)
    return cap.problem


def violations(p: LocalProblem, result: PlanResult, samples: int = 8, *, motions: bool = True) -> list[str]:
    """What is wrong with a successful answer (empty when nothing): shape, joint limits,
    the speed limit (consecutive key frames closer than r), a key frame within the
    margin (for an anytime prefix, over its key frames), and with `motions`: a motion that SegmentContext.motion_free refuses, or a
    contact found by CollisionChecker.contacts at `samples` instants of each motion."""
    out = []
    frames = np.asarray(result.keyframes, float)
    # an anytime answer is a prefix: key frames 1..m, m >= 1, each checked like a whole one's
    m = len(frames) if result.partial and frames.ndim == 2 and 1 <= len(frames) < p.n else p.n
    if frames.shape != (m, p.start.size):
        return [f"key frames of shape {frames.shape}, expected {(m, p.start.size)}"]
    path = np.vstack([p.start, frames])
    if np.any(frames < p.lower - 1e-9) or np.any(frames > p.upper + 1e-9):
        out.append("outside the joint limits")
    steps = np.linalg.norm(np.diff(path, axis=0), axis=1)
    if np.any(steps >= p.graph.r):
        out.append(f"speed limit: step {steps.max():.3f} >= r {p.graph.r}")
    ctx = p.context
    clear = [tuple(float(v[0]) for v in ctx.clearance(d, path[d][None, :])) for d in range(m + 1)]
    for d in range(1, m + 1):
        if min(clear[d]) <= p.margin:
            out.append(f"key frame {d} within the margin: {clear[d]}")
        if motions and not ctx.motion_free(d, path[d - 1], path[d], clear[d - 1], clear[d], 8):
            out.append(f"motion into key frame {d} refused by motion_free")
    if not motions:
        return out
    checker = ctx.checker
    own_shapes = set(checker.kin.group_shape_names(p.group))
    sl = checker.skeleton.group_slice(p.group)
    for d in range(1, m + 1):
        for f in np.linspace(0.0, 1.0, samples + 1)[1:]:
            q = (1 - f) * ctx.parents[d - 1] + f * ctx.parents[d]
            q[sl] = (1 - f) * path[d - 1] + f * path[d]
            hits = [c for c in checker.contacts(q) if c.shape in own_shapes]
            if hits:
                out.append(f"contact at key frame {d - 1}+{f:.2f}: {hits[0]}")
    return out
