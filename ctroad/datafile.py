"""Loading and validating the project's YAML data files (skeleton, clips, scenes).

Every error names the file, the line, the field (as a dotted path) and what was
expected, so a user can fix a hand-written file without reading code::

    scenes/scene_a.yaml:14: obstacles[2].size: expected a list of 3 positive numbers, got [0.2, -1, 0.3]
"""
from __future__ import annotations

import math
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


#: libyaml's parser where PyYAML was built with it (5-10x faster; the same nodes and
#: marks, so the same lines in errors).
_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


class Document:
    """A parsed YAML file plus the line of every node, for error messages."""

    def __init__(self, file: str | Path, data: Any, lines: dict[FieldPath, int]):
        self.file = Path(file)
        self.data = data
        self._lines = lines

    @classmethod
    def load(cls, file: str | Path) -> "Document":
        """Raises DataFileError when the file is missing or is not valid YAML."""
        path = Path(file)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise DataFileError(path, "", f"cannot read file ({exc.strerror})") from None
        try:
            node = yaml.compose(text, Loader=_LOADER)
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            line = mark.line + 1 if mark else None
            raise DataFileError(path, "", f"not valid YAML ({getattr(exc, 'problem', exc)})", line) from None
        lines: dict[FieldPath, int] = {}
        try:
            data = _construct(node, (), lines) if node is not None else None
        except _Duplicate as d:
            raise DataFileError(path, _format_path(d.path), f"key {d.key!r} given twice (first on line "
                                f"{d.first}): YAML would keep only the last one", d.line) from None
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


def _construct(node: yaml.Node, path: FieldPath, lines: dict[FieldPath, int]) -> Any:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out = {}
        first: dict[Any, int] = {}
        for key_node, value_node in node.value:
            key = _scalar(key_node)
            line = key_node.start_mark.line + 1
            try:
                seen = key in first
            except TypeError:   # an unhashable key (a list): YAML cannot map it either
                seen = False
            if seen:
                raise _Duplicate(path + (key,), key, line, first[key])
            first[key] = line
            out[key] = _construct(value_node, path + (key,), lines)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_construct(child, path + (i,), lines) for i, child in enumerate(node.value)]
    return _scalar(node)


def _scalar(node: yaml.Node) -> Any:
    loader = yaml.SafeLoader("")
    try:
        return loader.construct_object(node, deep=True)
    finally:
        loader.dispose()
