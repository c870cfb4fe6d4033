"""`ctroad launch FILE [name:=value ...]`: run a graph from a launch file."""
from __future__ import annotations

import argparse


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "launch", help="run a node graph from a launch file",
        description="Validate a YAML launch file (and its includes), then start the bus and "
                    "every node; Ctrl-C stops them all (a second Ctrl-C escalates). "
                    "Exit code: 0 clean, 1 a node failed, 2 invalid launch file.")
    p.add_argument("file", help="launch file (YAML)")
    p.add_argument("overrides", nargs="*", metavar="name:=value", help="argument overrides")
    p.add_argument("--check", action="store_true", help="validate only, start nothing")
    p.add_argument("--show-args", action="store_true",
                   help="list the file's arguments, each with its default and what it is, and start nothing")
    p.set_defaults(func=handler)


def handler(args: argparse.Namespace) -> int:
    # The launcher (zmq, the nodes' modules) loads only when a graph is launched.
    from ctroad.runtime.launch_file import format_arguments, launch_arguments, load_launch, parse_overrides
    from ctroad.runtime.launcher import Launcher

    if args.show_args:
        print(f"{args.file}: arguments (name:=value)\n{format_arguments(launch_arguments(args.file))}")
        return 0
    overrides = parse_overrides(args.overrides)
    if _builds_worlds(load_launch(args.file, overrides, check_parameters=False)):
        # Checking the nodes' parameters builds the scene's worlds, which loads the
        # kernels: on a fresh machine that is where the compile happens. Said here, with
        # a bar, before the checks; the nodes started after them load the kernels cached.
        from ctroad.precompile import ensure_compiled

        ensure_compiled(who="ctroad launch")
    spec = load_launch(args.file, overrides)
    if args.check:
        print(f"{spec.file}: valid, {len(spec.nodes)} nodes: "
              + ", ".join(n.name for n in spec.nodes))
        return 0
    return Launcher(spec).run()


def _builds_worlds(spec) -> bool:
    """Whether a node of the graph plans or guards a scene (it takes a `scene` parameter)."""
    return any("scene" in n.params for n in spec.nodes)
