"""Shared option of the introspection verbs: which running graph to talk to."""
from __future__ import annotations

import argparse

from ctroad.runtime.bus import BusAddress


def add_graph_option(p: argparse.ArgumentParser) -> None:
    p.add_argument("--graph", type=int, metavar="PID",
                   help="launcher pid of the graph (needed only if several are running)")


def graph_bus(args: argparse.Namespace) -> BusAddress:
    from ctroad.runtime.graphs import find_graph
    return find_graph(args.graph).bus
