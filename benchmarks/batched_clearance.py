"""The batched collision path beside the exact coal path it replaced, on the same
configurations: configurations checked per second per group, and their verdicts.

For scenes A-D and random obstacle fields (boxes and cylinders beside and above the
path), random configurations of each local group (joint values uniform within their
limits; the root at random points along the path; for an arm, a random waist) are
checked three ways, timed in the same run:

* ``exact, 1/call``: the exact path (:class:`ctroad.collision.exact.ExactClearance`:
  coal for every pair a cheap bound does not put beyond the cap), one configuration
  per call, as the depth-first search used to ask;
* ``exact, batch``: the exact path with the whole batch in one call;
* ``batched``: the checker's path (forward kinematics and sphere / box bounds in one
  compiled call, coal only for pairs nearer than ``exact_below``: the planner's
  :meth:`CollisionChecker.env_clearance_of`), at the batch sizes the search uses (one
  expansion's successors, ~16) and larger;
* ``pose, bound 16/call``: the same 16 at a time as two calls, the shapes posed
  (:meth:`CollisionChecker.group_world`) then bounded (:meth:`env_clearance`), as this
  benchmark timed the batched path before the planner's queries became one call.

Verdicts on every configuration: *free* (clearance above the planner's margin) and
*collides* (clearance <= 0) by both paths; a disagreement is counted as more
conservative (the batched path says less room) or not.

    python benchmarks/batched_clearance.py [--configs 100000] [--fields 8] [--seed 0]
"""
from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from ctroad.collision.exact import ExactClearance
from ctroad.params import Params
from ctroad.scene.model import Scene
from ctroad.scene.obstacle import Obstacle
from ctroad.session import World

GROUPS = ("waist", "hl", "hr")


