"""Everything a run's nodes share, built the same way in every process.

Each node of the pipeline builds its own :class:`World` from the same launch
arguments (scene, parameter overrides), so all of them see the same skeleton,
scene, parameters and collision geometry, and the in-process runner builds the
very same objects: this is what makes the lockstep graph commit exactly what
``ctroad run`` commits.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

from ctroad.avatar.skeleton import Skeleton, load_skeleton
from ctroad.collision.checker import CollisionChecker
from ctroad.params import Params
from ctroad.scene.model import Scene, load_scene


@dataclass
class World:
    skeleton: Skeleton
    scene: Scene
    params: Params
    checker: CollisionChecker

    @classmethod
    def build(cls, scene: str, overrides: dict | str | None = None) -> "World":
        """scene: a name (A-D) or file; overrides: {name: value} or its JSON text.
        Raises DataFileError / CtroadError on a bad scene or parameter."""
        if isinstance(overrides, str):
            overrides = json.loads(overrides) if overrides.strip() else {}
        params = Params().with_overrides(
            {k: (",".join(v) if isinstance(v, (list, tuple)) else str(v)) for k, v in (overrides or {}).items()})
        skeleton = load_skeleton()
        sc = load_scene(scene)
        return cls(skeleton, sc, params, CollisionChecker(skeleton, sc))
