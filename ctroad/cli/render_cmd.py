"""`ctroad render FILE.mcap`: re-render a recorded run into a video and a contact sheet.

No graph runs: the scene comes from the log's /scene message (its file's text) and
the pictures from /avatar/state, rebuilt into frames the way the renderer node does,
then drawn by the same offline renderer (``ctroad.render.offline.render_run``).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ctroad import CtroadError
from ctroad.params import Params
from ctroad.units import NS

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(subparsers) -> None:
    p = subparsers.add_parser("render", help="re-render a recorded run (.mcap) into a video and contact sheet",
                              description="Re-render a recorded run into video.mp4 and contact_sheet.png, "
                                          "from its /scene and /avatar/state messages, without the graph.")
    p.add_argument("file", help="the run's .mcap log")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="output folder (default: <file's folder>/<file's stem>_render)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("--fps", type=float, default=30.0, help="video frames per second of the run's time")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    p.add_argument("--avatar", default="", metavar="NAME",
                   help="a log of several avatars (launch/avatars.yaml): the one whose chase camera to render "
                        "(the others are drawn where they were)")
    p.set_defaults(func=render_handler)


def render_handler(args: argparse.Namespace) -> int:
    import tempfile

    from ctroad.bag.runlog import scene_file, scene_info, shown_frames
    from ctroad.scene.model import load_scene

    if args.width <= 0 or args.height <= 0 or args.fps <= 0:
        raise CtroadError("--width, --height and --fps must be positive")
    src = Path(args.file)
    info = scene_info(src, args.avatar)
    frames = shown_frames(src, args.avatar)
    if not frames:
        raise CtroadError(f"{src}: no {'/' + args.avatar if args.avatar else ''}/avatar/state messages to render")
    with tempfile.TemporaryDirectory(prefix="ctroad-render-") as tmp:
        scene = load_scene(scene_file(info, tmp))
    others = {}
    if scene.avatars:    # the others, where their own /avatar/state showed them
        if args.avatar not in scene.avatar_names:
            raise CtroadError(f"{src}: scene {scene.name!r} has the avatars {', '.join(scene.avatar_names)}: "
                              f"pick one with --avatar NAME")
        others = {n: shown_frames(src, n) for n in scene.avatar_names if n != args.avatar}
        scene = scene.for_avatar(args.avatar)
    out = Path(args.out) if args.out else src.parent / f"{src.stem}_render"
    out.mkdir(parents=True, exist_ok=True)
    # Imported late: it loads the GL stack, which `ctroad --help` must not pay for.
    from ctroad.render.offline import render_run

    span_s = (frames[-1].time_ns - frames[0].time_ns) / NS
    print(f"rendering {len(frames)} states ({span_s:.2f} s of scene {info.name}) at {args.width}x{args.height}, "
          f"{args.fps:g} fps", file=sys.stderr)
    from ctroad.session.session import departures
    from ctroad.session.world import avatar_skeleton

    params = Params().with_overrides(info.params_json or None)
    result = render_run(frames, scene, out, fps=args.fps, width=args.width, height=args.height,
                        progress=not args.quiet, others=others, sheet_scores=departures(frames, params),
                        skeleton=avatar_skeleton(params))
    print(f"video:         {result.video} ({result.video_frames} frames, {result.video_frames / args.fps:.2f} s)")
    print(f"contact sheet: {result.contact_sheet}")
    print(f"drawn:         {result.rendered_frames} frames, {result.render_ms_median:.1f} ms median "
          f"({result.render_ms_p99:.1f} ms p99)")
    return 0
