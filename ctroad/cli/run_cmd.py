"""`ctroad run SCENE --queue-size N --seed S [--planner NAME] [--json]`: one pass test."""
from __future__ import annotations

import argparse
import json
import sys

SUMMARY_ROWS = (
    ("passed", "passed within the time limit"),
    ("straight", "passed in one go (never stuck)"),
    ("stuck_times", "times stuck"),
    ("passed_time_s", "time to the finish line (s)"),
    ("planner_calls_total", "planning calls"),
    ("planner_success_rate", "planning success rate"),
    ("collision_checks_total", "collision checks (local planners)"),
    ("collisions_shown", "frames that collided"),
    ("plan_call_ms_p50", "planning call p50 (ms)"),
    ("plan_call_ms_p99", "planning call p99 (ms)"),
    ("keyframes_sha256", "committed key frames (sha256)"),
)


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "run", help="run one pass test in one process, deterministically",
        description="Run the paper's pass test on one scene in one process (simulated clock, "
                    "zero planning latency) and print its summary.",
    )
    p.add_argument("scene", help="A, B, C, D or a scene file path")
    p.add_argument("--queue-size", "-n", type=int, default=5, help="key-frame queue size |Q| (default 5)")
    p.add_argument("--seed", "-s", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--planner", "-p", default="ctroadmap", help="local planner by name (default ctroadmap)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="override a parameter (repeatable); see README for the list")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.add_argument("--out", help="also write summary.json (and, with --video, video.mp4) into this folder")
    p.add_argument("--video", action="store_true", help="render the run offscreen into --out")
    p.set_defaults(func=main)


def parse_overrides(items: list[str]) -> dict[str, str]:
    from ctroad import CtroadError

    out = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name:
            raise CtroadError(f"--param expects NAME=VALUE, got {item!r}")
        out[name.strip()] = value.strip()
    return out


def main(args: argparse.Namespace) -> int:
    from ctroad import CtroadError
    from ctroad.params import Params
    from ctroad.sim.runner import run_pass_test

    if args.queue_size < 1:
        raise CtroadError(f"--queue-size must be >= 1, got {args.queue_size}")
    if args.video and not args.out:
        raise CtroadError("--video needs --out FOLDER")
    params = Params().with_overrides(parse_overrides(args.param))
    record = run_pass_test(args.scene, args.queue_size, args.seed, args.planner, params=params,
                           keep_frames=bool(args.video))
    summary = record.summary
    if args.out:
        write_outputs(args.out, record, args.scene, args.video)
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(format_summary(summary))
    return 0


def format_summary(summary: dict) -> str:
    head = f"scene {summary['scene']}  |Q|={summary['queue_size']}  seed={summary['seed']}  planner={summary['planner']}"
    width = max(len(label) for _, label in SUMMARY_ROWS)
    lines = [head, "-" * len(head)]
    for key, label in SUMMARY_ROWS:
        lines.append(f"{label:<{width}}  {summary.get(key)}")
    return "\n".join(lines)


def write_outputs(out: str, record, scene: str, video: bool) -> None:
    from pathlib import Path

    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(record.summary, indent=2) + "\n")
    if video:
        from ctroad.render.offline import render_run
        from ctroad.scene.model import load_scene

        render_run(record.frames, load_scene(scene), folder)
