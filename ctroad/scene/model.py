"""Scene files: load, validate, and the geometry the rest of ctroad needs.

A scene file (YAML) lists obstacles (box, cylinder, a mesh file trimesh can load, or
a level: a glTF / OBJ / PLY scene file whose every mesh node becomes an obstacle, with
its transform, or a VRML97 / X3D file whose boxes and cylinders do,
:mod:`ctroad.scene.vrml`), the avatar's start pose, the finish line (a distance along the start
heading) and the time limit. Instead of a finish distance a scene may give a
``route``: waypoints the walk goes through in order, its corners rounded by
``turn_radius_m``; it finishes across the last leg at the last point. Every bad
field is a :class:`DataFileError` naming the file, the line, the field and what was
expected.
"""
from __future__ import annotations

import io
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

import ctroad.scenes
from ctroad.datafile import DataFileError, Document, Limits, read_limited_bytes
from ctroad.messages.avatar import MAX_OBSTACLES, MAX_TEXT
from ctroad.rotations import euler_xyz
from ctroad.scene.motion import MODES, Motion
from ctroad.scene.obstacle import Obstacle
from ctroad.scene.route import Route, RouteError
from ctroad.scene.vrml import load_vrml

OBSTACLE_TYPES = ("box", "cylinder", "mesh", "level")
SCENE_NAMES = ("A", "B", "C", "D")

#: Default radius of a route's rounded corners (m).
TURN_RADIUS_M = 1.0

#: Heights (m) at which a route point is tested to lie outside every obstacle: the
#: torso's, from the knees to the head.
_STANDING_HEIGHTS = np.linspace(0.3, 1.7, 15)


@dataclass(frozen=True)
class AvatarCourse:
    """One avatar of a scene with several: its name (it namespaces the avatar's topics),
    start pose (x, z, yaw) and finish (a distance straight ahead, or a route)."""

    name: str
    start: np.ndarray
    finish_distance: float
    route: Route | None = None


@dataclass(frozen=True)
class Scene:
    name: str
    description: str
    obstacles: tuple[Obstacle, ...]
    start: np.ndarray  # (3,) root x, z, yaw
    finish_distance: float  # metres along the start heading
    time_limit_s: float
    source: Path | None = None
    route: Route | None = None  # the course, when it is not straight ahead (finish_distance: its length)
    avatars: tuple[AvatarCourse, ...] = ()   # several avatars: each one's course (start, finish: the first's)

    @property
    def avatar_names(self) -> tuple[str, ...]:
        """The avatars' names; one avatar has none."""
        return tuple(a.name for a in self.avatars)

    def for_avatar(self, name: str) -> "Scene":
        """The scene as one of its avatars walks it: that avatar's start and finish (and
        no avatars: the others are the runner's to place).

        Raises:
            KeyError: no avatar of that name (the message lists the known ones).
        """
        for a in self.avatars:
            if a.name == name:
                return replace(self, start=a.start.copy(), finish_distance=a.finish_distance, route=a.route,
                               avatars=())
        raise KeyError(f"no avatar {name!r} in scene {self.name!r} (it has: {', '.join(self.avatar_names) or 'one, unnamed'})")

    @property
    def heading(self) -> np.ndarray:
        """Unit (x, z) direction the avatar faces at the start."""
        yaw = self.start[2]
        return np.array([np.sin(yaw), np.cos(yaw)])

    def progress(self, x: float, z: float) -> float:
        """Signed distance from the start along the start heading, or along the route (m)."""
        if self.route is not None:
            return self.route.project(np.array([x, z]))[0]
        return float(np.dot(np.array([x, z]) - self.start[:2], self.heading))

    def finish_pose(self) -> tuple[np.ndarray, float]:
        """Where the finish line crosses the course ((2,) x, z) and the heading there."""
        if self.route is not None:
            return self.route.points[-1].copy(), self.route.end_yaw
        return self.start[:2] + self.finish_distance * self.heading, float(self.start[2])

    @property
    def moving(self) -> tuple[int, ...]:
        """Indices of the obstacles that move."""
        return tuple(i for i, ob in enumerate(self.obstacles) if ob.motion is not None)

    def passed(self, x: float, z: float) -> bool:
        return self.progress(x, z) >= self.finish_distance


