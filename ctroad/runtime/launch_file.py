"""Launch files (YAML): load, substitute arguments, follow includes, validate.

Everything is checked before anything starts; each error names the file, line and
column, the field, and what was expected. Format::

    args:                      # declared arguments; override with name:=value
      rate_hz: 1000            # a default ...
      out: {doc: "sink file"}  # ... or none: then the argument is required ...
      queue_size: {default_from: ctroad.nodes.playback}   # ... or a node's declared one
                               # (module:parameter when the names differ;
                               # ctroad.runtime.launch_args)
      mode: {default: a, choices: [a, b]}   # ... and the values it may take
    include:
      - file: other.yaml       # relative to this file
        args: {rate_hz: $(arg rate_hz)}
        forward: true          # also pass it every argument of this file (and those given to
                               # this file that it does not declare itself)
        if: $(arg with_other)  # or unless: ... (true or false)
        ns: a0                 # its nodes in namespace a0: named a0/<name>, their topics
                               # /a0/... (all but the graph-wide ones: /rt/..., /avatars/...);
                               # several words ("a0 a1", or a list): one copy per namespace.
                               # $(ns) in the included file says which.
    bus: {transport: ipc}      # ipc (default) | tcp with host (127.0.0.1), pub_port, sub_port; hwm;
                               # a non-loopback host needs allow_remote: true and secret_file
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
        if: $(arg use_source)               # or unless: ... (true or false): start it or not;
                                            # or a comparison: $(arg mode) == b (or !=)

Only the top-level file may hold bus. clock, shutdown and ready_timeout_s may come
from an included file; the including file's own setting wins.

An argument given to a file that the file does not declare must be taken by one of its
forwarding includes, or it is an error. Every node's parameters are checked against
what its node class declares (:mod:`ctroad.runtime.parameters`) once the file is read;
an error that comes from an argument's value names the argument (``argument
queue_size:=0: ...``).
"""
from __future__ import annotations

import ipaddress
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ctroad.messages.topics import TopicError, check_name
from ctroad.runtime.bus_auth import SecretError, read_token
from ctroad.runtime.launch_args import Argument, Bound, bind, format_arguments, read_arguments
from ctroad.runtime.launch_nodes import check_node_parameters, condition, read_node
from ctroad.runtime.launch_spec import (NAME_RE, LaunchError, LaunchSpec, NodeSpec, RespawnSpec, SourceFile,
                                        parse_overrides)

__all__ = ["Argument", "LaunchError", "LaunchSpec", "NodeSpec", "RespawnSpec", "format_arguments",
           "launch_arguments", "load_launch", "parse_overrides"]

_TOP = ("args", "include", "nodes", "bus", "clock", "shutdown", "ready_timeout_s")


@dataclass
class _Read:
    """What reading one file gave: its nodes; the arguments it accepts (its own and,
    through forwarding includes, theirs) and those of them a forwarding include sets
    itself (argument -> why it cannot be given); and every argument value of the file
    and the files it forwards to (what a run was launched with)."""

    nodes: list[NodeSpec]
    accepts: dict[str, Argument]
    fixed: dict[str, str]
    effective: dict


def _read(path: Path, given: dict[str, Bound], forwarded: dict[str, Bound], stack: tuple[Path, ...],
          top: LaunchSpec, origin: tuple[SourceFile, yaml.Node] | None, namespace: str = "",
          listing: bool = False) -> _Read:
    """Read one file. `given`: arguments passed to it by name (value, top-level
    argument it came from); `forwarded`: arguments a forwarding include passes on,
    used where this file declares them; `namespace`: the one its nodes run in;
    `listing`: only its arguments are wanted (a required one may be missing)."""
    def fail(what: str) -> LaunchError:
        return origin[0].err(origin[1], "include", what) if origin else LaunchError(what)
    f, m = _open(path, namespace, fail)
    # Arguments first: every other field may use them.
    declared = read_arguments(f, m)
    bind(f, declared, given, forwarded, fail, top_level=origin is None, listing=listing)
    if "bus" in m and origin is not None:
        raise f.err(m["bus"], "bus", "allowed only in the top-level launch file")
    read = _Read([], dict(declared), {}, dict(f.args))
    # What a forwarding include gets: this file's arguments and whatever it was given
    # (or forwarded) without declaring it.
    passing = {**forwarded, **given, **{n: (f.args[n], f.origins[n]) for n in declared}}
    if "include" in m:
        inc = m["include"]
        if not isinstance(inc, yaml.SequenceNode):
            raise f.err(inc, "include", "expected a list of files")
        for i, item in enumerate(inc.value):
            _include(f, item, f"include[{i}]", path, stack, top, passing, read, listing)
    _check_given(path, given, declared, read, fail)
    # The file's own settings, after its includes': the including file's win.
    _globals(f, m, top)
    if "nodes" in m:
        nl = m["nodes"]
        if not isinstance(nl, yaml.SequenceNode):
            raise f.err(nl, "nodes", "expected a list of nodes")
        for i, n in enumerate(nl.value):
            spec = read_node(f, n, f"nodes[{i}]", top.skipped)
            if spec is not None:
                read.nodes.append(spec)
    return read


