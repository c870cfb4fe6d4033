"""The renderer checks at its door what it will draw: one bad message never costs the
video (through the node harness: the real node, codec and delivery)."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ctroad.messages.avatar import AVATAR_STATE, AVATAR_TRACKS, SCENE, AvatarState, AvatarTrack, SceneInfo
from ctroad.nodes.renderer import RendererNode
from ctroad.runtime.testing import NodeHarness
from ctroad.session import World

DOF = len(World.build("A").skeleton.dof_names)


def state(t_ns: int, dof: int = DOF) -> AvatarState:
    return AvatarState(t_ns, np.zeros(dof), 0.0, 0.0, "play", 0, False, 0, 0)


def test_the_renderer_keeps_only_what_it_can_draw_and_still_writes_its_video(tmp_path):
    """A state stamped 1000 s ahead, or with a q of 3 values, once failed the video
    step at Ctrl-C (exit 1, no video)."""
    r = NodeHarness(RendererNode, "renderer", params={"nice": 0, "live_fps": 0.0, "width": 64, "height": 48,
                                                      "video_fps": 10.0})
    r.feed(AVATAR_STATE, state(0))                  # before /scene: no avatar to check it against
    r.feed(SCENE, SceneInfo("A", "A", "", 5, 0, "ctroadmap", "{}", str(tmp_path)))
    sender = "playback/1"
    for i in range(6):
        r.advance(100_000_000)
        r.feed(AVATAR_STATE, state(i * 100_000_000), sender)
        if i == 2:
            r.feed(AVATAR_STATE, replace(state(i * 100_000_000 + 1), q=np.zeros(3)), sender)
            r.feed(AVATAR_STATE, state(1000 * 10**9), sender)
            r.feed(AVATAR_STATE, state(100_000_000), sender)   # back in time
    assert r.refusals == {("/avatar/state", "a state before /scene"): 1,
                          ("/avatar/state", "a state of the wrong width"): 1,
                          ("/avatar/state", "a state ahead of the graph's clock"): 1,
                          ("/avatar/state", "a state not after the last one"): 1}
    r.stop()
    assert (tmp_path / "video.mp4").stat().st_size > 0 and (tmp_path / "contact_sheet.png").is_file()


def test_the_renderer_keeps_tracks_of_the_scenes_other_avatars_only(tmp_path):
    scene = str(Path(__file__).resolve().parents[2] / "scenes" / "avatars_crossing.yaml")
    r = NodeHarness(RendererNode, "renderer", params={"nice": 0, "live_fps": 0.0, "video": False, "avatar": "a0"})
    r.feed(SCENE, SceneInfo("crossing", scene, "", 5, 0, "ctroadmap", "{}", str(tmp_path)))
    track = AvatarTrack("a1", 0, np.zeros(1), np.zeros((1, DOF)), np.zeros(1))
    for i in range(100):
        r.feed(AVATAR_TRACKS, replace(track, name=f"stranger{i}"))   # once kept, each, for good
    r.feed(AVATAR_TRACKS, replace(track, q=np.zeros((1, 3))))
    r.feed(AVATAR_TRACKS, track)
    assert r.refusals == {("/avatars/track", "a track of an avatar the scene does not have"): 100,
                          ("/avatars/track", "a track of the wrong width"): 1}
