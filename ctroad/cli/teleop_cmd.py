"""`ctroad teleop`: drive a running graph's avatar from this terminal (like ROS's
teleop_twist_keyboard). Arrows or WASD walk and turn, space stops, q quits.

Run it in its own terminal beside a graph whose input node does not drive, e.g.
``ctroad launch launch/scene.yaml scene:=C input:=none await_cmd:=false endless:=true``.
It sends while a key asks for motion and a stop for half a second after, then nothing
(:mod:`ctroad.viewer.arbitration`: the newest active source wins), so it and a browser
viewer can share a graph.
"""
from __future__ import annotations

import argparse
import os
import re
import select
import sys
import time

from ctroad import CtroadError
from ctroad.cli.graph_option import add_graph_option

# key -> (speed or None to keep it, turn rad/s)
KEYS = {"\x1b[A": (1.0, 0.0), "w": (1.0, 0.0), "\x1b[B": (-1.0, 0.0), "s": (-1.0, 0.0),
        "\x1b[D": (None, 0.8), "a": (None, 0.8), "\x1b[C": (None, -0.8), "d": (None, -0.8), " ": (0.0, 0.0)}
TOKEN = re.compile(r"\x1b\[[A-D]|.", re.S)

# What the verb runs is imported in its handler: `ctroad --help` imports every verb's module.


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("teleop", help="drive the avatar of a running graph from the keyboard",
                       description=__doc__.splitlines()[0])
    add_graph_option(p)
    p.add_argument("--rate", type=float, default=30.0, help="commands per second (default 30)")
    p.add_argument("--turn-hold", type=float, default=0.3, help="a turn lasts this long after its key (s)")
    p.add_argument("--avatar", default="", metavar="NAME",
                   help="a graph of several avatars (launch/avatars.yaml input:=none): drive this one "
                        "(its /NAME/cmd)")
    p.set_defaults(func=main)


class KeyState:
    """The command the keys held so far ask for. A turn lasts `turn_hold_s` after
    its last key (terminals repeat a held key), walking lasts until changed."""

    def __init__(self, turn_hold_s: float):
        self.speed = 0.0
        self.turn = 0.0
        self.turn_until = 0.0
        self.turn_hold_s = turn_hold_s

    def feed(self, text: str, now: float) -> bool:
        """Apply the keys in `text`; False when q was pressed."""
        for key in TOKEN.findall(text):
            if key == "q":
                return False
            if key in KEYS:
                speed, turn = KEYS[key]
                if speed is None:
                    self.turn, self.turn_until = turn, now + self.turn_hold_s
                else:
                    self.speed, self.turn = speed, 0.0
        if now > self.turn_until:
            self.turn = 0.0
        return True


def main(args: argparse.Namespace) -> int:
    import termios
    import tty

    from ctroad.bag.play import join_bus
    from ctroad.messages.avatar import CMD, Cmd
    from ctroad.messages.codec import encode
    from ctroad.runtime.graphs import find_graph

    if not sys.stdin.isatty():
        raise CtroadError("teleop reads the keyboard: run it in a terminal")
    from ctroad.viewer.arbitration import ActiveSource

    if args.avatar and not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", args.avatar):
        raise CtroadError(f"--avatar: expected a name of letters, digits and '_', got {args.avatar!r}")
    topic = f"/{args.avatar}{CMD.name}" if args.avatar else CMD.name   # the avatar's namespace
    bus = join_bus(find_graph(args.graph).bus, f"teleop/{os.getpid()}")
    state = KeyState(args.turn_hold)
    source = ActiveSource()
    old = termios.tcgetattr(sys.stdin)
    print("arrows/WASD: walk and turn, space: stop, q: quit", file=sys.stderr, flush=True)
    period = 1.0 / args.rate
    try:
        tty.setcbreak(sys.stdin.fileno())
        while True:
            ready = select.select([sys.stdin], [], [], period)[0]
            text = os.read(sys.stdin.fileno(), 64).decode(errors="ignore") if ready else ""
            now = time.monotonic()
            if not state.feed(text, now):
                break
            if source.should_send(state.speed, state.turn, now):   # idle: silent
                bus.send(topic, encode(Cmd(time.time_ns(), state.speed, state.turn, "teleop")))
            print(f"\rspeed {state.speed:+.1f}  turn {state.turn:+.1f}   ", end="", file=sys.stderr, flush=True)
    finally:
        termios.tcsetattr(sys.stdin, termios.TCSADRAIN, old)
        if source.was_active:   # we drove: leave the avatar standing
            bus.send(topic, encode(Cmd(time.time_ns(), 0.0, 0.0, "teleop")))
        bus.close()
        print(file=sys.stderr)
    return 0
