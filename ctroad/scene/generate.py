"""Seeded generators of scene families, written as ordinary scene files.

    ctroad scene generate --list
    ctroad scene generate hall --seed 3 --out hall_3.yaml

A family is a function of a ``numpy.random.Generator`` that lays out obstacles in the
frame of the walk (``station`` metres ahead of the start, ``lateral`` metres to the
left, ``y`` up); :func:`generate` turns that into a scene document in world
coordinates. The same family and seed always give the same file. The crowd families
(:mod:`ctroad.scene.crowd`) lay out several avatars' courses too, ``--avatars`` of them.

Before a scene is written it is checked, by the check the caller gives
(:func:`ctroad.cli.scene_check.torso_passes`, the one ``ctroad scene`` and ``ctroad bench``
give: the global planner walks the root from the start to the finish line, each step's
root path clear of every obstacle by the footprint margin, as in a run; it lives a floor
up, with the sessions and planners it runs). A layout that fails the check is drawn again from the next sub-seed (at most
:data:`MAX_DRAWS` times), so every written scene can be walked; what the upper body
has to do on the way is the planners' business, and the benchmark's.

The families keep the torso's path free (things stand or hang beside it, or leave an
opening in a wall) and put things within the arms' and shoulders' reach: the
shoulders are 0.5 m wide, the torso 0.3 m, the hands swing some 0.3 m from the
centre line.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
import yaml

from ctroad import CtroadError
from ctroad.scene import crowd
from ctroad.scene.layout import Layout, box as _box, post as _post
from ctroad.scene.route import Route

#: Layouts drawn for one seed before giving up (each from its own sub-seed).
MAX_DRAWS = 20


@dataclass(frozen=True)
class Family:
    name: str
    summary: str
    make: Callable[..., Layout]   # make(rng); a crowd's make(rng, avatars, seed)
    crowd: bool = False


def _side(rng: np.random.Generator) -> float:
    return 1.0 if rng.random() < 0.5 else -1.0


def furnished_room(rng: np.random.Generator) -> Layout:
    """A room crossed corner to corner: tables, chairs, a shelf and a floor lamp beside
    the diagonal, at the height of the hands, the elbows and the shoulders."""
    obstacles = []
    station = 0.9
    for i in range(int(rng.integers(4, 7))):
        side = _side(rng)
        kind = rng.choice(["table", "chair", "shelf", "lamp"])
        turn = float(rng.uniform(-20, 20))
        if kind == "table":
            w, h, d = rng.uniform(0.6, 1.0), rng.uniform(0.70, 0.80), rng.uniform(0.5, 0.8)
            lateral = side * (w / 2 + rng.uniform(0.24, 0.36))
            obstacles.append(_box(f"table_{i}", station, lateral, h / 2, (w, h, d), turn))
        elif kind == "chair":
            lateral = side * (0.22 + rng.uniform(0.24, 0.34))
            obstacles.append(_box(f"chair_{i}_seat", station, lateral, 0.23, (0.44, 0.46, 0.44), turn))
            obstacles.append(_box(f"chair_{i}_back", station + 0.2, lateral, 0.7, (0.44, 0.5, 0.05), turn))
        elif kind == "shelf":
            w, h, d = rng.uniform(0.6, 1.0), rng.uniform(1.6, 2.0), 0.3
            lateral = side * (d / 2 + rng.uniform(0.3, 0.42))
            obstacles.append(_box(f"shelf_{i}", station, lateral, h / 2, (d, h, w), 0.0))
        else:
            lateral = side * rng.uniform(0.3, 0.42)
            obstacles.append(_post(f"lamp_{i}_pole", station, lateral, 0.8, 0.02, 1.6))
            obstacles.append(_post(f"lamp_{i}_shade", station, lateral, 1.5, 0.18, 0.25))
        station += float(rng.uniform(0.8, 1.2))
    return Layout("a furnished room crossed diagonally", 45.0, round(station + 0.6, 2), obstacles)


def hall(rng: np.random.Generator) -> Layout:
    """A hall: posts either side of the walk, lamps hanging at head and shoulder height."""
    obstacles = []
    station = 1.0
    for i in range(int(rng.integers(4, 8))):
        side = _side(rng)
        if rng.random() < 0.5:
            r = float(rng.uniform(0.05, 0.12))
            obstacles.append(_post(f"post_{i}", station, side * (r + rng.uniform(0.22, 0.35)), 1.25, r, 2.5))
        else:
            low = float(rng.uniform(1.25, 1.6))            # the lamp's lower edge
            r = float(rng.uniform(0.12, 0.22))
            lateral = side * (r + rng.uniform(0.1, 0.25))
            obstacles.append(_post(f"lamp_{i}", station, lateral, low + 0.1, r, 0.2))
            obstacles.append(_post(f"lamp_{i}_cord", station, lateral, (low + 0.2 + 3.0) / 2, 0.01, 3.0 - low - 0.2))
        station += float(rng.uniform(0.6, 1.1))
    return Layout("a hall with posts and hanging lamps", 0.0, round(station + 0.6, 2), obstacles)


def doorways(rng: np.random.Generator) -> Layout:
    """Walls across the walk, each with a door narrower than the arms' swing."""
    obstacles = []
    station = 1.2
    for i in range(int(rng.integers(2, 5))):
        width = float(rng.uniform(0.5, 0.75))
        centre = float(rng.uniform(-0.05, 0.05))
        half = 2.0
        thick = float(rng.uniform(0.1, 0.25))
        left_w = half - (centre + width / 2)
        right_w = half + (centre - width / 2)
        obstacles.append(_box(f"door_{i}_left", station, centre + width / 2 + left_w / 2, 1.1, (left_w, 2.2, thick)))
        obstacles.append(_box(f"door_{i}_right", station, centre - width / 2 - right_w / 2, 1.1,
                              (right_w, 2.2, thick)))
        obstacles.append(_box(f"door_{i}_lintel", station, centre, 2.1, (width, 0.2, thick)))
        station += float(rng.uniform(1.2, 1.8))
    return Layout("a sequence of doorways narrower than the arms' swing", 0.0, round(station, 2), obstacles)


