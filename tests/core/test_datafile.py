"""Data and launch files: a key given twice is an error naming file, line and key
(YAML itself would silently keep the last one)."""
from __future__ import annotations

import pytest

from ctroad.datafile import DataFileError
from ctroad.runtime.launch_file import LaunchError, load_launch
from ctroad.scene.model import load_scene
from ctroad.sim.script import ScriptedDriver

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
