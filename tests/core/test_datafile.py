"""Data and launch files: a key given twice is an error naming file, line and key
(YAML itself would silently keep the last one); a file beyond a limit (not a regular
file, too large, too many YAML nodes or obstacles) is refused at once, naming the
file and the limit."""
from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ctroad.datafile import DataFileError
from ctroad.messages.avatar import MAX_TEXT
from ctroad.runtime.launch_file import LaunchError, load_launch
from ctroad.scene.model import SCENE_MAX_BYTES, SCENE_MAX_OBSTACLES, load_scene
from ctroad.sim.script import ScriptedDriver

LAUNCH_DIR = Path(__file__).resolve().parents[2] / "launch"

SCENE = """\
name: dup
start: {x: 0.0, z: 0.0, yaw: 0.0}
finish_distance: 5.0
time_limit_s: 30
obstacles:
  - {type: box, center: [0, 1, 2], size: [1, 1, 1], size: [2, 2, 2]}
"""


def test_a_duplicate_key_in_a_scene_file_names_file_line_and_key(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text(SCENE)
    with pytest.raises(DataFileError) as e:
        load_scene(str(p))
    assert e.value.line == 6 and "obstacles[0].size" in str(e.value)
    assert "key 'size' given twice" in str(e.value) and str(p) in str(e.value)


def test_a_duplicate_key_at_the_top_of_a_timeline(tmp_path):
    p = tmp_path / "t.yaml"
    p.write_text("- {t: 0.0, speed: 1.0, turn: 0.0, t: 2.0}\n")
    with pytest.raises(DataFileError, match=r"t.yaml:1: \[0\].t: key 't' given twice"):
        ScriptedDriver.load(str(p))


@pytest.mark.parametrize("text, what", [
    ("args: {a: 1, a: 2}\nnodes: [{name: n, module: ctroad.nodes.demo_sink}]\n", "argument 'a' declared twice"),
    ("nodes:\n  - name: n\n    module: ctroad.nodes.demo_source\n    params: {rate_hz: 10.0, rate_hz: 20.0}\n",
     "key 'rate_hz' given twice"),
    ("nodes:\n  - name: n\n    name: m\n    module: ctroad.nodes.demo_sink\n", "key 'name' given twice"),
])
def test_a_duplicate_key_in_a_launch_file_is_refused(tmp_path, text, what):
    p = tmp_path / "l.yaml"
    p.write_text(text)
    with pytest.raises(LaunchError, match=what) as e:
        load_launch(p)
    assert str(p) in str(e.value)


# ------------------------------------------------------------------ limits

BOMB = """\
name: bomb
a: &a [lol, lol, lol, lol, lol, lol, lol, lol, lol, lol]
b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a, *a]
c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b, *b]
d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c, *c]
e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d, *d]
f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e, *e]
g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f, *f]
h: &h [*g, *g, *g, *g, *g, *g, *g, *g, *g, *g]
i: &i [*h, *h, *h, *h, *h, *h, *h, *h, *h, *h]
start: {x: 0, z: 0}
obstacles: *i
"""


def refused_fast(path, *, match: str, limit_s: float = 1.0) -> DataFileError:
    t0 = time.perf_counter()
    with pytest.raises(DataFileError, match=match) as e:
        load_scene(str(path))
    assert time.perf_counter() - t0 < limit_s
    assert str(path) in str(e.value)
    return e.value


def test_an_alias_bomb_is_refused_before_it_expands(tmp_path):
    p = tmp_path / "bomb.yaml"
    p.write_text(BOMB)       # a billion strings once expanded
    err = refused_fast(p, match=r"more than 1000000 YAML nodes .*: the limit for a scene file")
    assert err.line is not None


def test_what_is_not_a_regular_file_is_refused_at_once(tmp_path):
    fifo = tmp_path / "scene.fifo"
    os.mkfifo(fifo)          # nobody writes: reading it would wait for good
    refused_fast(fifo, match="a FIFO: a scene file must be a regular file")
    refused_fast("/dev/zero", match="a character device: a scene file must be a regular file")


def test_a_scene_file_beyond_the_size_limit_is_refused_unread(tmp_path, monkeypatch):
    p = tmp_path / "big.yaml"
    p.write_text("name: big\nstart: {x: 0, z: 0}\nfinish_distance: 3\nobstacles: []\n" + "#" * SCENE_MAX_BYTES)
    refused_fast(p, match=f"bytes, larger than the limit of {SCENE_MAX_BYTES} bytes for a scene file")
    monkeypatch.setenv("CTROAD_SCENE_MAX_BYTES", str(2 * SCENE_MAX_BYTES))
    assert load_scene(str(p)).name == "big"
    monkeypatch.setenv("CTROAD_SCENE_MAX_BYTES", str(MAX_TEXT + 1))    # more than /scene carries
    refused_fast(p, match=r"CTROAD_SCENE_MAX_BYTES='\d+': expected a number of bytes from 1 to")


def test_a_scene_with_more_obstacles_than_the_limit_is_refused(tmp_path):
    p = tmp_path / "many.yaml"
    p.write_text("name: many\nstart: {x: 0, z: 0}\nfinish_distance: 3\nobstacles:\n" + "".join(
        f"  - {{name: b{i}, type: box, center: [{i}, 1, 50], size: [0.1, 0.1, 0.1]}}\n"
        for i in range(SCENE_MAX_OBSTACLES + 1)))
    err = refused_fast(p, match=f"obstacles: {SCENE_MAX_OBSTACLES + 1} obstacles, more than the limit of "
                                f"{SCENE_MAX_OBSTACLES} obstacles for a scene", limit_s=3.0)
    assert err.line == 5


def _mesh_scene(d: Path, mesh: str, kind: str = "mesh") -> Path:
    where = "center: [0, 1, 50], " if kind == "mesh" else ""
    p = d / "meshy.yaml"
    p.write_text("name: meshy\nstart: {x: 0, z: 0}\nfinish_distance: 3\nobstacles:\n"
                 f"  - {{name: m, type: {kind}, {where}file: {mesh}}}\n")
    return p


@pytest.mark.parametrize("kind", ["mesh", "level"])
def test_a_mesh_or_level_a_scene_names_is_read_within_limits(tmp_path, monkeypatch, kind):
    """A FIFO where a mesh should be is refused at once; a file over the size limit
    unread; a mesh of more triangles than the limit after parsing, naming the count."""
    import trimesh
    import ctroad.scene.model as model

    os.mkfifo(tmp_path / "pipe.obj")
    refused_fast(_mesh_scene(tmp_path, "pipe.obj", kind), match="a FIFO: a mesh file trimesh can load" if kind == "mesh"
                 else "a FIFO: a level file trimesh can load")
    trimesh.creation.icosphere(subdivisions=3).export(tmp_path / "ball.obj")     # 1,280 triangles
    assert load_scene(_mesh_scene(tmp_path, "ball.obj", kind)).obstacles
    monkeypatch.setattr(model, "MESH_MAX_TRIANGLES", 1000)
    refused_fast(_mesh_scene(tmp_path, "ball.obj", kind), match="has 1280 triangles, more than the limit of 1000")
    monkeypatch.setattr(model, "MESH_MAX_BYTES", 1000)
    refused_fast(_mesh_scene(tmp_path, "ball.obj", kind), match="bytes, larger than the limit of 1000 bytes")


@pytest.mark.parametrize("make, what", [
    (lambda d: (d / "bomb.yaml", (d / "bomb.yaml").write_text(BOMB))[0], "YAML nodes"),
    (lambda d: (d / "s.fifo", os.mkfifo(d / "s.fifo"))[0], "a FIFO"),
])
def test_the_launcher_refuses_a_scene_any_node_would_refuse(tmp_path, make, what):
    """`ctroad launch` checks every node's scene before it starts anything: exit 2,
    naming the file and the limit, and no node (the launch's own check is the nodes')."""
    path = make(tmp_path)
    r = subprocess.run([sys.executable, "-m", "ctroad", "launch", "--check", str(LAUNCH_DIR / "scene.yaml"),
                        f"scene:={path}"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and str(path) in r.stderr and what in r.stderr, r.stderr[-2000:]
    assert "Traceback" not in r.stderr