def corridor(rng: np.random.Generator) -> Layout:
    """A corridor whose walls carry things at arm's height: shelves, a radiator, boxes."""
    width = float(rng.uniform(1.0, 1.3))
    length = float(rng.uniform(6.0, 8.0))
    obstacles = [_box("wall_left", length / 2, width / 2 + 0.05, 1.2, (0.1, 2.4, length)),
                 _box("wall_right", length / 2, -width / 2 - 0.05, 1.2, (0.1, 2.4, length))]
    station = 1.0
    for i in range(int(rng.integers(3, 6))):
        side = _side(rng)
        kind = rng.choice(["shelf", "radiator", "crate"])
        depth = float(rng.uniform(0.15, width / 2 - 0.2))
        lateral = side * (width / 2 - depth / 2)
        if kind == "shelf":
            obstacles.append(_box(f"shelf_{i}", station, lateral, float(rng.uniform(0.9, 1.4)),
                                  (depth, 0.04, rng.uniform(0.5, 1.0))))
        elif kind == "radiator":
            obstacles.append(_box(f"radiator_{i}", station, lateral, 0.45, (min(depth, 0.15), 0.6, 0.9)))
        else:
            h = float(rng.uniform(0.5, 1.0))
            obstacles.append(_box(f"crate_{i}", station, lateral, h / 2, (depth, h, 0.5), float(rng.uniform(-15, 15))))
        station += float(rng.uniform(0.9, 1.4))
    finish = min(station + 0.3, length - 0.3)
    return Layout("a corridor with things on its walls", 0.0, round(finish, 2), obstacles)


