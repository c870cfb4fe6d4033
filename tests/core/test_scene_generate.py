"""Generated scene families: seeded, written as ordinary scene files, checked before
they are written, and walkable by the avatar with nothing shown in collision."""
from __future__ import annotations

import numpy as np
import pytest

from ctroad.cli import main
from ctroad.cli.scene_check import torso_passes
from ctroad.scene import generate as gen
from ctroad.scene.model import load_scene
from ctroad.sim.runner import run_pass_test

# The families of one avatar (the crowds': test_crowd_scenes).
SINGLE = [name for name, f in gen.FAMILIES.items() if not f.crowd]


def test_list_names_every_family(capsys):
    assert main(["scene", "generate", "--list"]) == 0
    out = capsys.readouterr().out
    for name in gen.FAMILIES:
        assert name in out


@pytest.mark.parametrize("family", SINGLE)
def test_a_generated_scene_loads_and_the_avatar_walks_it_with_nothing_shown_in_collision(family, tmp_path):
    path = tmp_path / f"{family}.yaml"
    assert main(["scene", "generate", family, "--seed", "1", "--out", str(path)]) == 0
    scene = load_scene(path)
    assert scene.name == f"{family}-1" and len(scene.obstacles) >= 3
    assert torso_passes(path) is None
    s = run_pass_test(str(path), 5, 0, "ctroadmap").summary
    assert s["passed"] and s["collisions_shown"] == 0 and s["self_collisions_shown"] == 0
    if scene.moving:    # the crossing's carts are timed to meet the avatar: it waits for them
        assert family == "crossing" and s["waits"] > 0


def test_the_same_seed_writes_the_same_file_and_another_seed_another(tmp_path):
    a, _ = gen.generate("hall", 7, tmp_path / "a.yaml", check=torso_passes)
    b, _ = gen.generate("hall", 7, tmp_path / "b.yaml", check=torso_passes)
    c, _ = gen.generate("hall", 8, tmp_path / "c.yaml", check=torso_passes)
    assert a.read_bytes() == b.read_bytes()
    centres = lambda p: np.array([o.pose[:3, 3] for o in load_scene(p).obstacles])  # noqa: E731
    assert centres(a).shape != centres(c).shape or not np.allclose(centres(a), centres(c))


def test_things_stand_within_the_arms_reach_of_the_walk(tmp_path):
    # A family that put everything out of reach would test nothing: some obstacle of
    # every family is within 0.7 m of the line the avatar walks (straight ahead, or
    # the route).
    for family in SINGLE:
        scene = load_scene(gen.generate(family, 0, tmp_path / f"{family}.yaml", check=torso_passes)[0])
        ahead = scene.heading
        left = np.array([ahead[1], -ahead[0]])

        def lateral(xz):
            return scene.route.project(xz)[1] if scene.route else float(np.dot(xz - scene.start[:2], left))
        near = [o for o in scene.obstacles if abs(lateral(o.pose[[0, 2], 3])) < 0.7]
        assert near, family


def test_a_layout_the_torso_cannot_pass_is_never_written(tmp_path, monkeypatch, capsys):
    def wall(rng):
        return gen.Layout("a wall across the walk", 0.0, 4.0,
                          [gen._box("wall", 2.0, 0.0, 1.1, (6.0, 2.2, 0.2))])
    monkeypatch.setitem(gen.FAMILIES, "wall", gen.Family("wall", "a wall across the walk", wall))
    out = tmp_path / "wall.yaml"
    assert main(["scene", "generate", "wall", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "no layout" in err and "torso finds no way" in err
    assert not out.exists() and not list(tmp_path.iterdir())


def test_check_says_which_file_the_torso_cannot_walk(tmp_path, capsys):
    blocked = tmp_path / "blocked.yaml"
    blocked.write_text("name: blocked\nstart: {x: 0, z: 0}\nfinish_distance: 4\nobstacles:\n"
                       "  - {name: wall, type: box, center: [0, 1.1, 2], size: [6, 2.2, 0.2]}\n")
    assert main(["scene", "check", "B", str(blocked)]) == 1
    out = capsys.readouterr().out
    assert "B: ok" in out and f"{blocked}: the torso finds no way on" in out


def test_an_unknown_family_or_a_negative_seed_is_a_usage_error(tmp_path, capsys):
    assert main(["scene", "generate", "castle", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "unknown scene family 'castle'" in capsys.readouterr().err
    assert main(["scene", "generate", "hall", "--seed", "-1", "--out", str(tmp_path / "x.yaml")]) == 2
    assert not (tmp_path / "x.yaml").exists()
