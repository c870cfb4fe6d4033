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

Parameters: see ``PARAMETERS``.
"""
from __future__ import annotations

from ctroad.messages.avatar import AVATAR_STATE, CMD, AvatarState, Cmd
from ctroad.params import Params
from ctroad.runtime.node import Node, run_node
from ctroad.runtime.parameters import Param, ParameterError, Parameters
from ctroad.session import parameters as run_params
from ctroad.sim.driver import PassTestDriver
from ctroad.sim.script import ScriptedDriver
from ctroad.units import NS


def _script_given(values: dict) -> None:
    if values["mode"] == "script" and not values["script"]:
        raise ParameterError("script", "", "mode script needs a timeline file (script:=FILE)")


def _timeline(path: str) -> None:
    if path:
        ScriptedDriver.load(path)   # DataFileError names the entry and field


class InputNode(Node):
    PARAMETERS = Parameters(
        Param("mode", "pass_test", choices=("pass_test", "script", "none")),
        Param("script", "", doc="a timeline file (YAML list of {t, speed, turn})", check=_timeline),
        Param("rate_hz", 30.0, gt=0, le=10_000, doc="how often a script's command is sent"),
        run_params.PARAMS,
        rules=(_script_given,),
    )

    def setup(self) -> None:
        self.mode = self.param("mode")
        self.params = Params().with_overrides(self.param("params"))
        self.out = self.publisher(CMD)
        self.t0: int | None = None
        if self.mode == "pass_test":
            self.driver = PassTestDriver(self.params)
            self.subscribe(AVATAR_STATE, self.on_state)
        elif self.mode == "script":
            self.driver = ScriptedDriver.load(self.param("script"))
            self.create_timer(int(NS / self.param("rate_hz")), self.scripted)
        # mode none: someone else drives (the browser viewer, or `ctroad teleop` in a terminal)

    def on_state(self, s: AvatarState) -> None:
        cmd = self.driver.command(s.stamp_ns / NS, s.progress)
        self.out.publish(Cmd(s.stamp_ns, cmd.speed, cmd.turn, "pass_test", self.driver.stuck_times,
                             self.driver.backing_off))

    def scripted(self) -> None:
        now = self.clock.now_ns()
        self.t0 = now if self.t0 is None else self.t0
        cmd = self.driver.command((now - self.t0) / NS, 0.0)
        self.out.publish(Cmd(now, cmd.speed, cmd.turn, "script"))


def main() -> None:
    run_node(InputNode, "input")


if __name__ == "__main__":
    main()
