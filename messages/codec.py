"""The one msgpack codec of the project, and the base class of every message type.

A message type is a dataclass that subclasses :class:`Message` and names its wire
type and version::

    @dataclass
    class Heartbeat(Message, type_name="ctroad/Heartbeat", version=1):
        node: str
        pid: int

Wire form of a message body (one msgpack value)::

    [type_name: str, version: int, {field: value, ...}]

numpy arrays travel as msgpack extension 1 holding ``u8 len, dtype.str, u8 ndim,
ndim × i64 shape, raw bytes`` (little-endian header; data in C order, in the array's
own dtype, byte order included); a nested message travels as extension 2 holding its own body. Nothing is
ever pickled: decoding only builds registered dataclasses from plain values.
"""
from __future__ import annotations

import dataclasses
import math
import struct
import types
import typing
from typing import Any, Callable, ClassVar

import msgpack
import numpy as np

from ctroad import CtroadError

#: Largest body `decode` accepts by default, bytes. Bigger frames are refused before
#: msgpack sees them, so a garbage length prefix cannot make a node allocate gigabytes.
MAX_FRAME_BYTES = 64 * 1024 * 1024

_EXT_NDARRAY = 1
_EXT_MESSAGE = 2

_TYPES: dict[str, type["Message"]] = {}
_DTYPES: dict[bytes, np.dtype] = {}   # parsed dtype strings: np.dtype() costs ~1 µs


class DecodeError(CtroadError):
    """A frame on `topic` could not be turned into a valid message; `reason` says why."""

    def __init__(self, topic: str, reason: str) -> None:
        self.topic = topic
        self.reason = reason
        super().__init__(f"bad message on topic {topic!r}: {reason}")


class _Invalid(Exception):
    """Internal: a field value failed validation (turned into DecodeError)."""


class Message:
    """Base of all message types. Subclass with ``type_name=`` and ``version=``.

    Raises:
        TypeError: at class creation, when `type_name` is missing or already used by
            another class.
    """

    TYPE_NAME: ClassVar[str] = ""
    VERSION: ClassVar[int] = 0

    def __init_subclass__(cls, type_name: str | None = None, version: int = 1, **kw: Any) -> None:
        super().__init_subclass__(**kw)
        if not type_name:
            raise TypeError(f"message class {cls.__qualname__} needs type_name=...")
        old = _TYPES.get(type_name)
        # Re-running a module (importlib.reload, runpy) re-creates the class: allow it.
        if old is not None and (old.__module__, old.__qualname__) != (cls.__module__, cls.__qualname__):
            raise TypeError(
                f"message type name {type_name!r} is already used by "
                f"{old.__module__}.{old.__qualname__}")
        cls.TYPE_NAME = type_name
        cls.VERSION = int(version)
        _TYPES[type_name] = cls


def message_types() -> dict[str, type[Message]]:
    """All registered message types, by wire type name (a copy)."""
    return dict(_TYPES)


# ----------------------------------------------------------------------------- encode

def _default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        if obj.dtype.hasobject:
            raise TypeError("numpy arrays of dtype object cannot be sent")
        # Not ascontiguousarray: it turns 0-d arrays into 1-d ones.
        arr = obj if obj.flags.c_contiguous else obj.copy(order="C")
        ds = arr.dtype.str.encode()
        # A flat binary header, not a nested msgpack: half the cost on the hot path.
        head = struct.pack(f"<B{len(ds)}sB{arr.ndim}q", len(ds), ds, arr.ndim, *arr.shape)
        return msgpack.ExtType(_EXT_NDARRAY, head + arr.tobytes())
    if isinstance(obj, Message):
        return msgpack.ExtType(_EXT_MESSAGE, encode(obj))
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode a value of type {type(obj).__name__}")


def encode(msg: Message) -> bytes:
    """Serialise one message to its msgpack body.

    Raises:
        TypeError: `msg` is not a Message, or holds a value the codec cannot carry.
    """
    if not isinstance(msg, Message):
        raise TypeError(f"expected a Message, got {type(msg).__name__}")
    names = _schema(type(msg)).names
    return msgpack.packb([msg.TYPE_NAME, msg.VERSION, {n: getattr(msg, n) for n in names}],
                         default=_default, use_bin_type=True)


