"""Overrides as users give them, parsed once: ``NAME=VALUE`` (a run's parameters, the
search's options) and ``name:=value`` (a launch file's arguments).

:func:`parse` splits what a user typed into names and raw values. :class:`Options` is
a frozen dataclass of named, typed values with ranges (declared with :func:`number`,
:func:`names`, :func:`text` and :func:`flag`) that checks every value when it is made
and applies overrides by name: :class:`ctroad.params.Params` and
:class:`ctroad.planning.ctroadmap.SearchOptions` are two.
"""
from __future__ import annotations

import dataclasses
import json
import math
import re
from dataclasses import field
from typing import Any, ClassVar, Iterable, Mapping

from ctroad import CtroadError

_TRUE, _FALSE = ("true", "yes", "on", "1"), ("false", "no", "off", "0")


def parse(source: str | Iterable[str] | Mapping[str, Any] | None, *, sep: str = "=", form: str = "NAME=VALUE",
          what: str = "override", error: type[CtroadError] = CtroadError,
          name: re.Pattern | None = None) -> dict[str, Any]:
    """Overrides as a mapping name -> raw value, from any of the forms users give them:

    * None or "" — none;
    * a JSON object text — ``'{"k_per_clip": 12}'`` (a recorded log's form);
    * items ``NAME<sep>VALUE``, as a list (an option repeated, argv) or one text with
      items separated by spaces or ``;`` — ``"k_per_clip=12 arm_clips=arm_swing,twist"``;
    * a mapping — returned as it is.

    `form` and `what` word the error (``{what} 'x': expected {form}``); `name`, when
    given, is the pattern every name must match.

    Raises:
        error: an item is not NAME<sep>VALUE, or the JSON is not an object.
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
                raise error(f"{what}s: not valid JSON ({exc})") from None
            if not isinstance(data, dict):
                raise error(f"{what}s: expected a JSON object, got {text!r}")
            return data
        items: Iterable[str] = text.replace(";", " ").split()
    else:
        items = source
    out: dict[str, Any] = {}
    for item in items:
        key, found, value = str(item).partition(sep)
        key = key.strip()
        if not found or not key or (name is not None and not name.match(key)):
            raise error(f"{what} {item!r}: expected {form}")
        out[key] = value.strip()
    return out


# -- typed options -------------------------------------------------------------------------

def number(default, *, gt: float | None = None, ge: float | None = None, le: float | None = None):
    """A numeric field with its range (finite always)."""
    return field(default=default, metadata={"gt": gt, "ge": ge, "le": le})


def names(default: tuple[str, ...]):
    """A field of one or more names (``a,b,c`` as text)."""
    return field(default=default, metadata={"names": True})


def text(default: str):
    """A field of one non-empty name or path."""
    return field(default=default, metadata={"text": True})


def flag(default: bool):
    """A true / false field (``true``, ``yes``, ``on``, ``1`` or their opposites as text)."""
    return field(default=default, metadata={"flag": True})


class Options:
    """A frozen dataclass of typed values, each checked against its field when made.

    Subclasses set `WHAT` (how an error names a field: "parameter") and `ERROR` (the
    error raised: a CtroadError)."""

    WHAT: ClassVar[str] = "option"
    ERROR: ClassVar[type[CtroadError]] = CtroadError

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if not _fits(f, getattr(self, f.name)):
                raise self.ERROR(f"{self.WHAT} {f.name}: expected {_expected(f)}, got {getattr(self, f.name)!r}")

    @classmethod
    def parse(cls, source: str | Iterable[str] | Mapping[str, Any] | None) -> dict[str, Any]:
        """Overrides as a mapping, from any form :func:`parse` reads.

        Raises:
            ERROR: an item is not NAME=VALUE, or the JSON is not an object.
        """
        return parse(source, what=f"{cls.WHAT} override", error=cls.ERROR)

    def with_overrides(self, overrides: str | Iterable[str] | Mapping[str, Any] | None):
        """A copy with `overrides` (any form :func:`parse` reads; values as text or as
        typed JSON/YAML values) applied.

        Raises:
            ERROR: an unknown name, a value of the wrong type or out of range.
        """
        fields = {f.name: f for f in dataclasses.fields(self)}
        changes = {}
        for key, value in self.parse(overrides).items():
            if key not in fields:
                raise self.ERROR(f"unknown {self.WHAT} {key!r}; known: {', '.join(sorted(fields))}")
            try:
                changes[key] = _convert(fields[key], getattr(self, key), value)
            except (TypeError, ValueError):
                raise self.ERROR(f"{self.WHAT} {key}: expected {_expected(fields[key])}, got {value!r}") from None
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in dataclasses.asdict(self).items()}


def _expected(f: dataclasses.Field) -> str:
    m = f.metadata
    if m.get("names"):
        return "a comma-separated list of one or more names"
    if m.get("text"):
        return "a non-empty name or path"
    if m.get("flag"):
        return "true or false"
    kind = "an integer" if isinstance(f.default, int) else "a finite number"
    bounds = [f"> {m['gt']:g}" if m.get("gt") is not None else None,
              f">= {m['ge']:g}" if m.get("ge") is not None else None,
              f"<= {m['le']:g}" if m.get("le") is not None else None]
    bounds = [b for b in bounds if b]
    return f"{kind} {' and '.join(bounds)}" if bounds else kind


def _convert(f: dataclasses.Field, current: Any, value: Any) -> Any:
    """`value` (text or a typed value) as the type of `current`. Raises ValueError."""
    if f.metadata.get("flag"):
        if isinstance(value, bool):
            return value
        word = str(value).strip().lower()
        if word in _TRUE + _FALSE:
            return word in _TRUE
        raise ValueError(value)
    if isinstance(current, str):
        if not isinstance(value, str):
            raise ValueError(value)
        return value.strip()
    if isinstance(current, tuple):
        items = [str(v).strip() for v in value] if isinstance(value, (list, tuple)) else str(value).split(",")
        return tuple(s.strip() for s in items if s.strip())
    if isinstance(value, bool):
        raise ValueError(value)
    if isinstance(current, int):
        if isinstance(value, float):
            if not value.is_integer():
                raise ValueError(value)
            return int(value)
        return int(value)
    return float(value)


def _fits(f: dataclasses.Field, value: Any) -> bool:
    m = f.metadata
    if m.get("names"):
        return isinstance(value, tuple) and len(value) > 0 and all(isinstance(v, str) and v for v in value)
    if m.get("text"):
        return isinstance(value, str) and bool(value.strip())
    if m.get("flag"):
        return isinstance(value, bool)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        return False
    return ((m.get("gt") is None or value > m["gt"]) and (m.get("ge") is None or value >= m["ge"])
            and (m.get("le") is None or value <= m["le"]))
