"""JSON Schemas built from message dataclasses, and messages turned into JSON values.

The schema of a type describes its *fields object* ``{field: value, ...}``: on a
``msgpack`` channel that object is the third element of the codec's envelope
``[type_name, version, fields]``; on a ``json`` channel (``ctroad bag export --json``)
it is the whole message. numpy arrays are nested lists of numbers in JSON (their dtype
and shape go with the schema's description), bytes are base64 strings, and non-finite
floats (NaN, ±inf), which JSON cannot spell, become null.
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

SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


def _type_schema(tp: Any, defs: dict[str, dict]) -> dict:
    """JSON Schema of one field annotation; nested messages go into `defs` once."""
    if tp is Any:
        return {}
    if tp is type(None):
        return {"type": "null"}
    if tp is bool:
        return {"type": "boolean"}
    if tp is int:
        return {"type": "integer"}
    if tp is float:
        return {"type": ["number", "null"], "description": "null stands for NaN or ±inf"}
    if tp is str:
        return {"type": "string"}
    if tp is bytes:
        return {"type": "string", "contentEncoding": "base64"}
    if tp is np.ndarray:
        return {"type": "array", "description": "numpy array as nested lists (C order)"}
    if isinstance(tp, type) and issubclass(tp, Message):
        if tp.TYPE_NAME not in defs:
            defs[tp.TYPE_NAME] = {}            # placeholder first: recursive types terminate
            defs[tp.TYPE_NAME] = _object_schema(tp, defs)
        return {"$ref": f"#/$defs/{tp.TYPE_NAME}"}
    if tp in (list, tuple):
        return {"type": "array"}
    if tp is dict:
        return {"type": "object"}
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [_type_schema(a, defs) for a in args]}
    if origin is list:
        return {"type": "array", "items": _type_schema(args[0], defs) if args else {}}
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _type_schema(args[0], defs)}
        return {"type": "array", "prefixItems": [_type_schema(a, defs) for a in args],
                "minItems": len(args), "maxItems": len(args)}
    if origin is dict:
        # JSON object keys are strings: non-string keys are written with str().
        return {"type": "object", "additionalProperties": _type_schema(args[1], defs) if args else {}}
    return {}


def _object_schema(cls: type[Message], defs: dict[str, dict]) -> dict:
    hints = typing.get_type_hints(cls)
    fields = [f for f in dataclasses.fields(cls) if f.init]
    props = {f.name: _type_schema(hints[f.name], defs) for f in fields}
    required = [f.name for f in fields
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    return {"type": "object", "title": cls.TYPE_NAME, "properties": props, "required": required,
            "additionalProperties": False}


def json_schema(cls: type[Message]) -> dict:
    """The JSON Schema (draft 2020-12) of `cls`'s fields object.

    Raises:
        TypeError: `cls` is not a Message dataclass.
    """
    if not (isinstance(cls, type) and issubclass(cls, Message) and dataclasses.is_dataclass(cls)):
        raise TypeError(f"expected a Message dataclass, got {cls!r}")
    defs: dict[str, dict] = {}
    schema = {"$schema": SCHEMA_DIALECT, **_object_schema(cls, defs),
              "$comment": f"ctroad message {cls.TYPE_NAME} version {cls.VERSION}"}
    defs.pop(cls.TYPE_NAME, None)
    if defs:
        schema["$defs"] = defs
    return schema


def schema_bytes(cls: type[Message]) -> bytes:
    """`json_schema(cls)` as compact UTF-8 JSON, the data of an MCAP Schema record."""
    return json.dumps(json_schema(cls), separators=(",", ":"), sort_keys=True).encode()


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
