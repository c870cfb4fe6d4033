"""The `--graph PID` option every verb that talks to a running graph shares."""
from __future__ import annotations

import argparse


def add_graph_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--graph", type=int, metavar="PID",
                   help="launcher pid of the graph (needed only if several are running)")


def graph_bus(args: argparse.Namespace):
    """The bus of the graph chosen by --graph (or the only one running)."""
    from ctroad.runtime.graphs import find_graph   # zmq: loaded by the verbs that reach a graph

    return find_graph(args.graph).bus