def scenes_dir() -> Path:
    return Path(ctroad.scenes.__file__).parent


def resolve_scene(name_or_path: str | Path) -> Path:
    """'A'…'D' (any case) -> the bundled scene file; anything else is a path."""
    text = str(name_or_path)
    if text.upper() in SCENE_NAMES:
        return scenes_dir() / f"scene_{text.lower()}.yaml"
    path = Path(text)
    if not path.exists():
        raise DataFileError(path, "", f"no such scene file (expected a path or one of {', '.join(SCENE_NAMES)})")
    return path


#: A scene file's limits, the same wherever it is read (the launcher's check, every
#: node, ``ctroad run``): its text travels whole in /scene, and its obstacles' poses in
#: one /scene/obstacles message, so neither may exceed what those carry. The size is
#: far above any real scene (the bundled ones are a few KB); CTROAD_SCENE_MAX_BYTES
#: sets another, up to what /scene carries.
SCENE_MAX_BYTES = 1024 * 1024
SCENE_MAX_BYTES_ENV = "CTROAD_SCENE_MAX_BYTES"
SCENE_MAX_OBSTACLES = MAX_OBSTACLES
#: The most a mesh or level file a scene names may be (bytes), and its triangles: far
#: above a furnished level, well below what would take a node's memory (a mesh's
#: triangles are collision geometry in every planner).
MESH_MAX_BYTES = 64 * 1024 * 1024
MESH_MAX_TRIANGLES = 1_000_000


def scene_limits(path: Path) -> Limits:
    """The limits of the scene file `path` (its size: CTROAD_SCENE_MAX_BYTES, else
    :data:`SCENE_MAX_BYTES`).

    Raises:
        DataFileError: CTROAD_SCENE_MAX_BYTES is not a number of bytes /scene can carry.
    """
    text = os.environ.get(SCENE_MAX_BYTES_ENV, "")
    if not text:
        return Limits(SCENE_MAX_BYTES, what="a scene file")
    try:
        n = int(text)
    except ValueError:
        n = 0
    if not 1 <= n <= MAX_TEXT:
        raise DataFileError(path, "", f"{SCENE_MAX_BYTES_ENV}={text!r}: expected a number of bytes from 1 to "
                                      f"{MAX_TEXT} (what /scene carries)")
    return Limits(n, what="a scene file")


def load_scene(name_or_path: str | Path, *, max_obstacles: int = SCENE_MAX_OBSTACLES) -> Scene:
    """Load and validate a scene, within its limits (:func:`scene_limits`, at most
    `max_obstacles` obstacles).

    Raises:
        DataFileError: on any bad field, or a file beyond a limit (naming it).
    """
    path = resolve_scene(name_or_path)
    doc = Document.load(path, scene_limits(path))
    doc.mapping((), ["name", "description", "start", "finish_distance", "route", "time_limit_s", "obstacles",
                     "avatars"], required=["name", "obstacles"])
    name = doc.string(("name",))
    description = doc.string(("description",)) if "description" in doc.data else ""
    limit = doc.number(("time_limit_s",), positive=True) if "time_limit_s" in doc.data else 30.0
    obstacles = []
    names = set()
    entries = doc.sequence(("obstacles",))
    too_many = f"more than the limit of {max_obstacles} obstacles for a scene"
    if len(entries) > max_obstacles:
        raise doc.error(("obstacles",), f"{len(entries)} obstacles, {too_many}")
    for i, _ in enumerate(entries):
        for ob in _load_obstacles(doc, ("obstacles", i)):
            if ob.name in names:
                raise doc.error(("obstacles", i, "name"), f"expected a unique name, {ob.name!r} is used twice")
            names.add(ob.name)
            obstacles.append(ob)
            if len(obstacles) > max_obstacles:   # an entry can hold several (a level's meshes)
                raise doc.error(("obstacles", i), too_many)
    if "avatars" in doc.data:
        for key in ("start", "finish_distance", "route"):
            if key in doc.data:
                raise doc.error((key,), "a scene with avatars gives each avatar its own start and finish; "
                                        f"expected no top-level {key}")
        avatars = []
        for i, _ in enumerate(doc.sequence(("avatars",), min_length=1)):
            p = ("avatars", i)
            doc.mapping(p, ["name", "start", "finish_distance", "route"], required=["start"])
            label = doc.string(p + ("name",)) if "name" in doc.get(p) else f"a{i}"
            if not _AVATAR_NAME.match(label):
                raise doc.error(p + ("name",), f"expected a name of letters, digits and '_' starting with a "
                                               f"letter (it names topics), got {label!r}")
            if label in {a.name for a in avatars}:
                raise doc.error(p + ("name",), f"expected a unique name, {label!r} is used twice")
            avatars.append(AvatarCourse(label, *_load_course(doc, p, obstacles)))
        first = avatars[0]
        return Scene(name, description, tuple(obstacles), first.start, first.finish_distance, limit, doc.file,
                     first.route, tuple(avatars))
    if "start" not in doc.data:
        raise doc.error((), "missing required field 'start' (or 'avatars')")
    start, finish, route = _load_course(doc, (), obstacles)
    return Scene(name, description, tuple(obstacles), start, finish, limit, doc.file, route)


