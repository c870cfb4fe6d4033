"""Build scenes/avatars/skinned_humanoid.glb: a character as character tools export one,
a glTF 2.0 skin (one mesh of ~5,000 vertices, each bound to up to two bones with
weights that blend at the elbows, knees, shoulders and neck) over a skeleton with VRM
humanoid bone names, y up and facing +z, its arms hanging down. The arm bones carry
rest rotations of their own (a bone's local +y along it, as rigs often do), so an
importer has to fold them into its joint frames. The committed file is this script's
output:

    python scenes/avatars/make_skinned_humanoid.py
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import trimesh
from trimesh.transformations import rotation_matrix, translation_matrix

# Bone: (parent, position in the model at rest (m), rest rotation about z (deg)).
BONES = {
    "hips": (None, (0.0, 0.95, 0.0), 0),
    "spine": ("hips", (0.0, 1.05, 0.0), 0),
    "neck": ("spine", (0.0, 1.55, 0.0), 0),
    "head": ("neck", (0.0, 1.65, 0.0), 0),
    "leftUpperArm": ("spine", (0.20, 1.47, 0.0), 180),
    "leftLowerArm": ("leftUpperArm", (0.20, 1.18, 0.0), 180),
    "leftHand": ("leftLowerArm", (0.20, 0.92, 0.0), 180),
    "rightUpperArm": ("spine", (-0.20, 1.47, 0.0), 180),
    "rightLowerArm": ("rightUpperArm", (-0.20, 1.18, 0.0), 180),
    "rightHand": ("rightLowerArm", (-0.20, 0.92, 0.0), 180),
    "leftUpperLeg": ("hips", (0.09, 0.90, 0.0), 0),
    "leftLowerLeg": ("leftUpperLeg", (0.09, 0.47, 0.0), 0),
    "leftFoot": ("leftLowerLeg", (0.09, 0.04, 0.0), 0),
    "rightUpperLeg": ("hips", (-0.09, 0.90, 0.0), 0),
    "rightLowerLeg": ("rightUpperLeg", (-0.09, 0.47, 0.0), 0),
    "rightFoot": ("rightLowerLeg", (-0.09, 0.04, 0.0), 0),
}
NAMES = list(BONES)


def global_matrix(bone: str) -> np.ndarray:
    _, pos, deg = BONES[bone]
    return translation_matrix(pos) @ rotation_matrix(np.radians(deg), [0, 0, 1])


def tube(a, b, radius: float) -> trimesh.Trimesh:
    """A capsule from point a to point b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    m = trimesh.creation.capsule(height=float(np.linalg.norm(b - a)), radius=radius, count=[20, 20])
    m.apply_transform(trimesh.geometry.align_vectors([0, 0, 1], b - a))
    m.apply_translation((a + b) / 2)
    return m


