"""Planners by name, including those other packages add through entry points.

Another package adds a planner with an entry point in the group
``ctroad.planners``: ``mine = "my_pkg.planner:MyPlanner"`` (a class or factory
called with the planner's options).

A built-in planner may need an optional dependency (``_REQUIRES``): it is still
listed by :func:`available`; :func:`unavailable` says what to install, and
:func:`create` raises :class:`PlannerUnavailableError` with the install command.
"""
from __future__ import annotations

import importlib.util
from importlib import metadata
from typing import Callable

from ctroad import CtroadError
from ctroad.planning.base import PlannerSpecs

ENTRY_POINT_GROUP = "ctroad.planners"


class UnknownPlannerError(CtroadError):
    pass


class PlannerUnavailableError(CtroadError):
    """A known planner whose optional dependency is not installed."""


class PlannerSpecsError(CtroadError):
    """A planner does not declare what it can do (no PlannerSpecs)."""


class PlannerOptionsError(CtroadError):
    """A planner was given an option it does not take."""


_BUILTIN: dict[str, str] = {
    "ctroadmap": "ctroad.planning.ctroadmap:improved",
    "ctroadmap-paper": "ctroad.planning.ctroadmap:paper_faithful",
    "canned": "ctroad.planning.canned:CannedPlanner",
    "potential-field": "ctroad.planning.potential_field:PotentialFieldPlanner",
    "ompl-rrtconnect": "ctroad.planning.ompl_rrtconnect:OMPLRRTConnect",
}

# planner -> (module it imports, how to install it)
_REQUIRES: dict[str, tuple[str, str]] = {
    "ompl-rrtconnect": ("ompl", "pip install 'ctroad[ompl]'  (or: pip install 'ompl>=2.0')"),
}


def _load(target: str) -> Callable:
    module, _, attr = target.partition(":")
    return getattr(__import__(module, fromlist=[attr]), attr)


def available() -> dict[str, str]:
    """name -> 'module:attribute' of every known planner (installed or not)."""
    found = dict(_BUILTIN)
    for ep in metadata.entry_points(group=ENTRY_POINT_GROUP):
        found.setdefault(ep.name, ep.value)
    return found


def unavailable() -> dict[str, str]:
    """name -> install command, for the known planners whose dependency is missing."""
    return {name: hint for name, (module, hint) in _REQUIRES.items()
            if importlib.util.find_spec(module) is None}


def usable() -> list[str]:
    """Names of the planners that can be created here, sorted."""
    missing = unavailable()
    return sorted(n for n in available() if n not in missing)


def create(name: str, **options):
    """A new planner instance (constructors do no work: a planner is set up by its
    options alone). Raises UnknownPlannerError listing the known names,
    PlannerUnavailableError with the install command, PlannerOptionsError for an
    option the planner does not take (a planner that checks its options raises its
    own CtroadError), or PlannerSpecsError when the planner declares no
    :class:`~ctroad.planning.base.PlannerSpecs`."""
    known = available()
    if name not in known:
        raise UnknownPlannerError(f"unknown planner {name!r}; known planners: {', '.join(sorted(known))}")
    missing = unavailable()
    if name in missing:
        raise PlannerUnavailableError(f"planner {name!r} is not available: its dependency "
                                      f"{_REQUIRES[name][0]!r} is not installed; install it with: {missing[name]}")
    factory = _load(known[name])
    try:
        planner = factory(**options)
    except TypeError as exc:   # constructors do no work: a keyword it does not take
        raise PlannerOptionsError(f"planner {name!r} ({known[name]}): {exc}") from None
    if not isinstance(getattr(planner, "specs", None), PlannerSpecs):
        raise PlannerSpecsError(f"planner {name!r} ({known[name]}) declares no specs: give it an attribute "
                                "`specs` holding a ctroad.planning.base.PlannerSpecs")
    return planner


def specs(name: str, **options):
    """What planner `name` declares it can do (its PlannerSpecs), for callers that
    need only that (playback: the guard and the look-ahead). Raises as create does."""
    return create(name, **options).specs
