"""The Foxglove node through Foxglove's own protocol: a client that subscribes to what a
running graph's node advertises and decodes its scene updates; and the scene it draws."""
from __future__ import annotations

import os
import re
import threading

import numpy as np
import pytest

pytest.importorskip("foxglove")
pytest.importorskip("websockets")
pytest.importorskip("google.protobuf")

from foxglove.messages import SceneEntity  # noqa: E402
from google.protobuf import json_format  # noqa: E402

from ctroad.session.world import World  # noqa: E402
from ctroad.viewer.foxglove_client import FoxgloveClient, protobuf_class  # noqa: E402
from ctroad.render.foxglove_scene import TO_Z_UP, AvatarPainter, body_shapes  # noqa: E402
from runtime.support import CTROAD, REPO, Launch, ctroad  # noqa: E402

URL_RE = re.compile(r"\[foxglove\] info: Foxglove: open connection, Foxglove WebSocket, (ws://127\.0\.0\.1:\d+)")
TOPICS = ["/scene/entities", "/avatar/body", "/avatar/keyframes", "/avatar/path", "/plan/latency", "/avatar/state"]


def _primitives(entity: dict) -> int:
    return sum(len(entity.get(k, [])) for k in ("cubes", "spheres", "cylinders"))


@pytest.fixture(scope="module")
def served(tmp_path_factory):
    """Scene A through the process graph with viewer:=foxglove, and everything a client
    subscribed to every advertised channel received while it ran."""
    tmp = tmp_path_factory.mktemp("foxglove")
    env = dict(os.environ, CTROAD_RUNTIME_DIR=str(tmp / "rt"))
    argv = [*CTROAD, "launch", str(REPO / "launch" / "scene_a.yaml"), "viewer:=foxglove", "port:=0",
            "renderer:=false", "record:=false", f"out:={tmp / 'out'}"]
    lg = Launch(argv, tmp / "launch.log", env)
    try:
        assert lg.wait_for(URL_RE.pattern, timeout=120), lg.output()[-3000:]
        url = URL_RE.search(lg.output()).group(1)
        got: dict[str, list] = {}
        with FoxgloveClient(url) as fg:
            channels = fg.wait_for_channels(TOPICS, timeout_s=30)
            fg.subscribe(channels)
            for m in fg.messages(timeout_s=20):     # until the graph has stopped
                got.setdefault(m.topic, []).append(m.data)
        assert lg.wait(120) == 0, lg.output()[-3000:]
        yield got, lg.output(), {c.topic: c for c in channels}
    finally:
        lg.kill_everything()


def test_the_protocol_advertises_typed_channels(served):
    _, _, channels = served
    assert channels["/avatar/body"].encoding == "protobuf"
    assert channels["/avatar/body"].schema_name == "foxglove.SceneUpdate"
    assert channels["/plan/latency"].encoding == "json"


def test_a_scene_update_holds_the_avatars_body_posed_at_each_frame(served):
    got, _, _ = served
    bodies = [e for u in got["/avatar/body"] for e in u["entities"] if e["id"] == "avatar/body"]
    assert len(bodies) > 30, len(bodies)     # a run of ~8 s at the frame rate
    skeleton = World.build("A").skeleton
    expected = sum(3 if s.shape.kind == "capsule" else 1 for s in body_shapes(skeleton))
    assert all(_primitives(e) == expected for e in bodies)
    # z is up: the head high, the feet on the floor; and the avatar walks along +x
    heights = [p["pose"]["position"].get("z", 0.0) for p in bodies[-1]["spheres"] + bodies[-1]["cubes"]]
    assert max(heights) > 1.4 and min(heights) < 0.1
    xs = [np.mean([p["pose"]["position"].get("x", 0.0) for p in e["cubes"]]) for e in bodies]
    assert xs[-1] - xs[0] > 3.0


