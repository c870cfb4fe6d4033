"""Messages made from their types: valid ones, and well-typed ones with bad values.

Everything here is read off the dataclasses and their constraints
(:mod:`ctroad.messages.constraints`), so a new type or field is covered without being
listed. Used by the tests (round trips, property tests of every node) and by the fuzz
benchmark (``benchmarks/fuzz_bus.py``), with a ``random.Random`` for speed:

    rng = random.Random(0)
    msg = valid_message(Cmd, rng)                # passes decode, field values random
    edge = valid_message(Cmd, rng, extreme=True) # values at their bounds, longest arrays
    for v in bad_values(Cmd):                    # each one must be refused by decode
        body = encode(v.apply(msg, rng))         # v.field, v.what ("not finite", ...)
"""
from __future__ import annotations

import dataclasses
import math
import random
import types
import typing
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from ctroad.messages.codec import Message
from ctroad.messages.constraints import INT64_MAX, Array, MaxLen, OneOf, Range, constraints_of

_TEXT = "aZ_/ü0 "


def _hints(cls: type[Message]) -> dict[str, Any]:
    return typing.get_type_hints(cls, include_extras=True)


def _split(tp: Any) -> tuple[Any, list]:
    if typing.get_origin(tp) is typing.Annotated:
        base, *meta = typing.get_args(tp)
        return base, constraints_of(meta)
    return tp, []


def _first(cons: list, kind: type) -> Any:
    return next((c for c in cons if isinstance(c, kind)), None)


class _Ctx:
    """Per message: one shared length n, so arrays that run along the key frames agree."""

    def __init__(self, rng: random.Random, extreme: bool) -> None:
        self.rng, self.extreme = rng, extreme
        self.n = rng.randint(2, 6)

    def length(self, lo: int, hi: int, first: bool) -> int:
        if self.extreme:
            return hi if first else self.rng.choice((lo, hi))
        n = self.n if first else self.rng.randint(lo, min(hi, lo + 4))
        return max(lo, min(hi, n))


def _number(base: type, r: Range | None, ctx: _Ctx) -> Any:
    lo = r.lo if r is not None and r.lo is not None else None
    hi = r.hi if r is not None and r.hi is not None else None
    rng = ctx.rng
    if base is int:
        a = -(2**31) if lo is None else int(lo)
        b = 2**31 if hi is None else int(hi)
        if ctx.extreme:
            return rng.choice((a, b))
        return rng.randint(a, min(b, a + 10**6)) if b - a > 10**6 and rng.random() < 0.5 else rng.randint(a, b)
    a = -1e3 if lo is None else float(lo)
    b = 1e3 if hi is None else float(hi)
    if ctx.extreme:
        return rng.choice((a, b, 0.0, -0.0, 5e-324 if a <= 5e-324 <= b else a))
    return rng.uniform(a, b)


def _array(c: Array | None, ctx: _Ctx) -> np.ndarray:
    rng = ctx.rng
    dtype = c.dtype if c is not None and c.dtype is not None else np.dtype(rng.choice(("<f8", "|u1", "<i4")))
    dims = c.dims if c is not None and c.dims is not None else [(0, 4)] * rng.randint(0, 2)
    shape = tuple(ctx.length(lo, hi, i == 0) for i, (lo, hi) in enumerate(dims))
    size = math.prod(shape)
    bound = c.bound if c is not None and c.bound is not None else 1e3
    nprng = np.random.default_rng(rng.getrandbits(32))
    if c is not None and c.increasing:
        steps = nprng.integers(1, 10**9, size) if dtype.kind in "iu" else nprng.uniform(1e-3, 1, size)
        start = 0 if not ctx.extreme else (INT64_MAX - int(steps.sum()) if dtype.kind in "iu" else bound / 2)
        return (start + np.cumsum(steps)).astype(dtype).reshape(shape)
    if dtype.kind == "f":
        vals = nprng.uniform(-bound, bound, size) if not ctx.extreme else nprng.choice([-bound, bound, 0.0], size)
    elif dtype.kind == "b":
        vals = nprng.integers(0, 2, size)
    else:
        info = np.iinfo(dtype)
        vals = nprng.integers(max(info.min, -10**6), min(info.max, 10**6), size)
    return np.asarray(vals).astype(dtype).reshape(shape)


def _value(tp: Any, ctx: _Ctx, depth: int = 0) -> Any:
    base, cons = _split(tp)
    rng = ctx.rng
    one_of = _first(cons, OneOf)
    if one_of is not None:
        return rng.choice(one_of.values)
    max_len = _first(cons, MaxLen)
    n_items = rng.randint(0, min(3, max_len.n if max_len else 3))
    if base is typing.Any:
        return rng.choice((1, "x", None, [1, 2], {"k": 1.5}))
    if base is bool:
        return rng.random() < 0.5
    if base in (int, float):
        return _number(base, _first(cons, Range), ctx)
    if base is str:
        return "".join(rng.choice(_TEXT) for _ in range(min(n_items * 3, max_len.n if max_len else 9)))
    if base is bytes:
        return rng.randbytes(min(n_items * 5, max_len.n if max_len else 15))
    if base is type(None):
        return None
    if base is np.ndarray:
        return _array(_first(cons, Array), ctx)
    if isinstance(base, type) and issubclass(base, Message):
        return _message(base, ctx, depth + 1)
    if base in (list, tuple, dict):
        return {list: [1, "a"], tuple: (1, 2), dict: {"k": 1}}[base]
    origin, args = typing.get_origin(base), typing.get_args(base)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)] if depth > 1 else list(args)
        return _value(rng.choice(options), ctx, depth)
    if origin is list:
        return [_value(args[0], ctx, depth) for _ in range(n_items)]
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_value(args[0], ctx, depth) for _ in range(n_items))
        return tuple(_value(a, ctx, depth) for a in args)
    if origin is dict:
        out = {}
        for _ in range(n_items):
            out[_value(args[0], ctx, depth)] = _value(args[1], ctx, depth)
        return out
    raise TypeError(f"no sample for {tp!r}")


