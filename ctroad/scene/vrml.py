"""Levels in the paper's own format: VRML97 (``.wrl``) and its XML form, X3D (``.x3d``).

The subset a level of boxes and posts needs: ``Transform`` (``translation``,
``rotation`` as axis and angle, ``scale``) and ``Group`` nesting, ``Shape`` nodes whose
``geometry`` is a ``Box`` (``size``) or a ``Cylinder`` (``radius``, ``height``, its axis
along the local y, as VRML has it), and ``DEF`` names; everything else (appearance,
viewpoints, world info, lights) is read past. Each shape becomes a box or cylinder
obstacle, not a mesh, so a hand-written VRML scene A gives the same obstacles as
``scenes/scene_a.yaml`` and the same run.

Every error is a :class:`~ctroad.datafile.DataFileError` naming the file, the line and
what was expected (a ``USE``, a sheared box, a cylinder scaled unevenly across its axis).
"""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ctroad.datafile import DataFileError, Limits, read_limited
from ctroad.rotations import euler_xyz
from ctroad.scene.obstacle import Obstacle

#: ctroad's cylinders run along their local z; VRML's along y.
_Y_TO_Z = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"|[{}\[\]]|[^\s{}\[\],"#]+|#[^\n]*|\n|,')


@dataclass
class _Node:
    kind: str
    line: int
    name: str = ""                             # its DEF
    fields: dict = field(default_factory=dict)  # name -> list of numbers, or list of _Node
    children: list = field(default_factory=list)


# -- VRML97 -----------------------------------------------------------------------------
class _Tokens:
    def __init__(self, text: str, path: Path):
        self.path = path
        self.items: list[tuple[str, int]] = []
        line = 1
        for m in _TOKEN.finditer(text):
            tok = m.group(0)
            if tok == "\n":
                line += 1
            elif tok == "," or tok.startswith("#"):
                continue
            else:
                self.items.append((tok, line))
        self.i = 0

    def error(self, what: str, line: int | None = None) -> DataFileError:
        at = line if line is not None else (self.items[min(self.i, len(self.items) - 1)][1] if self.items else 1)
        return DataFileError(self.path, "", what, line=at)

    def peek(self) -> str | None:
        return self.items[self.i][0] if self.i < len(self.items) else None

    def next(self) -> tuple[str, int]:
        if self.i >= len(self.items):
            raise self.error("unexpected end of file (a '}' or ']' is missing)")
        self.i += 1
        return self.items[self.i - 1]

    def expect(self, tok: str) -> None:
        got, line = self.next()
        if got != tok:
            raise self.error(f"expected '{tok}', got {got!r}", line)


def _number(tok: str) -> float | None:
    try:
        return float(tok)
    except ValueError:
        return None


def _vrml_node(ts: _Tokens) -> _Node:
    tok, line = ts.next()
    name = ""
    if tok == "USE":
        raise ts.error("USE is not supported (write the node out again)", line)
    if tok == "DEF":
        name, _ = ts.next()
        tok, line = ts.next()
    node = _Node(tok, line, name)
    ts.expect("{")
    while ts.peek() != "}":
        key, _ = ts.next()
        nxt = ts.peek()
        after = ts.items[ts.i + 1][0] if ts.i + 1 < len(ts.items) else None
        if nxt == "[":                          # a list of nodes or of numbers
            ts.next()
            values: list = []
            while ts.peek() != "]":
                if ts.peek() is None:
                    raise ts.error("unexpected end of file (a ']' is missing)")
                n = _number(ts.peek())
                if n is not None:
                    ts.next()
                    values.append(n)
                else:
                    values.append(_vrml_node(ts))
            ts.next()
            node.fields[key] = values
        elif nxt in ("DEF", "USE") or (nxt is not None and _number(nxt) is None and after == "{"):
            node.fields[key] = [_vrml_node(ts)]  # one node: geometry Box { ... }
        else:
            values = []
            while ts.peek() is not None and _number(ts.peek()) is not None:
                values.append(float(ts.next()[0]))
            if not values:                             # a string, TRUE/FALSE, NULL: not geometry
                if ts.peek() is None:
                    raise ts.error("unexpected end of file (a '}' is missing)")
                ts.next()
            node.fields[key] = values
    ts.next()
    node.children = [c for c in node.fields.get("children", []) if isinstance(c, _Node)]
    return node


def _parse_vrml(path: Path, text: str) -> list[_Node]:
    if not text.startswith("#VRML V2.0"):
        raise DataFileError(path, "", "expected a VRML97 file starting with '#VRML V2.0 utf8'", line=1)
    ts = _Tokens(text, path)
    nodes = []
    while ts.peek() is not None:
        if ts.peek() in ("ROUTE", "PROTO", "EXTERNPROTO"):
            raise ts.error(f"{ts.peek()} is not supported in a level (boxes and cylinders in transforms)")
        nodes.append(_vrml_node(ts))
    return nodes


# -- X3D (XML) --------------------------------------------------------------------------
def _parse_x3d(path: Path, text: str) -> list[_Node]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DataFileError(path, "", f"not valid XML: {exc}", line=exc.position[0]) from None
    scene = root.find("Scene") if root.tag == "X3D" else None
    if scene is None:
        raise DataFileError(path, "", "expected an X3D document: <X3D><Scene>...</Scene></X3D>")

    def convert(el: ET.Element) -> _Node:
        if "USE" in el.attrib:
            raise DataFileError(path, el.tag, "USE is not supported (write the node out again)")
        node = _Node(el.tag, 0, el.attrib.get("DEF", ""))
        for key, raw in el.attrib.items():
            nums = [_number(v) for v in raw.replace(",", " ").split()]
            if nums and all(n is not None for n in nums):
                node.fields[key] = nums
        kids = [convert(c) for c in el]
        if el.tag == "Shape":
            node.fields["geometry"] = [k for k in kids if k.kind in ("Box", "Cylinder", "Sphere", "Cone",
                                                                     "IndexedFaceSet")]
        else:
            node.children = kids
        return node

    return [convert(c) for c in scene]


