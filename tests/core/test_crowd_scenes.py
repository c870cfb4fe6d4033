"""Crowd scenes: seeded, deterministic, N avatars apart from each other, the density of
one busy place whatever N, each avatar's course walkable by its torso."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from ctroad import CtroadError
from ctroad.cli import main
from ctroad.cli.scene_check import torso_passes
from ctroad.scene import crowd
from ctroad.scene import generate as gen
from ctroad.scene.layout import Layout, box
from ctroad.scene.model import load_scene
from ctroad.session.world import avatar_worlds

KINDS = [f"crowd-{k}" for k in crowd.KINDS]


def _generate(family: str, seed: int, out, n: int):
    return gen.generate(family, seed, out, check=torso_passes, avatars=n)


def spots(scene) -> np.ndarray:
    """(N, 2, 2) every avatar's start and finish (x, z)."""
    out = []
    for a in scene.avatars:
        ahead = np.array([math.sin(a.start[2]), math.cos(a.start[2])])
        out.append([a.start[:2], a.start[:2] + a.finish_distance * ahead])
    return np.array(out)


@pytest.mark.parametrize("family", KINDS)
def test_the_same_family_seed_and_count_write_the_same_bytes(family, tmp_path):
    a, _ = _generate(family, 3, tmp_path / "a.yaml", 7)
    b, _ = _generate(family, 3, tmp_path / "b.yaml", 7)
    c, _ = _generate(family, 4, tmp_path / "c.yaml", 7)
    assert a.read_bytes() == b.read_bytes()
    assert not np.allclose(spots(load_scene(a)), spots(load_scene(c)))


@pytest.mark.parametrize("family", KINDS)
@pytest.mark.parametrize("n", [1, 64])
def test_n_avatars_stand_apart_and_walk_7_to_10_m_to_a_finish_in_nobodys_way(family, n, tmp_path):
    path, _ = _generate(family, 0, tmp_path / "s.yaml", n)
    scene = load_scene(path)
    names = scene.avatar_names
    assert len(names) == n == len(set(names)) and scene.name == f"{family}-0-n{n}"
    assert scene.time_limit_s == 30
    lo, hi = crowd.FINISH_M
    assert all(lo <= a.finish_distance <= hi for a in scene.avatars) and (lo, hi) == (7.0, 10.0)
    worlds = avatar_worlds(path)        # refuses avatars that touch where they start
    assert list(worlds) == list(names)
    # Nobody starts or finishes where another starts or finishes (a finished avatar
    # stands there).
    flat = spots(scene).reshape(-1, 2)
    d = np.linalg.norm(flat[:, None] - flat[None], axis=2)
    owner = np.repeat(np.arange(n), 2)
    d[owner[:, None] == owner[None]] = np.inf
    assert d.min() >= crowd.SPOT_GAP_M


@pytest.mark.parametrize("kind", crowd.KINDS)
def test_the_place_grows_with_the_crowd_and_its_density_stays(kind, tmp_path):
    """Ground per avatar (the box around everyone's start and finish) at 64 avatars is
    within a factor 1.4 of that at 8."""
    def area_per_avatar(n):
        s = load_scene(_generate(f"crowd-{kind}", 1, tmp_path / f"{n}.yaml", n)[0])
        flat = spots(s).reshape(-1, 2)
        return np.prod(flat.max(axis=0) - flat.min(axis=0)) / n
    few, many = area_per_avatar(8), area_per_avatar(64)
    assert 1 / 1.4 < many / few < 1.4, (few, many)


def test_crowd_takes_its_kind_from_the_seed(tmp_path):
    for seed in range(3):
        kind = crowd.kind_of(seed)
        a = load_scene(_generate("crowd", seed, tmp_path / f"crowd_{seed}.yaml", 5)[0])
        b = load_scene(_generate(f"crowd-{kind}", seed, tmp_path / f"{kind}_{seed}.yaml", 5)[0])
        assert np.allclose(spots(a), spots(b)) and [o.name for o in a.obstacles] == [o.name for o in b.obstacles]
    assert [crowd.kind_of(s) for s in range(10)].count("plaza") == 4


def _walled(layout: Layout) -> Layout:
    """The layout with a wall across every corridor, 6 m along."""
    return dataclasses.replace(layout, obstacles=layout.obstacles + [box("across", 6.0, 0.0, 1.25, (80.0, 2.5, 0.2))])


def test_a_layout_an_avatar_cannot_walk_is_drawn_again(tmp_path, monkeypatch):
    draws = []

    def walled_once(rng, n):
        draws.append(n)
        layout = crowd.corridor(rng, n)
        return _walled(layout) if len(draws) == 1 else layout
    monkeypatch.setitem(crowd.MAKERS, "corridor", walled_once)
    path, draw = _generate("crowd-corridor", 0, tmp_path / "c.yaml", 4)
    assert draw == 1 and draws == [4, 4]
    assert torso_passes(path) is None and "across" not in [o.name for o in load_scene(path).obstacles]


def test_a_crowd_that_can_never_pass_is_a_clear_error_and_writes_nothing(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(crowd.MAKERS, "corridor", lambda rng, n: _walled(crowd.corridor(rng, n)))
    with pytest.raises(CtroadError, match="no layout of 20 let the torso through"):
        _generate("crowd-corridor", 0, tmp_path / "c.yaml", 2)
    assert main(["scene", "generate", "crowd-corridor", "--avatars", "2", "--out", str(tmp_path / "c.yaml")]) == 2
    assert "avatar a0: the torso finds no way on" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("value", ["0", "65", "eight", "-3", "2.5"])
def test_a_bad_avatar_count_exits_2_saying_what_was_expected(value, tmp_path, capsys):
    out = tmp_path / "x.yaml"
    assert main(["scene", "generate", "crowd", "--avatars", value, "--out", str(out)]) == 2
    assert f"--avatars: expected an integer from 1 to 64, got '{value}'" in capsys.readouterr().err
    assert not out.exists()


def test_avatars_for_a_family_of_one_avatar_is_refused(tmp_path, capsys):
    assert main(["scene", "generate", "hall", "--avatars", "3", "--out", str(tmp_path / "x.yaml")]) == 2
    assert "hall is a scene of one avatar" in capsys.readouterr().err


def test_generate_names_the_file_by_family_seed_and_count(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["scene", "generate", "crowd", "--seed", "1", "--avatars", "3"]) == 0
    assert "crowd (crowd-corridor) seed 1, 3 avatars" in capsys.readouterr().out
    assert load_scene(tmp_path / "crowd_1_n3.yaml").avatar_names == ("a0", "a1", "a2")
    assert "--avatars 3" in (tmp_path / "crowd_1_n3.yaml").read_text().splitlines()[0]
