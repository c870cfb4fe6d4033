"""A humanoid's links and joints as a URDF file gives them, in the file's units and axes.

The form a bone map reads a humanoid in (:mod:`ctroad.avatar.urdf`): a URDF file is read
into it as it is, a glTF skin (:mod:`ctroad.avatar.gltf`) as links with fitted capsules
and spherical joints.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctroad.datafile import DataFileError


@dataclass(frozen=True)
class UrdfGeometry:
    kind: str              # box | sphere | capsule | cylinder | mesh
    origin: np.ndarray     # (4, 4) in the link's frame, the file's units
    size: np.ndarray | None = None
    radius: float = 0.0
    length: float = 0.0
    mesh: Path | None = None               # a mesh's file
    mesh_scale: np.ndarray | None = None   # (3,)
    rgba: tuple | None = None              # a visual's colour


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str              # revolute | continuous | prismatic | fixed | spherical | floating | planar
    parent: str
    child: str
    origin: np.ndarray     # (4, 4)
    axis: np.ndarray       # (3,) unit, in the child link's frame
    lower: float | None
    upper: float | None


@dataclass(frozen=True)
class Urdf:
    file: Path
    links: dict[str, list[UrdfGeometry]]
    joints: dict[str, UrdfJoint]
    visuals: dict[str, list[UrdfGeometry]] | None = None    # link -> its <visual> geometry

    def error(self, where: str, message: str) -> DataFileError:
        return DataFileError(self.file, where, message)
