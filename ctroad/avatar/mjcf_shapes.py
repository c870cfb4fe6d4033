"""An MJCF humanoid's collision shapes and the pairs of them never checked, as MuJoCo
treats its geoms (:mod:`ctroad.avatar.mjcf` has the rules)."""
from __future__ import annotations

import numpy as np

from ctroad.avatar.skeleton import Joint, Shape, frame_with_z
from ctroad.datafile import Document


def mjcf_shapes(doc: Document, model, tree, owner: dict[int, int], by_body: dict[int, str],
            frames: dict[int, np.ndarray], joints: dict[str, Joint], groups: dict, scale: float
            ) -> tuple[dict[str, Shape], list[Shape], dict[str, int]]:
    """The humanoid's colliding geoms as shapes in their ctroad joints' frames (the legs
    group's apart), and each shape's geom."""
    m, mj = model.m, model.mujoco
    renames = doc.mapping(("geoms",), [m.geom(g).name for g in range(m.ngeom) if m.geom(g).name]) \
        if "geoms" in doc.data else {}
    for g, new in renames.items():
        if not isinstance(new, str) or not new:
            raise doc.error(("geoms", g), f"expected a shape name, got {new!r}")
    dof_joint = {d: n for n, j in joints.items() for d in j.dofs}
    leg_joints = {dof_joint[d] for d in groups.get("legs", ()) if d in dof_joint}
    in_legs: dict[str, bool] = {}
    for n, j in joints.items():   # parents first
        in_legs[n] = n in leg_joints or (j.parent is not None and in_legs[j.parent] and not j.dofs)
    t = mj.mjtGeom
    shapes: dict[str, Shape] = {}
    legs: list[Shape] = []
    shape_geom: dict[str, int] = {}
    per_body: dict[int, int] = {}
    for g in range(m.ngeom):
        body = int(m.geom_bodyid[g])
        if body not in tree.parent:
            continue
        k = per_body[body] = per_body.get(body, -1) + 1
        if not m.geom_contype[g] and not m.geom_conaffinity[g]:
            continue     # drawn only: it collides with nothing in the file either
        file_name = m.geom(g).name
        name = renames.get(file_name) or file_name or f"{model.body_name[body]}:{k}"
        element = f"geom[{file_name or k}] of body[{model.body_name[body]}]"
        joint = by_body[owner[body]]
        # the geom's frame in its joint's: its body's frame there, then the geom's in the body
        in_body = np.eye(4)
        rotation = np.zeros(9)
        mj.mju_quat2Mat(rotation, m.geom_quat[g])
        in_body[:3, :3] = rotation.reshape(3, 3)
        in_body[:3, 3] = m.geom_pos[g] * scale
        local = frames[body] @ in_body
        size = m.geom_size[g] * scale
        kind = int(m.geom_type[g])
        if kind == int(t.mjGEOM_BOX):
            shape = Shape(name, joint, "box", local, size=2 * size)
        elif kind == int(t.mjGEOM_SPHERE):
            shape = Shape(name, joint, "sphere", local, radius=float(size[0]))
        elif kind in (int(t.mjGEOM_CAPSULE), int(t.mjGEOM_CYLINDER)):   # a cylinder: the capsule holding it
            shape = Shape(name, joint, "capsule", local, radius=float(size[0]), length=float(2 * size[1]))
        elif kind == int(t.mjGEOM_ELLIPSOID):
            shape = _ellipsoid_cover(name, joint, local, size)
        else:
            what = {int(t.mjGEOM_MESH): "a mesh", int(t.mjGEOM_PLANE): "a plane", int(t.mjGEOM_HFIELD):
                    "a height field"}.get(kind, f"a geom of type {kind}")
            raise model.error(element, f"{what} is not a collision shape ctroad takes: give the body capsules, "
                                       f"spheres, boxes, cylinders or ellipsoids (or contype=\"0\" "
                                       f"conaffinity=\"0\" to draw it only)")
        if name in shapes or any(s.name == name for s in legs):
            raise doc.error(("geoms",), f"two shapes named {name!r} (name the file's geoms apart)")
        shape_geom[name] = g
        if in_legs[joint]:
            legs.append(shape)
        else:
            shapes[name] = shape
    for g in renames:
        if not any(m.geom(shape_geom[s]).name == g for s in shape_geom):
            raise doc.error(("geoms", g), f"{model.file}: geom {g!r} is not one of the humanoid's colliding geoms")
    return shapes, legs, shape_geom


def _ellipsoid_cover(name: str, joint: str, local: np.ndarray, semi: np.ndarray) -> Shape:
    """The smaller of two shapes that hold an ellipsoid (semi-axes `semi` along its x, y,
    z): the box of its extents, or the capsule along its longest axis with the middle
    one's radius and a segment 2 (a - b) long (a point of the ellipsoid is within b of
    it, since the shortest semi-axis is no longer)."""
    order = np.argsort(semi)[::-1]
    a, b_ = float(semi[order[0]]), float(semi[order[1]])
    capsule = np.pi * b_ * b_ * 2 * (a - b_) + 4 / 3 * np.pi * b_ ** 3
    if capsule <= 8 * float(np.prod(semi)):
        turned = local.copy()
        turned[:3, :3] = local[:3, :3] @ frame_with_z(np.eye(3)[order[0]])
        return Shape(name, joint, "capsule", turned, radius=b_, length=2 * (a - b_))
    return Shape(name, joint, "box", local, size=2 * np.asarray(semi, float))


def never_checked(model, shape_geom: dict[str, int]) -> set[frozenset[str]]:
    """Pairs of shapes whose geoms MuJoCo never checks against each other (module notes)."""
    m = model.m
    weld = m.body_weldid
    filter_parent = not (m.opt.disableflags & int(model.mujoco.mjtDisableBit.mjDSBL_FILTERPARENT))
    excluded = set()
    for s in m.exclude_signature[:m.nexclude]:
        excluded.add(frozenset((int(s) >> 16, int(s) & 0xFFFF)))
    out = set()
    items = list(shape_geom.items())
    for i, (a, ga) in enumerate(items):
        for b, gb in items[i + 1:]:
            ba, bb = int(m.geom_bodyid[ga]), int(m.geom_bodyid[gb])
            wa, wb = int(weld[ba]), int(weld[bb])
            never = (wa == wb
                     or (filter_parent and (wa == int(weld[m.body_parentid[wb]]) or wb == int(weld[m.body_parentid[wa]])))
                     or frozenset((ba, bb)) in excluded or frozenset((wa, wb)) in excluded
                     or not (m.geom_contype[ga] & m.geom_conaffinity[gb] or m.geom_contype[gb] & m.geom_conaffinity[ga]))
            if never:
                out.add(frozenset((a, b)))
    return out