# ----------------------------------------------------------------------------- decode

def _ext_hook(code: int, data: bytes) -> Any:
    if code == _EXT_NDARRAY:
        try:
            n = data[0]
            ds = data[1:1 + n]
            ndim = data[1 + n]
            shape = struct.unpack_from(f"<{ndim}q", data, 2 + n)
            dtype = _DTYPES.get(ds)
            if dtype is None:
                dtype = np.dtype(ds.decode("ascii"))
                if dtype.hasobject:
                    raise _Invalid("array of dtype object refused")
                if len(_DTYPES) < 256:  # bounded: garbage must not grow it forever
                    _DTYPES[ds] = dtype
        except _Invalid:
            raise
        except Exception as exc:  # any malformation of the extension payload
            raise _Invalid(f"malformed array: {exc}") from None
        start = 2 + n + 8 * ndim
        if min(shape, default=0) < 0 or len(data) - start != math.prod(shape) * dtype.itemsize:
            raise _Invalid(f"array bytes do not match dtype {dtype.str} and shape {shape}")
        # Read-only view on the frame: no copy on the hot path.
        return np.frombuffer(data, dtype=dtype, offset=start).reshape(shape)
    if code == _EXT_MESSAGE:
        return _decode_obj(data)
    raise _Invalid(f"unknown msgpack extension {code}")


def _decode_obj(data: bytes, expected: type[Message] | None = None) -> Message:
    try:
        obj = msgpack.unpackb(data, ext_hook=_ext_hook, raw=False, strict_map_key=True)
    except _Invalid:
        raise
    except Exception as exc:
        raise _Invalid(f"not msgpack ({type(exc).__name__}: {exc})") from None
    if not (isinstance(obj, list) and len(obj) == 3 and isinstance(obj[0], str)
            and type(obj[1]) is int and isinstance(obj[2], dict)):
        raise _Invalid("not a message envelope [type_name, version, fields]")
    type_name, version, fields = obj
    cls = _TYPES.get(type_name)
    if cls is None:
        raise _Invalid(f"unknown message type {type_name!r}")
    if expected is not None and cls is not expected:
        raise _Invalid(f"expected message type {expected.TYPE_NAME!r}, got {type_name!r}")
    if version != cls.VERSION:
        raise _Invalid(f"{type_name} version {version} received, this build speaks {cls.VERSION}")
    return _schema(cls).build(fields)


def decode(data: bytes, topic: str, expected: type[Message] | None = None,
           max_bytes: int = MAX_FRAME_BYTES) -> Message:
    """Parse and validate one message body received on `topic`.

    Args:
        data: the body frame.
        topic: topic name, only used to say where a bad frame came from.
        expected: the type the topic carries; None accepts any registered type.
        max_bytes: frames longer than this are refused unread.

    Raises:
        DecodeError: garbage bytes, an oversized frame, an unknown or unexpected type,
            a version mismatch, a missing, extra or wrongly typed field.
    """
    if len(data) > max_bytes:
        raise DecodeError(topic, f"frame of {len(data)} bytes exceeds the {max_bytes}-byte limit")
    try:
        return _decode_obj(data, expected)
    except _Invalid as exc:
        raise DecodeError(topic, str(exc)) from None


# ----------------------------------------------------------------------------- schema

Check = Callable[[Any, str], Any]


