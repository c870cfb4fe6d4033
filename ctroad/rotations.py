"""Rotation matrices, vectorised over frames: what importing captured motion and
humanoids needs (a ground-floor helper, like the axes conventions beside it).

Every function takes stacks — ``(n, 4)`` quaternions, ``(n, 3, 3)`` matrices — so a
clip of thousands of frames is converted in a few numpy calls.
"""
from __future__ import annotations

import numpy as np


def quaternions_to_matrices(q: np.ndarray) -> np.ndarray:
    """(n, 4) quaternions as (w, x, y, z), normalised here -> (n, 3, 3)."""
    q = np.asarray(q, dtype=float)
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
    ], axis=-2)


def axis_rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Rotations by `angles` (n,) about one unit `axis` (3,) -> (n, 3, 3) (Rodrigues)."""
    a = np.asarray(axis, dtype=float)
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    t = np.asarray(angles, dtype=float)[:, None, None]
    return np.eye(3) + np.sin(t) * k + (1.0 - np.cos(t)) * (k @ k)


def rotation_vectors(r: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations -> (n, 3) axis * angle (the log map), angle in [0, pi]."""
    r = np.asarray(r, dtype=float)
    cos = np.clip((np.trace(r, axis1=-2, axis2=-1) - 1.0) / 2.0, -1.0, 1.0)
    angle = np.arccos(cos)
    w = np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0], r[:, 1, 0] - r[:, 0, 1]], axis=-1)
    s = np.sin(angle)
    out = np.zeros_like(w)
    small = angle < 1e-6
    out[small] = w[small] / 2.0
    regular = ~small & (angle < np.pi - 1e-4)
    out[regular] = w[regular] * (angle[regular] / (2.0 * s[regular]))[:, None]
    # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
    for i in np.nonzero(~small & ~regular)[0]:
        b = (r[i] + np.eye(3)) / 2.0
        j = int(np.argmax(np.diag(b)))
        axis = b[:, j] / np.sqrt(max(b[j, j], 1e-12))
        out[i] = axis / np.linalg.norm(axis) * angle[i]
    return out


def rotation_matrices(v: np.ndarray) -> np.ndarray:
    """(n, 3) axis * angle -> (n, 3, 3) rotations (the exp map, Rodrigues)."""
    angle = np.linalg.norm(v, axis=1)
    unit = v / np.where(angle < 1e-12, 1.0, angle)[:, None]
    x, y, z = unit[:, 0], unit[:, 1], unit[:, 2]
    zero = np.zeros_like(x)
    k = np.stack([np.stack([zero, -z, y], 1), np.stack([z, zero, -x], 1), np.stack([-y, x, zero], 1)], 1)
    s, c = np.sin(angle)[:, None, None], (1.0 - np.cos(angle))[:, None, None]
    return np.eye(3) + s * k + c * (k @ k)


def rotation_angles(r: np.ndarray) -> np.ndarray:
    """(n, 3, 3) -> (n,) the angle of each rotation (rad), the geodesic distance to identity."""
    cos = (np.trace(np.asarray(r, dtype=float), axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def heading_yaw(r: np.ndarray, forward: np.ndarray = np.array([0.0, 0.0, 1.0])) -> np.ndarray:
    """(n, 3, 3) orientations in a +y-up frame -> (n,) the yaw (about +y, rad) that turns
    `forward` towards where each orientation points it, projected on the ground."""
    f = np.asarray(r, dtype=float) @ forward
    # With +y up, a yaw psi turns +z into (sin psi, 0, cos psi).
    return np.arctan2(f[:, 0], f[:, 2]) - np.arctan2(forward[0], forward[2])


def euler_xyz(angles: np.ndarray) -> np.ndarray:
    """Angles (3,) about x, y, z (rad), applied x first -> (3, 3): Rz Ry Rx (a scene's
    ``rotation_deg``, a joint map's ``rest``)."""
    rx, ry, rz = angles
    cx, sx, cy, sy, cz, sz = np.cos(rx), np.sin(rx), np.cos(ry), np.sin(ry), np.cos(rz), np.sin(rz)
    mx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    my = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    mz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return mz @ my @ mx
