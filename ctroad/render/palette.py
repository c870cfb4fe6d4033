"""The colours everything that draws a run uses (the offscreen renderer, the Foxglove
viewer), with no GL: linear RGBA, 0..1."""
from __future__ import annotations

# Nothing but a collision is saturated red, so "red pixels" means "something collides"
# (the tests rely on it).
COLOURS = {
    "sky": (0.72, 0.82, 0.92, 1.0),
    "floor_light": (0.60, 0.60, 0.57, 1.0),
    "floor_dark": (0.46, 0.47, 0.46, 1.0),
    "finish": (0.98, 0.85, 0.10, 1.0),
    "box": (0.38, 0.55, 0.78, 1.0),
    "cylinder": (0.30, 0.66, 0.55, 1.0),
    "mesh": (0.62, 0.60, 0.70, 1.0),
    "shirt": (0.16, 0.42, 0.52, 1.0),
    "skin": (0.93, 0.80, 0.66, 1.0),
    "trousers": (0.22, 0.24, 0.34, 1.0),
    "shoes": (0.12, 0.12, 0.12, 1.0),
    "collision": (0.95, 0.05, 0.04, 1.0),
    "other_shirt": (0.86, 0.47, 0.12, 1.0),     # the other avatars of a scene with several
}
_PART_COLOUR = {"head": "skin", "neck": "skin", "l_hand": "skin", "r_hand": "skin", "pelvis": "trousers"}


def part_colour(name: str) -> str:
    """The colour (a key of COLOURS) of a drawn body part, by its name."""
    if name.startswith("foot:"):
        return "shoes"
    if name.startswith("leg:"):
        return "trousers"
    return _PART_COLOUR.get(name, "shirt")
