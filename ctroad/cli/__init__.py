"""The `ctroad` command: one program, ROS-like verbs.

Each verb lives in its own module `ctroad.cli.<verb>_cmd` with a
`register(subparsers)` function; heavy imports happen inside the handlers so
`ctroad --help` stays fast.
"""
from __future__ import annotations

import argparse
import importlib
import sys

from ctroad import CtroadError, __version__

# Modules that add verbs. Keep this the only list of them.
VERB_MODULES = ("run", "bench", "launch", "topic", "node", "teleop", "bag", "render", "scene", "clips", "doctor")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="ctroad",
        description="Walking avatar with real-time upper-body obstacle avoidance.",
    )
    parser.add_argument("--version", action="version", version=f"ctroad {__version__}")
    sub = parser.add_subparsers(dest="verb", metavar="VERB")
    for name in VERB_MODULES:
        try:
            module = importlib.import_module(f"ctroad.cli.{name}_cmd")
        except ModuleNotFoundError as exc:
            if exc.name == f"ctroad.cli.{name}_cmd":
                continue  # verb not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CtroadError as exc:
        print(f"ctroad {args.verb}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
