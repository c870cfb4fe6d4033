"""The node parameters every part of a run is built from, declared once.

Playback, the global planner and each local planner build their :class:`World` from
the same ``scene`` and ``params``; playback and the local planners name the same
``planner`` and ``seed``. Each node lists these in its ``PARAMETERS`` beside its own,
so the launcher checks them before it starts anything.
"""
from __future__ import annotations

from ctroad.runtime.parameters import Param


def _scene(value: str) -> None:
    from ctroad.session.world import World

    # DataFileError names the file, line and field; the start pose is free.
    world = World.build(value)
    # The launcher checks parameters in its own process before it starts any node: the
    # compiled collision kernels go into numba's on-disk cache here, once, and the
    # planners started next load them. Left to the nodes, five processes would each
    # compile them at once on a fresh machine (~15 s alone on 2 cores, past the ready
    # timeout together); with a warm cache this costs milliseconds.
    world.checker.warm_up()


def _overrides(value: str) -> None:
    from ctroad.params import Params

    Params().with_overrides(value)


def _planner(value: str) -> None:
    from ctroad.planning import registry

    registry.specs(value)   # unknown (listing the known ones), not installed, or no specs


SCENE = Param("scene", doc="A, B, C, D or a scene file", check=_scene)
PARAMS = Param("params", "", doc="parameter overrides: NAME=VALUE items (space or ';' separated) or a JSON object",
               check=_overrides)
PLANNER = Param("planner", "ctroadmap", doc="local planner by name", check=_planner)
SEED = Param("seed", 0, ge=0, doc="random seed")
QUEUE_SIZE = Param("queue_size", 5, ge=1, le=1000, doc="key-frame queue size |Q|")
