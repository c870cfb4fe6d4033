"""renderer: the avatar, offscreen (pyrender on EGL), live and into a video.

It keeps every /avatar/state it receives (small) and, at its own rate, renders the
latest one (``live_fps``; 0 turns live rendering off): rendering never blocks
playback or planning, it only drops to the newest state. It runs under SCHED_IDLE
(and niced), so it draws only with the CPU the planners leave; a picture that would
start late is skipped, not drawn in a burst. When the graph stops it
writes ``video.mp4`` — a steady ``video_fps`` of the run's own time, rendered from
the kept states, so a lagging live view never makes a jerky video — and
``contact_sheet.png`` into the run's folder (from /scene), with a progress bar; the
sheet shows the frames where the waist and arms moved furthest out of their natural
motion (the run's goal functions, from /scene's parameters).

Each live picture is also published, JPEG-encoded, on /render/frame (for the
browser viewer); a slow subscriber drops pictures, it never slows the renderer.

In a scene with several avatars (``avatar``: the one it follows) it draws the others
too, where their tracks on /avatars/track showed them.

It checks at its door what it keeps to draw, so one bad message never costs the video
(each refusal is counted and logged once per kind): a state or another avatar's track
before /scene named the avatar, with a configuration of another width than the
avatar's skeleton, not after the last one kept, or further ahead of the graph's clock
than ``ahead_s`` (a log played faster than real time into a renderer needs more); a
track of an avatar the scene does not have.

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ctroad.messages.avatar import (AVATAR_STATE, AVATAR_TRACKS, RENDER_FRAME, SCENE, AvatarState, AvatarTrack,
                                    RenderedFrame, SceneInfo)
from ctroad.playback.loop import Flow, ShownFrame
from ctroad.datafile import DataFileError
from ctroad.runtime.node import MessageRefused, Node, run_node
from ctroad.runtime.parameters import Param, Parameters
from ctroad.scene.model import load_scene
from ctroad.units import NS


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="JPEG", quality=quality)
    return buf.getvalue()


class RendererNode(Node):
    PARAMETERS = Parameters(
        Param("width", 640, ge=16, le=7680, doc="picture width (px)"),
        Param("height", 480, ge=16, le=4320, doc="picture height (px)"),
        Param("live_fps", 15.0, ge=0, le=240, doc="live pictures per second (0: none)"),
        Param("video_fps", 30.0, gt=0, le=240, doc="the video's frame rate (of the run's own time)"),
        Param("nice", 10, ge=0, le=19, doc="yield the CPU to the planners on a small machine"),
        Param("idle", True, doc="run under SCHED_IDLE (Linux): draw only with the CPU nobody else wants, so "
                                "the renderer never takes the planners' time"),
        Param("video", True, doc="write video.mp4 and contact_sheet.png when the graph stops"),
        # (the names of ctroad.render.gl.SHADINGS: importing it here would load OpenGL into
        # the launcher, which reads these parameters, and a GL process cannot fork nodes)
        Param("live_shading", "lambert", choices=("lambert", "pbr"),
              doc="the live pictures' shading: lambert (diffuse light only, about half a "
                  "640x480 frame's cost on a software rasteriser) or pbr (pyrender's)"),
        Param("video_shading", "pbr", choices=("lambert", "pbr"), doc="the video's and contact sheet's shading"),
        Param("publish_frames", True, doc="publish each live picture on /render/frame (JPEG)"),
        Param("jpeg_quality", 80, ge=1, le=100),
        Param("avatar", "", doc="a scene with several avatars: the one it follows (the others are drawn "
                                "where /avatars/track shows them)"),
        Param("ahead_s", 10.0, gt=0, le=1e6, doc="a state further ahead of the graph's clock than this (s) is "
                                                 "refused: the video spans the states it keeps"),
    )

    def setup(self) -> None:
        self.width = self.param("width")
        self.height = self.param("height")
        self.live_fps = self.param("live_fps")
        self.video_fps = self.param("video_fps")
        self.write_video = self.param("video")
        self.live_shading = self.param("live_shading")
        self.video_shading = self.param("video_shading")
        nice = self.param("nice")
        if nice:
            os.nice(nice)
        self.idle = False
        if self.param("idle") and hasattr(os, "SCHED_IDLE"):
            try:   # set before GL starts its threads, which inherit the policy
                os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
                self.idle = True
            except OSError as exc:
                self.log(f"SCHED_IDLE refused ({exc.strerror}); running niced only", "warning")
        self.info: SceneInfo | None = None
        self.scene = None
        self.renderer = None
        self.frames: list[ShownFrame] = []
        self.latest: ShownFrame | None = None
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self.live_drawn = 0
        self.first_live_ns: int | None = None   # the run's time of the first live picture's state
        self.live_ms: list[float] = []
        self.frames_out = self.publisher(RENDER_FRAME) if self.param("publish_frames") else None
        self.jpeg_quality = self.param("jpeg_quality")
        self.subscribe(SCENE, self.on_scene)
        self.subscribe(AVATAR_STATE, self.on_state)
        self.avatar = self.param("avatar")
        self.ahead_ns = int(self.param("ahead_s") * NS)
        self.dof: int | None = None                       # the avatar's configuration width, from /scene
        self.others: dict[str, list[ShownFrame]] = {}   # another avatar's shown frames, by name
        self.other_names: tuple = ()                      # the scene's other avatars
        if self.avatar:
            self.subscribe(AVATAR_TRACKS, self.on_track)
        self._live_timer = None
        if self.live_fps > 0:
            # pyrender, trimesh and OpenGL take ~2 s to import: here, before this node says
            # it is ready (the graph starts when every node is), not in the run's first
            # live picture, which took the run's first 1.3 s of pictures with it. (This
            # module must not import them: the launcher reads its parameters, and a
            # process with GL loaded cannot fork the nodes.)
            import ctroad.render.scene_view  # noqa: F401
            # A frame that takes longer than the period must not be followed by a burst
            # of catch-up frames of the same state: skip to the next due time.
            self._live_timer = self.create_timer(int(NS / self.live_fps), self.draw_live)
            self._live_timer.max_catch_up = 0

    def on_scene(self, msg: SceneInfo) -> None:
        if self.info is None:
            try:
                scene = load_scene(msg.path)
            except DataFileError as exc:   # keep waiting for a /scene we can draw
                raise MessageRefused("scene file not readable", str(exc)) from None
            if self.avatar:
                if self.avatar not in scene.avatar_names:
                    raise MessageRefused("a scene without the avatar followed",
                                         f"{self.avatar!r} is not among {', '.join(scene.avatar_names) or 'none'}")
                self.other_names = tuple(n for n in scene.avatar_names if n != self.avatar)
                scene = scene.for_avatar(self.avatar)
            self.info, self.scene = msg, scene
            self.dof = len(self.skeleton().dof_index)
            if self.live_fps > 0:   # ready before the first state comes (the graph starting)
                self._open_renderer()

    def on_track(self, msg: AvatarTrack) -> None:
        if msg.name == self.avatar or msg.after_ns < 0:
            return
        if msg.name not in self.other_names:
            raise MessageRefused("a track of an avatar the scene does not have",
                                 f"{msg.name[:60]!r} is not among {', '.join(self.other_names) or 'none'}")
        self._check_width(msg.q[0], "a track")
        frames = self.others.setdefault(msg.name, [])
        if frames and frames[-1].time_ns >= msg.after_ns:   # a frame's track again (its plan came in)
            frames.pop()
        frames.append(ShownFrame(msg.after_ns, np.array(msg.q[0]), float(msg.distances[0]), Flow.PLAY, 0, False))

    def _check_width(self, q, what: str) -> None:
        if self.dof is None:
            raise MessageRefused(f"{what} before /scene", "the avatar it shows is not known yet")
        if len(q) != self.dof:
            raise MessageRefused(f"{what} of the wrong width", f"{len(q)} values, the avatar has {self.dof} DOFs")

    def _run_now_ns(self) -> int | None:
        """The graph's clock as playback stamps its states (ns since the graph started;
        lockstep: its simulated time), None while not known (no Start yet)."""
        if self.clock.mode == "lockstep":
            return self.clock.now_ns()
        return None if self.graph_started_ns is None else self.clock.now_ns() - self.graph_started_ns

    def on_state(self, s: AvatarState) -> None:
        self._check_width(s.q, "a state")
        if self.last_ns is not None and s.stamp_ns <= self.last_ns:
            raise MessageRefused("a state not after the last one", f"at {s.stamp_ns} ns, the last at {self.last_ns} ns")
        now = self._run_now_ns()
        if now is not None and s.stamp_ns > now + self.ahead_ns:
            raise MessageRefused("a state ahead of the graph's clock",
                                 f"at {s.stamp_ns / NS:.3f} s, the graph is at {now / NS:.3f} s")
        frame = ShownFrame(s.stamp_ns, np.array(s.q), s.distance, Flow(s.flow), s.queue_length, s.colliding)
        if self.write_video:  # keep the run's states only when a video is to be made of them
            self.frames.append(frame)
        self.first_ns = frame.time_ns if self.first_ns is None else self.first_ns
        self.last_ns = frame.time_ns
        self.latest = frame

    def skeleton(self):
        """The run's avatar (its `skeleton` parameter, from /scene)."""
        from ctroad.params import Params
        from ctroad.session.world import avatar_skeleton

        return avatar_skeleton(Params().with_overrides(self.info.params_json or None))

    def _open_renderer(self) -> None:
        from ctroad.render.scene_view import Renderer

        self.renderer = Renderer(self.scene, self.skeleton(), width=self.width, height=self.height,
                                 others=self.other_names, shading=self.live_shading).open()

    def draw_live(self) -> None:
        if self.scene is None or self.latest is None:
            return
        if self.renderer is None:
            self._open_renderer()
        t = time.perf_counter()
        frame = self.latest
        image = self.renderer.render(frame, {n: fs[-1].q for n, fs in self.others.items()
                                             if n in self.other_names})
        self.live_ms.append((time.perf_counter() - t) * 1e3)
        self.live_drawn += 1
        if self.first_live_ns is None:
            self.first_live_ns = frame.time_ns
        if self.frames_out is not None:
            self.frames_out.publish(RenderedFrame(frame.time_ns, image.shape[1], image.shape[0],
                                                  encode_jpeg(image, self.jpeg_quality), frame.flow.value,
                                                  frame.queue_length, frame.colliding))

    def on_stop(self) -> None:
        if self.renderer is not None:
            self.renderer.close()
        if self.info is None or self.first_ns is None:
            return
        out = Path(self.info.out_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            self.log(f"cannot write into the run folder {out}: {exc.strerror}; no video", "error")
            return
        stats = {"live_frames": self.live_drawn, "live_fps_target": self.live_fps, "sched_idle": self.idle,
                 "live_shading": self.live_shading,
                 "live_skipped": self._live_timer.skipped if self._live_timer is not None else 0,
                 "live_render_ms_median": float(np.median(self.live_ms)) if self.live_ms else None,
                 "live_first_state_s": (self.first_live_ns - self.first_ns) / NS if self.first_live_ns is not None
                 else None}
        span = (self.last_ns - self.first_ns) / NS
        if self.live_ms and span > 0:
            stats["live_fps_achieved"] = self.live_drawn / span
        if self.write_video and self.frames:
            from ctroad.render.offline import render_run
            from ctroad.session.session import departures

            result = render_run(self.frames, self.scene, out, fps=self.video_fps, width=self.width,
                                height=self.height, sheet_scores=departures(self.frames, self.info.params_json or None),
                                others={n: fs for n, fs in self.others.items() if n in self.other_names},
                                skeleton=self.skeleton(), shading=self.video_shading)
            stats.update(video_frames=result.video_frames, video_render_ms_median=result.render_ms_median)
            self.log(f"wrote {out / 'video.mp4'} and the contact sheet ({len(self.frames)} states)")
        (out / "render.json").write_text(json.dumps(stats, indent=2) + "\n")


def main() -> None:
    run_node(RendererNode, "renderer")


if __name__ == "__main__":
    main()
