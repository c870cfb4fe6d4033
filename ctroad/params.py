"""Every value the paper leaves to us, as one set of named, documented parameters.

Defaults are the values the README explains. Overrides come in one syntax wherever a
user gives them (``ctroad run --param NAME=VALUE``, the launch files' ``params:=``
argument, a node's ``params`` parameter): ``NAME=VALUE`` items, or a JSON object (what
a recorded log holds). :meth:`Params.parse` reads both; :meth:`Params.with_overrides`
applies them; every value is checked against its field's range, so a NaN speed or a
zero key-frame interval is an error naming the parameter, not a nonsense run. Every
run's summary records the values it used.
"""
from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping

from ctroad import CtroadError


class ParamsError(CtroadError):
    """A parameter override names no parameter, or gives a value out of its range."""


def _num(default, *, gt: float | None = None, ge: float | None = None, le: float | None = None):
    """A numeric field with its range (finite always)."""
    return field(default=default, metadata={"gt": gt, "ge": ge, "le": le})


def _names(default: tuple[str, ...]):
    return field(default=default, metadata={"names": True})


def _text(default: str):
    return field(default=default, metadata={"text": True})


@dataclass(frozen=True)
class Params:
    # Time and walking
    t_interval_s: float = _num(0.2, gt=0, le=5)      # key frames are this far apart (s)
    walk_speed: float = _num(1.0, gt=0, le=10)        # m/s along the path
    frame_rate: float = _num(30.0, gt=0, le=1000)     # playback frames per second in the in-process runner
    # Activity graphs
    k_per_clip: int = _num(16, ge=2, le=10_000)       # configurations interpolated from each clip
    r_arm: float = _num(0.6, gt=0, le=10)             # edge radius for the arms (rad): the limb-speed limit per key frame
    r_waist: float = _num(0.3, gt=0, le=10)           # edge radius for the waist (rad)
    max_added: int = _num(400, ge=0)                  # vertices Enhance may add per graph before the oldest is forgotten
    arm_clips: tuple[str, ...] = _names(("arm_swing", "raise_arm_forward", "raise_arm_sideways", "pull_arm_in"))
    waist_clips: tuple[str, ...] = _names(("bend_forward", "twist", "lean_sideways", "duck_and_turn"))
    # "bundled": the clips above and the hand-written swing; else a clip library's name
    # (scenes/libraries: "deepmimic", captured motion) or file, which names its own clips
    clip_library: str = _text("bundled")
    # The avatar: "bundled" (scenes/avatar.yaml), an imported humanoid in scenes/avatars
    # ("deepmimic_humanoid": a URDF through its bone map) or a skeleton / bone-map file
    skeleton: str = _text("bundled")
    # Search
    margin_m: float = _num(0.01, ge=0, le=1)          # key frames keep at least this clearance (m)
    check_budget: int = _num(2500, ge=1)              # collision checks one group may spend on one call
    expand_tries: int = _num(4, ge=1, le=1000)        # random new neighbours tried per dead end (improved search)
    motion_max_depth: int = _num(6, ge=0, le=30)      # bisection depth of the motion check between key frames
    # Global planner
    horizon_m: float = _num(3.0, gt=0, le=100)        # how far ahead the root path is planned (m)
    lateral_range_m: float = _num(1.5, ge=0, le=20)   # how far sideways it may go around an obstacle (m)
    footprint_margin_m: float = _num(0.02, ge=0, le=1)
    # Several avatars: nearer than this (m, root to root) at a key frame's time, an avatar
    # commits no key frame past what one before it in the scene's order has committed,
    # and planners plan around another avatar standing where its track ends too (0: off)
    right_of_way_m: float = _num(2.5, ge=0, le=100)
    # Pass-test driver
    stuck_window_s: float = _num(1.0, gt=0, le=60)    # no forward progress for this long while commanded forward = stuck
    stuck_progress_m: float = _num(0.05, ge=0, le=10)
    backoff_s: float = _num(1.0, ge=0, le=60)         # how long the driver backs off when stuck

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            _check(f, getattr(self, f.name))

    # -- overrides -------------------------------------------------------------------------
    @staticmethod
    def parse(source: str | Iterable[str] | Mapping[str, Any] | None) -> dict[str, Any]:
        """Overrides as a mapping, from any of the forms users give them:

        * None or "" — none;
        * a JSON object text — ``'{"k_per_clip": 12}'`` (a recorded log's form);
        * ``NAME=VALUE`` items, as a list (``--param`` repeated) or one text with items
          separated by spaces or ``;`` — ``"k_per_clip=12 arm_clips=arm_swing,twist"``;
        * a mapping — returned as it is.

        Raises:
            ParamsError: an item is not NAME=VALUE, or the JSON is not an object.
        """
        if source is None:
            return {}
        if isinstance(source, Mapping):
            return dict(source)
        if isinstance(source, str):
            text = source.strip()
            if not text:
                return {}
            if text.startswith("{"):
                try:
                    data = json.loads(text)
                except ValueError as exc:
                    raise ParamsError(f"parameter overrides: not valid JSON ({exc})") from None
                if not isinstance(data, dict):
                    raise ParamsError(f"parameter overrides: expected a JSON object, got {text!r}")
                return data
            items: Iterable[str] = text.replace(";", " ").split()
        else:
            items = source
        out: dict[str, Any] = {}
        for item in items:
            name, sep, value = str(item).partition("=")
            if not sep or not name.strip():
                raise ParamsError(f"parameter override {item!r}: expected NAME=VALUE")
            out[name.strip()] = value.strip()
        return out

    def with_overrides(self, overrides: str | Iterable[str] | Mapping[str, Any] | None) -> "Params":
        """A new Params with `overrides` (any form :meth:`parse` reads; values as text
        or as typed JSON/YAML values) applied.

        Raises:
            ParamsError: an unknown name, a value of the wrong type or out of range.
        """
        fields = {f.name: f for f in dataclasses.fields(self)}
        changes = {}
        for name, value in Params.parse(overrides).items():
            if name not in fields:
                raise ParamsError(f"unknown parameter {name!r}; known: {', '.join(sorted(fields))}")
            changes[name] = _convert(fields[name], getattr(self, name), value)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


