"""`ctroad bag record|info|play|recover|export|rerun`: MCAP message logs (see docs/bag.md)."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


from ctroad.cli.graph_option import add_graph_option as _graph_option

#: `bag info`'s exit status for a file with damaged records (what is intact is reported).
DAMAGED = 3

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(subparsers) -> None:
    p = subparsers.add_parser("bag", help="record, inspect, replay, repair and export MCAP logs",
                              description="Record, inspect, replay, repair and export MCAP logs.")
    sub = p.add_subparsers(dest="bag_verb", metavar="ACTION", required=True)

    rp = sub.add_parser("record", help="record a running graph's topics into an MCAP file",
                        description="Record a running graph's topics until Ctrl-C (or --duration).")
    rp.add_argument("topics", nargs="*", metavar="TOPIC", help="topics to record (default: all)")
    rp.add_argument("-o", "--out", required=True, help="the .mcap file to write")
    rp.add_argument("--exclude", nargs="*", default=None, metavar="TOPIC",
                    help="topics not to record when recording all (default: /rt/clock_ack)")
    rp.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (0: never)")
    rp.add_argument("--compression", choices=("zstd", "lz4", "none"), default="zstd")
    _graph_option(rp)
    rp.set_defaults(func=record_handler)

    ip = sub.add_parser("info", help="topics, types, counts, rates, duration and size",
                        description="Summarise a log; works on a file that was never finished. "
                                    "Exit status: 0 readable, 3 damaged (the undamaged parts are "
                                    "reported), 2 not a log or not readable at all.")
    ip.add_argument("file")
    ip.add_argument("--json", action="store_true", help="print the summary as JSON")
    ip.set_defaults(func=info_handler)

    pp = sub.add_parser("play", help="publish a log onto a running graph, paced by its log time",
                        description="Publish a log's messages onto a running graph's bus at their "
                                    "logged pace (× rate), with the log's time on /bag/clock.")
    pp.add_argument("file")
    pp.add_argument("-r", "--rate", type=float, default=1.0, help="speed factor (2: twice as fast)")
    pp.add_argument("-l", "--loop", type=int, nargs="?", const=0, default=1, metavar="N",
                    help="play N times (bare --loop: until Ctrl-C)")
    pp.add_argument("-s", "--start", type=float, default=0.0, help="skip the first S s of log time")
    pp.add_argument("-u", "--duration", type=float, default=None, help="play only S s of log time")
    pp.add_argument("--topics", nargs="+", default=None, metavar="TOPIC",
                    help="play only these recorded topics (may name /rt/... topics)")
    pp.add_argument("--exclude", nargs="+", default=[], metavar="TOPIC", help="topics not to play")
    pp.add_argument("--remap", nargs="+", default=[], metavar="FROM:=TO",
                    help="publish recorded topic FROM as TO")
    pp.add_argument("--clock-hz", type=float, default=100.0, help="/bag/clock rate (0: none)")
    pp.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    _graph_option(pp)
    pp.set_defaults(func=play_handler)

    cp = sub.add_parser("recover", help="rewrite an unfinished log into a complete one",
                        description="Rewrite a log whose writer died into a complete file "
                                    "(summary and index), and report what was lost.")
    cp.add_argument("file")
    cp.add_argument("-o", "--out", required=True, help="the complete file to write")
    cp.set_defaults(func=recover_handler)

    ep = sub.add_parser("export", help="convert a log for other tools (Foxglove)",
                        description="Write a copy of a log in another message encoding.")
    ep.add_argument("file")
    ep.add_argument("--json", action="store_true", required=True,
                    help="json message encoding with JSON Schemas (what Foxglove decodes)")
    ep.add_argument("-o", "--out", required=True, help="the file to write")
    ep.set_defaults(func=export_handler)

    xp = sub.add_parser("rerun", help="re-run a recorded run's planner inputs and compare the answers",
                        description="Feed each local group's recorded inputs (/plan/root, and for the "
                                    "arms the recorded /plan/waist) to a fresh planner, in the recorded "
                                    "order, and compare its answers with the recorded ones, segment by "
                                    "segment. Exit status 1 if any answer is not identical.")
    xp.add_argument("file")
    xp.add_argument("--planner", default=None, metavar="NAME",
                    help="planner to re-run with (default: the recorded one)")
    xp.add_argument("--out", default=None, metavar="REPORT.md",
                    help="Markdown report (default: rerun_<planner>.md beside the file)")
    xp.add_argument("-q", "--quiet", action="store_true", help="no progress lines")
    xp.add_argument("--avatar", default="", metavar="NAME",
                    help="a log of several avatars (launch/avatars.yaml): whose planners to re-run")
    xp.set_defaults(func=rerun_handler)


def record_handler(args: argparse.Namespace) -> int:
    from ctroad.nodes.recorder import DEFAULT_EXCLUDE, Recorder
    from ctroad.runtime.config import NodeConfig
    from ctroad.runtime.graphs import find_graph
    g = find_graph(args.graph)
    params = {"out": args.out, "topics": args.topics, "duration_s": args.duration,
              "compression": args.compression, "launch_file": g.launch_file,
              "exclude": DEFAULT_EXCLUDE if args.exclude is None else args.exclude}
    return Recorder(NodeConfig(name="bag_record", params=params, bus=g.bus)).run()


def info_handler(args: argparse.Namespace) -> int:
    from ctroad.bag.info import bag_info
    info = bag_info(args.file)
    print(info.to_json() if args.json else info.format())
    return DAMAGED if info.damage else 0


def play_handler(args: argparse.Namespace) -> int:
    from ctroad.bag import BagError
    from ctroad.bag.play import PlayOptions, play
    from ctroad.runtime.graphs import find_graph
    remap = {}
    for item in args.remap:
        src, sep, dst = item.partition(":=")
        if not sep:
            raise BagError(f"--remap {item!r}: expected FROM:=TO")
        remap[src] = dst
    opt = PlayOptions(rate=args.rate, loops=args.loop, start_s=args.start, duration_s=args.duration,
                      topics=args.topics, exclude=args.exclude, remap=remap, clock_hz=args.clock_hz)
    opt.check()   # before looking for a graph: a bad option is the first thing to hear about
    rep = play(args.file, find_graph(args.graph).bus, opt, None if args.quiet else sys.stderr)
    print(rep.format())
    return 130 if rep.interrupted else 0


def recover_handler(args: argparse.Namespace) -> int:
    from ctroad.bag.rewrite import recover
    print(recover(args.file, args.out).format())
    return 0


def export_handler(args: argparse.Namespace) -> int:
    from ctroad.bag.rewrite import export_json
    print(export_json(args.file, args.out).format())
    return 0


def rerun_handler(args: argparse.Namespace) -> int:
    from ctroad.bag.rerun import rerun, write_report
    rep = rerun(args.file, args.planner, None if args.quiet else sys.stderr, avatar=args.avatar)
    out = Path(args.out) if args.out else Path(args.file).parent / f"rerun_{rep.planner.replace(', ', '+')}.md"
    print(rep.format())
    print(f"report: {write_report(rep, out)}")
    return 0 if rep.all_identical else 1
