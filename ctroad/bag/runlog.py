"""What a recorded pipeline run holds for tools that work without the graph.

The playback node publishes the scene file's text on /scene (latched), so a log alone
is enough to rebuild the scene: :func:`scene_file` writes that text to a file the
scene loader reads. Used by ``ctroad render FILE.mcap`` and ``ctroad bag rerun``.

A log of several avatars (``launch/avatars.yaml``) holds each avatar's topics under its
namespace (``/a0/scene``, ``/a0/avatar/state``): `avatar` picks one.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ctroad.bag import BagError
from ctroad.bag.reader import BagReader
from ctroad.messages.avatar import AVATAR_STATE, SCENE, AvatarState, SceneInfo
from ctroad.playback.loop import Flow, ShownFrame


def _topic(name: str, avatar: str) -> str:
    return f"/{avatar}{name}" if avatar else name


def avatars_in(path: str | Path) -> list[str]:
    """The avatars whose pipelines a log holds (their namespaces' /scene), in order."""
    with BagReader(path) as bag:
        names = {m.topic for m in bag.messages()}
    return sorted(t[1:-len(SCENE.name)] for t in names if t.endswith(SCENE.name) and t != SCENE.name)


def scene_info(path: str | Path, avatar: str = "") -> SceneInfo:
    """The run's first /scene message (`avatar`'s, in a log of several). Raises
    BagError if the log has none (naming the avatars it holds, if any)."""
    topic = _topic(SCENE.name, avatar)
    with BagReader(path) as bag:
        for _, _, msg in bag.decoded([topic]):
            return msg
    several = avatars_in(path)
    if several:
        raise BagError(f"{path}: no {topic} message; the log holds the avatars {', '.join(several)} "
                       f"(pick one: --avatar NAME)")
    raise BagError(f"{path}: no {topic} message (not a pipeline run, or recorded without it)")


def scene_file(info: SceneInfo, folder: str | Path) -> Path:
    """A scene file for `info`: its recorded text written into `folder` (under the
    original file's name, so messages about it read the same). A scene recorded
    without text (none was read from a file) falls back to the recorded path.
    Mesh obstacles name their mesh files relative to the scene file: those must
    still exist beside the original."""
    if not info.text:
        if info.path and Path(info.path).exists():
            return Path(info.path)
        raise BagError(f"/scene holds no scene text and {info.path!r} does not exist")
    out = Path(folder) / (Path(info.path).name or "scene.yaml")
    out.write_text(info.text)
    return out


def shown_frames(path: str | Path, avatar: str = "") -> list[ShownFrame]:
    """The frames playback showed (/avatar/state; `avatar`'s in a log of several),
    rebuilt the way the renderer node rebuilds them, in stamp order."""
    frames = []
    with BagReader(path) as bag:
        for _, _, s in bag.decoded([_topic(AVATAR_STATE.name, avatar)]):
            assert isinstance(s, AvatarState)
            frames.append(ShownFrame(s.stamp_ns, np.array(s.q), s.distance, Flow(s.flow), s.queue_length,
                                     s.colliding))
    # Log order is receipt order; the video follows the run's own time.
    frames.sort(key=lambda f: f.time_ns)
    return frames
