"""The one msgpack codec of the project, and the base class of every message type.

A message type is a dataclass that subclasses :class:`Message` and names its wire
type and version::

    @dataclass
    class Heartbeat(Message, type_name="ctroad/Heartbeat", version=1):
        node: str
        pid: Annotated[int, Range(0, 2**31 - 1)]      # value constraints: constraints.py

Wire form of a message body (one msgpack value, plain: no extension types, so a
generic msgpack decoder gives what the log's JSON Schemas describe)::

    [type_name: str, version: int, {field: value, ...}]

A numpy array travels as the map ``{"dtype": dtype.str, "shape": [...], "data":
bin}`` (data in C order, in the array's own dtype, byte order included); a nested
message as its own ``[type_name, version, fields]`` list. Decoding is driven by the
field types, so a map is an array only where the field says so. Bodies written by
older builds (arrays as msgpack extension 1, nested messages as extension 2) still
decode. Nothing is ever pickled: decoding only builds registered dataclasses from
plain values.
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
from ctroad.messages.constraints import INT64_MAX, Constraint, Invalid, constraints_of, invalid

#: Largest body `decode` accepts by default, bytes. Bigger frames are refused before
#: msgpack sees them, so a garbage length prefix cannot make a node allocate gigabytes.
MAX_FRAME_BYTES = 64 * 1024 * 1024
#: Bounds of an array's wire header: a garbage shape must not cost more than reading it.
MAX_NDIM = 32
MAX_DTYPE_CHARS = 32

_EXT_NDARRAY = 1   # older builds' wire form, still read (logs)
_EXT_MESSAGE = 2
_ARRAY_KEYS = frozenset(("dtype", "shape", "data"))

_TYPES: dict[str, type["Message"]] = {}
_DTYPES: dict[str, np.dtype] = {}   # parsed dtype strings: np.dtype() parses anew each call


class DecodeError(CtroadError):
    """A frame on `topic` could not be turned into a valid message.

    `reason` says why, in full; `kind` is its stable part (no values: ``field speed:
    out of range``), by which refusals are counted and logged once.
    """

    def __init__(self, topic: str, reason: str, kind: str | None = None) -> None:
        self.topic = topic
        self.reason = reason
        self.kind = kind or reason
        super().__init__(f"bad message on topic {topic!r}: {reason}")


#: Internal name kept for the checks below (a failed check raises it).
_Invalid = Invalid


class Message:
    """Base of all message types. Subclass with ``type_name=`` and ``version=``.

    A type may also define ``inconsistency(self) -> str | None``: why its field values,
    each valid alone, do not fit together (None: they do). `decode` calls it last.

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

    def inconsistency(self) -> str | None:
        return None

    @classmethod
    def upgrade(cls, version: int, fields: dict) -> dict | None:
        """The fields of an older `version` of this type as this version's (a log
        written by an older build), or None where that version cannot be read."""
        return None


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
        # A memoryview: msgpack packs it as bin without a copy of the data.
        return {"dtype": arr.dtype.str, "shape": list(arr.shape), "data": memoryview(arr)}
    if isinstance(obj, Message):
        return _envelope(obj)
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"cannot encode a value of type {type(obj).__name__}")


def _envelope(msg: Message) -> list:
    return [msg.TYPE_NAME, msg.VERSION, {n: getattr(msg, n) for n in _schema(type(msg)).names}]


def encode(msg: Message) -> bytes:
    """Serialise one message to its msgpack body.

    Raises:
        TypeError: `msg` is not a Message, or holds a value the codec cannot carry.
    """
    if not isinstance(msg, Message):
        raise TypeError(f"expected a Message, got {type(msg).__name__}")
    return msgpack.packb(_envelope(msg), default=_default, use_bin_type=True)


# ----------------------------------------------------------------------------- decode