#: An avatar's name: it namespaces its topics.
_AVATAR_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _load_course(doc: Document, p: tuple, obstacles: list[Obstacle]) -> tuple[np.ndarray, float, Route | None]:
    """An avatar's start pose and finish (a distance straight ahead, or a route) at `p`
    (the scene itself, or one of its avatars)."""
    here = doc.get(p) if p else doc.data
    doc.mapping(p + ("start",), ["x", "z", "yaw_deg"], required=["x", "z"])
    start = np.array([
        doc.number(p + ("start", "x")), doc.number(p + ("start", "z")),
        np.radians(doc.number(p + ("start", "yaw_deg"))) if "yaw_deg" in here["start"] else 0.0,
    ])
    route = None
    if "route" in here:
        if "finish_distance" in here:
            raise doc.error(p + ("finish_distance",), "a scene with a route finishes at the route's last point; "
                                                      "expected no finish_distance")
        route = _load_route(doc, start, p)
        start[2] = route.start_yaw
        finish = route.length
        _check_route_points(doc, route, obstacles, p)
    elif "finish_distance" not in here:
        raise doc.error(p, "missing required field 'finish_distance' (or a 'route')")
    else:
        finish = doc.number(p + ("finish_distance",), positive=True)
    return start, finish, route


def _load_route(doc: Document, start: np.ndarray, at: tuple = ()) -> Route:
    """The route's points (after the start) and corner radius; the start's heading, if
    the file gives one, must be the first leg's."""
    r = at + ("route",)
    doc.mapping(r, ["points", "turn_radius_m"], required=["points"])
    radius = doc.number(r + ("turn_radius_m",), positive=True) if "turn_radius_m" in doc.get(r) \
        else TURN_RADIUS_M
    points = [start[:2]]
    for i, _ in enumerate(doc.sequence(r + ("points",), min_length=1)):
        p = r + ("points", i)
        doc.mapping(p, ["x", "z"], required=["x", "z"])
        points.append(np.array([doc.number(p + ("x",)), doc.number(p + ("z",))]))
    given_yaw = "yaw_deg" in doc.get(at + ("start",))
    try:
        route = Route(np.array(points), radius, start_yaw=float(start[2]) if given_yaw else None)
    except RouteError as exc:
        raise doc.error(r + ("points", exc.index), str(exc)) from None
    if given_yaw and abs(np.degrees(route.start_yaw - start[2])) > 1.0:
        raise doc.error(r + ("points", 0), f"expected a point straight ahead of the start (yaw_deg "
                                                f"{np.degrees(start[2]):g}); it lies at {np.degrees(route.start_yaw):.1f} "
                                                f"degrees (or leave start.yaw_deg out)")
    return route


