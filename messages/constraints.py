"""Value constraints of message fields: what a well-typed value must also be.

A field states them with ``typing.Annotated``; :func:`ctroad.messages.codec.decode`
checks them after the type, before any handler or sequence bookkeeping sees the
message, and the log's JSON Schemas carry them (:mod:`ctroad.bag.schema`)::

    @dataclass
    class Cmd(Message, type_name="ctroad/Cmd", version=1):
        speed: Annotated[float, Range(-1.0, 1.0)]          # finite, within [-1, 1]
        flow: Annotated[str, OneOf("plan", "play", "reset")]
        times_ns: Annotated[np.ndarray, Array("int64", dims=[(2, 1100)], increasing=True)]

A refused value raises :class:`Invalid` with a *kind* — a short label that names the
field and what was wrong but no value (``field speed: out of range``), so that a flood
of bad messages is counted and logged per kind, never once per message — and a
*detail* that says what the value was.
"""
from __future__ import annotations

import math
import re
from typing import Any, Iterable, Sequence

import numpy as np

INT64_MAX = 2**63 - 1
_SMALL = 64   # arrays up to this many elements are checked in Python (see Array.check)
_INDEX = re.compile(r"\[[^\]]*\]")


class Invalid(Exception):
    """A value failed its checks. `kind`: stable label; `detail`: what was seen."""

    def __init__(self, kind: str, detail: str = "") -> None:
        self.kind = kind
        self.detail = detail
        super().__init__(f"{kind}: {detail}" if detail else kind)


def field_kind(path: str, what: str) -> str:
    """The kind label of a problem `what` at field `path`, indexes removed
    (``keyframes[3]`` and ``keyframes[4]`` are one kind)."""
    return f"field {_INDEX.sub('[]', path)}: {what}"


def invalid(path: str, what: str, detail: str = "") -> Invalid:
    return Invalid(field_kind(path, what), detail)


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


class Constraint:
    """Base of the constraints: `check` raises Invalid; `schema` gives the JSON
    Schema keywords that say the same (`form`: "wire" after plain msgpack decoding,
    or "json" for ``bag export --json``)."""

    def check(self, value: Any, path: str) -> None:
        raise NotImplementedError

    def schema(self, form: str) -> dict:
        return {}


class Range(Constraint):
    """A number that is finite (floats) and within [lo, hi] (None: unbounded)."""

    def __init__(self, lo: float | None = None, hi: float | None = None) -> None:
        self.lo, self.hi = lo, hi

    def check(self, value: Any, path: str) -> None:
        if isinstance(value, float) and not math.isfinite(value):
            raise invalid(path, "not finite", _show(value))
        if (self.lo is not None and value < self.lo) or (self.hi is not None and value > self.hi):
            raise invalid(path, "out of range", f"{_show(value)} not in [{self.lo}, {self.hi}]")

    def schema(self, form: str) -> dict:
        out = {}
        if self.lo is not None:
            out["minimum"] = self.lo
        if self.hi is not None:
            out["maximum"] = self.hi
        return out


class OneOf(Constraint):
    """One of the given values."""

    def __init__(self, *values: Any) -> None:
        self.values = tuple(values)

    def check(self, value: Any, path: str) -> None:
        if value not in self.values:
            raise invalid(path, "not one of the choices",
                          f"{_show(value)}; expected one of {', '.join(map(str, self.values))}")

    def schema(self, form: str) -> dict:
        return {"enum": list(self.values)}


class MaxLen(Constraint):
    """A str, bytes, list or dict of at most `n` items (characters, bytes, entries)."""

    def __init__(self, n: int) -> None:
        self.n = int(n)

    def check(self, value: Any, path: str) -> None:
        if len(value) > self.n:
            raise invalid(path, "too long", f"{len(value)} items, at most {self.n}")

    def schema(self, form: str) -> dict:
        # bytes have no JSON Schema type on the wire (msgpack bin): nothing to say there.
        return {"maxLength": self.n, "maxItems": self.n, "maxProperties": self.n}


Dim = "int | tuple[int, int]"


