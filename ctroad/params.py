"""Every value the paper leaves to us, as one set of named, documented parameters.

Defaults are the values the README explains. Overrides come in one syntax wherever a
user gives them (``ctroad run --param NAME=VALUE``, the launch files' ``params:=``
argument, a node's ``params`` parameter): ``NAME=VALUE`` items, or a JSON object (what
a recorded log holds), read by :func:`ctroad.overrides.parse`;
:meth:`Params.with_overrides` applies them; every value is checked against its field's
range, so a NaN speed or a zero key-frame interval is an error naming the parameter,
not a nonsense run. Every run's summary records the values it used.
"""
from __future__ import annotations

from dataclasses import dataclass

from ctroad import CtroadError
from ctroad.overrides import Options, names, number, text


class ParamsError(CtroadError):
    """A parameter override names no parameter, or gives a value out of its range."""


@dataclass(frozen=True)
class Params(Options):
    # Time and walking
    t_interval_s: float = number(0.2, gt=0, le=5)      # key frames are this far apart (s)
    walk_speed: float = number(1.0, gt=0, le=10)        # m/s along the path
    frame_rate: float = number(30.0, gt=0, le=1000)     # playback frames per second in the in-process runner
    # Activity graphs
    k_per_clip: int = number(16, ge=2, le=10_000)       # configurations interpolated from each clip
    r_arm: float = number(0.6, gt=0, le=10)             # edge radius for the arms (rad): the limb-speed limit per key frame
    r_waist: float = number(0.3, gt=0, le=10)           # edge radius for the waist (rad)
    max_added: int = number(400, ge=0)                  # vertices Enhance may add per graph before the oldest is forgotten
    arm_clips: tuple[str, ...] = names(("arm_swing", "raise_arm_forward", "raise_arm_sideways", "pull_arm_in"))
    waist_clips: tuple[str, ...] = names(("bend_forward", "twist", "lean_sideways", "duck_and_turn"))
    # "bundled": the clips above and the hand-written swing; else a clip library's name
    # (scenes/libraries: "deepmimic", captured motion) or file, which names its own clips
    clip_library: str = text("bundled")
    # The avatar: "bundled" (scenes/avatar.yaml), an imported humanoid in scenes/avatars
    # ("deepmimic_humanoid": a URDF through its bone map) or a skeleton / bone-map file
    skeleton: str = text("bundled")
    # Search
    margin_m: float = number(0.01, ge=0, le=1)          # key frames keep at least this clearance (m)
    check_budget: int = number(2500, ge=1)              # collision checks one group may spend on one call
    # Global planner
    horizon_m: float = number(3.0, gt=0, le=100)        # how far ahead the root path is planned (m)
    lateral_range_m: float = number(1.5, ge=0, le=20)   # how far sideways it may go around an obstacle (m)
    footprint_margin_m: float = number(0.02, ge=0, le=1)
    # Several avatars: nearer than this (m, root to root) at a key frame's time, an avatar
    # commits no key frame past what one before it in the scene's order has committed,
    # and planners plan around another avatar standing where its track ends too (0: off)
    right_of_way_m: float = number(2.5, ge=0, le=100)
    # Pass-test driver
    stuck_window_s: float = number(1.0, gt=0, le=60)    # no forward progress for this long while commanded forward = stuck
    stuck_progress_m: float = number(0.05, ge=0, le=10)
    backoff_s: float = number(1.0, ge=0, le=60)         # how long the driver backs off when stuck

    WHAT = "parameter"
    ERROR = ParamsError
