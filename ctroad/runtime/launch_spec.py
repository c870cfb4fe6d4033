"""What a launch file says, once read: the specs the launcher runs, and the source
file being read (argument values and where each came from, for error messages).

Split from :mod:`ctroad.runtime.launch_file`, which reads files into these.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ctroad import CtroadError, overrides
from ctroad.runtime.bus import DEFAULT_HWM

ARG_RE = re.compile(r"\$\(arg ([A-Za-z_][A-Za-z0-9_]*)\)")
NS_RE = re.compile(r"\$\(ns\)")
NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
ENTRY_RE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
REQUIRED = object()
RESERVED_NAMES = ("launch", "bus")


class LaunchError(CtroadError):
    """A launch file is invalid; the message says where and what was expected."""


@dataclass
class RespawnSpec:
    enabled: bool = False
    delay_s: float = 1.0
    max: int = 5


@dataclass
class NodeSpec:
    name: str                        # ns/name in a namespace
    where: str                       # file:line of the node's entry
    namespace: str = ""              # the include's (``ns``): its topics are /ns/...
    module: str | None = None
    entry_point: str | None = None
    params: dict = field(default_factory=dict)
    remap: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)
    respawn: RespawnSpec = field(default_factory=RespawnSpec)
    required: bool = False
    joins_bus: bool = True
    argv: list = field(default_factory=list)
    # where each parameter's value came from: the top-level argument that set it, and
    # the file:line:col of its entry (for errors found after reading)
    param_args: dict = field(default_factory=dict)
    param_where: dict = field(default_factory=dict)


@dataclass
class LaunchSpec:
    file: str
    nodes: list[NodeSpec]
    args: dict
    transport: str = "ipc"
    host: str = "127.0.0.1"
    pub_port: int = 0
    sub_port: int = 0
    hwm: int = DEFAULT_HWM
    allow_remote: bool = False   # a tcp bus on a non-loopback host (needs secret_file)
    secret_file: str = ""        # CURVE: the graph's shared secret (ctroad.runtime.bus_auth)
    clock_mode: str = "wall"
    tick_ns: int = 1_000_000
    ticks: int = 0
    follow: str = ""  # lockstep: never run ahead of the log time published on this topic
    sigint_timeout_s: float = 5.0
    sigterm_timeout_s: float = 3.0
    ready_timeout_s: float = 30.0
    skipped: list = field(default_factory=list)   # "name (why)" of nodes left out by if/unless
    checked: bool = False      # every node's parameters were checked against its declaration


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["a:=1", "b:=x"]`` → ``{"a": 1, "b": "x"}`` (values read as YAML scalars).

    Raises:
        LaunchError: an item is not ``name:=value``.
    """
    raw = overrides.parse(list(items), sep=":=", form="name:=value", what="argument", error=LaunchError,
                          name=NAME_RE)
    return {name: _scalar(text) for name, text in raw.items()}


def _scalar(text: str) -> Any:
    """A command line's value as YAML reads it (``1`` an int, ``true`` a bool); the text
    itself where YAML reads no scalar."""
    try:
        value = yaml.safe_load(text) if text else ""
    except yaml.YAMLError:
        return text
    return value if isinstance(value, (str, int, float, bool)) or value is None else text


class SourceFile:
    """One launch file being read, with its argument values and, for each, the
    top-level argument it came from (None: a value written in a file)."""

    def __init__(self, path: Path, text: str, namespace: str = "") -> None:
        self.path = path
        self.namespace = namespace   # what $(ns) says: the include's namespace, "" outside one
        self.loader = yaml.SafeLoader(text)
        self.args: dict[str, Any] = {}
        self.origins: dict[str, str | None] = {}

    def origin(self, node: yaml.Node | None) -> str | None:
        """The top-level argument whose value `node` is (a whole-string $(arg x)), if any."""
        if isinstance(node, yaml.ScalarNode) and isinstance(node.value, str):
            whole = ARG_RE.fullmatch(node.value.strip())
            if whole:
                return self.origins.get(whole.group(1))
        return None

    def err(self, node: yaml.Node | None, fld: str, what: str) -> LaunchError:
        if node is None:
            return LaunchError(f"{self.path}: {fld}: {what}")
        m = node.start_mark
        arg = self.origin(node)
        if arg is not None:  # the user typed the value: name what they typed
            what = f"argument {arg}:={self.value(node, fld)!r}: {what}"
        return LaunchError(f"{self.path}:{m.line + 1}:{m.column + 1}: {fld}: {what}")

    def where(self, node: yaml.Node) -> str:
        return f"{self.path}:{node.start_mark.line + 1}"

    def mapping(self, node: yaml.Node, fld: str, keys: tuple[str, ...]) -> dict[str, yaml.Node]:
        if not isinstance(node, yaml.MappingNode):
            raise self.err(node, fld, f"expected a mapping with keys {', '.join(keys)}")
        out: dict[str, yaml.Node] = {}
        for k, v in node.value:
            key = k.value if isinstance(k, yaml.ScalarNode) else None
            if key not in keys:
                raise self.err(k, fld, f"unknown key {key!r} (expected one of: {', '.join(keys)})")
            if key in out:
                raise self.err(k, fld, f"key {key!r} given twice")
            out[key] = v
        return out

    def value(self, node: yaml.Node, fld: str) -> Any:
        """Any YAML value, with $(arg x) substituted in every string."""
        if isinstance(node, yaml.ScalarNode):
            v = self.loader.construct_object(node)
            return self.subst(v, node, fld) if isinstance(v, str) else v
        if isinstance(node, yaml.SequenceNode):
            return [self.value(x, f"{fld}[{i}]") for i, x in enumerate(node.value)]
        out = {}
        for k, v in node.value:
            key = self.value(k, fld)
            if not isinstance(key, str):
                raise self.err(k, fld, f"keys must be strings, got {key!r}")
            if key in out:
                raise self.err(k, fld, f"key {key!r} given twice (YAML would keep only the last one)")
            out[key] = self.value(v, f"{fld}.{key}")
        return out

    def subst(self, text: str, node: yaml.Node, fld: str) -> Any:
        def arg(name: str) -> Any:
            if name not in self.args:
                known = ", ".join(sorted(self.args)) or "none"
                raise self.err(node, fld, f"$(arg {name}): no such argument (declared: {known})")
            return self.args[name]
        text = NS_RE.sub(self.namespace, text)
        whole = ARG_RE.fullmatch(text)
        if whole:
            return arg(whole.group(1))
        return ARG_RE.sub(lambda m: str(arg(m.group(1))), text)

    def typed(self, node: yaml.Node, fld: str, kind: type | tuple, label: str) -> Any:
        v = self.value(node, fld)
        ok = isinstance(v, kind) and not (isinstance(v, bool) and bool not in (
            kind if isinstance(kind, tuple) else (kind,)))
        if not ok:
            raise self.err(node, fld, f"expected {label}, got {v!r}")
        return float(v) if kind == (int, float) else v

    def positive(self, node: yaml.Node, fld: str, kind: Any, label: str, zero_ok: bool = True) -> Any:
        v = self.typed(node, fld, kind, label)
        if v < 0 or (v == 0 and not zero_ok):
            raise self.err(node, fld, f"expected {label}, got {v!r}")
        return v
