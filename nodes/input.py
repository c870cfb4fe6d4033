"""input: the user's commands on /cmd.

Modes (parameter ``mode``):

* ``pass_test`` — the paper's protocol as a scripted user (hold forward; when stuck,
  back off and retry): answers every /avatar/state with the command for the next
  frame, so a lockstep run is deterministic;
* ``script`` — a timeline file (``script``: YAML list of ``{t, speed, turn}``), sent
  at ``rate_hz``;
* ``keyboard`` — teleop in a terminal: arrows or WASD to walk and turn, space to
  stop, q to quit; sent at ``rate_hz``.

Parameters: mode ("pass_test"), script (""), rate_hz (30.0), params (JSON, "").
"""
from __future__ import annotations

import os
import re
import select
import sys

from ctroad.messages.avatar import AVATAR_STATE, CMD, AvatarState, Cmd
from ctroad.params import Params
from ctroad.runtime.node import Node, NodeError, run_node
from ctroad.sim.driver import PassTestDriver
from ctroad.sim.script import ScriptedDriver

NS = 1e9
KEYS = {"\x1b[A": (1.0, 0.0), "w": (1.0, 0.0), "\x1b[B": (-1.0, 0.0), "s": (-1.0, 0.0),
        "\x1b[D": (None, 0.8), "a": (None, 0.8), "\x1b[C": (None, -0.8), "d": (None, -0.8), " ": (0.0, 0.0)}


class InputNode(Node):
    def setup(self) -> None:
        self.mode = self.param("mode", "pass_test")
        params = self.param("params", "")
        overrides = __import__("json").loads(params) if params else {}
        self.params = Params().with_overrides({k: str(v) for k, v in overrides.items()})
        self.out = self.publisher(CMD)
        self.speed, self.turn = 0.0, 0.0
        script = self.param("script", "")
        if self.mode == "pass_test":
            self.driver = PassTestDriver(self.params)
            self.subscribe(AVATAR_STATE, self.on_state)
        elif self.mode == "script":
            if not script:
                raise NodeError("mode script needs the parameter script (a timeline file)")
            self.driver = ScriptedDriver.load(script)
            self.create_timer(int(NS / self.param("rate_hz", 30.0)), self.scripted)
        elif self.mode == "keyboard":
            if not sys.stdin.isatty():
                raise NodeError("keyboard mode needs a terminal on standard input")
            self.create_timer(int(NS / self.param("rate_hz", 30.0)), self.keyboard)
            self._tty = None
        else:
            raise NodeError(f"parameter mode must be pass_test, script or keyboard, got {self.mode!r}")

    def on_state(self, s: AvatarState) -> None:
        cmd = self.driver.command(s.stamp_ns / NS, s.progress)
        self.out.publish(Cmd(s.stamp_ns, cmd.speed, cmd.turn, "pass_test", self.driver.stuck_times,
                             self.driver.backing_off))

    def scripted(self) -> None:
        now = self.clock.now_ns()
        self.t0 = getattr(self, "t0", now)
        cmd = self.driver.command((now - self.t0) / NS, 0.0)
        self.out.publish(Cmd(now, cmd.speed, cmd.turn, "script"))

    def keyboard(self) -> None:
        import termios
        import tty

        if self._tty is None:
            self._tty = termios.tcgetattr(sys.stdin)
            tty.setcbreak(sys.stdin.fileno())
            print("arrows/WASD: walk and turn, space: stop, q: quit", file=sys.stderr, flush=True)
        key = ""
        while select.select([sys.stdin], [], [], 0)[0]:
            key += os.read(sys.stdin.fileno(), 8).decode(errors="ignore")
        for k in re.findall(r"\x1b\[[A-D]|.", key, flags=re.S):  # arrow escape sequences or single keys
            if k == "q":
                self.stop("quit key")
                return
            if k in KEYS:
                speed, turn = KEYS[k]
                self.speed = self.speed if speed is None else speed
                self.turn = turn if speed is None else 0.0
        self.out.publish(Cmd(self.clock.now_ns(), self.speed, self.turn, "keyboard"))
        self.turn = 0.0  # a turn lasts while the key repeats

    def on_stop(self) -> None:
        if getattr(self, "_tty", None) is not None:
            import termios

            termios.tcsetattr(sys.stdin, termios.TCSADRAIN, self._tty)


def main() -> None:
    run_node(InputNode, "input")


if __name__ == "__main__":
    main()
