"""What a node process is told by its launcher: name, namespace, parameters, remapping,
bus, clock.

The launcher passes it in environment variables (one JSON value each), so any program,
not only ones written against this runtime, can be started the same way.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Mapping

from ctroad import CtroadError
from ctroad.runtime.bus import DEFAULT_HWM, BusAddress
from ctroad.runtime.bus_auth import Credentials, SecretError
from ctroad.runtime.clock import MODES, WALL
from ctroad.runtime.graphs import find_graph

ENV_NAME = "CTROAD_NODE_NAME"
ENV_PARAMS = "CTROAD_PARAMS"
ENV_REMAP = "CTROAD_REMAP"
ENV_BUS = "CTROAD_BUS"
#: The node's own keys on the bus (bus_auth.Credentials), never the graph's secret.
ENV_CREDENTIALS = "CTROAD_BUS_CREDENTIALS"
ENV_CLOCK = "CTROAD_CLOCK"
ENV_WAIT_START = "CTROAD_WAIT_START"
ENV_HWM = "CTROAD_HWM"
ENV_LAUNCHER_PID = "CTROAD_LAUNCHER_PID"
ENV_LAUNCH = "CTROAD_LAUNCH"
ENV_NAMESPACE = "CTROAD_NAMESPACE"
#: Which start of the node this is (1, then 2, 3... after respawns): set by the launcher.
ENV_START = "CTROAD_START"


class ConfigError(CtroadError):
    """A node's configuration is malformed."""


@dataclass
class NodeConfig:
    """Settings of one node, read once at its start.

    Attributes:
        name: node name, unique in the graph (``ns/name`` in a namespace).
        namespace: the include's namespace (``a0``, ``a/b``; empty: none): every topic
            the node uses, except the graph-wide ones (``Topic.shared``), is ``/ns/...``
            on the wire, so one launch file can run a pipeline per avatar.
        params: parameter values (JSON-compatible).
        remap: topic name in the code → name on the wire.
        bus: proxy addresses; None only for the in-memory test double.
        credentials: the node's own keys on the secured bus (from its launcher); None:
            derived from the bus's secret file when it names one.
        clock_mode: "wall" or "lockstep".
        wait_for_start: hold timers until the launcher's Start (True under a launcher).
        hwm: socket high-water marks, messages.
        launch: what the graph was launched with (empty outside a launcher):
            ``{"file": path, "args": {name: value}, "seeds": {node: seed}, "stamp":
            "YYYYmmdd-HHMMSS", "checked": bool}``, the arguments' values after defaults
            and forwarding, each node's ``seed`` parameter (for the recorder's
            metadata), when the graph started (its default run folder, the same for
            every node), and whether the launcher ran every parameter's check already.
    """

    name: str
    params: dict = field(default_factory=dict)
    remap: dict = field(default_factory=dict)
    bus: BusAddress | None = None
    clock_mode: str = WALL
    wait_for_start: bool = False
    hwm: int = DEFAULT_HWM
    launch: dict = field(default_factory=dict)
    namespace: str = ""
    credentials: Credentials | None = None

    def __post_init__(self) -> None:
        if self.clock_mode not in MODES:
            raise ConfigError(f"node {self.name}: clock mode {self.clock_mode!r} is not one of {MODES}")

    def to_env(self) -> dict[str, str]:
        """Environment variables that `from_env` reads back."""
        env = {ENV_NAME: self.name, ENV_PARAMS: json.dumps(self.params),
               ENV_REMAP: json.dumps(self.remap), ENV_CLOCK: self.clock_mode,
               ENV_WAIT_START: "1" if self.wait_for_start else "0", ENV_HWM: str(self.hwm)}
        if self.bus is not None:
            env[ENV_BUS] = self.bus.to_env()
        if self.launch:
            env[ENV_LAUNCH] = json.dumps(self.launch)
        if self.namespace:
            env[ENV_NAMESPACE] = self.namespace
        if self.credentials is not None:
            env[ENV_CREDENTIALS] = self.credentials.to_env()
        return env

    @classmethod
    def from_env(cls, default_name: str, environ: Mapping[str, str] | None = None) -> "NodeConfig":
        """Read the launcher's variables; without a launcher, find a running graph.

        Raises:
            ConfigError: a variable is malformed, or no bus can be found.
        """
        env = os.environ if environ is None else environ
        name = env.get(ENV_NAME, default_name)
        try:
            params = json.loads(env.get(ENV_PARAMS, "{}"))
            remap = json.loads(env.get(ENV_REMAP, "{}"))
            hwm = int(env.get(ENV_HWM, DEFAULT_HWM))
            launch = json.loads(env.get(ENV_LAUNCH, "{}"))
        except ValueError as exc:
            raise ConfigError(f"node {name}: malformed launcher variable: {exc}") from None
        if not isinstance(params, dict) or not isinstance(remap, dict) or not isinstance(launch, dict):
            raise ConfigError(f"node {name}: {ENV_PARAMS}, {ENV_REMAP} and {ENV_LAUNCH} must be JSON objects")
        if ENV_BUS in env:
            bus = BusAddress.from_env(env[ENV_BUS])
        else:
            bus = find_graph().bus
        try:
            credentials = Credentials.from_env(env[ENV_CREDENTIALS]) if ENV_CREDENTIALS in env else None
        except SecretError as exc:
            raise ConfigError(f"node {name}: {exc}") from None
        return cls(name=name, params=params, remap=remap, bus=bus,
                   clock_mode=env.get(ENV_CLOCK, WALL),
                   wait_for_start=env.get(ENV_WAIT_START, "0") == "1", hwm=hwm, launch=launch,
                   namespace=env.get(ENV_NAMESPACE, ""), credentials=credentials)

    def run_folder(self, out: str = "") -> Path:
        """Where a run writes: `out` if given, else ``runs/<the graph's start>`` (one
        folder for every node of a launch; outside a launcher, this moment's)."""
        if out:
            return Path(out)
        return Path("runs") / (self.launch.get("stamp") or datetime.now().strftime("%Y%m%d-%H%M%S"))
