"""Loading and validating the project's YAML data files (skeleton, clips, scenes).

Every error names the file, the line, the field (as a dotted path) and what was
expected, so a user can fix a hand-written file without reading code::

    scenes/scene_a.yaml:14: obstacles[2].size: expected a list of 3 positive numbers, got [0.2, -1, 0.3]

A file is read within limits, each refused at once with the file and the limit named
(:class:`Limits`): a regular file only (a FIFO or a device would block or never end),
at most `max_bytes`, and at most `max_nodes` YAML nodes counted with every alias
expanded, counted while the file is parsed, so an alias bomb ("billion laughs") is
refused before it is expanded.
"""
from __future__ import annotations

import math
import os
import stat
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterable, Sequence

import yaml

from ctroad import CtroadError

FieldPath = tuple  # of str | int


class DataFileError(CtroadError):
    """A data file is missing, unreadable, or has a field with a bad value."""

    def __init__(self, file: str | Path, field: str, message: str, line: int | None = None):
        self.file = str(file)
        self.field = field
        self.message = message
        self.line = line
        where = f"{self.file}:{line}" if line else self.file
        super().__init__(f"{where}: {field}: {message}" if field else f"{where}: {message}")

    def __reduce__(self):
        # Its own arguments, not the formatted text: so it survives pickling (a
        # process pool's worker sends its error back this way).
        return (type(self), (self.file, self.field, self.message, self.line))


class _Duplicate(Exception):
    def __init__(self, path: FieldPath, key: Any, line: int, first: int) -> None:
        self.path, self.key, self.line, self.first = path, key, line, first


def _format_path(path: FieldPath) -> str:
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


#: libyaml's parser where PyYAML was built with it (5-10x faster; the same events and
#: marks, so the same lines in errors).
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: Bounds of any data file, far above the project's own (its largest YAML file is 6 KB).
DEFAULT_MAX_BYTES = 16 * 1024 * 1024
DEFAULT_MAX_NODES = 1_000_000


@dataclass(frozen=True)
class Limits:
    """What one data file may be: `max_bytes` long, `max_nodes` YAML nodes (mappings,
    sequences and scalars, every alias counted as what it stands for); `what` names
    the kind of file in errors ("a scene file")."""

    max_bytes: int = DEFAULT_MAX_BYTES
    max_nodes: int = DEFAULT_MAX_NODES
    what: str = "a data file"


