"""Humanoids from glTF 2.0 skins: the skeleton, collision capsules fitted to the skin,
and the skinned mesh that the renderer deforms by linear blend skinning.

A glTF skin is a list of joint nodes (each with its rest transform: translation,
rotation, scale or a matrix) and a mesh whose vertices are bound to up to four joints
each, with weights. :func:`load_skin_model` reads a ``.glb`` (or a ``.gltf`` beside its
buffers) into the form a bone map reads a URDF in (:class:`ctroad.avatar.urdf_model.Urdf`:
links with collision geometry, joints with origins), so one bone map format serves
both (``gltf:`` where a URDF's map says ``urdf:``; the skin's joints have no axes or
limits, so the map gives every DOF's). Each bone's collision shape is the capsule,
along the bone (towards its child joint) or its vertices' main axis, that holds every
vertex the bone moves most: the smallest such radius, then the shortest
segment (a bone with several child joints, as the hips: along its vertices' main
axis). The skin's bind pose must be its joints' rest pose (the inverse bind
matrices the inverses of the joints' global transforms), as exporters write it.
"""
from __future__ import annotations

import base64
import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import frame_with_z
from ctroad.avatar.urdf_model import Urdf, UrdfGeometry, UrdfJoint
from ctroad.datafile import DataFileError

_COMPONENTS = {5120: "i1", 5121: "u1", 5122: "<i2", 5123: "<u2", 5125: "<u4", 5126: "<f4"}
_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}


@dataclass(frozen=True)
class SkinMesh:
    """The skinned mesh in the file's model space: vertices (V, 3), faces (F, 3), the
    skin joint (index into `bones`) and weight of each vertex's influences (V, 4)."""

    bones: tuple[str, ...]
    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    weights: np.ndarray
    frames: dict              # bone -> (4, 4) its global transform in the model at rest


@dataclass(frozen=True)
class Skin:
    """A skinned mesh bound to a ctroad skeleton: vertices (V, 3) in ctroad's axes and
    metres at rest (the root joint at the origin of the ground), faces, and for each
    vertex up to four (joint index into `joints`, weight). `deform` poses it."""

    joints: tuple[str, ...]
    rest: np.ndarray          # (J, 3) each joint's origin at rest (its frame is the world's there)
    vertices: np.ndarray
    faces: np.ndarray
    index: np.ndarray         # (V, 4)
    weights: np.ndarray       # (V, 4), rows sum to 1

    def deform(self, world: dict[str, np.ndarray]) -> np.ndarray:
        """Linear blend skinning: world {joint: (4, 4)} (Kinematics.world of one
        configuration, [0]) -> the vertices (V, 3) there: sum_k w_k S_k v with S_k the
        joint's motion from rest (joint frames are aligned with the world at rest)."""
        m = np.stack([world[j] for j in self.joints])                  # (J, 4, 4)
        rot, shift = m[:, :3, :3], m[:, :3, 3] - np.einsum("jab,jb->ja", m[:, :3, :3], self.rest)
        out = np.zeros_like(self.vertices)
        for k in range(self.index.shape[1]):
            j, w = self.index[:, k], self.weights[:, k:k + 1]
            if not w.any():
                continue
            out += w * (np.einsum("vab,vb->va", rot[j], self.vertices) + shift[j])
        return out


def _read(path: Path) -> tuple[dict, list[bytes]]:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DataFileError(path, "", f"cannot read the file ({exc.strerror or exc})") from None
    if data[:4] == b"glTF":
        if len(data) < 20:
            raise DataFileError(path, "", "a truncated GLB file")
        length, kind = struct.unpack_from("<I4s", data, 12)
        if kind != b"JSON":
            raise DataFileError(path, "", "expected a GLB file whose first chunk is JSON")
        doc = json.loads(data[20:20 + length])
        rest = 20 + length
        chunks = [data[rest + 8:rest + 8 + struct.unpack_from("<I", data, rest)[0]]] if rest + 8 <= len(data) else []
    else:
        try:
            doc = json.loads(data)
        except (ValueError, UnicodeDecodeError):
            raise DataFileError(path, "", "expected a glTF file (.glb, or .gltf JSON)") from None
        chunks = []
    buffers = []
    for i, b in enumerate(doc.get("buffers", [])):
        uri = b.get("uri")
        if uri is None:
            if not chunks:
                raise DataFileError(path, f"buffers[{i}]", "expected the GLB binary chunk")
            buffers.append(chunks[0])
        elif uri.startswith("data:"):
            buffers.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            try:
                buffers.append((path.parent / uri).read_bytes())
            except OSError:
                raise DataFileError(path, f"buffers[{i}].uri", f"no such file: {path.parent / uri}") from None
    return doc, buffers


