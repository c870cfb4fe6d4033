"""Whether a scene lets the torso through: ``ctroad scene check``, and the check every
generated scene passes before it is written (:func:`ctroad.scene.generate.generate`).

The global planner walks the root from the start to the finish line as a run would,
so the check needs the world a run builds (:mod:`ctroad.session.world`) and the
planner: it stands above both, beside the commands that run it.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ctroad.datafile import DataFileError
from ctroad.params import Params
from ctroad.planning.global_planner import Command, GlobalPlanner, Lane
from ctroad.scene.model import load_scene
from ctroad.session.world import World


def torso_passes(path: Path) -> str | None:
    """Walk the root from the scene's start to its finish line with the global planner,
    as a run would (forward at walking speed, a second of path at a time). None when
    it gets there; otherwise why not."""
    try:
        base = load_scene(path)
        if base.avatars:     # each avatar's course, the others aside
            for name in base.avatar_names:
                why = _torso_walks(World.build(base.for_avatar(name), Params()))
                if why is not None:
                    return f"avatar {name}: {why}"
            return None
        world = World.build(base, Params())
    except DataFileError as exc:
        return str(exc)
    return _torso_walks(world)


def _torso_walks(world: World) -> str | None:
    scene = world.scene
    planner = GlobalPlanner(world.checker, world.params)
    lane = Lane.of_scene(scene)
    pose, walked = scene.start.copy(), 0.0
    step = np.arange(6) * 0.2
    # Each second of path is planned at its own time, so moving obstacles are where
    # they will be then; the run's time limit bounds the walk.
    for k in range(int(scene.time_limit_s / step[-1])):
        plan = planner.plan(pose, walked, lane, Command(1.0), k * step[-1] + step)
        if not plan.success:
            return f"the torso finds no way on at {scene.progress(pose[0], pose[1]):.2f} m ({plan.reason})"
        pose, walked = plan.poses[-1].copy(), float(plan.distances[-1])
        if scene.passed(pose[0], pose[1]):
            return None
    return f"the torso does not reach the finish line within the time limit ({scene.time_limit_s:g} s)"
