"""Planners by name, including those other packages add through entry points.

Another package adds a planner with an entry point in the group
``ctroad.planners``: ``mine = "my_pkg.planner:MyPlanner"`` (a class or factory
called with the planner's options).
"""
from __future__ import annotations

from importlib import metadata
from typing import Callable

from ctroad import CtroadError

ENTRY_POINT_GROUP = "ctroad.planners"


class UnknownPlannerError(CtroadError):
    pass


_BUILTIN: dict[str, str] = {
    "ctroadmap": "ctroad.planning.ctroadmap:improved",
    "ctroadmap-paper": "ctroad.planning.ctroadmap:paper_faithful",
    "canned": "ctroad.planning.canned:CannedPlanner",
}


def _load(target: str) -> Callable:
    module, _, attr = target.partition(":")
    return getattr(__import__(module, fromlist=[attr]), attr)


def available() -> dict[str, str]:
    """name -> 'module:attribute' of every known planner."""
    found = dict(_BUILTIN)
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep.value)
    return found


def create(name: str, **options):
    """A new planner instance. Raises UnknownPlannerError listing the known names."""
    known = available()
    if name not in known:
        raise UnknownPlannerError(f"unknown planner {name!r}; known planners: {', '.join(sorted(known))}")
    return _load(known[name])(**options)