def _open(path: Path, namespace: str, fail) -> tuple[SourceFile, dict[str, yaml.Node]]:
    """The file, parsed: its reader and its top-level mapping."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise fail(f"cannot read launch file {path}: {exc.strerror}") from None
    f = SourceFile(path, text, namespace)
    try:
        root = f.loader.get_single_node()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f":{mark.line + 1}:{mark.column + 1}" if mark else ""
        raise LaunchError(f"{path}{at}: not valid YAML: {getattr(exc, 'problem', exc)}") from None
    if root is None:
        raise LaunchError(f"{path}: empty launch file (expected a mapping with 'nodes')")
    return f, f.mapping(root, "top level", _TOP)


def _include(f: SourceFile, item: yaml.Node, fld: str, path: Path, stack: tuple[Path, ...], top: LaunchSpec,
             passing: dict[str, Bound], read: _Read, listing: bool) -> None:
    """One entry of ``include``: its file read (once per namespace) into `read`."""
    sub_args: dict[str, Bound] = {}
    forward = False
    spaces = [f.namespace]
    if isinstance(item, yaml.MappingNode):
        im = f.mapping(item, fld, ("file", "args", "forward", "if", "unless", "ns"))
        if "file" not in im:
            raise f.err(item, fld, "missing key 'file'")
        rel = f.typed(im["file"], f"{fld}.file", str, "a file path")
        if "args" in im:
            if not isinstance(im["args"], yaml.MappingNode):
                raise f.err(im["args"], f"{fld}.args", "expected a mapping")
            for k, v in im["args"].value:
                if str(k.value) in sub_args:
                    raise f.err(k, f"{fld}.args", f"argument {k.value!r} given twice")
                sub_args[str(k.value)] = (f.value(v, f"{fld}.args.{k.value}"), f.origin(v))
        if "forward" in im:
            forward = f.typed(im["forward"], f"{fld}.forward", bool, "true or false")
        why = condition(f, im, fld)
        if why is not None:
            top.skipped.append(f"{rel} ({why})")
            return
        if "ns" in im:
            spaces = [f"{f.namespace}/{w}" if f.namespace else w for w in _namespaces(f, im["ns"], f"{fld}.ns")]
    else:
        rel = f.typed(item, fld, str, "a file path or {file, args, forward, if, unless}")
    target = (path.parent / rel).resolve()
    if target in stack or target == path:
        chain = " → ".join(p.name for p in (*stack, path, target))
        raise f.err(item, fld, f"include cycle: {chain}")
    sub_forwarded = {n: v for n, v in passing.items() if n not in sub_args} if forward else {}
    for space in spaces:
        sub = _read(target, sub_args, sub_forwarded, (*stack, path), top, (f, item), space, listing)
        read.nodes += sub.nodes
        if forward:
            for n, a in sub.accepts.items():
                read.accepts.setdefault(n, a)
            read.fixed.update(sub.fixed)
            read.fixed.update({n: f"{fld} sets {n}: {v[0]!r}" for n, v in sub_args.items()})
            for n, v in sub.effective.items():
                read.effective.setdefault(n, v)


def _check_given(path: Path, given: dict[str, Bound], declared: dict[str, Argument], read: _Read, fail) -> None:
    """Every argument given to a file is declared there or taken by a forwarding include."""
    for name in given:
        if name in declared:
            continue
        if name in read.fixed:
            raise fail(f"{path}: argument {name!r} cannot be given here: {read.fixed[name]}")
        if name not in read.accepts:
            passed_on = sorted(set(read.accepts) - set(declared))
            raise fail(f"{path}: unknown argument {name!r} (declared: {', '.join(declared) or 'none'}"
                       + (f"; taken by its includes: {', '.join(passed_on)}" if passed_on else "") + ")")


def _namespaces(f: SourceFile, node: yaml.Node, fld: str) -> list[str]:
    """An include's ``ns``: one name, several separated by spaces or commas, or a list."""
    v = f.value(node, fld)
    words = v if isinstance(v, list) else str(v).replace(",", " ").split() if isinstance(v, str) else None
    if not words or not all(isinstance(w, str) and NAME_RE.match(w) for w in words):
        raise f.err(node, fld, f"expected one or more names of letters, digits and '_', got {v!r}")
    if len(set(words)) != len(words):
        raise f.err(node, fld, f"a namespace is named twice in {v!r}")
    return words


