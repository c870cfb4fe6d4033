"""Everything a run's parts share, built the same way in every process.

Each node of the pipeline builds its own :class:`World` from the same launch
arguments (scene, parameter overrides), so all of them see the same skeleton,
scene, parameters, clips and collision geometry; the in-process runner builds the
very same objects. This is what makes the lockstep graph commit exactly what
``ctroad run`` commits.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ctroad.avatar.skeleton import Skeleton, load_skeleton
from ctroad.collision.checker import CollisionChecker
from ctroad.datafile import DataFileError, bundled_or_file
from ctroad.motion.library import BUNDLED, ClipLibrary, bundled_library, library_path, load_library
from ctroad.motion.goal import GoalFunction, goal_functions
from ctroad.params import Params, ParamsError
from ctroad.scene.model import Scene, load_scene


def initial_configuration(skeleton: Skeleton, scene: Scene, goals: dict[str, GoalFunction]) -> np.ndarray:
    """(D,) standing at the start pose, arms at the swing's phase 0, waist upright."""
    q = np.zeros(len(skeleton.dof_index))
    q[skeleton.group_slice("root")] = scene.start
    for group, goal in goals.items():
        q[skeleton.group_slice(group)] = goal.sample(np.zeros(1), np.zeros(1))[0]
    return q


_LIBRARIES: dict[tuple, ClipLibrary] = {}
_SKELETONS: dict[tuple, Skeleton] = {}


def avatar_skeleton(params: Params) -> Skeleton:
    """The skeleton `params.skeleton` names: 'bundled' (scenes/avatar.yaml), an imported
    humanoid's bone map in scenes/avatars (``deepmimic_humanoid``), or a file (a skeleton
    file, or a bone map: :mod:`ctroad.avatar.bone_map`). Kept per process, by file and time.

    Raises:
        ParamsError: a name that is no file.
        DataFileError: a bad skeleton, bone map or URDF file.
    """
    from ctroad.avatar.skeleton import default_skeleton_path
    from ctroad.avatar.bone_map import is_bone_map, load_bone_map

    path = default_skeleton_path() if params.skeleton == BUNDLED else avatar_path(params.skeleton)
    if not path.is_file():
        raise ParamsError(f"parameter skeleton: expected 'bundled', an avatar in scenes/avatars or a skeleton "
                          f"or bone-map file, got {params.skeleton!r} (no file {path})")
    key = (str(path.resolve()), path.stat().st_mtime_ns)
    if key not in _SKELETONS:
        _SKELETONS[key] = load_bone_map(path) if is_bone_map(path) else load_skeleton(path)
    return _SKELETONS[key]


def avatar_path(name: str):
    """An avatar's name in scenes/avatars (``deepmimic_humanoid``) or a file's path -> the file."""
    return bundled_or_file("avatars", name)


def clip_library(params: Params, skeleton: Skeleton) -> ClipLibrary:
    """The library `params.clip_library` names (kept per process, by the library file
    and the skeleton file: a bench builds many worlds from one library, and retargeting
    its motions takes a second).

    Raises:
        ParamsError: arm_clips / waist_clips changed beside a library, which names its own.
        DataFileError: a bad library, joint map or motion file.
    """
    if params.clip_library == BUNDLED:
        return bundled_library(params.arm_clips, params.waist_clips, skeleton)
    default = Params()
    changed = [n for n in ("arm_clips", "waist_clips") if getattr(params, n) != getattr(default, n)]
    if changed:
        raise ParamsError(f"parameter {changed[0]}: applies to the bundled clips; clip_library="
                          f"{params.clip_library} names its own (its arm / waist lists)")
    path = library_path(params.clip_library)
    if not path.is_file():
        raise ParamsError(f"parameter clip_library: expected 'bundled', a library in scenes/libraries "
                          f"or a library file, got {params.clip_library!r} (no file {path})")
    if skeleton.source is None:          # a skeleton built in memory: nothing to key it by
        return load_library(path, skeleton)
    key = (str(path.resolve()), path.stat().st_mtime_ns, str(skeleton.source))
    if key not in _LIBRARIES:
        _LIBRARIES[key] = load_library(path, skeleton)
    return _LIBRARIES[key]


