"""Node parameters, declared once next to the node that reads them.

A node class lists what it reads::

    class Playback(Node):
        PARAMETERS = Parameters(
            Param("queue_size", 5, ge=1, doc="key-frame queue size |Q|"),
            Param("clock_check", "wall", choices=("wall", "lockstep")),
            Param("scene", doc="A-D or a scene file", check=load_scene))   # no default: required

Each value is checked by type (from the default, or ``kind``), range, choices and an
optional ``check`` callable (which raises ``ValueError("expected ...")``). The node
checks its values at setup, and the launcher checks every node of a launch file the
same way before it starts any process (``ctroad launch`` and ``--check``): a bad
value is an error naming the parameter, the value and what was expected.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Iterator, Mapping

from ctroad import CtroadError

REQUIRED: Any = object()


class ParameterError(CtroadError):
    """A node parameter is missing, unknown, or has a bad value.

    Attributes: name, value, and `detail`: what was expected ("expected an integer
    >= 1"), or why the value was refused; `missing` / `unknown` for those cases."""

    def __init__(self, name: str, value: Any, detail: str, *, missing: bool = False, unknown: bool = False):
        self.name, self.value, self.detail = name, value, detail
        self.missing, self.unknown = missing, unknown
        if missing:
            text = f"parameter {name!r} is required ({detail})"
        elif unknown:
            text = f"unknown parameter {name!r} (declared: {detail})"
        elif detail.startswith("expected "):
            text = f"parameter {name}: {detail}, got {value!r}"
        else:
            text = f"parameter {name}: {detail}"
        super().__init__(text)


_KIND_LABEL = {int: "an integer", float: "a number", str: "a string", bool: "true or false",
               list: "a list", dict: "a mapping"}


@dataclass(frozen=True)
class Param:
    """One declared parameter. `kind` defaults to the default's type; a float accepts
    an integer; numbers must be finite."""

    name: str
    default: Any = REQUIRED
    doc: str = ""
    kind: type | None = None
    choices: tuple | None = None
    gt: float | None = None
    ge: float | None = None
    le: float | None = None
    check: Callable[[Any], Any] | None = None

    @property
    def type(self) -> type:
        if self.kind is not None:
            return self.kind
        if self.default is REQUIRED or self.default is None:
            return str
        return type(self.default)

    def expected(self) -> str:
        """What a good value is, in words."""
        if self.choices is not None:
            return "one of " + ", ".join(map(str, self.choices))
        label = _KIND_LABEL.get(self.type, self.type.__name__)
        bounds = [f"> {self.gt:g}" if self.gt is not None else "", f">= {self.ge:g}" if self.ge is not None else "",
                  f"<= {self.le:g}" if self.le is not None else ""]
        bounds = [b for b in bounds if b]
        return f"{label} {' and '.join(bounds)}" if bounds else label

    def validate(self, value: Any, checks: bool = True) -> Any:
        """The value, normalised (an int given for a float becomes a float); `checks`:
        run `check` too (False: it passed already, in the launcher).

        Raises:
            ParameterError: wrong type, out of range, not a choice, or refused by `check`.
        """
        t = self.type
        ok = type(value) is t or (t is float and type(value) is int)
        if ok and t in (int, float):
            value = t(value)
            ok = math.isfinite(value) and (self.gt is None or value > self.gt) and (
                self.ge is None or value >= self.ge) and (self.le is None or value <= self.le)
        if ok and self.choices is not None:
            ok = value in self.choices
        if not ok:
            raise ParameterError(self.name, value, f"expected {self.expected()}")
        if self.check is not None and checks:
            try:
                self.check(value)
            except (ValueError, CtroadError) as exc:
                raise ParameterError(self.name, value, str(exc)) from None
        return value


class Parameters:
    """A node's declared parameters. `rules` check several values together: each is
    called with the resolved values and raises ParameterError (a rule marked
    ``builds = True``, which builds things as a `check` does, runs where checks run)."""

    def __init__(self, *params: Param, rules: Iterable[Callable[[dict], None]] = ()) -> None:
        self._params = {p.name: p for p in params}
        if len(self._params) != len(params):
            raise ValueError("a parameter is declared twice")
        self.rules = tuple(rules)

    def __iter__(self) -> Iterator[Param]:
        return iter(self._params.values())

    def __contains__(self, name: str) -> bool:
        return name in self._params

    def __getitem__(self, name: str) -> Param:
        return self._params[name]

    def resolve(self, given: Mapping[str, Any], checks: bool = True) -> dict[str, Any]:
        """Every declared parameter's value: given (validated) or its default.
        `checks`: run each parameter's `check` (False: they passed in the launcher,
        which checked every node's parameters before it started any).

        Raises:
            ParameterError: an unknown name, a missing required one, a bad value, or
                a rule that refuses the combination.
        """
        for name in given:
            if name not in self._params:
                raise ParameterError(name, given[name], ", ".join(self._params) or "none", unknown=True)
        out: dict[str, Any] = {}
        for name, p in self._params.items():
            if name in given:
                out[name] = p.validate(given[name], checks)
            elif p.default is REQUIRED:
                raise ParameterError(name, None, p.doc or p.expected(), missing=True)
            else:
                out[name] = p.default
        for rule in self.rules:
            if checks or not getattr(rule, "builds", False):   # one that builds things is a check too
                rule(out)
        return out


def declared_parameters(module_name: str) -> Parameters | None:
    """The parameters declared by the node class of a node module (the one class
    defined in it whose PARAMETERS are a :class:`Parameters`), or None when it
    declares none."""
    module = importlib.import_module(module_name)
    found = [obj for obj in vars(module).values()
             if isinstance(obj, type) and obj.__module__ == module.__name__
             and isinstance(getattr(obj, "PARAMETERS", None), Parameters)]
    return found[0].PARAMETERS if len(found) == 1 else None