def test_the_obstacles_key_frames_path_and_latency_are_served(served):
    got, log, _ = served
    scene = World.build("A").scene
    ids = {e["id"] for u in got["/scene/entities"] for e in u["entities"]}
    assert {f"obstacle/{ob.name}" for ob in scene.obstacles} <= ids
    ghosts = [e for u in got["/avatar/keyframes"] for e in u["entities"]]
    assert ghosts and max(_primitives(e) for e in ghosts) > 0
    assert all(p["color"]["a"] < 1 for e in ghosts for p in e.get("cubes", []))
    lines = [e["lines"][0] for u in got["/avatar/path"] for e in u["entities"]]
    assert lines and len(lines[-1]["points"]) >= 2
    calls = got["/plan/latency"]
    assert calls and all(c["latency_ms"] >= 0 and "slack_ms" in c for c in calls)
    assert {s["flow"] for s in got["/avatar/state"]} <= {"plan", "play", "reset"}
    assert re.search(r"\[foxglove\] info: Foxglove: sent \d+ messages", log)


def test_shapes_in_contact_are_red_and_avatars_are_their_own_entities():
    world = World.build("A")
    sk, scene = world.skeleton, world.scene
    a0 = AvatarPainter(sk, scene, name="a0", checker=world.checker)
    a1 = AvatarPainter(sk, scene, name="a1", shirt="other_shirt", checker=world.checker)
    q = np.zeros(len(sk.dof_index))
    table = next(ob for ob in scene.obstacles if ob.kind == "box")
    q[sk.group_slice("root")] = [table.pose[0, 3] + 0.3, table.pose[2, 3], scene.start[2]]   # in the table
    assert a0.contacts(q, 0.0)
    schema = SceneEntity.get_schema()
    cls = protobuf_class(schema.name, schema.data)

    def decoded(entity) -> dict:
        return json_format.MessageToDict(cls.FromString(entity.encode()), preserving_proto_field_name=True)

    def reds(entity) -> int:
        return sum(p["color"]["r"] > 0.9 and p["color"].get("g", 0.0) < 0.1
                   for k in ("cubes", "spheres", "cylinders") for p in entity.get(k, []))
    red, plain = decoded(a0.body(q, 0.0, colliding=True)), decoded(a0.body(q, 0.0, colliding=False))
    assert reds(red) > 0 and reds(plain) == 0
    other = decoded(a1.body(q, 0.0, colliding=False))
    assert (red["id"], other["id"]) == ("a0/body", "a1/body")
    assert other["cubes"][0]["color"] != plain["cubes"][0]["color"] or \
        other["cylinders"][0]["color"] != plain["cylinders"][0]["color"]   # its own shirt
    # the ctroad world's up (y) is Foxglove's z, its start heading (z) Foxglove's x
    assert np.allclose(TO_Z_UP[:3, :3] @ [0, 1, 0], [0, 0, 1]) and np.allclose(TO_Z_UP[:3, :3] @ [0, 0, 1], [1, 0, 0])


def test_one_server_for_every_avatar_and_loopback_unless_asked(tmp_path):
    p = ctroad("launch", "--check", str(REPO / "launch" / "avatars.yaml"), "viewer:=foxglove",
               f"scene:={REPO / 'scenes' / 'avatars_corridor.yaml'}")
    assert p.returncode == 0, p.stderr
    names = p.stdout.split("nodes: ")[1].strip().split(", ")
    assert [n for n in names if n.endswith("foxglove")] == ["foxglove"]
    bad = tmp_path / "remote.yaml"
    node = "nodes:\n  - name: foxglove\n    module: ctroad.nodes.foxglove\n    params: {host: 0.0.0.0%s}\n"
    bad.write_text(node % "")
    p = ctroad("launch", "--check", str(bad))
    assert p.returncode == 2 and "not a loopback address" in p.stderr and "allow_remote" in p.stderr
    bad.write_text(node % ", allow_remote: true")
    assert ctroad("launch", "--check", str(bad)).returncode == 0