def _dtype(ds: Any) -> np.dtype:
    dtype = _DTYPES.get(ds)
    if dtype is None:
        if not isinstance(ds, str) or len(ds) > MAX_DTYPE_CHARS:
            raise _Invalid("malformed array", f"dtype {ds!r:.40}")
        try:
            dtype = np.dtype(ds)
        except Exception as exc:
            raise _Invalid("malformed array", f"dtype {ds!r:.40}: {exc}") from None
        if dtype.hasobject:
            raise _Invalid("array of dtype object refused")
        if len(_DTYPES) < 256:  # bounded: garbage must not grow it forever
            _DTYPES[ds] = dtype
    return dtype


def _array(dtype: np.dtype, shape: tuple, data: bytes) -> np.ndarray:
    if len(data) != math.prod(shape) * dtype.itemsize:
        raise _Invalid("array bytes do not match", f"{len(data)} bytes for dtype {dtype.str} and shape {shape}")
    # Read-only view on the frame: no copy on the hot path.
    return np.frombuffer(data, dtype=dtype).reshape(shape)


def _array_from_map(v: dict) -> np.ndarray:
    """The wire form ``{"dtype", "shape", "data"}`` -> an array (read-only view)."""
    if v.keys() != _ARRAY_KEYS:
        raise _Invalid("malformed array", f"keys {sorted(map(str, v))[:5]}, expected dtype, shape, data")
    shape, data = v["shape"], v["data"]
    if not (isinstance(shape, list) and len(shape) <= MAX_NDIM
            and all(type(n) is int and 0 <= n <= INT64_MAX for n in shape)):
        raise _Invalid("malformed array", f"shape {shape!r:.60}")
    if not isinstance(data, bytes):
        raise _Invalid("malformed array", f"data is {type(data).__name__}, expected bytes")
    return _array(_dtype(v["dtype"]), tuple(shape), data)


def _legacy_ext_hook(code: int, data: bytes) -> Any:
    """Older builds' extension types (arrays 1, nested messages 2): logs still read."""
    if code == _EXT_NDARRAY:
        try:
            n = data[0]
            ds = data[1:1 + n].decode("ascii")
            ndim = data[1 + n]
            shape = struct.unpack_from(f"<{ndim}q", data, 2 + n)
        except Exception as exc:  # any malformation of the extension payload
            raise _Invalid("malformed array", str(exc)) from None
        if min(shape, default=0) < 0:
            raise _Invalid("array bytes do not match", f"negative shape {shape}")
        return _array(_dtype(ds), shape, data[2 + n + 8 * ndim:])
    if code == _EXT_MESSAGE:
        return _build(_unpack(data))
    raise _Invalid("unknown msgpack extension", str(code))


def _unpack(data: bytes) -> Any:
    try:
        return msgpack.unpackb(data, ext_hook=_legacy_ext_hook, raw=False, strict_map_key=True)
    except _Invalid:
        raise
    except Exception as exc:
        raise _Invalid("not msgpack", f"{type(exc).__name__}: {str(exc)[:80]}") from None


def _build(obj: Any, expected: type[Message] | None = None) -> Message:
    """An unpacked envelope ``[type_name, version, fields]`` -> its validated message."""
    if not (isinstance(obj, list) and len(obj) == 3 and isinstance(obj[0], str)
            and type(obj[1]) is int and isinstance(obj[2], dict)):
        raise _Invalid("not a message envelope [type_name, version, fields]")
    type_name, version, fields = obj
    cls = _TYPES.get(type_name)
    if cls is None:
        raise _Invalid("unknown message type", repr(type_name[:60]))
    if expected is not None and cls is not expected:
        raise _Invalid(f"expected message type {expected.TYPE_NAME!r}", f"got {type_name!r}")
    if version != cls.VERSION:
        upgraded = cls.upgrade(version, fields) if version < cls.VERSION else None
        if upgraded is None:
            raise _Invalid("version mismatch",
                           f"{type_name} version {version} received, this build speaks {cls.VERSION}")
        fields = upgraded
    return _schema(cls).build(fields)


