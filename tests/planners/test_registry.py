"""Finding planners by name: built-ins, unknown names, optional dependencies, entry points."""
from __future__ import annotations

import importlib.util
from importlib import metadata

import pytest

from ctroad.planning import registry


def test_every_builtin_is_listed():
    names = set(registry.available())
    assert {"ctroadmap", "ctroadmap-paper", "canned", "potential-field", "ompl-rrtconnect"} <= names


def test_unknown_name_lists_the_known_ones():
    with pytest.raises(registry.UnknownPlannerError) as err:
        registry.create("nope")
    assert "potential-field" in str(err.value) and "ompl-rrtconnect" in str(err.value)


def test_missing_ompl_is_listed_unavailable_with_the_install_command(monkeypatch):
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ompl" else real(name, *a))
    assert "ompl-rrtconnect" in registry.available()
    assert "ompl-rrtconnect" not in registry.usable()
    assert "pip install" in registry.unavailable()["ompl-rrtconnect"]
    with pytest.raises(registry.PlannerUnavailableError, match="pip install"):
        registry.create("ompl-rrtconnect")


def test_entry_point_adds_a_planner(monkeypatch):
    ep = metadata.EntryPoint("mine", "ctroad.planning.canned:CannedPlanner", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry.metadata, "entry_points", lambda group: [ep] if group == ep.group else [])
    assert registry.available()["mine"] == ep.value
    assert registry.create("mine").name == "canned"


def test_a_planner_must_declare_its_specs(monkeypatch):
    ep = metadata.EntryPoint("bare", "types:SimpleNamespace", registry.ENTRY_POINT_GROUP)
    monkeypatch.setattr(registry.metadata, "entry_points", lambda group: [ep] if group == ep.group else [])
    with pytest.raises(registry.PlannerSpecsError, match="declares no specs"):
        registry.create("bare")
    assert registry.specs("canned").plays_unchecked and not registry.specs("ctroadmap").plays_unchecked
    assert registry.specs("ctroadmap").exact_motions and not registry.specs("ctroadmap-paper").exact_motions
