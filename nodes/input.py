"""input: the user's commands on /cmd.

Modes (parameter ``mode``):

* ``pass_test`` — the paper's protocol as a scripted user (hold forward; when stuck,
  back off and retry): answers every /avatar/state with the command for the next
  frame, so a lockstep run is deterministic;
* ``script`` — a timeline file (``script``: YAML list of ``{t, speed, turn}``), sent
  at ``rate_hz``;
* ``none`` — sends nothing: another program drives (the browser viewer, or the
  keyboard teleop ``ctroad teleop`` run in its own terminal, since nodes have no
  terminal of their own).

Parameters: mode ("pass_test"), script (""), rate_hz (30.0), params (JSON, "").
"""
from __future__ import annotations


from ctroad.messages.avatar import AVATAR_STATE, CMD, AvatarState, Cmd
from ctroad.params import Params
from ctroad.runtime.node import Node, NodeError, run_node
from ctroad.sim.driver import PassTestDriver
from ctroad.sim.script import ScriptedDriver

NS = 1e9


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
        elif self.mode == "none":
            pass  # someone else drives: the browser viewer, or `ctroad teleop` in a terminal
        else:
            raise NodeError(f"parameter mode must be pass_test, script or none, got {self.mode!r}")

    def on_state(self, s: AvatarState) -> None:
        cmd = self.driver.command(s.stamp_ns / NS, s.progress)
        self.out.publish(Cmd(s.stamp_ns, cmd.speed, cmd.turn, "pass_test", self.driver.stuck_times,
                             self.driver.backing_off))

    def scripted(self) -> None:
        now = self.clock.now_ns()
        self.t0 = getattr(self, "t0", now)
        cmd = self.driver.command((now - self.t0) / NS, 0.0)
        self.out.publish(Cmd(now, cmd.speed, cmd.turn, "script"))

def main() -> None:
    run_node(InputNode, "input")


if __name__ == "__main__":
    main()