def decode(data: bytes, topic: str, expected: type[Message] | None = None,
           max_bytes: int = MAX_FRAME_BYTES) -> Message:
    """Parse and validate one message body received on `topic`: its type, then every
    field's type and value constraints (:mod:`ctroad.messages.constraints`), then the
    type's own `inconsistency` check.

    Args:
        data: the body frame.
        topic: topic name, only used to say where a bad frame came from.
        expected: the type the topic carries; None accepts any registered type.
        max_bytes: frames longer than this are refused unread.

    Raises:
        DecodeError: garbage bytes, an oversized frame, an unknown or unexpected type,
            a version mismatch, a missing, extra or wrongly typed field, a value out of
            its declared range or shape, or fields inconsistent with each other.
    """
    if len(data) > max_bytes:
        raise DecodeError(topic, f"frame of {len(data)} bytes exceeds the {max_bytes}-byte limit",
                          "frame too large")
    try:
        return _build(_unpack(data), expected)
    except _Invalid as exc:
        raise DecodeError(topic, str(exc), exc.kind) from None


# ----------------------------------------------------------------------------- schema

Check = Callable[[Any, str], Any]


def _type_label(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _wrong(path: str, expected: str, v: Any) -> Invalid:
    return invalid(path, "wrong type", f"expected {expected}, got {type(v).__name__}")


def _checker(tp: Any) -> Check:
    """Build a function that validates (and normalises) a decoded value against `tp`."""
    if tp is Any:
        return lambda v, path: v
    if typing.get_origin(tp) is typing.Annotated:
        return _annotated_checker(tp)
    if tp is type(None):
        return _check_none
    if tp is float:
        return _check_float
    if tp in (int, bool, str, bytes):
        return _exact_checker(tp)
    if tp is np.ndarray:
        return _check_array
    if isinstance(tp, type) and issubclass(tp, Message):
        return _message_checker(tp)
    if tp in (list, dict, tuple):  # bare containers: any items
        tp = {list: list[Any], dict: dict[Any, Any], tuple: tuple[Any, ...]}[tp]
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        return _union_checker(args)
    if origin is list:
        return _list_checker(args)
    if origin is tuple:
        return _tuple_checker(args)
    if origin is dict:
        return _dict_checker(args)
    raise TypeError(f"message field type {tp!r} is not supported by the codec")


def _annotated_checker(tp: Any) -> Check:
    base = _checker(typing.get_args(tp)[0])
    cons: list[Constraint] = constraints_of(tp.__metadata__)

    def check_annotated(v: Any, path: str) -> Any:
        v = base(v, path)
        for c in cons:
            c.check(v, path)
        return v
    return check_annotated


def _check_none(v: Any, path: str) -> Any:
    if v is not None:
        raise _wrong(path, "None", v)
    return v


def _check_float(v: Any, path: str) -> Any:
    if type(v) is float:
        return v
    if type(v) is int:  # msgpack packs 1.0 written as 1 by a peer as int
        return float(v)
    raise _wrong(path, "float", v)


def _exact_checker(tp: type) -> Check:
    def check_exact(v: Any, path: str) -> Any:
        if type(v) is not tp:  # exact: bool is not an int here
            raise _wrong(path, tp.__name__, v)
        return v
    return check_exact


def _check_array(v: Any, path: str) -> Any:
    if isinstance(v, dict):
        try:
            return _array_from_map(v)
        except _Invalid as exc:
            raise invalid(path, exc.kind, exc.detail) from None
    if isinstance(v, np.ndarray):   # an older build's extension type
        return v
    raise _wrong(path, "numpy array", v)


def _message_checker(tp: type) -> Check:
    def check_msg(v: Any, path: str) -> Any:
        if isinstance(v, list):
            try:
                return _build(v, tp)
            except _Invalid as exc:
                raise invalid(path, exc.kind, exc.detail) from None
        if isinstance(v, tp):           # an older build's extension type
            return v
        raise _wrong(path, tp.TYPE_NAME, v)
    return check_msg


def _union_checker(args: tuple) -> Check:
    options = [_checker(a) for a in args]
    label = " | ".join(_type_label(a) for a in args)

    def check_union(v: Any, path: str) -> Any:
        first: Invalid | None = None
        for opt in options:
            try:
                return opt(v, path)
            except _Invalid as exc:
                # The right type with a bad value says more than "wrong type".
                if first is None and not exc.kind.endswith("wrong type"):
                    first = exc
        raise first or _wrong(path, label, v)
    return check_union


def _list_checker(args: tuple) -> Check:
    item = _checker(args[0]) if args else _checker(Any)

    def check_list(v: Any, path: str) -> Any:
        if not isinstance(v, list):
            raise _wrong(path, "list", v)
        return [item(x, f"{path}[{i}]") for i, x in enumerate(v)]
    return check_list


def _tuple_checker(args: tuple) -> Check:
    if len(args) == 2 and args[1] is Ellipsis:
        each = _checker(args[0])

        def check_tuple_var(v: Any, path: str) -> Any:
            if not isinstance(v, (list, tuple)):
                raise _wrong(path, "tuple", v)
            return tuple(each(x, f"{path}[{i}]") for i, x in enumerate(v))
        return check_tuple_var
    items = [_checker(a) for a in args]

    def check_tuple(v: Any, path: str) -> Any:
        if not isinstance(v, (list, tuple)) or len(v) != len(items):
            raise invalid(path, "wrong type", f"expected a tuple of {len(items)}, got {v!r:.60}")
        return tuple(c(x, f"{path}[{i}]") for i, (c, x) in enumerate(zip(items, v)))
    return check_tuple


def _dict_checker(args: tuple) -> Check:
    kc, vc = (_checker(args[0]), _checker(args[1])) if args else (_checker(Any), _checker(Any))

    def check_dict(v: Any, path: str) -> Any:
        if not isinstance(v, dict):
            raise _wrong(path, "dict", v)
        return {kc(k, f"{path} key"): vc(x, f"{path}[{k!r}]") for k, x in v.items()}
    return check_dict


class _Schema:
    def __init__(self, cls: type[Message]) -> None:
        if not dataclasses.is_dataclass(cls):
            raise TypeError(f"message class {cls.__qualname__} must be a @dataclass")
        hints = typing.get_type_hints(cls, include_extras=True)
        self.cls = cls
        fields = [f for f in dataclasses.fields(cls) if f.init]
        self.names = tuple(f.name for f in fields)
        self.checks = {f.name: _checker(hints[f.name]) for f in fields}
        self.consistent = cls.inconsistency is not Message.inconsistency

    def build(self, fields: dict) -> Message:
        missing = [n for n in self.names if n not in fields]
        if missing:
            raise _Invalid("missing field", f"{self.cls.TYPE_NAME}: {', '.join(missing)}")
        if len(fields) != len(self.names):
            extra = sorted(str(k)[:40] for k in fields if k not in self.checks)
            raise _Invalid("unexpected field", f"{self.cls.TYPE_NAME}: {', '.join(extra[:5])}")
        values = {n: c(fields[n], n) for n, c in self.checks.items()}
        try:
            msg = self.cls(**values)
        except (TypeError, ValueError) as exc:  # __post_init__ checks of the type itself
            raise _Invalid("inconsistent fields", f"{self.cls.TYPE_NAME}: {exc}") from None
        if self.consistent:
            why = msg.inconsistency()
            if why is not None:
                raise _Invalid("inconsistent fields", f"{self.cls.TYPE_NAME}: {why}")
        return msg


_SCHEMAS: dict[type, _Schema] = {}


def _schema(cls: type[Message]) -> _Schema:
    # Built lazily: at __init_subclass__ time @dataclass has not run yet.
    s = _SCHEMAS.get(cls)
    if s is None:
        s = _SCHEMAS[cls] = _Schema(cls)
    return s