def turns(rng: np.random.Generator) -> Layout:
    """A course with two turns (an S or a U-bend's half, left or right first), things at
    both corners: a post or a hanging lamp on the inside, a shelf or a crate on the
    outside, within the arms' reach of the rounded path; a few more along the legs."""
    radius = float(rng.uniform(0.9, 1.3))
    legs = [float(rng.uniform(2.2, 3.2)), float(rng.uniform(2.4, 3.2)), float(rng.uniform(2.2, 3.2))]
    first = _side(rng) * float(rng.uniform(60, 90))
    second = (-1.0 if rng.random() < 0.7 else 1.0) * np.sign(first) * float(rng.uniform(60, 90))
    heading, point, points = 0.0, np.zeros(2), []
    for leg, turn in zip(legs, (first, second, 0.0)):
        point = point + leg * np.array([math.sin(math.radians(heading)), math.cos(math.radians(heading))])
        points.append(point.copy())
        heading += turn
    route = Route(np.vstack([np.zeros(2), points]), radius)
    obstacles = []
    for c, turn in enumerate((first, second)):
        # The corner's middle: where the route passes nearest the waypoint.
        station, _ = route.project(points[c])
        inside = 1.0 if turn > 0 else -1.0   # a left turn (yaw up) has its centre on the left
        if rng.random() < 0.6:
            r = float(rng.uniform(0.04, 0.08))
            obstacles.append(_post(f"corner_{c}_post", station, inside * (r + rng.uniform(0.22, 0.3)), 1.1, r, 2.2))
        else:
            low = float(rng.uniform(1.25, 1.5))
            r = float(rng.uniform(0.12, 0.2))
            lateral = inside * (r + rng.uniform(0.1, 0.2))
            obstacles.append(_post(f"corner_{c}_lamp", station, lateral, low + 0.1, r, 0.2))
            obstacles.append(_post(f"corner_{c}_cord", station, lateral, (low + 0.2 + 3.0) / 2, 0.01, 3.0 - low - 0.2))
        depth = float(rng.uniform(0.25, 0.4))
        if rng.random() < 0.5:
            obstacles.append(_box(f"corner_{c}_shelf", station, -inside * (depth / 2 + rng.uniform(0.24, 0.32)),
                                  float(rng.uniform(0.85, 1.1)), (depth, 0.04, rng.uniform(0.6, 0.9))))
        else:
            h = float(rng.uniform(0.75, 0.95))
            obstacles.append(_box(f"corner_{c}_crate", station, -inside * (depth / 2 + rng.uniform(0.26, 0.34)),
                                  h / 2, (depth, h, rng.uniform(0.5, 0.8)), float(rng.uniform(-15, 15))))
    for i in range(int(rng.integers(1, 3))):
        station = float(rng.uniform(0.8, route.length - 0.8))
        r = float(rng.uniform(0.05, 0.1))
        obstacles.append(_post(f"post_{i}", station, _side(rng) * (r + rng.uniform(0.24, 0.34)), 1.2, r, 2.4))
    return Layout("a course with two turns and things at the corners", 0.0, 0.0, obstacles,
                  route=[(float(p[0]), float(p[1])) for p in points], turn_radius_m=round(radius, 3))