def _check_route_points(doc: Document, route: Route, obstacles: list[Obstacle], at: tuple = ()) -> None:
    """Where the route passes each of its points (a corner's point is cut by the
    rounded corner: the route's point nearest to it) lies outside every obstacle at the
    torso's heights: otherwise the walk could never get there."""
    for i, point in enumerate(route.points[1:]):
        s, _ = route.project(point)
        (x, z), = route.frame([s])[0]
        column = np.column_stack([np.full(len(_STANDING_HEIGHTS), x), _STANDING_HEIGHTS,
                                  np.full(len(_STANDING_HEIGHTS), z)])
        for ob in obstacles:
            if ob.motion is None and ob.contains(column).any():
                where = "" if np.hypot(x - point[0], z - point[1]) < 1e-6 else \
                    f" (the rounded corner at this point, x={x:.2f}, z={z:.2f})"
                raise doc.error(at + ("route", "points", i), f"expected a point the avatar can stand at; the route "
                                                       f"passes x={point[0]:g}, z={point[1]:g}{where} inside "
                                                       f"obstacle {ob.name!r}")


_FIELDS = {
    "box": (["size"], ["size"]),
    "cylinder": (["radius", "height"], ["radius", "height"]),
    "mesh": (["file", "scale"], ["file"]),
    "level": (["file", "scale"], ["file"]),
}


def _typed(doc: Document, p: tuple, what: str, types: tuple[str, ...]) -> tuple[dict, str]:
    """The mapping at `p` and its `type` (one of `types`): an obstacle, a motion."""
    raw = doc.get(p)
    if not isinstance(raw, dict):
        raise doc.error(p, f"expected a mapping describing {what}, got {raw!r}")
    if "type" not in raw:
        raise doc.error(p, f"missing required field 'type' ({', '.join(types)})")
    return raw, doc.string(p + ("type",), types)


def _load_obstacles(doc: Document, p: tuple) -> list[Obstacle]:
    """The obstacles one entry gives: itself, or a level's meshes."""
    raw, kind = _typed(doc, p, "an obstacle", OBSTACLE_TYPES)
    return _load_level(doc, p, raw) if kind == "level" else [_load_obstacle(doc, p)]


def _load_level(doc: Document, p: tuple, raw: dict) -> list[Obstacle]:
    """A level file's mesh nodes, each an obstacle named ``<name>/<node>``: its
    triangles in a frame that is the node's world transform (rigid part; the node's
    scale stays in the vertices), placed by the entry's ``center`` (default the
    origin) and ``rotation_deg``, the whole scaled by ``scale``. Axes as glTF's: y up."""
    doc.mapping(p, ["name", "type", "file", "scale", "center", "rotation_deg"], required=["name", "file"])
    name = doc.string(p + ("name",))
    file = doc.string(p + ("file",))
    path = (doc.file.parent / file) if not Path(file).is_absolute() else Path(file)
    scale = doc.number(p + ("scale",), positive=True) if "scale" in raw else 1.0
    place = np.eye(4)
    if "center" in raw:
        place[:3, 3] = doc.vector(p + ("center",), 3)
    if "rotation_deg" in raw:
        place[:3, :3] = euler_xyz(np.radians(doc.vector(p + ("rotation_deg",), 3)))
    if path.suffix.lower() in (".wrl", ".vrml", ".x3d"):
        return _vrml_level(name, path, place, scale)
    data = _mesh_bytes(doc, p, path, "expected a level file trimesh can load (glTF, OBJ, PLY...)")
    try:
        import trimesh

        level = trimesh.load(io.BytesIO(data), file_type=path.suffix[1:].lower(), force="scene")
    except Exception as exc:  # trimesh raises many kinds; all mean the same to a user
        raise doc.error(p + ("file",), f"expected a level file trimesh can load (glTF, OBJ, PLY...), "
                                       f"got {file!r} ({exc})") from None
    triangles = sum(len(getattr(level.geometry[g], "faces", ())) for _, g in
                    (level.graph[n] for n in level.graph.nodes_geometry))
    if triangles > MESH_MAX_TRIANGLES:
        raise doc.error(p + ("file",), f"{file!r} has {triangles} triangles, more than the limit of "
                                       f"{MESH_MAX_TRIANGLES} for a level")
    out = []
    for node in level.graph.nodes_geometry:
        transform, geometry = level.graph[node]
        mesh = level.geometry[geometry]
        if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
            continue                                      # points, lines: nothing to collide with
        m = np.asarray(transform, float)
        linear, shift = m[:3, :3] * scale, m[:3, 3] * scale
        u, _, vt = np.linalg.svd(linear)
        rot = u @ vt
        if np.linalg.det(rot) < 0:                        # a mirrored node: keep a proper rotation
            u[:, -1] *= -1
            rot = u @ vt
        pose = np.eye(4)
        pose[:3, :3], pose[:3, 3] = rot, shift
        pose = place @ pose
        local = np.asarray(mesh.vertices, float) @ (rot.T @ linear).T   # the node's scale, in its frame
        out.append(Obstacle(f"{name}/{node}", "mesh", pose, vertices=local,
                            faces=np.asarray(mesh.faces, np.int64)))
    if not out:
        raise doc.error(p + ("file",), f"expected a level with triangle meshes, {file!r} has none")
    return out


