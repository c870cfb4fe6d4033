"""Is any drawn part of the avatar ever inside anything? An independent check of the guard.

Generates the `crossing` (carts crossing the walk) and `doorways` families, runs the pass
test on each scene, and checks every shown frame as the renderer draws it (its triangle
meshes, the legs and feet included) against the obstacles where they are at that frame's
time, with python-fcl's mesh collision (:mod:`ctroad.render.audit`: none of the guard's
machinery). Prints, per family, the runs, how many passed and went straight, the frames
checked, and the contacts found, the legs' and feet's apart; and every contact.

    python benchmarks/drawn_contacts.py [--families crossing,doorways] [--seeds 20] [--queues 5]
"""
from __future__ import annotations

import argparse
import tempfile
from collections import Counter
from pathlib import Path

from ctroad.cli.scene_check import torso_passes
from ctroad.render.audit import DrawnAudit
from ctroad.scene.generate import generate
from ctroad.session.world import World
from ctroad.sim.runner import run_pass_test

LEGS = ("leg:", "foot:")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--families", default="crossing,doorways")
    ap.add_argument("--seeds", type=int, default=20, help="seeds 0 .. N-1 of each family")
    ap.add_argument("--queues", default="5")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="ctroad-drawn-"))
    print("| family | |Q| | runs | passed | straight | frames checked | contacts (legs, feet) | contacts (rest) |\n"
          "|---|---|---|---|---|---|---|---|")
    every = []
    for family in args.families.split(","):
        scenes = [generate(family, s, work / f"{family}_{s}.yaml", check=torso_passes)[0] for s in range(args.seeds)]
        for q in (int(v) for v in args.queues.split(",")):
            tally, frames = Counter(), 0
            for seed, scene in enumerate(scenes):
                run = run_pass_test(scene, q, 0, keep_frames=True)
                world = World.build(scene)
                audit = DrawnAudit(world.skeleton, world.scene)
                found = audit.run(run.frames)
                frames += audit.frames_checked
                tally["passed"] += run.summary["passed"]
                tally["straight"] += run.summary["straight"]
                tally["legs"] += sum(c.part.startswith(LEGS) for c in found)
                tally["rest"] += sum(not c.part.startswith(LEGS) for c in found)
                every += [(family, seed, q, c) for c in found]
            print(f"| {family} | {q} | {len(scenes)} | {tally['passed']} | {tally['straight']} | {frames} "
                  f"| {tally['legs']} | {tally['rest']} |", flush=True)
    for family, seed, q, c in every:
        print(f"{family} seed {seed} |Q| {q}: {c.part} in {c.obstacle} at t = {c.time_s} s")
    print(f"{len(every)} contacts in all")


if __name__ == "__main__":
    main()
