"""`ctroad topic list|echo TOPIC|hz TOPIC` against a running graph."""
from __future__ import annotations

import argparse

from ctroad.cli.graph_option import add_graph_option, graph_bus

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(subparsers) -> None:
    p = subparsers.add_parser("topic", help="inspect the topics of a running graph",
                              description="Inspect the topics of a running graph.")
    sub = p.add_subparsers(dest="topic_verb", metavar="ACTION", required=True)
    lp = sub.add_parser("list", help="topics with their type, publishers and subscribers",
                        description="List the topics the running nodes publish or subscribe.")
    lp.add_argument("--all", action="store_true", help="include the runtime's own /rt topics")
    add_graph_option(lp)
    lp.set_defaults(func=list_handler)
    ep = sub.add_parser("echo", help="print the messages of a topic",
                        description="Print each message of TOPIC on one line.")
    ep.add_argument("topic", help="topic name, e.g. /demo/data")
    ep.add_argument("-n", "--count", type=int, default=0, help="stop after N messages (0: never)")
    ep.add_argument("--timeout", type=float, default=None, help="stop after this many s of silence")
    add_graph_option(ep)
    ep.set_defaults(func=echo_handler)
    hp = sub.add_parser("hz", help="print the rate of a topic",
                        description="Print the message rate of TOPIC every window, and gaps seen.")
    hp.add_argument("topic", help="topic name")
    hp.add_argument("-w", "--window", type=float, default=1.0, help="window, s")
    hp.add_argument("-n", "--count", type=int, default=0, help="stop after N windows (0: never)")
    add_graph_option(hp)
    hp.set_defaults(func=hz_handler)


def list_handler(args: argparse.Namespace) -> int:
    from ctroad.runtime.introspect import collect_heartbeats
    topics: dict[str, tuple[str, set, set]] = {}
    for name, hb in collect_heartbeats(graph_bus(args)).items():
        for side, table in ((1, hb.publishes), (2, hb.subscribes)):
            for t, ty in table.items():
                entry = topics.setdefault(t, (ty, set(), set()))
                entry[side].add(name)
    for t in sorted(topics):
        if t.startswith("/rt/") and not args.all:
            continue
        ty, pubs, subs = topics[t]
        print(f"{t} [{ty}]  publishers: {', '.join(sorted(pubs)) or '-'}  "
              f"subscribers: {', '.join(sorted(subs)) or '-'}")
    return 0


def echo_handler(args: argparse.Namespace) -> int:
    from ctroad.runtime.introspect import format_message, messages
    n = 0
    for msg in messages(graph_bus(args), args.topic, args.timeout):
        print(format_message(msg), flush=True)
        n += 1
        if args.count and n >= args.count:
            break
    return 0


def hz_handler(args: argparse.Namespace) -> int:
    from ctroad.runtime.introspect import rates
    for i, (hz, n, gaps) in enumerate(rates(graph_bus(args), args.topic, args.window), 1):
        print(f"{args.topic}: {hz:.1f} Hz ({n} messages, {gaps} lost)", flush=True)
        if args.count and i >= args.count:
            break
    return 0
