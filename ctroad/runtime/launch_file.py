"""Launch files (YAML): load, substitute arguments, follow includes, validate.

Everything is checked before anything starts; each error names the file, line and
column, the field, and what was expected. Format::

    args:                      # declared arguments; override with name:=value
      rate_hz: 1000            # a default ...
      out: {doc: "sink file"}  # ... or none: then the argument is required
    include:
      - file: other.yaml       # relative to this file
        args: {rate_hz: $(arg rate_hz)}
    bus: {transport: ipc}      # ipc (default) | tcp with host (127.0.0.1), pub_port, sub_port; hwm
    clock: {mode: wall}        # wall | lockstep with tick_ns and ticks (then stop); follow: /bag/clock
                               # (lockstep time never runs ahead of `ctroad bag play`'s log time)
    shutdown: {sigint_timeout_s: 5, sigterm_timeout_s: 3}
    ready_timeout_s: 30
    nodes:
      - name: source
        module: ctroad.nodes.demo_source    # or entry_point: pkg.mod:function
        params: {rate_hz: $(arg rate_hz)}   # whole-string $(arg x) keeps the type
        remap: {/demo/data: /demo/raw}
        env: {OMP_NUM_THREADS: 1}
        respawn: {delay_s: 0.5, max: 3}     # or true / false
        required: false                     # its exit stops the graph
        joins_bus: true                     # false: a program that never reports ready
        argv: []                            # extra command-line arguments

Only the top-level file may hold bus, clock, shutdown and ready_timeout_s.
"""
from __future__ import annotations

import ast
import importlib.util
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ctroad import CtroadError
from ctroad.messages.topics import TopicError, check_name
from ctroad.runtime.bus import DEFAULT_HWM

_ARG_RE = re.compile(r"\$\(arg ([A-Za-z_][A-Za-z0-9_]*)\)")
_NODE_NAME_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_ENTRY_RE = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
_REQUIRED = object()
_RESERVED_NAMES = ("launch", "bus")


class LaunchError(CtroadError):
    """A launch file is invalid; the message says where and what was expected."""


@dataclass
class RespawnSpec:
    enabled: bool = False
    delay_s: float = 1.0
    max: int = 5