def _type_label(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _checker(tp: Any) -> Check:
    """Build a function that validates (and normalises) a decoded value against `tp`."""
    if tp is Any:
        return lambda v, path: v
    if tp is type(None):
        def check_none(v: Any, path: str) -> Any:
            if v is not None:
                raise _Invalid(f"field {path}: expected None, got {type(v).__name__}")
            return v
        return check_none
    if tp is float:
        def check_float(v: Any, path: str) -> Any:
            if type(v) is float:
                return v
            if type(v) is int:  # msgpack packs 1.0 written as 1 by a peer as int
                return float(v)
            raise _Invalid(f"field {path}: expected float, got {type(v).__name__}")
        return check_float
    if tp in (int, bool, str, bytes):
        def check_exact(v: Any, path: str) -> Any:
            if type(v) is not tp:  # exact: bool is not an int here
                raise _Invalid(f"field {path}: expected {tp.__name__}, got {type(v).__name__}")
            return v
        return check_exact
    if tp is np.ndarray:
        def check_array(v: Any, path: str) -> Any:
            if not isinstance(v, np.ndarray):
                raise _Invalid(f"field {path}: expected numpy array, got {type(v).__name__}")
            return v
        return check_array
    if isinstance(tp, type) and issubclass(tp, Message):
        def check_msg(v: Any, path: str) -> Any:
            if not isinstance(v, tp):
                raise _Invalid(f"field {path}: expected {tp.TYPE_NAME}, got {type(v).__name__}")
            return v
        return check_msg
    if tp in (list, dict, tuple):  # bare containers: any items
        tp = {list: list[Any], dict: dict[Any, Any], tuple: tuple[Any, ...]}[tp]
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        options = [_checker(a) for a in args]
        label = " | ".join(_type_label(a) for a in args)

        def check_union(v: Any, path: str) -> Any:
            for opt in options:
                try:
                    return opt(v, path)
                except _Invalid:
                    pass
            raise _Invalid(f"field {path}: expected {label}, got {type(v).__name__}")
        return check_union
    if origin is list:
        item = _checker(args[0]) if args else _checker(Any)

        def check_list(v: Any, path: str) -> Any:
            if not isinstance(v, list):
                raise _Invalid(f"field {path}: expected list, got {type(v).__name__}")
            return [item(x, f"{path}[{i}]") for i, x in enumerate(v)]
        return check_list
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            each = _checker(args[0])

            def check_tuple_var(v: Any, path: str) -> Any:
                if not isinstance(v, (list, tuple)):
                    raise _Invalid(f"field {path}: expected tuple, got {type(v).__name__}")
                return tuple(each(x, f"{path}[{i}]") for i, x in enumerate(v))
            return check_tuple_var
        items = [_checker(a) for a in args]

        def check_tuple(v: Any, path: str) -> Any:
            if not isinstance(v, (list, tuple)) or len(v) != len(items):
                raise _Invalid(f"field {path}: expected a tuple of {len(items)}, got {v!r:.60}")
            return tuple(c(x, f"{path}[{i}]") for i, (c, x) in enumerate(zip(items, v)))
        return check_tuple
    if origin is dict:
        kc, vc = (_checker(args[0]), _checker(args[1])) if args else (_checker(Any), _checker(Any))

        def check_dict(v: Any, path: str) -> Any:
            if not isinstance(v, dict):
                raise _Invalid(f"field {path}: expected dict, got {type(v).__name__}")
            return {kc(k, f"{path} key"): vc(x, f"{path}[{k!r}]") for k, x in v.items()}
        return check_dict
    raise TypeError(f"message field type {tp!r} is not supported by the codec")


class _Schema:
    def __init__(self, cls: type[Message]) -> None:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"message class {cls.__qualname__} must be a @dataclass")
        hints = typing.get_type_hints(cls)
        self.cls = cls
        fields = [f for f in dataclasses.fields(cls) if f.init]
        self.names = tuple(f.name for f in fields)
        self.checks = {f.name: _checker(hints[f.name]) for f in fields}

    def build(self, fields: dict) -> Message:
        missing = [n for n in self.names if n not in fields]
        if missing:
            raise _Invalid(f"{self.cls.TYPE_NAME}: missing field(s) {', '.join(missing)}")
        if len(fields) != len(self.names):
            extra = sorted(k for k in fields if k not in self.checks)
            raise _Invalid(f"{self.cls.TYPE_NAME}: unexpected field(s) {', '.join(map(str, extra))}")
        values = {n: c(fields[n], n) for n, c in self.checks.items()}
        try:
            return self.cls(**values)
        except (TypeError, ValueError) as exc:  # __post_init__ checks of the type itself
            raise _Invalid(f"{self.cls.TYPE_NAME}: {exc}") from None


_SCHEMAS: dict[type, _Schema] = {}


def _schema(cls: type[Message]) -> _Schema:
    # Built lazily: at __init_subclass__ time @dataclass has not run yet.
    s = _SCHEMAS.get(cls)
    if s is None:
        s = _SCHEMAS[cls] = _Schema(cls)
    return s