def blend(mesh, bone, a, b, *, parent=None, child=None):
    """Vertex weights of a piece along bone a->b: the bone's, blended over the quarter
    next to each end with the parent's / child's (half and half at the joint)."""
    v = mesh.vertices
    t = np.clip((v - a) @ (b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    joints = np.zeros((len(v), 2), int)
    weights = np.zeros((len(v), 2))
    joints[:, 0], weights[:, 0] = NAMES.index(bone), 1.0
    if parent is not None:
        w = np.clip(0.5 - 2.0 * t, 0.0, 0.5)
        joints[:, 1], weights[:, 0], weights[:, 1] = NAMES.index(parent), 1.0 - w, w
    if child is not None:
        w = np.clip(2.0 * t - 1.5, 0.0, 0.5)
        mask = w > 0
        joints[mask, 1], weights[mask, 0], weights[mask, 1] = NAMES.index(child), 1.0 - w[mask], w[mask]
    return joints, weights


def pieces():
    p = {b: np.array(BONES[b][1]) for b in BONES}
    out = []
    pelvis = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    pelvis.apply_scale([0.16, 0.11, 0.11])
    pelvis.apply_translation(p["hips"] + [0, 0.0, 0])
    out.append((pelvis, *blend(pelvis, "hips", p["hips"], p["spine"])))
    torso = tube(p["spine"] + [0, 0.12, 0], p["neck"] - [0, 0.10, 0], 0.15)
    torso.vertices[:, 2] *= 0.7
    out.append((torso, *blend(torso, "spine", p["spine"], p["neck"])))
    neck = tube(p["neck"] - [0, 0.05, 0], p["neck"] + [0, 0.06, 0], 0.05)
    out.append((neck, *blend(neck, "neck", p["neck"] - [0, 0.1, 0], p["neck"] + [0, 0.06, 0], parent="spine")))
    head = trimesh.creation.icosphere(subdivisions=3, radius=0.11)
    head.apply_translation(p["head"] + [0, 0.08, 0.01])
    out.append((head, *blend(head, "head", p["head"], p["head"] + [0, 0.2, 0])))
    for side in ("left", "right"):
        ua, la, hand = p[f"{side}UpperArm"], p[f"{side}LowerArm"], p[f"{side}Hand"]
        upper = tube(ua - [0, 0.02, 0], la, 0.045)
        out.append((upper, *blend(upper, f"{side}UpperArm", ua, la, parent="spine", child=f"{side}LowerArm")))
        lower = tube(la, hand, 0.04)
        out.append((lower, *blend(lower, f"{side}LowerArm", la, hand, parent=f"{side}UpperArm")))
        palm = trimesh.creation.box(extents=[0.03, 0.17, 0.085])
        palm.apply_translation(hand - [0, 0.095, 0])
        out.append((palm, *blend(palm, f"{side}Hand", hand, hand - [0, 0.2, 0])))
        ul, ll, foot = p[f"{side}UpperLeg"], p[f"{side}LowerLeg"], p[f"{side}Foot"]
        thigh = tube(ul, ll, 0.06)
        out.append((thigh, *blend(thigh, f"{side}UpperLeg", ul, ll, parent="hips", child=f"{side}LowerLeg")))
        shin = tube(ll, foot + [0, 0.05, 0], 0.05)     # its cap ends at the ankle, above the sole
        out.append((shin, *blend(shin, f"{side}LowerLeg", ll, foot, parent=f"{side}UpperLeg")))
        sole = trimesh.creation.box(extents=[0.10, 0.06, 0.24])
        sole.apply_translation(foot + [0, -0.01, 0.05])
        out.append((sole, *blend(sole, f"{side}Foot", foot, foot + [0, 0, 0.2])))
    return out


def build() -> bytes:
    parts = pieces()
    vertices, faces, joints, weights = [], [], [], []
    base = 0
    for mesh, j, w in parts:
        vertices.append(mesh.vertices)
        faces.append(mesh.faces + base)
        joints.append(j)
        weights.append(w)
        base += len(mesh.vertices)
    v = np.concatenate(vertices).astype("<f4")
    f = np.concatenate(faces).astype("<u4")
    j4 = np.zeros((len(v), 4), "<u2")
    w4 = np.zeros((len(v), 4), "<f4")
    j4[:, :2] = np.concatenate(joints)
    w4[:, :2] = np.concatenate(weights)
    inverse_bind = np.stack([np.linalg.inv(global_matrix(b)).T for b in NAMES]).astype("<f4")  # column-major

    blobs, views, accessors = [], [], []

    def add(array, kind, component, target=None, minmax=False):
        data = np.ascontiguousarray(array).tobytes()
        offset = sum(len(b) for b in blobs)
        blobs.append(data + b"\0" * (-len(data) % 4))
        view = {"buffer": 0, "byteOffset": offset, "byteLength": len(data)}
        if target:
            view["target"] = target
        views.append(view)
        acc = {"bufferView": len(views) - 1, "componentType": component, "count": len(array), "type": kind}
        if minmax:
            acc["min"], acc["max"] = array.min(axis=0).tolist(), array.max(axis=0).tolist()
        accessors.append(acc)
        return len(accessors) - 1

    pos = add(v, "VEC3", 5126, 34962, minmax=True)
    jnt = add(j4, "VEC4", 5123, 34962)
    wgt = add(w4, "VEC4", 5126, 34962)
    idx = add(f.reshape(-1), "SCALAR", 5125, 34963)
    ibm = add(inverse_bind, "MAT4", 5126)

    nodes = []
    for b in NAMES:
        parent = BONES[b][0]
        local = global_matrix(b) if parent is None else np.linalg.inv(global_matrix(parent)) @ global_matrix(b)
        q = trimesh.transformations.quaternion_from_matrix(local)      # w, x, y, z
        node = {"name": b, "translation": np.round(local[:3, 3], 9).tolist()}
        if abs(q[0]) < 1 - 1e-12:
            node["rotation"] = [float(q[1]), float(q[2]), float(q[3]), float(q[0])]
        children = [NAMES.index(c) for c in NAMES if BONES[c][0] == b]
        if children:
            node["children"] = children
        nodes.append(node)
    nodes.append({"name": "body", "mesh": 0, "skin": 0})
    gltf = {
        "asset": {"version": "2.0", "generator": "ctroad scenes/avatars/make_skinned_humanoid.py"},
        "scene": 0,
        "scenes": [{"nodes": [0, len(nodes) - 1]}],
        "nodes": nodes,
        "meshes": [{"name": "body", "primitives": [{"attributes": {"POSITION": pos, "JOINTS_0": jnt,
                                                                    "WEIGHTS_0": wgt}, "indices": idx}]}],
        "skins": [{"name": "humanoid", "joints": list(range(len(NAMES))), "inverseBindMatrices": ibm,
                   "skeleton": 0}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": sum(len(b) for b in blobs)}],
    }
    text = json.dumps(gltf, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    binary = b"".join(blobs)
    return (struct.pack("<4sII", b"glTF", 2, 12 + 8 + len(text) + 8 + len(binary))
            + struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(binary), b"BIN\0") + binary)


if __name__ == "__main__":
    Path(__file__).with_name("skinned_humanoid.glb").write_bytes(build())