# -- the shapes -------------------------------------------------------------------------
def _vector(node: _Node, key: str, n: int, default: list[float], path: Path) -> np.ndarray:
    v = node.fields.get(key, default)
    if len(v) != n or not all(isinstance(x, float) for x in v):
        raise DataFileError(path, f"{node.kind}.{key}", f"expected {n} numbers, got {v!r}", line=node.line or None)
    return np.array(v, float)


def _rotation(axis_angle: np.ndarray) -> np.ndarray:
    """VRML's rotation (x, y, z, angle): about a coordinate axis exactly as a scene file's
    ``rotation_deg`` makes it (so the same pose, bit for bit), else by Rodrigues."""
    axis, angle = axis_angle[:3], axis_angle[3]
    norm = np.linalg.norm(axis)
    if angle == 0.0 or norm == 0.0:
        return np.eye(3)
    axis = axis / norm
    for i in range(3):
        if axis[i] == 1.0 or axis[i] == -1.0:
            e = np.zeros(3)
            e[i] = angle * axis[i]
            return euler_xyz(e)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _solids(nodes: list[_Node], path: Path) -> list[Obstacle]:
    out: list[Obstacle] = []

    def walk(node: _Node, rot: np.ndarray, scale: np.ndarray, shift: np.ndarray, name: str) -> None:
        name = node.name or name
        if node.kind == "Transform":
            for unsupported in ("center", "scaleOrientation"):
                if unsupported in node.fields:
                    raise DataFileError(path, f"Transform.{unsupported}", "is not supported (put the pose in "
                                        "translation, rotation and scale)", line=node.line or None)
            t = _vector(node, "translation", 3, [0.0, 0.0, 0.0], path)
            r = _rotation(_vector(node, "rotation", 4, [0.0, 0.0, 1.0, 0.0], path))
            s = _vector(node, "scale", 3, [1.0, 1.0, 1.0], path)
            if (s <= 0).any():
                raise DataFileError(path, "Transform.scale", f"expected positive numbers, got {list(s)}",
                                    line=node.line or None)
            if not np.allclose(scale, scale[0]) and not np.allclose(r, np.eye(3)):
                raise DataFileError(path, "Transform.rotation", "a rotation inside an uneven scale shears its "
                                    "shapes: expected the uneven scale innermost", line=node.line or None)
            # x_world = shift + rot diag(scale) (t + r diag(s) x); with `scale` even or `r`
            # the identity, that is (shift + rot diag(scale) t) + (rot r) diag(scale s) x.
            shift = shift + rot @ (scale * t)
            rot, scale = rot @ r, scale * s
        if node.kind != "Shape":               # Transform, Group and the like: their children
            for child in node.children:
                walk(child, rot, scale, shift, name)
        if node.kind == "Shape":
            geometry = [g for g in node.fields.get("geometry", []) if isinstance(g, _Node)]
            if not geometry:
                raise DataFileError(path, "Shape.geometry", "expected a Box or a Cylinder", line=node.line or None)
            g = geometry[0]
            label = name or f"shape{len(out)}"
            pose = np.eye(4)
            pose[:3, 3] = shift
            if g.kind == "Box":
                pose[:3, :3] = rot
                out.append(Obstacle(label, "box", pose, size=_vector(g, "size", 3, [2.0, 2.0, 2.0], path) * scale))
            elif g.kind == "Cylinder":
                if not np.isclose(scale[0], scale[2]):
                    raise DataFileError(path, "Cylinder", "expected the same scale across its axis (x and z)",
                                        line=g.line or None)
                pose[:3, :3] = rot @ _Y_TO_Z
                out.append(Obstacle(label, "cylinder", pose,
                                    radius=float(_vector(g, "radius", 1, [1.0], path)[0] * scale[0]),
                                    height=float(_vector(g, "height", 1, [2.0], path)[0] * scale[1])))
            else:
                raise DataFileError(path, "Shape.geometry", f"expected a Box or a Cylinder, got {g.kind}",
                                    line=g.line or None)

    for n in nodes:
        walk(n, np.eye(3), np.ones(3), np.zeros(3), "")
    return out


def load_vrml(path: str | Path, max_bytes: int = 64 * 1024 * 1024) -> list[Obstacle]:
    """The boxes and cylinders of a VRML97 (``.wrl``) or X3D (``.x3d``) level, as
    obstacles named by their ``DEF`` (cylinders along their pose's z, as ctroad's are),
    posed in the level's frame.

    Raises:
        DataFileError: unreadable, not a regular file or over `max_bytes`, not VRML97 /
            X3D, or outside the subset (named).
    """
    path = Path(path)
    text = read_limited(path, Limits(max_bytes, what="a level file"))
    nodes = _parse_x3d(path, text) if path.suffix.lower() == ".x3d" else _parse_vrml(path, text)
    solids = _solids(nodes, path)
    if not solids:
        raise DataFileError(path, "", "expected at least one Shape with a Box or a Cylinder")
    return solids
