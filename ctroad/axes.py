"""ctroad's axes (H-Anim's): +y up, the character faces +z, +x is its left.

Files made with other conventions (BVH captures, URDF / glTF humanoids) say which way
their character faces at rest; :func:`basis` turns their axes into ctroad's.
"""
from __future__ import annotations

import numpy as np

_FORWARD = {"+x": [1.0, 0, 0], "-x": [-1.0, 0, 0], "+z": [0, 0, 1.0], "-z": [0, 0, -1.0]}
#: The facings a file may give, y up.
FORWARD_AXES = tuple(_FORWARD)


def basis(forward: str) -> np.ndarray:
    """(3, 3): the source's axes into ctroad's (rows: ctroad's x, y, z in the source's
    axes), for a y-up character facing `forward` (one of :data:`FORWARD_AXES`) at rest."""
    f = np.array(_FORWARD[forward])
    up = np.array([0.0, 1.0, 0.0])
    return np.stack([np.cross(up, f), up, f])
