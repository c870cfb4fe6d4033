"""Everything a run's parts share, built the same way in every process.

Each node of the pipeline builds its own :class:`World` from the same launch
arguments (scene, parameter overrides), so all of them see the same skeleton,
scene, parameters, clips and collision geometry; the in-process runner builds the
very same objects. This is what makes the lockstep graph commit exactly what
``ctroad run`` commits.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from ctroad.avatar.skeleton import Skeleton, load_skeleton
from ctroad.collision.checker import CollisionChecker
from ctroad.motion.clips import Clip, load_clips
from ctroad.params import Params
from ctroad.scene.model import Scene, load_scene


@dataclass
class World:
    skeleton: Skeleton
    scene: Scene
    params: Params
    checker: CollisionChecker
    clips: dict[str, Clip]

    @classmethod
    def build(cls, scene: str | Scene, params: Params | str | Mapping[str, Any] | None = None, *,
              skeleton: Skeleton | None = None) -> "World":
        """scene: a name (A-D), a file, or a Scene; params: a Params, or overrides in
        any form :meth:`Params.parse` reads.

        Raises:
            DataFileError: a bad scene or skeleton file.
            ParamsError: a bad parameter override.
        """
        if not isinstance(params, Params):
            params = Params().with_overrides(params)
        skeleton = skeleton or load_skeleton()
        sc = scene if isinstance(scene, Scene) else load_scene(scene)
        return cls(skeleton, sc, params, CollisionChecker(skeleton, sc), load_clips())