def random_field(rng: np.random.Generator, k: int) -> Scene:
    """Boxes and cylinders beside and above a straight 4 m path."""
    obs = []
    for i in range(int(rng.integers(2, 7))):
        pose = np.eye(4)
        yaw = rng.uniform(-0.6, 0.6)
        c, s = np.cos(yaw), np.sin(yaw)
        pose[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
        side = rng.choice([-1, 1])
        if rng.uniform() < 0.3:
            upright = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
            pose[:3, :3] = upright
            pose[:3, 3] = [side * rng.uniform(0.25, 0.5), 0.5, rng.uniform(0.5, 4.0)]
            obs.append(Obstacle(f"c{i}", "cylinder", pose, radius=rng.uniform(0.04, 0.12), height=1.0))
        elif rng.uniform() < 0.5:
            pose[:3, 3] = [side * rng.uniform(0.35, 0.7), rng.uniform(0.4, 1.8), rng.uniform(0.5, 4.0)]
            obs.append(Obstacle(f"b{i}", "box", pose, size=rng.uniform([0.1, 0.1, 0.05], [0.6, 1.0, 0.6])))
        else:
            pose[:3, 3] = [0.0, rng.uniform(1.75, 2.1), rng.uniform(0.5, 4.0)]
            obs.append(Obstacle(f"o{i}", "box", pose, size=np.array([2.0, 0.4, rng.uniform(0.05, 0.3)])))
    return Scene(f"field{k}", "random", tuple(obs), np.zeros(3), 4.0, 30.0)


def configurations(world: World, group: str, n: int, rng: np.random.Generator):
    """(values (n, dof), base frames (n, 4, 4)) of random configurations along the path."""
    sk = world.skeleton
    lo, hi = sk.group_limits(group)
    q = np.zeros((n, len(sk.dof_index)))
    q[:, sk.group_slice(group)] = rng.uniform(lo, hi, (n, len(lo)))
    q[:, sk.dof_index["z"]] = rng.uniform(0.0, world.scene.finish_distance, n)
    q[:, sk.dof_index["x"]] = rng.uniform(-0.1, 0.1, n)
    q[:, sk.dof_index["yaw"]] = rng.uniform(-0.3, 0.3, n)
    if group != "waist":
        wl, wh = sk.group_limits("waist")
        q[:, sk.group_slice("waist")] = rng.uniform(wl, wh, (n, 2))
    return q[:, sk.group_slice(group)], world.checker.kin.group_base(group, q)


def timed(fn, repeats: int = 3) -> float:
    """Median seconds of `repeats` runs of fn()."""
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return statistics.median(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--configs", type=int, default=100_000, help="configurations in all (verdicts)")
    ap.add_argument("--fields", type=int, default=8, help="random obstacle fields beside A-D")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timing", type=int, default=600, help="configurations per timing sample")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    margin = Params().margin_m
    scenes: list = list("ABCD") + [random_field(rng, k) for k in range(args.fields)]
    per = max(1, args.configs // (len(scenes) * len(GROUPS)))
    rates = {g: {"exact, 1/call": [], "exact, batch": [], "pose, bound 16/call": [], "batched, 16/call": [],
                 "batched, batch": []} for g in GROUPS}
    verdicts = {"configs": 0, "agree: free": 0, "agree: in the margin": 0, "agree: collides": 0,
                "differ, batched more conservative": 0, "differ, batched less conservative": 0}

    split_differ = 0   # clearances of the one call that differ from posing, then bounding

    def verdict(c: float) -> str:
        return "free" if c > margin else "collides" if c <= 0 else "in the margin"

    worlds = [World.build(s) for s in scenes]
    for w in worlds:                                     # load the compiled kernels before timing
        w.checker.warm_up()
    t_all = time.perf_counter()
    for w in worlds:
        exact = ExactClearance(w.checker)
        for g in GROUPS:
            values, base = configurations(w, g, per, rng)
            world = w.checker.group_world(g, values, base)
            fast = w.checker.env_clearance_of(g, values, base)   # the planner's query
            split_differ += int(np.count_nonzero(fast != w.checker.env_clearance(g, world)))
            ref = exact.env(g, world)
            if g != "waist":                             # the arms against the avatar's own body too
                fast = np.minimum(fast, w.checker.self_clearance(g, values))
                ref = np.minimum(ref, exact.self_(g, w.checker.group_world(g, values)))
            for a, b in zip(fast.tolist(), ref.tolist()):
                verdicts["configs"] += 1
                va, vb = verdict(a), verdict(b)
                if va == vb:
                    verdicts[f"agree: {vb}"] += 1
                else:
                    verdicts["differ, batched more conservative" if a < b else "differ, batched less conservative"] += 1
            m = min(args.timing, per)
            v, bs = values[:m], base[:m]
            full = w.checker.group_world(g, v, bs)
            r = rates[g]
            r["exact, 1/call"].append(m / timed(lambda: [exact.env(g, full[i:i + 1]) for i in range(m)]))
            r["exact, batch"].append(m / timed(lambda: exact.env(g, full)))
            r["pose, bound 16/call"].append(m / timed(lambda: [w.checker.env_clearance(
                g, w.checker.group_world(g, v[i:i + 16], bs[i:i + 16])) for i in range(0, m, 16)]))
            r["batched, 16/call"].append(m / timed(lambda: [w.checker.env_clearance_of(
                g, v[i:i + 16], bs[i:i + 16]) for i in range(0, m, 16)]))
            r["batched, batch"].append(m / timed(lambda: w.checker.env_clearance_of(g, v, bs)))
    print(f"{verdicts['configs']} configurations over {len(scenes)} scenes (A-D and {args.fields} random fields), "
          f"{time.perf_counter() - t_all:.0f} s")
    print("\nconfigurations checked per second against the scene (median over scenes; batched includes "
          "forward kinematics, exact does not)")
    cols = list(next(iter(rates.values())))
    print(f"{'group':<7}" + "".join(f"{c:>21}" for c in cols) + f"{'batched/exact 1':>17}{'batched/exact b':>17}")
    for g in GROUPS:
        med = {c: statistics.median(rates[g][c]) for c in cols}
        print(f"{g:<7}" + "".join(f"{med[c]:>21,.0f}" for c in cols)
              + f"{med['batched, 16/call'] / med['exact, 1/call']:>16.1f}x"
              + f"{med['batched, batch'] / med['exact, batch']:>16.1f}x")
    print(f"\nverdicts (free: clearance > {margin} m; collides: <= 0; in between: in the margin):")
    for k, v in verdicts.items():
        print(f"  {k:<36} {v}")
    print(f"  {'one call differs from pose, bound':<36} {split_differ} (clearances, bit for bit)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