def crossing(rng: np.random.Generator) -> Layout:
    """Carts crossing the walk from either side, timed to meet the avatar on its way
    (it walks 1 m/s: it must slow or stand until each has gone by), and posts beside
    the walk for the arms."""
    obstacles = []
    station = 1.6
    for i in range(int(rng.integers(1, 4))):
        side = _side(rng)
        width, height, depth = (float(v) for v in rng.uniform([0.6, 0.7, 0.5], [1.0, 1.1, 0.8]))
        speed = float(rng.uniform(0.6, 1.2))
        reach = 2.6                                  # it starts and ends this far either side
        arrive = station + float(rng.uniform(-0.6, 0.4))   # s: when it is on the walk's line
        start = min(reach, speed * arrive)           # from no earlier than t = 0
        keys = [{"t": round(arrive - start / speed, 3), "station": station, "lateral": side * start},
                {"t": round(arrive + reach / speed, 3), "station": station, "lateral": -side * reach}]
        obstacles.append({**_box(f"cart_{i}", station, side * start, height / 2, [width, height, depth]),
                          "motion": {"type": "path", "keys": keys}})
        r = float(rng.uniform(0.04, 0.08))
        post = station + float(rng.uniform(0.7, 1.0))
        obstacles.append(_post(f"post_{i}", post, _side(rng) * (r + rng.uniform(0.24, 0.34)), 1.2, r, 2.4))
        station += float(rng.uniform(1.9, 2.6))
    return Layout("carts crossing the walk, and posts", 0.0, round(station, 2), obstacles)


def _crowd(kind: str) -> Callable[..., Layout]:
    return lambda rng, avatars, seed: crowd.layout(kind, rng, avatars, seed)


FAMILIES: dict[str, Family] = {f.name: f for f in (
    Family("room", "a furnished room crossed diagonally (tables, chairs, shelves, lamps)", furnished_room),
    Family("hall", "a hall with posts and lamps hanging at head and shoulder height", hall),
    Family("doorways", "walls across the walk with doors narrower than the arms' swing", doorways),
    Family("corridor", "a corridor with shelves, radiators and crates on its walls", corridor),
    Family("turns", "a course with two turns, posts, lamps, shelves and crates at the corners", turns),
    Family("crossing", "carts crossing the walk in front of the avatar, posts beside it", crossing),
    Family("crowd-plaza", "a crowd crossing a plaza north, south and diagonally between tables and posts "
                          "(--avatars N)", _crowd("plaza"), crowd=True),
    Family("crowd-corridor", "a crowd walking both ways along corridors side by side (--avatars N)",
           _crowd("corridor"), crowd=True),
    Family("crowd-junction", "a crowd crossing squares where four streets meet, from all four sides (--avatars N)",
           _crowd("junction"), crowd=True),
    Family("crowd", "a crowd-plaza, crowd-corridor or crowd-junction, in turn by the seed (--avatars N)",
           _crowd("crowd"), crowd=True),
)}


