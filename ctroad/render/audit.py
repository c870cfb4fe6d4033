"""What is drawn, checked against the scene by other means: an independent check of the guard.

The renderer's own triangle meshes (:func:`ctroad.render.geometry.body_parts`: every part
of the avatar as drawn, the legs and feet included, and each obstacle's mesh), posed at
each shown frame, the obstacles where they are at its time, tested for overlap with
python-fcl's mesh-against-mesh collision. Nothing of the planners' or the guard's
machinery is used (no cover spheres, no bounds, no coal), so a contact the guard let
through shows here. The meshes are inscribed in the shapes they draw (a capsule's and a
cylinder's vertices lie on the surface), so an overlap of meshes is an overlap of the
shapes: a found contact is real.

python-fcl is a development dependency (``pip install -e '.[dev]'``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ctroad.avatar.kinematics import Kinematics
from ctroad.avatar.skeleton import Skeleton
from ctroad.render.geometry import body_parts, obstacle_mesh
from ctroad.scene.model import Scene


@dataclass(frozen=True)
class DrawnContact:
    """A drawn part of the avatar inside an obstacle at a shown frame."""

    time_s: float
    part: str
    obstacle: str


def _fcl():
    try:
        import fcl
    except ImportError as e:      # a clear word rather than a traceback from deep inside
        raise RuntimeError("the drawn-contact audit needs python-fcl: pip install -e '.[dev]'") from e
    return fcl


def _bvh(fcl, mesh):
    model = fcl.BVHModel()
    model.beginModel(len(mesh.vertices), len(mesh.faces))
    model.addSubModel(np.asarray(mesh.vertices, float), np.asarray(mesh.faces, np.int64))
    model.endModel()
    return fcl.CollisionObject(model)


class DrawnAudit:
    """Checks shown configurations of one avatar against a scene, as drawn."""

    def __init__(self, skeleton: Skeleton, scene: Scene, *, prefix: tuple[str, ...] = ()):
        """`prefix`: check only the parts whose names start so (e.g. ``("leg:", "foot:")``;
        empty: every part)."""
        fcl = self._fcl = _fcl()
        self.kin = Kinematics(skeleton)
        self.parts = [p for p in body_parts(skeleton) if not prefix or p.name.startswith(prefix)]
        self._part_objects = [_bvh(fcl, p.mesh) for p in self.parts]
        # each mesh's reach from its own frame's origin: a sphere about the posed origin holds it
        self._part_reach = np.array([np.linalg.norm(p.mesh.vertices, axis=1).max() for p in self.parts])
        self.obstacles = list(scene.obstacles)
        self._ob_objects = [_bvh(fcl, obstacle_mesh(o)) for o in self.obstacles]
        self._ob_reach = np.array([np.linalg.norm(obstacle_mesh(o).vertices, axis=1).max() for o in self.obstacles])
        self._moving = frozenset(scene.moving)
        self.frames_checked = 0
        self.pairs_tested = 0

    def contacts(self, time_s: float, q: np.ndarray) -> list[DrawnContact]:
        """The drawn parts inside an obstacle for configuration `q` (D,) shown at `time_s`."""
        fcl = self._fcl
        self.frames_checked += 1
        world = self.kin.world(np.asarray(q, float)[None])
        poses = np.stack([world[p.joint][0] @ p.local for p in self.parts])            # (P, 4, 4)
        obs = np.stack([o.pose_at(time_s) if i in self._moving else o.pose for i, o in enumerate(self.obstacles)]) \
            if self.obstacles else np.zeros((0, 4, 4))
        gap = (np.linalg.norm(poses[:, None, :3, 3] - obs[None, :, :3, 3], axis=2)
               - self._part_reach[:, None] - self._ob_reach[None, :])
        found = []
        request = fcl.CollisionRequest()
        for i, k in np.argwhere(gap <= 0.0).tolist():
            a, b = self._part_objects[i], self._ob_objects[k]
            a.setTransform(fcl.Transform(poses[i, :3, :3], poses[i, :3, 3]))
            b.setTransform(fcl.Transform(obs[k, :3, :3], obs[k, :3, 3]))
            self.pairs_tested += 1
            if fcl.collide(a, b, request, fcl.CollisionResult()):
                found.append(DrawnContact(round(time_s, 4), self.parts[i].name, self.obstacles[k].name))
        return found

    def run(self, frames) -> list[DrawnContact]:
        """Every frame of a run kept with its frames (``keep_frames``): the contacts."""
        return [c for f in frames for c in self.contacts(f.time_ns / 1e9, f.q)]
