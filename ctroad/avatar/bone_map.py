"""Bone maps: a YAML file that names a humanoid's own file (a URDF, a glTF skin, or an
MJCF model) and says which of its joints and bodies are ctroad's. Each format has its
importer (:mod:`ctroad.avatar.urdf` for URDF and glTF, :mod:`ctroad.avatar.mjcf`); this
module tells a bone map from a skeleton file and hands it to the right one."""
from __future__ import annotations

from pathlib import Path

from ctroad.avatar.mjcf import load_mjcf_bone_map
from ctroad.avatar.skeleton import Skeleton
from ctroad.avatar.urdf import load_urdf_bone_map
from ctroad.datafile import DataFileError, Document

#: The keys that make a YAML file a bone map, and whose importer reads it.
FORMATS = ("urdf", "gltf", "mjcf")


def is_bone_map(path: str | Path) -> bool:
    """Whether a YAML file is a bone map (it names a `urdf`, a `gltf` or an `mjcf`), not a skeleton file."""
    try:
        doc = Document.load(path)
    except DataFileError:
        return False
    return isinstance(doc.data, dict) and any(key in doc.data for key in FORMATS)


def load_bone_map(path: str | Path) -> Skeleton:
    """A ctroad skeleton from a bone map and the file it names.

    Raises:
        DataFileError: the bone map's or the humanoid file's, the field or element and
            what was expected."""
    doc = Document.load(path)
    if isinstance(doc.data, dict) and "mjcf" in doc.data:
        return load_mjcf_bone_map(path)
    return load_urdf_bone_map(doc)