def scene_document(family: str, seed: int, layout: Layout, draw: int) -> dict:
    """The scene file's content, in world coordinates (the start at the origin)."""
    yaw = math.radians(layout.yaw_deg)
    ahead = np.array([math.sin(yaw), math.cos(yaw)])
    left = np.array([ahead[1], -ahead[0]])
    route = None
    if layout.route is not None:
        points = [lat * left + st * ahead for lat, st in layout.route]
        route = Route(np.vstack([np.zeros(2), points]), layout.turn_radius_m, start_yaw=yaw)
    def world(station: float, lateral: float) -> tuple[float, float, float]:
        """(x, z, heading in degrees) of a point in the walk's frame."""
        if route is None:
            x, z = station * ahead + lateral * left
            return float(x), float(z), layout.yaw_deg
        (centre,), (heading,), _ = route.frame([station])
        x, z = centre + lateral * np.array([math.cos(heading), -math.sin(heading)])
        return float(x), float(z), math.degrees(heading)

    obstacles = []
    for ob in layout.obstacles:
        x, z, heading = world(ob["station"], ob["lateral"])
        turn = heading + ob.get("yaw_deg", 0.0)
        entry = {"name": ob["name"], "type": ob["type"]}
        if "motion" in ob:      # a path in the walk's frame: its keys give the centre
            keys = []
            for key in ob["motion"]["keys"]:
                kx, kz, _ = world(key["station"], key["lateral"])
                keys.append({"t": key["t"], "center": [round(kx, 4), round(float(ob["y"]), 4), round(kz, 4)]})
            entry["motion"] = {**ob["motion"], "keys": keys}
        else:
            entry["center"] = [round(x, 4), round(float(ob["y"]), 4), round(z, 4)]
        if ob["type"] == "box":
            entry["size"] = [round(v, 4) for v in ob["size"]]
            if abs(turn) > 1e-9:
                entry["rotation_deg"] = [0.0, round(turn, 3), 0.0]
        else:
            entry["radius"] = round(float(ob["radius"]), 4)
            entry["height"] = round(float(ob["height"]), 4)
        obstacles.append(entry)
    name = f"{family}-{seed}" if layout.avatars is None else f"{family}-{seed}-n{len(layout.avatars)}"
    doc = {"name": name, "description": f"{layout.description} (generated: {family}, seed {seed}, draw {draw})"}
    if layout.avatars is not None:
        doc["avatars"] = []
        for a in layout.avatars:
            x, z, heading = world(a["station"], a["lateral"])
            doc["avatars"].append({"name": a["name"], "start": {"x": round(x, 4), "z": round(z, 4),
                                                                "yaw_deg": round(heading + a["yaw_deg"], 3)},
                                   "finish_distance": round(a["finish_distance"], 4)})
    else:
        doc["start"] = {"x": 0.0, "z": 0.0, "yaw_deg": layout.yaw_deg}
        if route is None:
            doc["finish_distance"] = layout.finish_distance
        else:
            doc["route"] = {"turn_radius_m": layout.turn_radius_m,
                            "points": [{"x": round(float(p[0]), 4), "z": round(float(p[1]), 4)} for p in points]}
    doc.update({"time_limit_s": 30, "obstacles": obstacles})
    return doc


def generate(family: str, seed: int, out: Path, *, check: Callable[[Path], str | None],
             avatars: int | None = None) -> tuple[Path, int]:
    """Write scene `family` of `seed` to `out`, once `check` passes it: a layout whose
    file `check` answers with a reason (the torso's way through, every avatar's for a
    crowd, :func:`ctroad.cli.scene_check.torso_passes`) is drawn again. `avatars`: a
    crowd family's avatar count (default :data:`ctroad.scene.crowd.DEFAULT_AVATARS`).
    Returns the path and which draw passed the check.

    Raises:
        CtroadError: an unknown family, a negative seed, an avatar count out of range
            or given to a family of one avatar, or no draw passing the check.
    """
    if family not in FAMILIES:
        raise CtroadError(f"unknown scene family {family!r} (expected one of {', '.join(FAMILIES)})")
    if seed < 0:
        raise CtroadError(f"--seed: expected an integer >= 0, got {seed}")
    make, option = FAMILIES[family].make, ""
    if FAMILIES[family].crowd:
        n = crowd.check_avatars(crowd.DEFAULT_AVATARS if avatars is None else avatars)
        make, option = (lambda rng: FAMILIES[family].make(rng, n, seed)), f" --avatars {n}"
    elif avatars is not None:
        crowds = ", ".join(f.name for f in FAMILIES.values() if f.crowd)
        raise CtroadError(f"--avatars: {family} is a scene of one avatar (the crowd families take it: {crowds})")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    why = ""
    for draw in range(MAX_DRAWS):
        rng = np.random.default_rng([seed, draw])
        doc = scene_document(family, seed, make(rng), draw)
        tmp = out.with_name(out.name + ".part")
        header = (f"# Generated by `ctroad scene generate {family} --seed {seed}{option}`: "
                  f"{FAMILIES[family].summary}.\n# Checked to let the torso through before it was written.\n")
        tmp.write_text(header + yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=110))
        why = check(tmp)
        if why is None:
            tmp.replace(out)      # only a checked scene ever appears under its name
            return out, draw
        tmp.unlink()
    raise CtroadError(f"{family} seed {seed}: no layout of {MAX_DRAWS} let the torso through (last: {why})")
