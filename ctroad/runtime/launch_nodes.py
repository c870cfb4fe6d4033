"""A launch file's node entries: read, conditioned (if / unless), and their
parameters checked against what each node class declares."""
from __future__ import annotations

import ast
import importlib.util
import json
import re
from pathlib import Path

import yaml

from ctroad.messages.topics import TopicError, check_name
from ctroad.runtime.launch_spec import (ARG_RE, ENTRY_RE, NAME_RE, RESERVED_NAMES, LaunchError, NodeSpec,
                                        RespawnSpec, SourceFile)
from ctroad.runtime.parameters import ParameterError, declared_parameters


def check_module(f: SourceFile, node: yaml.Node, fld: str, module: str, func: str | None) -> None:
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


#: A condition that compares an argument with a word: ``$(arg viewer) == foxglove``.
_COMPARISON = re.compile(r"(.*?)\s*(==|!=)\s*(.*)")


def spelled(value) -> str:
    """How a condition or a choice compares a value: as written, case aside (an argument
    given as ``true`` is the YAML boolean, substituted into text as ``True``)."""
    return str(value).strip().lower()


def condition(f: SourceFile, m: dict[str, yaml.Node], fld: str) -> str | None:
    """Why the entry with `if` / `unless` keys in `m` is left out, or None (it is kept).
    A condition is true or false, or compares two words (``A == B``, ``A != B``)."""
    for key, keep_when in (("if", True), ("unless", False)):
        if key in m:
            value = f.value(m[key], f"{fld}.{key}")
            compared = _COMPARISON.fullmatch(value.strip()) if isinstance(value, str) else None
            if compared:
                value = (spelled(compared.group(1)) == spelled(compared.group(3))) == (compared.group(2) == "==")
            elif isinstance(value, str) and value.lower() in ("true", "false"):
                value = value.lower() == "true"
            if not isinstance(value, bool):
                raise f.err(m[key], f"{fld}.{key}", f"expected true, false or a comparison (A == B, A != B), "
                                                    f"got {value!r}")
            if value != keep_when:
                raw = str(m[key].value).strip()
                whole = ARG_RE.fullmatch(raw)
                return f"{key}: {whole.group(1) if whole else raw} is {str(value).lower()}"
    return None


def read_node(f: SourceFile, node: yaml.Node, fld: str, skipped: list) -> NodeSpec | None:
    keys = ("name", "module", "entry_point", "params", "remap", "env", "respawn", "required", "joins_bus", "argv",
            "if", "unless")
    m = f.mapping(node, fld, keys)
    if "name" not in m:
        raise f.err(node, fld, "missing key 'name'")
    name = f.typed(m["name"], f"{fld}.name", str, "a node name")
    if not NAME_RE.match(name):
        raise f.err(m["name"], f"{fld}.name", f"expected letters, digits and '_', got {name!r}")
    if name in RESERVED_NAMES:
        raise f.err(m["name"], f"{fld}.name", f"{name!r} is reserved (the launcher's own output)")
    why = condition(f, m, fld)
    if why is not None:
        skipped.append(f"{f.namespace}/{name} ({why})" if f.namespace else f"{name} ({why})")
        return None
    spec = NodeSpec(name=f"{f.namespace}/{name}" if f.namespace else name, where=f.where(node),
                    namespace=f.namespace)
    if ("module" in m) == ("entry_point" in m):
        raise f.err(node, fld, f"node {name}: give exactly one of 'module' or 'entry_point'")
    if "module" in m:
        spec.module = f.typed(m["module"], f"{fld}.module", str, "a module name")
        check_module(f, m["module"], f"{fld}.module", spec.module, None)
    else:
        ep = f.typed(m["entry_point"], f"{fld}.entry_point", str, "module:function")
        if not ENTRY_RE.match(ep):
            raise f.err(m["entry_point"], f"{fld}.entry_point", f"expected module:function, got {ep!r}")
        mod, _, func = ep.partition(":")
        check_module(f, m["entry_point"], f"{fld}.entry_point", mod, func)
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
        if isinstance(m["params"], yaml.MappingNode):
            for k, v in m["params"].value:
                arg = f.origin(v)
                if arg is not None:
                    spec.param_args[k.value] = arg
                spec.param_where[k.value] = f"{f.path}:{v.start_mark.line + 1}:{v.start_mark.column + 1}"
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


def check_node_parameters(n: NodeSpec) -> None:
    """The node's parameters against what its node class declares (if it declares them).

    Raises:
        LaunchError: naming the argument the bad value came from, when it came from one."""
    if n.module is None:
        return
    try:
        declared = declared_parameters(n.module)
    except Exception as exc:  # the module is there (checked) but does not import
        raise LaunchError(f"{n.where}: node {n.name}: module {n.module!r} cannot be imported: "
                          f"{type(exc).__name__}: {exc}") from None
    if declared is None:
        return
    try:
        declared.resolve(n.params)
    except ParameterError as exc:
        arg = n.param_args.get(exc.name)
        where = n.param_where.get(exc.name, n.where)
        if arg is not None and not (exc.missing or exc.unknown):
            raise LaunchError(f"argument {arg}:={exc.value!r}: {exc.detail} "
                              f"(node {n.name}, parameter {exc.name}; {where})") from None
        raise LaunchError(f"{where}: node {n.name}: {exc}") from None