class Array(Constraint):
    """A numpy array of a given dtype and shape.

    Args:
        dtype: exact dtype (``"float64"``: native byte order), None for any.
        dims: one entry per dimension: an int (exact size) or (min, max); None: any shape.
        finite: every element finite (floats).
        bound: every element within [-bound, bound].
        increasing: 1-D and strictly increasing (times).
    """

    def __init__(self, dtype: str | None = None, dims: Sequence[int | tuple[int, int]] | None = None, *,
                 finite: bool = False, bound: float | None = None, increasing: bool = False) -> None:
        self.dtype = np.dtype(dtype) if dtype is not None else None
        self.dims = None if dims is None else [d if isinstance(d, tuple) else (d, d) for d in dims]
        self.finite, self.bound, self.increasing = finite, bound, increasing

    def check(self, value: Any, path: str) -> None:
        # Few numpy calls: on the small arrays of the hot path each costs 1-3 µs.
        arr: np.ndarray = value
        if self.dtype is not None and arr.dtype != self.dtype:
            raise invalid(path, "wrong dtype", f"{arr.dtype.str}, expected {self.dtype.str}")
        if self.dims is not None:
            if arr.ndim != len(self.dims):
                raise invalid(path, "wrong shape", f"{arr.shape}, expected {len(self.dims)} dimension(s)")
            for i, (n, (lo, hi)) in enumerate(zip(arr.shape, self.dims)):
                if n < lo or n > hi:
                    what = "too long" if n > hi and lo != hi else "wrong shape"
                    raise invalid(path, what, f"{arr.shape}: dimension {i} is {n}, expected "
                                  + (f"{lo}" if lo == hi else f"{lo} .. {hi}"))
        if arr.size == 0:
            return
        kind = arr.dtype.kind
        if arr.size <= _SMALL and kind in "iuf":
            # Python on the list is 3-5x cheaper than numpy reductions on a few values.
            # NaN fails every comparison, so it is refused wherever a bound is checked.
            vals = arr.ravel().tolist()
            b = self.bound
            if b is not None and not all(-b <= x <= b for x in vals):
                what = "not finite" if kind == "f" and not all(x - x == 0 for x in vals) else "out of range"
                raise invalid(path, what, "NaN or infinity in the array" if what == "not finite"
                              else f"values beyond ±{b:g}")
            if b is None and self.finite and kind == "f" and not all(x - x == 0 for x in vals):
                raise invalid(path, "not finite", "NaN or infinity in the array")
            if self.increasing and (arr.ndim != 1 or not all(x < y for x, y in zip(vals, vals[1:]))):
                raise invalid(path, "not increasing", "expected strictly increasing values")
            return
        if self.bound is not None and kind in "iuf":
            lo, hi = arr.min(), arr.max()        # a NaN propagates into both
            if not (lo >= -self.bound and hi <= self.bound):
                if kind == "f" and not np.isfinite(arr).all():
                    raise invalid(path, "not finite", "NaN or infinity in the array")
                raise invalid(path, "out of range", f"values beyond ±{self.bound:g}")
        elif self.finite and kind in "fc" and not np.isfinite(arr).all():
            raise invalid(path, "not finite", "NaN or infinity in the array")
        if self.increasing:
            if arr.ndim != 1 or (arr.size > 1 and not (arr[1:] > arr[:-1]).all()):
                raise invalid(path, "not increasing", "expected strictly increasing values")

    def schema(self, form: str) -> dict:
        if form != "wire":
            out: dict = {}
            if self.dims:
                out["minItems"], out["maxItems"] = self.dims[0]
            return out
        props: dict = {}
        if self.dtype is not None:
            props["dtype"] = {"const": self.dtype.str}
        if self.dims is not None:
            props["shape"] = {"prefixItems": [{"const": lo} if lo == hi else {"minimum": lo, "maximum": hi}
                                              for lo, hi in self.dims],
                              "minItems": len(self.dims), "maxItems": len(self.dims)}
        return {"properties": props} if props else {}


def constraints_of(metadata: Iterable[Any]) -> list[Constraint]:
    """The Constraint objects among an Annotated type's metadata."""
    return [m for m in metadata if isinstance(m, Constraint)]
