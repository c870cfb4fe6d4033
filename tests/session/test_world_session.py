"""The world session: every avatar of a world, what each hears of the others, the meter,
standoffs; and other avatars culled by space and time changing no plan."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.cli.scene_check import torso_passes
from ctroad.collision.checker import CollisionChecker
from ctroad.collision.swept import sweeper
from ctroad.scene.generate import generate
from ctroad.scene.model import scenes_dir
from ctroad.session.world import World
from ctroad.session.world_session import STANDOFF_M, STANDOFF_S, StandoffMeter
from ctroad.sim.runner import run_avatars

JUNCTION = scenes_dir() / "avatars_junction.yaml"


def test_two_avatars_standing_within_reach_for_two_seconds_are_one_standoff():
    meter = StandoffMeter()
    apart = np.array([STANDOFF_M + 0.5, 0.0])
    for k in range(200):                        # 30 fps: 6.7 s
        t = k / 30
        a, b = np.zeros(2), np.array([1.0, 0.0])
        c = apart + [0.0, 0.05 * k]             # a third walks by, beyond reach
        meter.check(t, {"a": a, "b": b, "c": c})
    assert meter.count == 1 and meter.first[0].startswith("a~b from 0.00")
    # one of them moves, then both stand again: a second one
    for k in range(200, 400):
        t = k / 30
        b = np.array([1.0 + (0.1 if k < 230 else 0.2), 0.0])
        meter.check(t, {"a": np.zeros(2), "b": b})
    assert meter.count == 2
    # walking ones, however near, are none
    other = StandoffMeter()
    for k in range(200):
        other.check(k / 30, {"a": np.array([0.0, 0.03 * k]), "b": np.array([0.8, 0.03 * k])})
    assert other.count == 0 and STANDOFF_S < 200 / 30


@pytest.mark.parametrize("queue_size", [3, 7])
def test_a_head_on_meeting_at_a_junction_resolves_without_a_standoff(queue_size):
    s = run_avatars(JUNCTION, queue_size, 0).summary
    assert s["passed"] and s["straight"] and s["standoffs"] == 0, s
    assert s["collisions_shown"] == 0 and s["avatar_contacts_shown"] == 0


def test_culling_other_avatars_by_space_and_time_changes_no_plan(tmp_path, monkeypatch):
    """Random crowds (generated plazas and junctions), every avatar's plans and checks
    with the other avatars culled (the default) and with every track in every query."""
    scenes = [generate(family, seed, tmp_path / f"{family}.yaml", check=torso_passes, avatars=4)[0]
              for family, seed in (("crowd-plaza", 1), ("crowd-junction", 2))]
    skeleton = World.build("A").skeleton
    for scene in scenes:
        before = sweeper(skeleton).tracks_culled
        culled = run_avatars(scene, 3, 0, max_time_s=4.0).summary["per_avatar"]
        assert sweeper(skeleton).tracks_culled > before      # some queries did leave tracks out
        monkeypatch.setattr(CollisionChecker, "cull_others", False)
        every = run_avatars(scene, 3, 0, max_time_s=4.0).summary["per_avatar"]
        monkeypatch.setattr(CollisionChecker, "cull_others", True)
        for name in culled:
            for key in ("keyframes_sha256", "collision_checks_total", "planner_calls_total", "collisions_shown"):
                assert culled[name][key] == every[name][key], (scene, name, key)