@dataclass
class NodeSpec:
    name: str
    where: str                       # file:line of the node's entry
    module: str | None = None
    entry_point: str | None = None
    params: dict = field(default_factory=dict)
    remap: dict = field(default_factory=dict)
    env: dict = field(default_factory=dict)
    respawn: RespawnSpec = field(default_factory=RespawnSpec)
    required: bool = False
    joins_bus: bool = True
    argv: list = field(default_factory=list)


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
    clock_mode: str = "wall"
    tick_ns: int = 1_000_000
    ticks: int = 0
    follow: str = ""  # lockstep: never run ahead of the log time published on this topic
    sigint_timeout_s: float = 5.0
    sigterm_timeout_s: float = 3.0
    ready_timeout_s: float = 30.0


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["a:=1", "b:=x"]`` → ``{"a": 1, "b": "x"}`` (values read as YAML scalars).

    Raises:
        LaunchError: an item is not ``name:=value``.
    """
    out = {}
    for item in items:
        name, sep, raw = item.partition(":=")
        if not sep or not _NODE_NAME_RE.match(name):
            raise LaunchError(f"argument {item!r}: expected name:=value")
        try:
            value = yaml.safe_load(raw) if raw else ""
        except yaml.YAMLError:
            value = raw
        out[name] = value if isinstance(value, (str, int, float, bool)) or value is None else raw
    return out


class _File:
    """One launch file being read, with its argument values."""

    def __init__(self, path: Path, text: str) -> None:
        self.path = path
        self.loader = yaml.SafeLoader(text)
        self.args: dict[str, Any] = {}

    def err(self, node: yaml.Node | None, fld: str, what: str) -> LaunchError:
        if node is None:
            return LaunchError(f"{self.path}: {fld}: {what}")
        m = node.start_mark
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
            out[key] = self.value(v, f"{fld}.{key}")
        return out

    def subst(self, text: str, node: yaml.Node, fld: str) -> Any:
        def arg(name: str) -> Any:
            if name not in self.args:
                known = ", ".join(sorted(self.args)) or "none"
                raise self.err(node, fld, f"$(arg {name}): no such argument (declared: {known})")
            return self.args[name]
        whole = _ARG_RE.fullmatch(text)
        if whole:
            return arg(whole.group(1))
        return _ARG_RE.sub(lambda m: str(arg(m.group(1))), text)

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


def _check_module(f: _File, node: yaml.Node, fld: str, module: str, func: str | None) -> None:
    try:
        spec = importlib.util.find_spec(module)
    except (ImportError, ValueError) as exc:
        raise f.err(node, fld, f"module {module!r} cannot be found ({exc})") from None
    if spec is None:
        raise f.err(node, fld, f"module {module!r} not found (is it installed?)")
    if func and spec.origin and spec.origin.endswith(".py"):
        # Look for the function without importing the node (it may pull in GL etc.).
        tree = ast.parse(Path(spec.origin).read_text())
        names = {n.name for n in tree.body if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))}
        if func not in names:
            raise f.err(node, fld, f"module {module!r} defines no function {func!r}")


def _node(f: _File, node: yaml.Node, fld: str) -> NodeSpec:
    keys = ("name", "module", "entry_point", "params", "remap", "env", "respawn", "required", "joins_bus", "argv")
    m = f.mapping(node, fld, keys)
    if "name" not in m:
        raise f.err(node, fld, "missing key 'name'")
    name = f.typed(m["name"], f"{fld}.name", str, "a node name")
    if not _NODE_NAME_RE.match(name):
        raise f.err(m["name"], f"{fld}.name", f"expected letters, digits and '_', got {name!r}")
    if name in _RESERVED_NAMES:
        raise f.err(m["name"], f"{fld}.name", f"{name!r} is reserved (the launcher's own output)")
    spec = NodeSpec(name=name, where=f.where(node))
    if ("module" in m) == ("entry_point" in m):
        raise f.err(node, fld, f"node {name}: give exactly one of 'module' or 'entry_point'")
    if "module" in m:
        spec.module = f.typed(m["module"], f"{fld}.module", str, "a module name")
        _check_module(f, m["module"], f"{fld}.module", spec.module, None)
    else:
        ep = f.typed(m["entry_point"], f"{fld}.entry_point", str, "module:function")
        if not _ENTRY_RE.match(ep):
            raise f.err(m["entry_point"], f"{fld}.entry_point", f"expected module:function, got {ep!r}")
        mod, _, func = ep.partition(":")
        _check_module(f, m["entry_point"], f"{fld}.entry_point", mod, func)
        spec.entry_point = ep
    if "params" in m:
        spec.params = f.value(m["params"], f"{fld}.params")
        if not isinstance(spec.params, dict):
            raise f.err(m["params"], f"{fld}.params", "expected a mapping of parameter values")
        try:
            json.dumps(spec.params, allow_nan=True)   # how they travel to the node
        except (TypeError, ValueError) as exc:
            raise f.err(m["params"], f"{fld}.params", f"expected plain values "
                        f"(numbers, strings, booleans, lists, mappings): {exc}") from None
    if "remap" in m:
        spec.remap = f.value(m["remap"], f"{fld}.remap")
        if not isinstance(spec.remap, dict):
            raise f.err(m["remap"], f"{fld}.remap", "expected a mapping /from: /to")
        for a, b in spec.remap.items():
            try:
                check_name(a), check_name(str(b))
            except TopicError as exc:
                raise f.err(m["remap"], f"{fld}.remap", str(exc)) from None
    if "env" in m:
        env = f.value(m["env"], f"{fld}.env")
        if not isinstance(env, dict) or not all(isinstance(v, (str, int, float, bool)) for v in env.values()):
            raise f.err(m["env"], f"{fld}.env", "expected a mapping NAME: scalar value")
        spec.env = {k: str(v) for k, v in env.items()}
    if "respawn" in m:
        r = m["respawn"]
        if isinstance(r, yaml.MappingNode):
            rm = f.mapping(r, f"{fld}.respawn", ("delay_s", "max"))
            spec.respawn = RespawnSpec(True)
            if "delay_s" in rm:
                spec.respawn.delay_s = f.positive(rm["delay_s"], f"{fld}.respawn.delay_s",
                                                  (int, float), "seconds >= 0")
            if "max" in rm:
                spec.respawn.max = f.positive(rm["max"], f"{fld}.respawn.max", int, "an integer >= 0")
        else:
            spec.respawn = RespawnSpec(f.typed(r, f"{fld}.respawn", bool,
                                               "true, false or {delay_s, max}"))
    if "required" in m:
        spec.required = f.typed(m["required"], f"{fld}.required", bool, "true or false")
    if "joins_bus" in m:
        spec.joins_bus = f.typed(m["joins_bus"], f"{fld}.joins_bus", bool, "true or false")
    if "argv" in m:
        spec.argv = f.value(m["argv"], f"{fld}.argv")
        if not isinstance(spec.argv, list) or not all(isinstance(a, (str, int, float)) for a in spec.argv):
            raise f.err(m["argv"], f"{fld}.argv", "expected a list of strings")
        spec.argv = [str(a) for a in spec.argv]
    return spec


_TOP = ("args", "include", "nodes", "bus", "clock", "shutdown", "ready_timeout_s")


def _read(path: Path, given: dict, stack: tuple[Path, ...], top: LaunchSpec | None,
          origin: tuple[_File, yaml.Node] | None) -> tuple[list[NodeSpec], dict]:
    def fail(what: str) -> LaunchError:
        return origin[0].err(origin[1], "include", what) if origin else LaunchError(what)
    try:
        text = path.read_text()
    except OSError as exc:
        raise fail(f"cannot read launch file {path}: {exc.strerror}") from None
    f = _File(path, text)
    try:
        root = f.loader.get_single_node()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
        raise LaunchError(f"{path}{at}: not valid YAML: {getattr(exc, 'problem', exc)}") from None
    if root is None:
        raise LaunchError(f"{path}: empty launch file (expected a mapping with 'nodes')")
    m = f.mapping(root, "top level", _TOP)
    # Arguments first: every other field may use them.
    declared: dict[str, Any] = {}
    if "args" in m:
        am = m["args"]
        if not isinstance(am, yaml.MappingNode):
            raise f.err(am, "args", "expected a mapping name: default")
        for k, v in am.value:
            name = k.value
            if not _NODE_NAME_RE.match(str(name)):
                raise f.err(k, "args", f"bad argument name {name!r}")
            if isinstance(v, yaml.MappingNode):
                vm = f.mapping(v, f"args.{name}", ("default", "doc"))
                declared[name] = f.loader.construct_object(vm["default"]) if "default" in vm else _REQUIRED
            else:
                declared[name] = f.loader.construct_object(v)
    for name in given:
        if name not in declared:
            raise fail(f"{path}: unknown argument {name!r} (declared: {', '.join(declared) or 'none'})")
    for name, default in declared.items():
        value = given.get(name, default)
        if value is _REQUIRED:
            raise fail(f"{path}: argument {name!r} is required (give {name}:=VALUE)")
        f.args[name] = value
    if origin is not None:
        for key in ("bus", "clock", "shutdown", "ready_timeout_s"):
            if key in m:
                raise f.err(m[key], key, "allowed only in the top-level launch file")
    else:
        _globals(f, m, top)
    nodes: list[NodeSpec] = []
    if "include" in m:
        inc = m["include"]
        if not isinstance(inc, yaml.SequenceNode):
            raise f.err(inc, "include", "expected a list of files")
        for i, item in enumerate(inc.value):
            fld = f"include[{i}]"
            sub_args: dict = {}
            if isinstance(item, yaml.MappingNode):
                im = f.mapping(item, fld, ("file", "args"))
                if "file" not in im:
                    raise f.err(item, fld, "missing key 'file'")
                rel = f.typed(im["file"], f"{fld}.file", str, "a file path")
                if "args" in im:
                    sub_args = f.value(im["args"], f"{fld}.args")
                    if not isinstance(sub_args, dict):
                        raise f.err(im["args"], f"{fld}.args", "expected a mapping")
            else:
                rel = f.typed(item, fld, str, "a file path or {file, args}")
            target = (path.parent / rel).resolve()
            if target in stack or target == path:
                chain = " → ".join(p.name for p in (*stack, path, target))
                raise f.err(item, fld, f"include cycle: {chain}")
            nodes += _read(target, sub_args, (*stack, path), top, (f, item))[0]
    if "nodes" in m:
        nl = m["nodes"]
        if not isinstance(nl, yaml.SequenceNode):
            raise f.err(nl, "nodes", "expected a list of nodes")
        nodes += [_node(f, n, f"nodes[{i}]") for i, n in enumerate(nl.value)]
    return nodes, f.args


def _globals(f: _File, m: dict, spec: LaunchSpec) -> None:
    if "bus" in m:
        bm = f.mapping(m["bus"], "bus", ("transport", "host", "pub_port", "sub_port", "hwm"))
        if "transport" in bm:
            spec.transport = f.typed(bm["transport"], "bus.transport", str, "ipc or tcp")
            if spec.transport not in ("ipc", "tcp"):
                raise f.err(bm["transport"], "bus.transport", f"expected ipc or tcp, got {spec.transport!r}")
        if "host" in bm:
            spec.host = f.typed(bm["host"], "bus.host", str, "a host address")
        for key in ("pub_port", "sub_port"):
            if key in bm:
                setattr(spec, key, f.positive(bm[key], f"bus.{key}", int, "a port number"))
        if "hwm" in bm:
            spec.hwm = f.positive(bm["hwm"], "bus.hwm", int, "a message count >= 0")
    if "clock" in m:
        cm = f.mapping(m["clock"], "clock", ("mode", "tick_ns", "ticks", "follow"))
        if "mode" in cm:
            spec.clock_mode = f.typed(cm["mode"], "clock.mode", str, "wall or lockstep")
            if spec.clock_mode not in ("wall", "lockstep"):
                raise f.err(cm["mode"], "clock.mode", f"expected wall or lockstep, got {spec.clock_mode!r}")
        if "tick_ns" in cm:
            spec.tick_ns = f.positive(cm["tick_ns"], "clock.tick_ns", int, "an integer > 0 (ns)", False)
        if "ticks" in cm:
            spec.ticks = f.positive(cm["ticks"], "clock.ticks", int, "an integer >= 0")
        if "follow" in cm:
            spec.follow = f.typed(cm["follow"], "clock.follow", str, "a topic name (e.g. /bag/clock)")
            if spec.follow:
                try:
                    check_name(spec.follow)
                except TopicError as exc:
                    raise f.err(cm["follow"], "clock.follow", str(exc)) from None
    if "shutdown" in m:
        sm = f.mapping(m["shutdown"], "shutdown", ("sigint_timeout_s", "sigterm_timeout_s"))
        for key in ("sigint_timeout_s", "sigterm_timeout_s"):
            if key in sm:
                setattr(spec, key, f.positive(sm[key], f"shutdown.{key}", (int, float), "seconds >= 0"))
    if "ready_timeout_s" in m:
        spec.ready_timeout_s = f.positive(m["ready_timeout_s"], "ready_timeout_s", (int, float),
                                          "seconds > 0", False)


def load_launch(path: str | Path, overrides: dict[str, Any] | None = None) -> LaunchSpec:
    """Read and validate a launch file and its includes.

    Raises:
        LaunchError: anything wrong, with file, line, field and what was expected.
    """
    p = Path(path).resolve()
    spec = LaunchSpec(file=str(p), nodes=[], args={})
    nodes, args = _read(p, dict(overrides or {}), (), spec, None)
    seen: dict[str, NodeSpec] = {}
    for n in nodes:
        if n.name in seen:
            raise LaunchError(f"{n.where}: node name {n.name!r} is already used at {seen[n.name].where}")
        seen[n.name] = n
    if not nodes:
        raise LaunchError(f"{p}: no nodes to launch")
    spec.nodes, spec.args = nodes, args
    return spec