def _vrml_level(name: str, path: Path, place: np.ndarray, scale: float) -> list[Obstacle]:
    """A VRML97 / X3D level's boxes and cylinders as box and cylinder obstacles."""
    out = []
    for ob in load_vrml(path, MESH_MAX_BYTES):
        pose = ob.pose.copy()
        pose[:3, 3] *= scale
        out.append(replace(ob, name=f"{name}/{ob.name}", pose=place @ pose,
                           size=None if ob.size is None else ob.size * scale,
                           radius=ob.radius * scale, height=ob.height * scale))
    return out


def _load_obstacle(doc: Document, p: tuple) -> Obstacle:
    raw, kind = _typed(doc, p, "an obstacle", OBSTACLE_TYPES)
    extra, required = _FIELDS[kind]
    path_motion = isinstance(raw.get("motion"), dict) and raw["motion"].get("type") == "path"
    # A path's keys say where the obstacle is: it has no centre of its own.
    doc.mapping(p, ["name", "type", "center", "rotation_deg", "motion", *extra],
                required=["name", *([] if path_motion else ["center"]), *required])
    name = doc.string(p + ("name",))
    if path_motion and "center" in raw:
        raise doc.error(p + ("center",), "a path motion's keys give the centre; expected no center")
    motion = None
    if "motion" in raw:
        if kind == "mesh":
            raise doc.error(p + ("motion",), "expected no motion on a mesh (a box or a cylinder may move)")
        motion = _load_motion(doc, p + ("motion",))
    pose = np.eye(4)
    pose[:3, 3] = motion.centres[0] if path_motion else doc.vector(p + ("center",), 3)
    rot = np.eye(3)
    if "rotation_deg" in raw:
        rot = euler_xyz(np.radians(doc.vector(p + ("rotation_deg",), 3)))
    if kind == "box":
        pose[:3, :3] = rot
        return Obstacle(name, kind, pose, size=np.array(doc.vector(p + ("size",), 3, positive=True)), motion=motion)
    if kind == "cylinder":
        # Cylinders stand upright (axis along world y) before `rotation_deg`.
        upright = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
        pose[:3, :3] = rot @ upright
        return Obstacle(name, kind, pose, radius=doc.number(p + ("radius",), positive=True),
                        height=doc.number(p + ("height",), positive=True), motion=motion)
    pose[:3, :3] = rot
    file = doc.string(p + ("file",))
    path = (doc.file.parent / file) if not Path(file).is_absolute() else Path(file)
    scale = doc.number(p + ("scale",), positive=True) if "scale" in raw else 1.0
    data = _mesh_bytes(doc, p, path, "expected a mesh file trimesh can load")
    try:
        import trimesh

        mesh = trimesh.load(io.BytesIO(data), file_type=path.suffix[1:].lower(), force="mesh")
    except Exception as exc:  # trimesh raises many kinds; all mean the same to a user
        raise doc.error(p + ("file",), f"expected a mesh file trimesh can load, got {file!r} ({exc})") from None
    if len(mesh.faces) > MESH_MAX_TRIANGLES:
        raise doc.error(p + ("file",), f"{file!r} has {len(mesh.faces)} triangles, more than the limit of "
                                       f"{MESH_MAX_TRIANGLES} for a mesh")
    if len(mesh.faces) == 0:
        raise doc.error(p + ("file",), f"expected a mesh with triangles, {file!r} has none")
    return Obstacle(name, kind, pose, vertices=np.asarray(mesh.vertices, float) * scale,
                    faces=np.asarray(mesh.faces, np.int64))