@dataclass
class World:
    skeleton: Skeleton
    scene: Scene
    params: Params
    checker: CollisionChecker
    library: ClipLibrary     # the clips of the activity graphs, the arms' goals, the legs' cycle
    avatar: str = ""         # which avatar of a scene with several this world is ("": the only one)
    #: The avatars before this one in the scene's order: they have the right of way (it
    #: commits no key frame near one of them past what that one has committed).
    yields_to: tuple[str, ...] = ()

    @classmethod
    def build(cls, scene: str | Scene, params: Params | str | Mapping[str, Any] | None = None, *,
              skeleton: Skeleton | None = None, avatar: str = "") -> "World":
        """scene: a name (A-D), a file, or a Scene; params: a Params, or overrides in
        any form :meth:`Params.parse` reads; avatar: which of a scene's avatars this
        world is (the scene as that avatar walks it; required for a scene with
        several, refused for one without).

        Raises:
            DataFileError: a bad scene or skeleton file, a scene whose start pose
                puts the avatar in an obstacle, a scene with several avatars and no
                (or an unknown) `avatar`, or an `avatar` for a scene without.
            ParamsError: a bad parameter override.
        """
        if not isinstance(params, Params):
            params = Params().with_overrides(params)
        skeleton = skeleton or avatar_skeleton(params)
        library = clip_library(params, skeleton)
        if library.legs is not None:
            # The legs' sweep (which the planners keep clear) is fitted to this cycle.
            skeleton = dataclasses.replace(skeleton, leg_cycle=library.legs)
        sc = scene if isinstance(scene, Scene) else load_scene(scene)
        yields_to: tuple[str, ...] = ()
        if sc.avatars:
            if not avatar:
                raise DataFileError(sc.source or sc.name, "avatars",
                                    f"the scene has {len(sc.avatars)} avatars ({', '.join(sc.avatar_names)}): a "
                                    f"world is one avatar's (avatar:=NAME); `ctroad run` and "
                                    f"launch/avatars.yaml run every avatar")
            names = sc.avatar_names
            yields_to = names[:names.index(avatar)] if avatar in names else ()
            try:
                sc = sc.for_avatar(avatar)
            except KeyError as exc:
                raise DataFileError(sc.source or sc.name, "avatars", exc.args[0]) from None
        elif avatar:
            raise DataFileError(sc.source or sc.name, "avatars",
                                f"no avatar {avatar!r}: the scene has one avatar, unnamed (give avatar:=\"\")")
        world = cls(skeleton, sc, params, CollisionChecker(skeleton, sc), library, avatar, yields_to)
        world.check_start()
        return world

    def check_start(self) -> None:
        """The avatar standing at the scene's start pose touches nothing: otherwise the
        first frame would show it inside an obstacle and no plan could leave it."""
        q = initial_configuration(self.skeleton, self.scene, goal_functions(self.skeleton, self.library))
        checks = self.checker.guard_checks
        contacts = self.checker.contacts(q)
        self.checker.guard_checks = checks     # not a frame shown
        if contacts:
            c = contacts[0]
            raise DataFileError(self.scene.source or self.scene.name, "start",
                                f"expected a pose where the avatar touches nothing; at x={self.scene.start[0]:g}, "
                                f"z={self.scene.start[1]:g} its {c.shape} is {-c.distance * 1e3:.0f} mm inside "
                                f"{c.other}")


def avatar_worlds(scene: str | Scene, params: Params | None = None) -> dict[str, World]:
    """Each avatar's world of a scene with several, by name in the scene's order,
    checked to stand apart where they start.

    Raises:
        DataFileError: a bad scene, a scene without avatars, an avatar whose start puts
            it in an obstacle, or two avatars that touch where they start.
    """
    from ctroad.collision.meter import AvatarContacts
    from ctroad.collision.others import Track

    base = scene if isinstance(scene, Scene) else load_scene(scene)
    if not base.avatars:
        raise DataFileError(base.source or base.name, "avatars",
                            "expected a scene with avatars (a list of {name, start, finish_distance})")
    params = params or Params()
    worlds = {name: World.build(base, params, avatar=name) for name in base.avatar_names}
    starts = {}
    for name, w in worlds.items():
        q = initial_configuration(w.skeleton, w.scene, goal_functions(w.skeleton, w.library))
        starts[name] = Track.still(name, 0.0, q, 0.0)
    AvatarContacts(next(iter(worlds.values())).skeleton).check_start(starts, base)
    return worlds