def _message(cls: type[Message], ctx: _Ctx, depth: int = 0) -> Message:
    hints = _hints(cls)
    for _ in range(20):   # a type's cross-field check may refuse a draw: draw again
        msg = cls(**{f.name: _value(hints[f.name], ctx, depth) for f in dataclasses.fields(cls) if f.init})
        if msg.inconsistency() is None:
            return msg
    raise ValueError(f"could not draw a consistent {cls.TYPE_NAME}")


def valid_message(cls: type[Message], rng: random.Random, extreme: bool = False) -> Message:
    """A message of `cls` whose every field satisfies its type and constraints;
    `extreme`: values at their bounds and arrays at their longest."""
    return _message(cls, _Ctx(rng, extreme))


@dataclass(frozen=True)
class BadValue:
    """One way to make a field of a message invalid while keeping it well typed."""

    field: str
    what: str                                  # e.g. "not finite", "too long", "wrong dtype"
    make: Callable[[Message, random.Random], Any]

    def apply(self, msg: Message, rng: random.Random) -> Message:
        """`msg` with this field replaced by a bad value (no check: the dataclass takes it)."""
        return dataclasses.replace(msg, **{self.field: self.make(msg, rng)})


def _bad_numbers(name: str, base: type, r: Range) -> list[BadValue]:
    out = []
    if base is float:
        for v, what in ((math.nan, "not finite"), (math.inf, "not finite"), (-math.inf, "not finite")):
            out.append(BadValue(name, what, lambda m, rng, v=v: v))
    if r.hi is not None:
        over = r.hi + 1 if base is int else (1e308 if r.hi < 1e308 else math.inf)
        out.append(BadValue(name, "out of range", lambda m, rng, v=over: v))
    if r.lo is not None:
        under = r.lo - 1 if base is int else (-1e308 if r.lo > -1e308 else -math.inf)
        if base is int and under < -(2**63):
            under = -(2**63)
        out.append(BadValue(name, "out of range", lambda m, rng, v=under: v))
    return out


def _bad_array(name: str, c: Array) -> list[BadValue]:
    out = []

    def like(m: Message) -> np.ndarray:
        return np.asarray(getattr(m, name))
    if c.dtype is not None:
        other = np.dtype("float32") if c.dtype != np.dtype("float32") else np.dtype("float64")
        out.append(BadValue(name, "wrong dtype", lambda m, rng: like(m).astype(other)))
    if c.dims is not None:
        dtype = c.dtype or np.dtype("float64")
        out.append(BadValue(name, "wrong shape", lambda m, rng: np.zeros((1,) * (len(c.dims) + 1), dtype)))
        lo, hi = c.dims[0]
        rest = tuple(d[0] if d[0] == d[1] else max(d[0], 1) for d in c.dims[1:])

        def long(m: Message, rng: random.Random, hi=hi) -> np.ndarray:
            n = rng.choice((hi + 1, 100_000))
            a = np.zeros((n, *rest), dtype)
            return np.arange(n, dtype=dtype).reshape(n, *(1,) * len(rest)) * np.ones(rest, dtype) \
                if c.increasing else a
        if lo != hi:
            out.append(BadValue(name, "too long", long))
        if lo > 0:
            out.append(BadValue(name, "wrong shape", lambda m, rng: np.zeros((0, *rest), dtype)))
    if (c.finite or c.bound is not None) and (c.dtype is None or c.dtype.kind == "f"):
        def nan(m: Message, rng: random.Random) -> np.ndarray:
            a = like(m).copy()
            if a.size:
                a.flat[rng.randrange(a.size)] = rng.choice((math.nan, math.inf, -math.inf))
            return a
        out.append(BadValue(name, "not finite", nan))
    if c.increasing:
        out.append(BadValue(name, "not increasing", lambda m, rng: like(m)[::-1].copy()))
    return out


def bad_values(cls: type[Message]) -> list[BadValue]:
    """Every listed way to give one field of `cls` a well-typed but refused value.

    Only fields that survive the change on their own are listed (e.g. a bad array is
    made from the message's own array, so its other dimensions stay right)."""
    out: list[BadValue] = []
    for f in dataclasses.fields(cls):
        if not f.init:
            continue
        base, cons = _split(_hints(cls)[f.name])
        for c in cons:
            if isinstance(c, Range) and base in (int, float):
                out += _bad_numbers(f.name, base, c)
            elif isinstance(c, OneOf) and base is str:
                out.append(BadValue(f.name, "not one of the choices", lambda m, rng: "bogus-choice"))
            elif isinstance(c, MaxLen) and base in (str, bytes):
                out.append(BadValue(f.name, "too long", lambda m, rng, n=c.n, b=base: (
                    "x" * (n + 1)) if b is str else b"x" * (n + 1)))
            elif isinstance(c, Array):
                out += _bad_array(f.name, c)
    return out