def _mesh_bytes(doc: Document, p: tuple, path: Path, expected: str) -> bytes:
    """The bytes of a mesh or level file a scene names, within :data:`MESH_MAX_BYTES`
    (a regular file: a FIFO is refused at once). Raises DataFileError at the scene's
    field: `expected`, what the file is, and why not."""
    try:
        return read_limited_bytes(path, Limits(MESH_MAX_BYTES, what=expected.removeprefix("expected ")))
    except DataFileError as exc:
        raise doc.error(p + ("file",), f"{expected}, got {doc.string(p + ('file',))!r} ({exc.message})") from None


MOTION_TYPES = ("path", "hinge")


def _increasing(doc: Document, p: tuple, times: list[float], label) -> None:
    for i in range(1, len(times)):
        if times[i] <= times[i - 1]:
            raise doc.error(label(i), f"expected a time after the one before ({times[i - 1]:g} s), got {times[i]:g}")


def _load_motion(doc: Document, p: tuple) -> Motion:
    """A path (timed key poses) or a hinge (an axis, two angles, two times)."""
    raw, kind = _typed(doc, p, "a motion", MOTION_TYPES)
    mode = doc.string(p + ("mode",), MODES) if "mode" in raw else "once"
    if kind == "path":
        doc.mapping(p, ["type", "mode", "keys"], required=["keys"])
        keys = doc.sequence(p + ("keys",), min_length=2)
        times, centres, yaws = [], [], []
        for i, _ in enumerate(keys):
            k = p + ("keys", i)
            doc.mapping(k, ["t", "center", "yaw_deg"], required=["t", "center"])
            times.append(doc.number(k + ("t",), minimum=0.0))
            centres.append(doc.vector(k + ("center",), 3))
            yaws.append(np.radians(doc.number(k + ("yaw_deg",))) if "yaw_deg" in doc.get(k) else 0.0)
        _increasing(doc, p, times, lambda i: p + ("keys", i, "t"))
        if mode == "loop" and (not np.allclose(centres[0], centres[-1]) or abs(yaws[0] - yaws[-1]) > 1e-9):
            raise doc.error(p + ("mode",), "a loop starts over where it began: expected the last key's centre "
                                           "and yaw_deg to be the first's (or mode back_and_forth)")
        return Motion("path", mode, np.array(times), centres=np.array(centres), yaws=np.array(yaws))
    doc.mapping(p, ["type", "mode", "axis", "point", "angles_deg", "times"],
                required=["axis", "point", "angles_deg", "times"])
    if mode == "loop":
        raise doc.error(p + ("mode",), "a hinge swings to and fro: expected once or back_and_forth")
    axis = np.array(doc.vector(p + ("axis",), 3))
    if np.linalg.norm(axis) < 1e-9:
        raise doc.error(p + ("axis",), "expected a direction (not all zero)")
    times = doc.vector(p + ("times",), 2)
    if times[0] < 0:
        raise doc.error(p + ("times",), f"expected times >= 0, got {times}")
    _increasing(doc, p, times, lambda i: p + ("times",))
    return Motion("hinge", mode, np.array(times), angles=np.radians(doc.vector(p + ("angles_deg",), 2)),
                  axis_point=np.array(doc.vector(p + ("point",), 3)), axis=axis / np.linalg.norm(axis))