def _globals(f: SourceFile, m: dict, spec: LaunchSpec) -> None:
    if "bus" in m:
        bm = f.mapping(m["bus"], "bus", ("transport", "host", "pub_port", "sub_port", "hwm", "allow_remote",
                                         "secret_file"))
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
        if "allow_remote" in bm:
            spec.allow_remote = f.typed(bm["allow_remote"], "bus.allow_remote", bool, "true or false")
        if "secret_file" in bm:
            rel = f.typed(bm["secret_file"], "bus.secret_file", str, "a file path")
            spec.secret_file = str((f.path.parent / Path(rel).expanduser()).resolve()) if rel else ""
            if spec.secret_file:
                try:
                    read_token(spec.secret_file)
                except SecretError as exc:
                    raise f.err(bm["secret_file"], "bus.secret_file", str(exc)) from None
        _check_remote(f, bm, spec)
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


def is_loopback(host: str) -> bool:
    """Whether `host` is reachable from this machine only (127.0.0.0/8, ::1, localhost)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False     # a name: it may resolve to anything, so it counts as remote


def _check_remote(f: SourceFile, bm: dict, spec: LaunchSpec) -> None:
    """A tcp bus that other machines can reach must say so and carry a shared secret."""
    if spec.transport != "tcp" or is_loopback(spec.host):
        return
    at = bm.get("host", bm.get("transport"))
    if not spec.allow_remote:
        raise f.err(at, "bus.host", f"{spec.host!r} is not a loopback address: a bus other machines can reach "
                    "needs allow_remote: true and a secret_file (CURVE; see docs/runtime.md)")
    if not spec.secret_file:
        raise f.err(at, "bus.secret_file", f"a bus on {spec.host!r} (allow_remote) needs a secret_file: "
                    "without one anyone who reaches the port can read and publish")


def load_launch(path: str | Path, overrides: dict[str, Any] | None = None, *,
                check_parameters: bool = True) -> LaunchSpec:
    """Read and validate a launch file and its includes, and (`check_parameters`) each
    node's parameters against its node class's declarations.

    Raises:
        LaunchError: anything wrong, with file, line, field and what was expected.
    """
    p = Path(path).resolve()
    spec = LaunchSpec(file=str(p), nodes=[], args={})
    given = {name: (value, name) for name, value in (overrides or {}).items()}
    read = _read(p, given, {}, (), spec, None)
    nodes = read.nodes
    seen: dict[str, NodeSpec] = {}
    for n in nodes:
        if n.name in seen:
            raise LaunchError(f"{n.where}: node name {n.name!r} is already used at {seen[n.name].where}")
        seen[n.name] = n
    if not nodes:
        raise LaunchError(f"{p}: no nodes to launch")
    spec.nodes, spec.args = nodes, read.effective
    if check_parameters:
        for n in nodes:
            check_node_parameters(n)
        spec.checked = True
    return spec


def launch_arguments(path: str | Path) -> dict[str, Argument]:
    """The arguments a launch file takes, its own and those its forwarding includes
    take (but not those an include sets itself), each with its default and doc.

    Raises:
        LaunchError: the file, or one it includes, is invalid.
    """
    p = Path(path).resolve()
    read = _read(p, {}, {}, (), LaunchSpec(file=str(p), nodes=[], args={}), None, listing=True)
    return {n: a for n, a in read.accepts.items() if n not in read.fixed}