def _accessor(path: Path, doc: dict, buffers: list[bytes], index: int) -> np.ndarray:
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(_COMPONENTS[acc["componentType"]])
    width = _WIDTH[acc["type"]]
    stride = view.get("byteStride") or dtype.itemsize * width
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    raw = buffers[view["buffer"]]
    count = acc["count"]
    if start + stride * (count - 1) + dtype.itemsize * width > len(raw):
        raise DataFileError(path, f"accessors[{index}]", "runs past the end of its buffer")
    rows = np.lib.stride_tricks.as_strided(np.frombuffer(raw, np.uint8, offset=start), (count, stride), (stride, 1))
    return rows[:, :dtype.itemsize * width].copy().view(dtype).reshape(count, width)


def _local(node: dict) -> np.ndarray:
    if "matrix" in node:
        return np.array(node["matrix"], float).reshape(4, 4).T
    m = np.eye(4)
    x, y, z, w = node.get("rotation", [0.0, 0.0, 0.0, 1.0])
    m[:3, :3] = [[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                 [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                 [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]]
    m[:3, :3] *= np.asarray(node.get("scale", [1.0, 1.0, 1.0]), float)[None, :]
    m[:3, 3] = node.get("translation", [0.0, 0.0, 0.0])
    return m


def load_skin_model(path: str | Path):
    """A glTF file's first skin -> (Urdf, SkinMesh): the skin's joints as links and
    spherical joints (rest transforms as origins), each link with its fitted capsule.

    Raises:
        DataFileError: not glTF, no skin, no skinned mesh, a bind pose that is not the
            rest pose."""
    path = Path(path)
    try:
        doc, buffers = _read(path)
        nodes = doc.get("nodes", [])
        skins = doc.get("skins", [])
        if not skins:
            raise DataFileError(path, "skins", "expected a skin (a character's joints and its mesh bound to "
                                               "them); the file has none")
        skin = skins[0]
        bones = [nodes[i].get("name") or f"joint{i}" for i in skin["joints"]]
        parent_of = {c: i for i, n in enumerate(nodes) for c in n.get("children", [])}
        globals_ = {}

        def global_of(i):
            if i not in globals_:
                globals_[i] = _local(nodes[i]) if i not in parent_of else global_of(parent_of[i]) @ _local(nodes[i])
            return globals_[i]

        joint_nodes = list(skin["joints"])
        bind = _accessor(path, doc, buffers, skin["inverseBindMatrices"]).reshape(-1, 4, 4).transpose(0, 2, 1) \
            if "inverseBindMatrices" in skin else np.stack([np.linalg.inv(global_of(i)) for i in joint_nodes])
        for b, i, ib in zip(bones, joint_nodes, bind):
            if not np.allclose(ib @ global_of(i), np.eye(4), atol=1e-4):
                raise DataFileError(path, "skins[0].inverseBindMatrices", f"joint {b!r}: its bind pose is not "
                                    f"its rest pose (the node's transform); expected a skin bound at rest")
        mesh_node = next((n for n in nodes if n.get("skin") == 0 and "mesh" in n), None)
        if mesh_node is None:
            raise DataFileError(path, "nodes", "expected a mesh node bound to the skin (a node with mesh and skin)")
        vertices, faces, joints, weights = [], [], [], []
        for k, prim in enumerate(doc["meshes"][mesh_node["mesh"]]["primitives"]):
            attrs = prim.get("attributes", {})
            missing = [a for a in ("POSITION", "JOINTS_0", "WEIGHTS_0") if a not in attrs]
            if missing:
                raise DataFileError(path, f"meshes[{mesh_node['mesh']}].primitives[{k}].attributes",
                                    f"expected {', '.join(missing)} (a skinned mesh)")
            v = _accessor(path, doc, buffers, attrs["POSITION"]).astype(float)
            base = sum(len(x) for x in vertices)
            if "indices" in prim:
                f = _accessor(path, doc, buffers, prim["indices"]).reshape(-1, 3).astype(np.int64)
            else:
                f = np.arange(len(v), dtype=np.int64).reshape(-1, 3)
            vertices.append(v)
            faces.append(f + base)
            joints.append(_accessor(path, doc, buffers, attrs["JOINTS_0"]).astype(np.int64))
            w = _accessor(path, doc, buffers, attrs["WEIGHTS_0"]).astype(float)
            weights.append(w / np.maximum(w.sum(axis=1, keepdims=True), 1e-12))
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise DataFileError(path, "", f"a malformed glTF file ({type(exc).__name__}: {exc})") from None
    mesh = SkinMesh(tuple(bones), np.concatenate(vertices), np.concatenate(faces), np.concatenate(joints),
                    np.concatenate(weights), {b: global_of(i) for b, i in zip(bones, joint_nodes)})
    links = {b: [] for b in bones}
    joint_list = {}
    index_of = {n: k for k, n in enumerate(joint_nodes)}
    # Each vertex's bone: its heaviest influence (the first of equals). A bone's capsule
    # holds its vertices as bound at rest; where the skin blends two bones a vertex
    # lies between the places the two would take it, within both capsules' reach.
    dominant = mesh.joints[np.arange(len(mesh.joints)), np.argmax(mesh.weights, axis=1)]
    for k, (b, i) in enumerate(zip(bones, joint_nodes)):
        g = global_of(i)
        moved = dominant == k
        if moved.any():
            local = (mesh.vertices[moved] - g[:3, 3]) @ g[:3, :3]      # (rigid rest frames assumed)
            children = [global_of(c) for c in nodes[i].get("children", []) if c in index_of]
            towards = np.linalg.inv(g)[:3, :3] @ (children[0][:3, 3] - g[:3, 3]) if len(children) == 1 else None
            links[b].append(_fitted_capsule(local, towards))
        p = parent_of.get(i)
        if p in index_of:
            joint_list[b] = UrdfJoint(b, "spherical", bones[index_of[p]], b, _local(nodes[i]),
                                      np.array([1.0, 0.0, 0.0]), None, None)
    return Urdf(path, links, joint_list), mesh


def bind_skin(mesh: SkinMesh, skeleton, owner: dict[str, str], root_bone: str, basis: np.ndarray,
              scale: float) -> Skin:
    """The mesh in ctroad's axes and metres at rest, each influence on the ctroad joint
    its bone moves with (`owner`: bone -> joint)."""
    world = Kinematics(skeleton).world(np.zeros((1, len(skeleton.dof_names))))
    joints = tuple(skeleton.joints)
    root = next(iter(skeleton.joints))
    g = np.linalg.inv(mesh.frames[root_bone])
    local = mesh.vertices @ g[:3, :3].T + g[:3, 3]
    vertices = world[root][0, :3, 3] + scale * local @ basis.T
    to_joint = np.array([joints.index(owner[b]) for b in mesh.bones])
    return Skin(joints, np.stack([world[j][0, :3, 3] for j in joints]), vertices, mesh.faces,
                to_joint[mesh.joints], mesh.weights)


def _fitted_capsule(points: np.ndarray, towards: np.ndarray | None):
    """The capsule along `towards` (else the points' main axis) through their centroid
    line that holds every point: radius the largest distance from the axis, the
    segment as short as that radius allows."""
    centre = points.mean(axis=0)
    if towards is not None and np.linalg.norm(towards) > 1e-9:
        axis = towards / np.linalg.norm(towards)
    else:
        axis = np.linalg.svd(points - centre, full_matrices=False)[2][0]
    rel = points - centre
    t = rel @ axis
    perp = rel - np.outer(t, axis)
    # the axis through the centre of the points' spread across it
    across = perp.min(axis=0) + (perp.max(axis=0) - perp.min(axis=0)) / 2
    across -= (across @ axis) * axis
    perp -= across
    d = np.linalg.norm(perp, axis=1)
    r = float(d.max()) + 1e-6
    reach = np.sqrt(np.maximum(r * r - d * d, 0.0))
    lo, hi = float((t + reach).min()), float((t - reach).max())      # the segment's ends
    if lo > hi:
        lo = hi = (lo + hi) / 2
    origin = np.eye(4)
    origin[:3, :3] = frame_with_z(axis)
    origin[:3, 3] = centre + across + axis * (lo + hi) / 2
    return UrdfGeometry("capsule", origin, radius=r, length=max(hi - lo, 1e-6))
