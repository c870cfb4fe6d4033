"""Re-running a recorded run's planner inputs (`ctroad bag rerun`), on a real recording:
scene C in lockstep through the process graph, recorded by the launch file's own
recorder. The same planner must give every recorded answer bit for bit; another one
gives a report that names the segments where it differs.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from ctroad.bag.reader import BagReader
from ctroad.bag.rerun import GROUPS, compare, read_run, rerun
from ctroad.messages.avatar import CMD, SCENE, Cmd, SceneInfo
from ctroad.nodes.recorder import Recorder
from ctroad.runtime.testing import NodeHarness
from runtime.support import recorded_scene_c

from .support import ctroad

@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> Path:
    return recorded_scene_c(tmp_path_factory)


def test_launch_records_the_run(recorded):
    assert recorded.is_file()
    with BagReader(recorded) as bag:
        assert bag.finished
        counts: dict[str, int] = {}
        for m in bag.messages():
            counts[m.topic] = counts.get(m.topic, 0) + 1
        meta = bag.metadata()
        requested = [msg.segment for _, _, msg in bag.decoded(["/plan/request"])]
        answered = {g: [(msg.segment, msg.attempt) for _, _, msg in bag.decoded([f"/plan/{g}"])] for g in GROUPS}
    assert counts["/scene"] == 1
    assert counts["/avatar/state"] > 100
    segments = counts["/plan/request"]
    assert segments > 5 and len(set(requested)) == segments
    assert counts["/plan/root"] == segments
    # Every segment's waist answered its first attempt; every answer (an arm's, or the
    # waist's re-plan around an arm's conflict) names a requested segment, once.
    assert sorted(s for s, a in answered["waist"] if a == 0) == sorted(requested)
    for g in GROUPS:
        assert len(set(answered[g])) == len(answered[g]) == counts[f"/plan/{g}"]
        assert {s for s, _ in answered[g]} <= set(requested)
    assert "/render/frame" not in counts and "/rt/clock_ack" not in counts
    args = json.loads(meta["launch"]["args"])
    assert args["scene"] == "C" and args["seed"] == 0 and args["planner"] == "ctroadmap"
    assert meta["launch"]["file"].endswith("scene_c.yaml")
    assert meta["seeds"] == {"playback": "0", "planner_waist": "0", "planner_hl": "0", "planner_hr": "0"}
    assert meta["ctroad"]["clock_mode"] == "lockstep"
    stats = meta["recorder_stats"]
    assert stats["gaps"] == "0" and stats["refused"] == "0"
    info = ctroad("bag", "info", str(recorded))
    assert info.returncode == 0, info.stderr
    assert "finished" in info.stdout


def test_every_message_of_a_run_validates_against_its_channel_schema(recorded):
    """What a tool that knows nothing of ctroad does: the mcap package's reader, plain
    msgpack decoding, a generic JSON Schema validator with the channel's schema."""
    import jsonschema
    import msgpack
    from mcap.reader import make_reader

    validators: dict[int, jsonschema.Draft202012Validator] = {}
    checked = 0
    with open(recorded, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            assert schema is not None and schema.encoding == "jsonschema", channel.topic
            v = validators.get(schema.id)
            if v is None:
                v = validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            errors = list(v.iter_errors(msgpack.unpackb(message.data)))
            assert not errors, (channel.topic, errors[0].message)
            checked += 1
    assert checked > 300 and len(validators) >= 8


def test_same_planner_gives_identical_answers(recorded):
    run = read_run(recorded)
    rep = rerun(recorded, progress=None)
    assert rep.planner == "ctroadmap"
    for g in GROUPS:
        c = rep.counts(g)
        # every recorded answer was re-made (the node's calls, all of them) and matched
        assert c["calls"] == len(run.answers[g]) > 5, c
        assert c["identical"] == c["calls"], [o.describe() for o in rep.outcomes if o.group == g]
    assert rep.all_identical
    assert not any(rep.not_replayed.values())


def test_comparison_is_bit_for_bit(recorded):
    """One ulp in one key frame, or a changed success, is a difference."""
    run = read_run(recorded)
    seg, rec = next(iter(run.answers["hl"].items()))
    assert compare("hl", seg, rec, rec).status == "identical"
    frames = np.array(rec.keyframes)
    frames.flat[3] = np.nextafter(frames.flat[3], np.inf)
    o = compare("hl", seg, rec, replace(rec, keyframes=frames))
    assert o.status == "differing" and 0 < o.max_dq < 1e-12
    o = compare("hl", seg, rec, replace(rec, success=False, keyframes=np.zeros((0, frames.shape[1]))))
    assert o.status == "differing" and "success True -> False" in o.details


def test_other_planner_gives_a_report(recorded, tmp_path):
    report = tmp_path / "report.md"
    p = ctroad("bag", "rerun", str(recorded), "--planner", "ctroadmap-paper", "--out", str(report), timeout=90)
    assert p.returncode == 1, p.stdout + p.stderr    # not identical
    assert "re-run planner:   ctroadmap-paper" in p.stdout
    assert "rerun: 100%" in p.stderr                 # progress
    named = re.findall(r"segment +(\d+) (waist|hl|hr) +(differing|failed)", p.stdout)
    assert named, p.stdout
    text = report.read_text()
    assert "# Re-run of `run.mcap`" in text and "ctroadmap-paper" in text
    rows = {int(m[0]): m[1:] for m in re.findall(r"^\| (\d+) \| (.*?) \| (.*?) \| (.*?) \|$", text, re.M)}
    assert len(rows) == len({seg for seg, _ in read_run(recorded).answers["waist"]})  # a row per segment
    for seg, group, status in named:
        assert rows[int(seg)][GROUPS.index(group)].startswith(status)


def test_rerun_of_a_log_without_a_run(tmp_path):
    from ctroad.bag.writer import BagWriter
    path = tmp_path / "empty.mcap"
    with BagWriter(path):
        pass
    p = ctroad("bag", "rerun", str(path))
    assert p.returncode == 2 and "no /scene message" in p.stderr


def test_recorder_takes_its_folder_from_scene(tmp_path):
    """With out and out_dir empty (playback picks runs/<timestamp>), the file goes into
    /scene's out_dir, and what came before /scene is written first."""
    h = NodeHarness(Recorder, "recorder", params={"out": "", "out_dir": ""})
    h.feed(CMD, Cmd(1, 0.5, 0.0, "test"))
    assert not list(tmp_path.rglob("*.mcap"))      # held: no folder known yet
    h.feed(SCENE, SceneInfo("C", "scene_c.yaml", "name: C", 5, 0, "ctroadmap", "{}", str(tmp_path / "run")))
    h.feed(CMD, Cmd(2, 0.5, 0.0, "test"))
    h.stop()
    with BagReader(tmp_path / "run" / "run.mcap") as bag:
        assert bag.finished
        got = [(topic, getattr(msg, "stamp_ns", None)) for topic, _, msg in bag.decoded()]
    assert got == [("/cmd", 1), ("/scene", None), ("/cmd", 2)]


def test_the_recorder_writes_only_what_the_codec_accepts(tmp_path, capsys):
    """Refused bodies are counted per topic and kind, logged once each, and not written:
    a well-typed bad value, another type on a topic, garbage, an unknown type."""
    import msgpack

    from ctroad.messages import encode
    out = tmp_path / "r.mcap"
    h = NodeHarness(Recorder, "recorder", params={"out": str(out)})
    good = Cmd(1, 0.5, 0.0, "test")
    for i in range(3):
        h.feed(CMD, good)
        h.feed(CMD, replace(good, speed=-50.0))                 # well typed, out of range
        h.feed(CMD, replace(good, turn=float("inf")))
        h.feed_body("/cmd", encode(SceneInfo("x", "", "", 1, 0, "p", "{}", "")))   # another type
        h.feed_body("/cmd", b"\x93garbage")
        h.feed_body("/some/topic", msgpack.packb(["no/Such", 1, {}]))          # unknown type
        h.feed_body("/some/topic", os.urandom(40))
    h.stop()
    with BagReader(out) as bag:
        got = [(m.topic, m.decode()) for m in bag.messages()]
        stats = bag.metadata()["recorder_stats"]
    assert got == [("/cmd", good)] * 3
    assert stats["refused"] == str(sum(h.refusals.values())) and int(stats["refused"]) >= 15
    assert h.refusals[("/cmd", "field speed: out of range")] == 3
    assert h.refusals[("/cmd", "field turn: not finite")] == 3
    err = capsys.readouterr().err
    assert err.count("refused a message on /cmd: field speed: out of range") == 1
    assert len([ln for ln in err.splitlines() if "refused a message" in ln]) == len(h.refusals)
