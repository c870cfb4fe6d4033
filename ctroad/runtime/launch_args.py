"""A launch file's arguments: declared, bound to values, and listed.

An argument is declared in a file's ``args:`` with a default (``rate_hz: 1000``), with
none (``out: {doc: "sink file"}``: required), or with the default a node declares for
the parameter it is passed to::

    queue_size: {default_from: ctroad.nodes.playback}            # its parameter of that name
    input: {default_from: "ctroad.nodes.input:mode", doc: ...}   # ... or of another name

so a node's default is written once, in its ``PARAMETERS``, and the launch file, the
node and ``ctroad launch FILE --show-args`` agree; without a ``doc`` the argument
takes the parameter's.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import yaml

from ctroad.runtime.launch_nodes import spelled
from ctroad.runtime.launch_spec import ENTRY_RE, NAME_RE, REQUIRED, LaunchError, SourceFile
from ctroad.runtime.parameters import REQUIRED as NO_DEFAULT
from ctroad.runtime.parameters import declared_parameters

#: What a launched value came from: (value, the top-level argument it came from or None).
Bound = tuple[Any, "str | None"]


@dataclass(frozen=True)
class Argument:
    """One declared argument: its default (REQUIRED: none), what it is, where the
    default is declared (``module:parameter``, or "" for the file itself) and the
    declaration's file:line."""

    name: str
    default: Any
    doc: str = ""
    default_from: str = ""
    where: str = ""
    choices: tuple = ()      # the values it may take (none: any)

    @property
    def required(self) -> bool:
        return self.default is REQUIRED


def read_arguments(f: SourceFile, m: dict[str, yaml.Node]) -> dict[str, Argument]:
    """The ``args:`` of a file (`m`: its top-level mapping), in order.

    Raises:
        LaunchError: a bad name, a name given twice, an unknown key, or a
            ``default_from`` naming no node module, no declared parameter or one
            without a default.
    """
    if "args" not in m:
        return {}
    am = m["args"]
    if not isinstance(am, yaml.MappingNode):
        raise f.err(am, "args", "expected a mapping name: default")
    declared: dict[str, Argument] = {}
    for k, v in am.value:
        name = k.value
        if not NAME_RE.match(str(name)):
            raise f.err(k, "args", f"bad argument name {name!r}")
        if name in declared:
            raise f.err(k, "args", f"argument {name!r} declared twice")
        declared[name] = _argument(f, name, v)
    return declared


def _argument(f: SourceFile, name: str, v: yaml.Node) -> Argument:
    where = f.where(v)
    if not isinstance(v, yaml.MappingNode):
        return Argument(name, f.loader.construct_object(v), where=where)
    vm = f.mapping(v, f"args.{name}", ("default", "doc", "default_from", "choices"))
    doc = f.typed(vm["doc"], f"args.{name}.doc", str, "a text") if "doc" in vm else ""
    choices = ()
    if "choices" in vm:
        allowed = f.loader.construct_object(vm["choices"], deep=True)
        if not isinstance(allowed, list) or not allowed:
            raise f.err(vm["choices"], f"args.{name}.choices", "expected a list of values")
        choices = tuple(allowed)
    if "default_from" not in vm:
        default = f.loader.construct_object(vm["default"]) if "default" in vm else REQUIRED
        return Argument(name, default, doc, where=where, choices=choices)
    fld = f"args.{name}.default_from"
    if "default" in vm:
        raise f.err(vm["default"], f"args.{name}", "give a default or default_from, not both")
    target = f.typed(vm["default_from"], fld, str, "a node module (module or module:parameter)")
    module, _, parameter = target.partition(":")
    if not ENTRY_RE.match(f"{module}:{parameter or name}"):
        raise f.err(vm["default_from"], fld, f"expected a node module, or module:parameter, got {target!r}")
    param = _declared(f, vm["default_from"], fld, module, parameter or name)
    return Argument(name, param.default, doc or param.doc, f"{module}:{param.name}", where, choices)


def _declared(f: SourceFile, node: yaml.Node, fld: str, module: str, parameter: str):
    try:
        declared = declared_parameters(module)
    except Exception as exc:  # missing, or it does not import: either way no declaration to read
        raise f.err(node, fld, f"module {module!r} cannot be imported ({type(exc).__name__}: {exc})") from None
    if declared is None:
        raise f.err(node, fld, f"module {module!r} declares no node parameters")
    if parameter not in declared:
        raise f.err(node, fld, f"node {module} declares no parameter {parameter!r} "
                               f"(its parameters: {', '.join(p.name for p in declared)})")
    param = declared[parameter]
    if param.default is NO_DEFAULT:
        raise f.err(node, fld, f"parameter {parameter!r} of {module} has no default (it is required): "
                               "declare the argument without one")
    return param


def bind(f: SourceFile, declared: dict[str, Argument], given: dict[str, Bound], forwarded: dict[str, Bound],
         fail: Callable[[str], LaunchError], top_level: bool, listing: bool = False) -> None:
    """Each declared argument's value into `f`: given by name, else forwarded by an
    including file, else its default (a top-level default counts as the user's).
    `listing`: a required argument left out takes "" (the arguments are being listed,
    nothing is launched).

    Raises:
        LaunchError: a required argument that no one gave (made by `fail`, which names
            the include that read the file).
    """
    for name, arg in declared.items():
        if name in given:
            value, origin = given[name]
        elif name in forwarded:
            value, origin = forwarded[name]
        else:
            value, origin = arg.default, (name if top_level else None)
        if value is REQUIRED:
            if not listing:
                raise fail(f"{f.path}: argument {name!r} is required (give {name}:=VALUE)")
            value = ""
        if arg.choices and spelled(value) not in {spelled(c) for c in arg.choices}:
            raise fail(f"{f.path}: argument {name}:={value!r}: expected one of "
                       + ", ".join(_text(c) for c in arg.choices))
        f.args[name], f.origins[name] = value, origin


def format_arguments(arguments: dict[str, Argument]) -> str:
    """One line an argument: ``name:=default``, the values it may take, where the
    default is declared, and what it is."""
    lines = []
    width = max((len(a.name) for a in arguments.values()), default=0)
    for a in arguments.values():
        default = "(required)" if a.required else f":={_text(a.default)}"
        if a.choices:
            default += f"  (one of {', '.join(_text(c) for c in a.choices)})"
        source = f"  [default of {a.default_from}]" if a.default_from else ""
        lines.append(f"  {a.name:<{width}} {default}{source}" + (f"\n  {'':<{width}}   {a.doc}" if a.doc else ""))
    return "\n".join(lines)


def _text(value: Any) -> str:
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, str):
        return repr(value) if not value or " " in value else value
    return str(value)
