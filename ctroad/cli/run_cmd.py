"""`ctroad run SCENE --queue-size N --seed S [--planner NAME] [--json]`: one pass test.

The options' defaults and words are the nodes' parameters
(:mod:`ctroad.session.parameters`), the ones a launch file's arguments take too. What
a run needs (the world, the planners, the compiled collision kernels; GL for
``--video``) is imported when one runs: ``ctroad --help`` reads every verb's options.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ctroad import CtroadError
from ctroad.overrides import parse
from ctroad.params import Params
from ctroad.session.parameters import PLANNER, QUEUE_SIZE, SEED


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="run one pass test in one process, deterministically",
        description="Run the paper's pass test on one scene in one process (simulated clock, "
                    "zero planning latency) and print its summary.",
    )
    p.add_argument("scene", help="A, B, C, D or a scene file path")
    p.add_argument("--queue-size", "-n", type=int, default=QUEUE_SIZE.default,
                   help=f"{QUEUE_SIZE.doc} (default {QUEUE_SIZE.default})")
    p.add_argument("--seed", "-s", type=int, default=SEED.default, help=f"{SEED.doc} (default {SEED.default})")
    p.add_argument("--planner", "-p", default=PLANNER.default, help=f"{PLANNER.doc} (default {PLANNER.default})")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override a parameter (repeatable); see README for the list")
    p.add_argument("--search", action="append", default=[], metavar="NAME=VALUE",
                   help="override an option of the planner's search (repeatable); ctroadmap's and "
                        "ctroadmap-paper's are in docs/search.md")
    p.add_argument("--skeleton", metavar="AVATAR",
                   help="the avatar: an imported humanoid in scenes/avatars (deepmimic_humanoid), or a skeleton "
                        "or bone-map file (the same as --param skeleton=AVATAR)")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", help="also write summary.json (and, with --video, video.mp4) into this folder")
    p.add_argument("--video", action="store_true", help="render the run offscreen into --out")
    p.set_defaults(func=main)


def main(args: argparse.Namespace) -> int:
    from ctroad.planning import registry
    from ctroad.precompile import ensure_compiled
    from ctroad.scene.model import load_scene
    from ctroad.session.summary import format_summary
    from ctroad.sim.runner import run_pass_test

    for option, decl, value in (("--queue-size", QUEUE_SIZE, args.queue_size), ("--seed", SEED, args.seed)):
        try:
            decl.validate(value)
        except CtroadError as exc:
            raise CtroadError(f"{option} {value}: {exc.detail}") from None
    if args.video and not args.out:
        raise CtroadError("--video needs --out FOLDER")
    ensure_compiled(who="ctroad run")   # a fresh machine: says so, with a bar, on stderr
    params = Params().with_overrides(args.param)
    if args.skeleton:
        params = params.with_overrides({"skeleton": args.skeleton})
    search = parse(args.search, what="--search", error=CtroadError)
    if load_scene(args.scene).avatars:
        if search:
            raise CtroadError("--search: a scene with several avatars runs each planner's own options")
        return _run_avatars(args, params)
    record = run_pass_test(args.scene, args.queue_size, args.seed, args.planner, params=params,
                           keep_frames=bool(args.video), planner_options=search)
    summary = record.summary
    if search:   # what the search ran with, beside the parameters
        summary["search_options"] = registry.create(args.planner, **search).options.to_dict()
    if args.out:
        write_outputs(args.out, record, args.scene, args.video, params)
    _print(summary, args.json, format_summary)
    return 0


def _print(summary: dict, as_json: bool, formatted) -> None:
    if as_json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(formatted(summary))


def _run_avatars(args: argparse.Namespace, params: Params) -> int:
    """A scene with several avatars: all of them in one world, each summary, and the
    world's (every avatar passed; frames where two touched; how close they came)."""
    from ctroad.scene.model import load_scene
    from ctroad.session.avatars import format_world_summary
    from ctroad.session.session import departures
    from ctroad.session.summary import format_summary
    from ctroad.session.world import avatar_skeleton
    from ctroad.sim.runner import run_avatars

    record = run_avatars(args.scene, args.queue_size, args.seed, args.planner, params=params,
                         keep_frames=bool(args.video))
    summary = record.summary
    if args.out:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        (Path(args.out) / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    if args.video:   # one video per avatar, its chase camera, the others drawn beside it
        from ctroad.render.offline import render_run   # GL: only for a video

        base = load_scene(args.scene)
        for name, one in record.avatars.items():
            folder = Path(args.out) / name
            folder.mkdir(exist_ok=True)
            render_run(one.frames, base.for_avatar(name), folder, sheet_scores=departures(one.frames, params),
                       others={n: r.frames for n, r in record.avatars.items() if n != name},
                       skeleton=avatar_skeleton(params))
    if args.json:
        _print(summary, True, None)
        return 0
    for name, one in summary["per_avatar"].items():
        print(f"avatar {name}: " + format_summary(one))
        print()
    print(format_world_summary(summary))
    return 0


def write_outputs(out: str, record, scene: str, video: bool, params: Params | None = None) -> None:
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(record.summary, indent=2) + "\n")
    if video:
        from ctroad.render.offline import render_run   # GL: only for a video
        from ctroad.scene.model import load_scene
        from ctroad.session.session import departures
        from ctroad.session.world import avatar_skeleton

        render_run(record.frames, load_scene(scene), folder, sheet_scores=departures(record.frames, params),
                   skeleton=avatar_skeleton(params or Params()))