def _expected(f: dataclasses.Field, current: Any) -> str:
    if f.metadata.get("names"):
        return "a comma-separated list of one or more names"
    if f.metadata.get("text"):
        return "a non-empty name or path"
    m = f.metadata
    kind = "an integer" if isinstance(current, int) else "a finite number"
    bounds = [f"> {m['gt']:g}" if m.get("gt") is not None else None,
              f">= {m['ge']:g}" if m.get("ge") is not None else None,
              f"<= {m['le']:g}" if m.get("le") is not None else None]
    bounds = [b for b in bounds if b]
    return f"{kind} {' and '.join(bounds)}" if bounds else kind


def _convert(f: dataclasses.Field, current: Any, value: Any) -> Any:
    """`value` (text or a typed value) as the type of `current`, or ParamsError."""
    try:
        if isinstance(current, str):
            if not isinstance(value, str):
                raise ValueError
            return value.strip()
        if isinstance(current, tuple):
            if isinstance(value, (list, tuple)):
                items = [str(v).strip() for v in value]
            else:
                items = str(value).split(",")
            return tuple(s.strip() for s in items if s.strip())
        if isinstance(value, bool):
            raise ValueError
        if isinstance(current, int):
            if isinstance(value, float):
                if not value.is_integer():
                    raise ValueError
                return int(value)
            return int(value)
        return float(value)
    except (TypeError, ValueError):
        raise ParamsError(f"parameter {f.name}: expected {_expected(f, current)}, got {value!r}") from None


def _check(f: dataclasses.Field, value: Any) -> None:
    m = f.metadata
    if m.get("names"):
        ok = isinstance(value, tuple) and len(value) > 0 and all(isinstance(v, str) and v for v in value)
    elif m.get("text"):
        ok = isinstance(value, str) and bool(value.strip())
    else:
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
        if ok and m.get("gt") is not None:
            ok = value > m["gt"]
        if ok and m.get("ge") is not None:
            ok = value >= m["ge"]
        if ok and m.get("le") is not None:
            ok = value <= m["le"]
    if not ok:
        raise ParamsError(f"parameter {f.name}: expected {_expected(f, f.default)}, got {value!r}")
