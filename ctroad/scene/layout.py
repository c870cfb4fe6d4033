"""What a scene family lays out (:class:`Layout`), and its obstacles' entries.

A family (:mod:`ctroad.scene.generate`, :mod:`ctroad.scene.crowd`) places obstacles in
the frame of the walk: ``station`` metres ahead of the start, ``lateral`` metres to the
left, ``y`` up; :func:`ctroad.scene.generate.scene_document` turns a layout into a scene
file's content in world coordinates.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Layout:
    """What a family lays out, in the frame of the walk. With a `route` (points after
    the start, in the walk's frame), stations and laterals are along the route and an
    obstacle's yaw is relative to the route's heading there; `finish_distance` is then
    unused (the route ends at its last point)."""

    description: str
    yaw_deg: float
    finish_distance: float
    obstacles: list[dict]      # each: name, type, station, lateral, y, (size | radius, height), yaw_deg
    route: list | None = None  # [(lateral, station)] waypoints in the walk's frame
    turn_radius_m: float = 1.0
    # A crowd (ctroad.scene.crowd): each avatar's name, start (station, lateral,
    # yaw_deg) and finish_distance; the scene's own start and finish are then unused.
    avatars: list[dict] | None = None


def box(name: str, station: float, lateral: float, y: float, size, yaw_deg: float = 0.0) -> dict:
    """A box's entry: centred at (station, lateral, y), edge lengths `size` (3,)
    (across, up, along), turned `yaw_deg` about the vertical."""
    return {"name": name, "type": "box", "station": station, "lateral": lateral, "y": y,
            "size": [float(v) for v in size], "yaw_deg": yaw_deg}


def post(name: str, station: float, lateral: float, y: float, radius: float, height: float) -> dict:
    """An upright cylinder's entry, centred at (station, lateral, y)."""
    return {"name": name, "type": "cylinder", "station": station, "lateral": lateral, "y": y,
            "radius": radius, "height": height}
