"""JSON Schemas built from message dataclasses, and messages turned into JSON values.

Two forms of the same type, each describing exactly what a generic tool holds:

* **wire** (:func:`wire_schema`), the schema of a recorded ``msgpack`` channel: the
  whole body as plain ``msgpack.unpackb`` gives it, the codec's envelope
  ``[type_name, version, {fields}]``; an array is the map ``{"dtype", "shape",
  "data"}`` (``data`` is msgpack bin, which JSON Schema has no type for), a nested
  message its own envelope. So ``jsonschema.validate(msgpack.unpackb(data), schema)``
  accepts every message a recorder wrote.
* **json** (:func:`json_schema`), for ``ctroad bag export --json``: the fields object
  as JSON; arrays are nested lists of numbers, bytes base64 strings, and non-finite
  floats (NaN, ±inf), which JSON cannot spell, become null.

Both carry the fields' value constraints (ranges, choices, lengths, array dtype and
shape) where JSON Schema can say them.
"""
from __future__ import annotations

import base64
import dataclasses
import json
import math
import types
import typing
from typing import Any

import numpy as np

from ctroad.messages.codec import Message
from ctroad.messages.constraints import constraints_of

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"
WIRE, JSON = "wire", "json"


def _merge(base: dict, extra: dict) -> dict:
    out = dict(base)
    for k, v in extra.items():
        if k == "properties" and "properties" in out:
            props = dict(out["properties"])
            for name, sub in v.items():
                props[name] = _merge(props.get(name, {}), sub)
            out["properties"] = props
        else:
            out[k] = v
    return out


def _array_schema(form: str) -> dict:
    if form == JSON:
        return {"type": "array", "description": "numpy array as nested lists (C order)"}
    return {"type": "object", "description": "numpy array: dtype string, shape, the bytes in C order",
            "properties": {"dtype": {"type": "string"},
                           "shape": {"type": "array", "items": {"type": "integer", "minimum": 0}},
                           "data": {"description": "msgpack bin: dtype.itemsize * prod(shape) bytes"}},
            "required": ["dtype", "shape", "data"], "additionalProperties": False}


def _type_schema(tp: Any, defs: dict[str, dict], form: str) -> dict:
    """JSON Schema of one field annotation; nested messages go into `defs` once."""
    if tp is Any:
        return {}
    if typing.get_origin(tp) is typing.Annotated:
        out = _type_schema(typing.get_args(tp)[0], defs, form)
        for c in constraints_of(tp.__metadata__):
            out = _merge(out, c.schema(form))
        return out
    if tp is type(None):
        return {"type": "null"}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        if form == JSON:
            return {"type": ["number", "null"], "description": "null stands for NaN or ±inf"}
        return {"type": "number"}
    if tp is str:
        return {"type": "string"}
    if tp is bytes:
        if form == JSON:
            return {"type": "string", "contentEncoding": "base64"}
        return {"description": "msgpack bin (bytes)"}
    if tp is np.ndarray:
        return _array_schema(form)
    if isinstance(tp, type) and issubclass(tp, Message):
        if tp.TYPE_NAME not in defs:
            defs[tp.TYPE_NAME] = {}            # placeholder first: recursive types terminate
            defs[tp.TYPE_NAME] = _object_schema(tp, defs, form) if form == JSON else _envelope(tp, defs)
        # A JSON Pointer spells "/" inside a name as "~1" (RFC 6901).
        return {"$ref": "#/$defs/" + tp.TYPE_NAME.replace("~", "~0").replace("/", "~1")}
    if tp in (list, tuple):
        return {"type": "array"}
    if tp is dict:
        return {"type": "object"}
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [_type_schema(a, defs, form) for a in args]}
    if origin is list:
        return {"type": "array", "items": _type_schema(args[0], defs, form) if args else {}}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _type_schema(args[0], defs, form)}
        return {"type": "array", "prefixItems": [_type_schema(a, defs, form) for a in args],
                "minItems": len(args), "maxItems": len(args)}
    if origin is dict:
        # JSON object keys are strings: non-string keys are written with str().
        return {"type": "object", "additionalProperties": _type_schema(args[1], defs, form) if args else {}}
    return {}


def _object_schema(cls: type[Message], defs: dict[str, dict], form: str) -> dict:
    hints = typing.get_type_hints(cls, include_extras=True)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    props = {f.name: _type_schema(hints[f.name], defs, form) for f in fields}
    if form == WIRE:   # the codec always writes every field
        required = [f.name for f in fields]
    else:
        required = [f.name for f in fields
                    if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    return {"type": "object", "title": cls.TYPE_NAME, "properties": props, "required": required,
            "additionalProperties": False}


def _envelope(cls: type[Message], defs: dict[str, dict]) -> dict:
    return {"type": "array", "title": cls.TYPE_NAME,
            "prefixItems": [{"const": cls.TYPE_NAME}, {"const": cls.VERSION}, _object_schema(cls, defs, WIRE)],
            "minItems": 3, "maxItems": 3}


def _check(cls: Any) -> None:
    if not (isinstance(cls, type) and issubclass(cls, Message) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"expected a Message dataclass, got {cls!r}")


def _finish(cls: type[Message], schema: dict, defs: dict[str, dict]) -> dict:
    schema = {"$schema": SCHEMA_DIALECT, **schema,
              "$comment": f"ctroad message {cls.TYPE_NAME} version {cls.VERSION}"}
    defs.pop(cls.TYPE_NAME, None)
    if defs:
        schema["$defs"] = defs
    return schema


def json_schema(cls: type[Message]) -> dict:
    """The JSON Schema (draft 2020-12) of `cls`'s fields object as JSON (export form).

    Raises:
        TypeError: `cls` is not a Message dataclass.
    """
    _check(cls)
    defs: dict[str, dict] = {}
    return _finish(cls, _object_schema(cls, defs, JSON), defs)


def wire_schema(cls: type[Message]) -> dict:
    """The JSON Schema (draft 2020-12) of `cls`'s body as plain msgpack decodes it.

    Raises:
        TypeError: `cls` is not a Message dataclass.
    """
    _check(cls)
    defs: dict[str, dict] = {}
    return _finish(cls, _envelope(cls, defs), defs)


def schema_bytes(cls: type[Message], form: str = WIRE) -> bytes:
    """The schema of `cls` in `form` as compact UTF-8 JSON, the data of an MCAP Schema record."""
    schema = wire_schema(cls) if form == WIRE else json_schema(cls)
    return json.dumps(schema, separators=(",", ":"), sort_keys=True).encode()


def to_jsonable(value: Any) -> Any:
    """A JSON-serialisable copy of a decoded message or field value (see module doc)."""
    if isinstance(value, Message):
        return {f.name: to_jsonable(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "f":
            return to_jsonable(value.tolist())   # tolist gives floats: NaN handled below
        if value.dtype.kind in "SUV":
            return to_jsonable(value.tolist())
        return value.tolist()
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, bytes):
        return base64.b64encode(value).decode("ascii")
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v) for v in value]
    if isinstance(value, dict):
        return {str(k): to_jsonable(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        return to_jsonable(value.item())
    return value
