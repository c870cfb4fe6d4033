"""`ctroad node list`: the nodes of a running graph, from their heartbeats."""
from __future__ import annotations

import argparse
import sys

from ctroad.cli.graph_option import add_graph_option, graph_bus

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(subparsers) -> None:
    p = subparsers.add_parser("node", help="inspect the nodes of a running graph",
                              description="Inspect the nodes of a running graph.")
    sub = p.add_subparsers(dest="node_verb", metavar="ACTION", required=True)
    lp = sub.add_parser("list", help="list nodes with pid, state and counters",
                        description="List the nodes heard within one heartbeat period "
                                    "(name, pid, state, messages in/out, drops, bad frames).")
    lp.add_argument("-v", "--verbose", action="store_true", help="also list each node's topics")
    add_graph_option(lp)
    lp.set_defaults(func=list_handler)


def list_handler(args: argparse.Namespace) -> int:
    from ctroad.runtime.introspect import collect_heartbeats, print_nodes
    beats = collect_heartbeats(graph_bus(args))
    if not beats:
        print("no node heard from", file=sys.stderr)
        return 1
    print_nodes(beats, sys.stdout, args.verbose)
    return 0
