"""The node parameters every part of a run is built from, declared once.

Playback, the global planner and each local planner build their :class:`World` from
the same ``scene`` and ``params``; playback and the local planners name the same
``planner`` and ``seed``. Each node lists these in its ``PARAMETERS`` beside its own,
so the launcher checks them before it starts anything.
"""
from __future__ import annotations

from pathlib import Path

from ctroad import CtroadError
from ctroad.params import Params
from ctroad.runtime.parameters import Param, ParameterError

# The checks below build scenes, worlds and planners (numpy, trimesh, the compiled
# collision kernels: seconds): those modules load when a check runs, because these
# declarations are read by every node module and by `ctroad --help` (`ctroad run`'s
# options' defaults).


#: Scenes whose check passed in this process (by file and modification time): a launch
#: file names the same scene for a dozen nodes, and a scene with several avatars builds
#: a world for each.
_CHECKED: set = set()


def _scene(value: str) -> None:
    from ctroad.scene.model import load_scene
    from ctroad.session.world import World, avatar_worlds

    path = Path(value)
    key = (str(path.resolve()), path.stat().st_mtime_ns) if path.is_file() else value
    if key in _CHECKED:
        return

    # DataFileError names the file, line and field; the start pose is free (every
    # avatar's, and they stand apart, in a scene with several).
    scene = load_scene(value)
    world = next(iter(avatar_worlds(scene).values())) if scene.avatars else World.build(scene)
    # The launcher checks parameters in its own process before it starts any node: the
    # compiled collision kernels go into numba's on-disk cache here, once, and the
    # planners started next load them. Left to the nodes, five processes would each
    # compile them at once on a fresh machine, together past the ready timeout; with a
    # warm cache this costs milliseconds.
    world.checker.warm_up()
    _CHECKED.add(key)


def _overrides(value: str) -> None:
    Params().with_overrides(value)


def _skeleton(value: str) -> None:
    if value:
        from ctroad.session.world import avatar_skeleton

        avatar_skeleton(Params(skeleton=value))   # ParamsError / DataFileError name what is wrong


def run_overrides(params: str, skeleton: str):
    """The run's Params: the `params` overrides, and `skeleton` over them when given."""
    merged = Params().with_overrides(params)
    if not skeleton:
        return merged
    if Path(skeleton).is_file():    # so the log names the file wherever it is read
        skeleton = str(Path(skeleton).resolve())
    return merged.with_overrides({"skeleton": skeleton})


def node_world(node):
    """The World a node's SCENE, PARAMS, SKELETON and AVATAR parameters name."""
    from ctroad.session.world import World

    return World.build(node.param("scene"), run_overrides(node.param("params"), node.param("skeleton")),
                       avatar=node.param("avatar"))


def skeleton_in_scene(values: dict) -> None:
    """A rule beside SCENE, PARAMS and SKELETON: an imported avatar stands free where the
    scene starts it (the scene's check builds the world with the bundled one)."""
    if not values.get("skeleton"):
        return
    from ctroad.scene.model import load_scene
    from ctroad.session.world import World, avatar_worlds

    try:
        params = run_overrides(values.get("params", ""), values["skeleton"])
        scene = load_scene(values["scene"])
        if scene.avatars:
            avatar_worlds(scene, params)
        else:
            World.build(scene, params)
    except CtroadError as exc:
        raise ParameterError("skeleton", values["skeleton"], str(exc)) from None


skeleton_in_scene.builds = True


def _planner(value: str) -> None:
    from ctroad.planning import registry

    registry.specs(value)   # unknown (listing the known ones), not installed, or no specs


SCENE = Param("scene", doc="A, B, C, D or a scene file", check=_scene)
PARAMS = Param("params", "", doc="parameter overrides: NAME=VALUE items (space or ';' separated) or a JSON object",
               check=_overrides)
PLANNER = Param("planner", "ctroadmap", doc="local planner by name", check=_planner)
SKELETON = Param("skeleton", "", doc="the avatar: bundled, an imported humanoid in scenes/avatars "
                                      "(deepmimic_humanoid) or a skeleton / bone-map file; empty: params' own",
                 check=_skeleton)
SEED = Param("seed", 0, ge=0, doc="random seed")
QUEUE_SIZE = Param("queue_size", 5, ge=1, le=1000, doc="key-frame queue size |Q|")
AWAIT_CMD = Param("await_cmd", True, doc="lockstep: hold each frame until the input node answered it (false: "
                                          "nothing answers /cmd, e.g. input:=none with ctroad teleop)")
AVATAR = Param("avatar", "", doc="which avatar of a scene with several (launch/avatar.yaml gives $(ns)); "
                                  "empty for a scene with one")


def avatar_in_scene(values: dict) -> None:
    """A rule beside SCENE and AVATAR: `avatar` names one of the scene's avatars, or is
    empty for a scene without (checked before anything starts)."""
    from ctroad.scene.model import load_scene

    name, scene = values.get("avatar", ""), load_scene(values["scene"])
    if scene.avatars and not name:
        raise ParameterError("avatar", name, f"scene {values['scene']} has {len(scene.avatars)} avatars "
                                             f"({', '.join(scene.avatar_names)}): launch/avatars.yaml runs a "
                                             f"pipeline for each (or name one: avatar:=NAME)")
    if scene.avatars and name not in scene.avatar_names:
        raise ParameterError("avatar", name, f"expected one of the avatars of scene {values['scene']}: "
                                             f"{', '.join(scene.avatar_names)}")
    if not scene.avatars and name:
        raise ParameterError("avatar", name, f"scene {values['scene']} has one avatar, unnamed: expected ''")


AVATARS = Param("avatars", "", doc="a scene with several avatars: every avatar the launch runs (names separated by "
                                   "spaces), checked to be the scene's")


def all_avatars_launched(values: dict) -> None:
    """A rule beside SCENE and AVATARS: a launch of a scene with several avatars runs
    every one of them (one left out would never be planned around, and in lockstep the
    others would wait for it)."""
    from ctroad.scene.model import load_scene

    words = values.get("avatars", "").replace(",", " ").split()
    if not words:
        return
    scene = load_scene(values["scene"])
    if sorted(words) != sorted(scene.avatar_names):
        raise ParameterError("avatars", values["avatars"],
                             f"expected the avatars of scene {values['scene']}: "
                             f"{' '.join(scene.avatar_names) or 'none (it has one, unnamed)'}")