def _kind_of(mode: int) -> str:
    for test, name in ((stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder")):
        if test(mode):
            return name
    return "not a regular file"


def read_limited_bytes(path: Path, limits: Limits) -> bytes:
    """The bytes of `path`, a regular file of at most `limits.max_bytes` bytes.

    Raises:
        DataFileError: missing or unreadable, not a regular file (checked without
            waiting on it: a FIFO is refused at once), or too large.
    """
    try:
        # O_NONBLOCK: opening a FIFO must not wait for a writer; the descriptor's own
        # stat then says what was opened (no race with a name that changes meanwhile).
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise DataFileError(path, "", f"cannot read file ({exc.strerror})") from None
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise DataFileError(path, "", f"{_kind_of(st.st_mode)}: {limits.what} must be a regular file")
        too_large = f"larger than the limit of {limits.max_bytes} bytes for {limits.what}"
        if st.st_size > limits.max_bytes:
            raise DataFileError(path, "", f"{st.st_size} bytes, {too_large}")
        try:
            data = f.read(limits.max_bytes + 1)   # the file may have grown since fstat
        except OSError as exc:
            raise DataFileError(path, "", f"cannot read file ({exc.strerror})") from None
    if len(data) > limits.max_bytes:
        raise DataFileError(path, "", f"more than {limits.max_bytes} bytes, {too_large}")
    return data


def read_limited(path: Path, limits: Limits) -> str:
    """The text of `path`, a regular file of at most `limits.max_bytes` bytes, UTF-8.

    Raises:
        DataFileError: as :func:`read_limited_bytes`, or not UTF-8.
    """
    data = read_limited_bytes(path, limits)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise DataFileError(path, "", f"not UTF-8 text (byte {exc.start})") from None


class Document:
    """A parsed YAML file plus the line of every node, for error messages."""

    def __init__(self, file: str | Path, data: Any, lines: dict[FieldPath, int]):
        self.file = Path(file)
        self.data = data
        self._lines = lines

    @classmethod
    def load(cls, file: str | Path, limits: Limits = Limits()) -> "Document":
        """Raises DataFileError when the file is missing, not a regular file, beyond
        one of `limits`, or not valid YAML (or holds a key twice)."""
        path = Path(file)
        text = read_limited(path, limits)
        try:
            data, lines = _Composer(limits).compose(yaml.parse(text, Loader=_LOADER))
        except _TooManyNodes as exc:
            raise DataFileError(path, "", f"more than {limits.max_nodes} YAML nodes (every alias counted as what it "
                                f"stands for): the limit for {limits.what}", exc.line) from None
        except _Duplicate as d:
            raise DataFileError(path, _format_path(d.path), f"key {d.key!r} given twice (first on line "
                                f"{d.first}): YAML would keep only the last one", d.line) from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = mark.line + 1 if mark else None
            raise DataFileError(path, "", f"not valid YAML ({getattr(exc, 'problem', exc)})", line) from None
        return cls(path, data, lines)

    def line(self, path: FieldPath) -> int | None:
        while path:
            if path in self._lines:
                return self._lines[path]
            path = path[:-1]
        return self._lines.get(())

    def error(self, path: FieldPath, message: str) -> DataFileError:
        return DataFileError(self.file, _format_path(path), message, self.line(path))

    # -- typed accessors -------------------------------------------------------------
    def get(self, path: FieldPath) -> Any:
        value = self.data
        for part in path:
            value = value[part]
        return value

    def mapping(self, path: FieldPath, keys: Iterable[str], required: Iterable[str] = ()) -> dict:
        """The mapping at `path`; rejects unknown keys and missing required ones."""
        value = self.get(path) if path else self.data
        if not isinstance(value, dict):
            raise self.error(path, f"expected a mapping, got {_show(value)}")
        allowed = set(keys)
        for key in value:
            if key not in allowed:
                raise self.error(path + (key,), f"unknown field; expected one of {', '.join(sorted(allowed))}")
        for key in required:
            if key not in value:
                raise self.error(path, f"missing required field '{key}'")
        return value

    def number(self, path: FieldPath, *, positive: bool = False, minimum: float | None = None,
               maximum: float | None = None) -> float:
        value = self.get(path)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise self.error(path, f"expected a number, got {_show(value)}")
        if positive and value <= 0:
            raise self.error(path, f"expected a positive number, got {_show(value)}")
        if minimum is not None and value < minimum:
            raise self.error(path, f"expected a number >= {minimum}, got {_show(value)}")
        if maximum is not None and value > maximum:
            raise self.error(path, f"expected a number <= {maximum}, got {_show(value)}")
        return float(value)

    def integer(self, path: FieldPath, *, minimum: int | None = None) -> int:
        value = self.get(path)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(path, f"expected an integer, got {_show(value)}")
        if minimum is not None and value < minimum:
            raise self.error(path, f"expected an integer >= {minimum}, got {_show(value)}")
        return value

    def string(self, path: FieldPath, choices: Sequence[str] | None = None) -> str:
        value = self.get(path)
        if not isinstance(value, str) or not value:
            raise self.error(path, f"expected a non-empty string, got {_show(value)}")
        if choices is not None and value not in choices:
            raise self.error(path, f"expected one of {', '.join(choices)}, got {_show(value)}")
        return value

    def vector(self, path: FieldPath, length: int, *, positive: bool = False) -> list[float]:
        value = self.get(path)
        what = f"a list of {length} {'positive ' if positive else ''}numbers"
        if not isinstance(value, list) or len(value) != length or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
        ):
            raise self.error(path, f"expected {what}, got {_show(value)}")
        if positive and any(v <= 0 for v in value):
            raise self.error(path, f"expected {what}, got {_show(value)}")
        return [float(v) for v in value]

    def sequence(self, path: FieldPath, *, min_length: int = 0) -> list:
        value = self.get(path)
        if not isinstance(value, list) or len(value) < min_length:
            raise self.error(path, f"expected a list of at least {min_length} item(s), got {_show(value)}")
        return value

    def file_field(self, path: FieldPath, *, needs: str = "it") -> Path:
        """A field naming another file: relative to this file, absolute, or
        ``pybullet_data:...`` inside the pybullet package's data (DeepMimic's clips and
        humanoid; `needs` says what that file is, for the error when pybullet is missing).
        Raises DataFileError when the file is not there."""
        text = self.string(path)
        if text.startswith("pybullet_data:"):
            try:
                import pybullet_data
            except ImportError:
                raise self.error(path, f"needs the pybullet package, which ships {needs} "
                                       "(pip install 'ctroad[capture]')") from None
            file = Path(pybullet_data.getDataPath()) / text.split(":", 1)[1]
        else:
            file = Path(text) if Path(text).is_absolute() else self.file.parent / text
        if not file.is_file():
            raise self.error(path, f"no such file: {file}")
        return file


def bundled_or_file(folder: str, name: str) -> Path:
    """A name of a file bundled in scenes/<folder> (``deepmimic``) or a file's path -> the file."""
    import ctroad.scenes

    if "/" in name or name.endswith((".yaml", ".yml")):
        return Path(name)
    return Path(ctroad.scenes.__file__).parent / folder / f"{name}.yaml"


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


class _TooManyNodes(Exception):
    def __init__(self, line: int) -> None:
        self.line = line


class _Open:
    """A mapping or sequence being composed: its value, where it is, its first node's
    count (for an anchor's size), and for a mapping the key waiting for its value."""

    __slots__ = ("value", "path", "start", "anchor", "key", "has_key", "first")

    def __init__(self, value, path: FieldPath, start: int, anchor: str | None) -> None:
        self.value, self.path, self.start, self.anchor = value, path, start, anchor
        self.key, self.has_key, self.first = None, False, {}


class _Composer:
    """Plain Python values (and the line of every field) from a YAML event stream, as
    PyYAML's safe loader would build them (an alias is its anchor's very value),
    counting nodes as it goes: an alias counts as many nodes as what it stands for,
    so a file whose expansion passes `limits.max_nodes` is refused at that alias,
    nothing expanded. Collection tags are ignored; a mapping key given twice is
    refused."""

    def __init__(self, limits: Limits) -> None:
        self.limit = limits.max_nodes
        self.count = 0
        self.lines: dict[FieldPath, int] = {}
        self.anchors: dict[str, tuple[Any, int]] = {}   # anchor -> (value, its nodes)
        self.loader = yaml.SafeLoader("")               # for its resolver and scalar constructors

    def compose(self, events) -> tuple[Any, dict[FieldPath, int]]:
        stack: list[_Open] = []
        root: list[Any] = []
        documents = 0
        try:
            for ev in events:
                if isinstance(ev, yaml.DocumentStartEvent):
                    documents += 1
                    if documents > 1:
                        raise yaml.composer.ComposerError("expected a single document in the stream", None,
                                                          "but found another document", ev.start_mark)
                    continue
                if isinstance(ev, (yaml.StreamStartEvent, yaml.StreamEndEvent, yaml.DocumentEndEvent)):
                    continue
                line = ev.start_mark.line + 1
                if isinstance(ev, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                    self._add(1, line)
                    path = self._place(stack, line)
                    value = {} if isinstance(ev, yaml.MappingStartEvent) else []
                    stack.append(_Open(value, path, self.count - 1, ev.anchor))
                    continue
                if isinstance(ev, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                    done = stack.pop()
                    if done.anchor is not None:
                        self.anchors[done.anchor] = (done.value, self.count - done.start)
                    self._attach(stack, root, done.value, line, done.path)
                    continue
                if isinstance(ev, yaml.AliasEvent):
                    if ev.anchor not in self.anchors:
                        raise yaml.composer.ComposerError(None, None, f"found undefined alias {ev.anchor!r}",
                                                          ev.start_mark)
                    value, nodes = self.anchors[ev.anchor]
                    self._add(nodes, line)
                else:   # a scalar
                    self._add(1, line)
                    value = self._scalar(ev)
                    if ev.anchor is not None:
                        self.anchors[ev.anchor] = (value, 1)
                path = self._place(stack, line)
                self._attach(stack, root, value, line, path)
        finally:
            self.loader.dispose()
        return (root[0] if root else None), self.lines

    def _add(self, nodes: int, line: int) -> None:
        self.count += nodes
        if self.count > self.limit:
            raise _TooManyNodes(line)

    def _scalar(self, ev: yaml.ScalarEvent) -> Any:
        loader = self.loader
        tag = ev.tag if ev.tag not in (None, "!") else loader.resolve(yaml.ScalarNode, ev.value, ev.implicit)
        node = yaml.ScalarNode(tag, ev.value, ev.start_mark, ev.end_mark, ev.style)
        constructor = loader.yaml_constructors.get(tag)
        if constructor is None:   # an unknown tag (!!python/object...): the safe loader's error
            return loader.construct_undefined(node)
        return constructor(loader, node)

    def _place(self, stack: list[_Open], line: int) -> FieldPath:
        """The path of the node that starts now, at `line` (its line recorded if it
        is a value; a mapping key has no path of its own)."""
        if not stack:
            path: FieldPath = ()
        else:
            top = stack[-1]
            if isinstance(top.value, list):
                path = top.path + (len(top.value),)
            elif top.has_key:
                path = top.path + (top.key,)
            else:
                return top.path   # a key
        self.lines[path] = line
        return path

    def _attach(self, stack: list[_Open], root: list, value: Any, line: int, path: FieldPath) -> None:
        if not stack:
            root.append(value)
            return
        top = stack[-1]
        if isinstance(top.value, list):
            top.value.append(value)
        elif not top.has_key:
            try:
                seen = value in top.first
            except TypeError:   # an unhashable key (a list): YAML cannot map it either
                raise yaml.constructor.ConstructorError("while constructing a mapping", None,
                                                        "found an unhashable key", None) from None
            if seen:
                raise _Duplicate(top.path + (value,), value, line, top.first[value])
            top.first[value] = line
            top.key, top.has_key = value, True
        else:
            top.value[top.key] = value
            top.has_key = False
