"""Every value the paper leaves to us, as one set of named, documented parameters.

Defaults are the values the README explains; each can be overridden (``ctroad run
--param name=value``) and every run's summary records the values it used.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from ctroad import CtroadError


@dataclass(frozen=True)
class Params:
    # Time and walking
    t_interval_s: float = 0.2      # key frames are this far apart (s)
    walk_speed: float = 1.0        # m/s along the path
    frame_rate: float = 30.0       # playback frames per second in the in-process runner
    # Activity graphs
    k_per_clip: int = 16           # configurations interpolated from each clip
    r_arm: float = 0.6             # edge radius for the arms (rad): the limb-speed limit per key frame
    r_waist: float = 0.3           # edge radius for the waist (rad)
    max_added: int = 400           # vertices Enhance may add per graph before the oldest is forgotten
    arm_clips: tuple[str, ...] = ("arm_swing", "raise_arm_forward", "raise_arm_sideways", "pull_arm_in")
    waist_clips: tuple[str, ...] = ("bend_forward", "twist", "lean_sideways", "duck_and_turn")
    # Search
    margin_m: float = 0.01         # key frames keep at least this clearance (m)
    check_budget: int = 2500       # collision checks one group may spend on one call
    expand_tries: int = 4          # random new neighbours tried per dead end (improved search)
    motion_max_depth: int = 6      # bisection depth of the motion check between key frames
    # Global planner
    horizon_m: float = 3.0         # how far ahead the root path is planned (m)
    lateral_range_m: float = 1.5   # how far sideways it may go around an obstacle (m)
    footprint_margin_m: float = 0.02
    # Pass-test driver
    stuck_window_s: float = 1.0    # no forward progress for this long while commanded forward = stuck
    stuck_progress_m: float = 0.05
    backoff_s: float = 1.0         # how long the driver backs off when stuck

    def with_overrides(self, overrides: dict[str, str]) -> "Params":
        """Values given as text (from the command line) -> a new Params.
        Raises CtroadError naming an unknown parameter or a bad value."""
        fields = {f.name: f for f in dataclasses.fields(self)}
        changes = {}
        for name, text in overrides.items():
            if name not in fields:
                raise CtroadError(f"unknown parameter {name!r}; known: {', '.join(sorted(fields))}")
            current = getattr(self, name)
            try:
                if isinstance(current, tuple):
                    changes[name] = tuple(s for s in str(text).split(",") if s)
                elif isinstance(current, int):
                    changes[name] = int(text)
                else:
                    changes[name] = float(text)
            except ValueError:
                raise CtroadError(f"parameter {name}: expected {type(current).__name__}, got {text!r}") from None
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}
