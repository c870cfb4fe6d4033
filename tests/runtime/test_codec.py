"""The codec: round trips, and every kind of bad frame raising DecodeError with the topic."""
from __future__ import annotations

from dataclasses import dataclass, field

import struct

import msgpack
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from ctroad.messages import DecodeError, Message, TopicError, decode, encode, lookup, topic
from ctroad.messages.demo import DEMO_DATA, DemoConfig, DemoSample
from ctroad.messages.runtime import Heartbeat


@dataclass
class Rich(Message, type_name="test/Rich", version=3):
    a: int
    b: float
    c: str | None
    arr: np.ndarray
    items: list[int] = field(default_factory=list)
    table: dict[str, float] = field(default_factory=dict)
    pair: tuple[int, str] = (0, "")
    inner: DemoConfig | None = None


def test_round_trip_of_every_field_kind():
    m = Rich(1, 2.5, None, np.arange(12, dtype=np.float32).reshape(3, 4), [1, 2], {"x": 1.0},
             (3, "y"), DemoConfig(2.0, "g"))
    out = decode(encode(m), "/t", Rich)
    assert (out.a, out.b, out.c, out.items, out.table, out.pair, out.inner) == \
        (1, 2.5, None, [1, 2], {"x": 1.0}, (3, "y"), DemoConfig(2.0, "g"))
    assert out.arr.dtype == np.float32 and out.arr.shape == (3, 4)
    np.testing.assert_array_equal(out.arr, m.arr)


@settings(max_examples=60, deadline=None)
@given(hnp.arrays(dtype=st.sampled_from([np.uint8, np.int32, np.float64, np.complex64, np.bool_,
                                         np.dtype(">f4")]),
                  shape=hnp.array_shapes(min_dims=0, max_dims=4, max_side=5)))
def test_arrays_survive_bit_for_bit(arr):
    out = decode(encode(DemoSample(1, 2, 0.5, arr)), "/t", DemoSample).payload
    assert out.dtype == arr.dtype and out.shape == arr.shape
    assert out.tobytes() == arr.tobytes()


def test_non_contiguous_array_is_sent_in_c_order():
    a = np.arange(20).reshape(4, 5)[:, ::2]
    np.testing.assert_array_equal(decode(encode(DemoSample(1, 2, 0.5, a)), "/t").payload, a)


def _body(type_name, version, fields):
    return msgpack.packb([type_name, version, fields], use_bin_type=True)


def _ext(dtype: bytes, shape: tuple, raw: bytes) -> msgpack.ExtType:
    """An array in older builds' wire form (msgpack extension 1), which logs still hold."""
    return msgpack.ExtType(1, struct.pack(f"<B{len(dtype)}sB{len(shape)}q", len(dtype), dtype,
                                          len(shape), *shape) + raw)


def _arr(dtype: str, shape: list, raw: bytes) -> dict:
    return {"dtype": dtype, "shape": shape, "data": raw}


GOOD = {"seq": 1, "stamp_ns": 2, "value": 0.5, "payload": _arr("|u1", [2], b"ab")}


@pytest.mark.parametrize("body, reason", [
    (b"\xc1\xff garbage", "not msgpack"),
    (msgpack.packb({"a": 1}), "not a message envelope"),
    (_body("no/Such", 1, {}), "unknown message type"),
    (_body("ctroad/DemoSample", 9, GOOD), "version 9"),
    (_body("ctroad/DemoSample", 1, {k: v for k, v in GOOD.items() if k != "value"}), "missing field: ctroad/DemoSample: value"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "extra": 1}), "unexpected field: ctroad/DemoSample: extra"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "seq": "one"}), "field seq: wrong type: expected int, got str"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "seq": True}), "field seq: wrong type: expected int, got bool"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": [1, 2]}), "expected numpy array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _arr("<f8", [3], b"ab")}), "do not match"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _arr("<f8", [-1, -2], b"ab")}), "malformed array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _arr("|O", [1], b"abcdefgh")}), "dtype object"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _arr("zz9", [1], b"a")}), "malformed array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": {"dtype": "<f8", "shape": [1]}}), "malformed array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _arr("<f8", [1], "text")}), "malformed array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _arr("<f8", [2**64 - 1], b"")}), "malformed array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _ext(b"<f8", (3,), b"ab")}), "do not match"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _ext(b"<f8", (-1, -2), b"ab")}), "do not match"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _ext(b"|O", (1,), b"abcdefgh")}), "dtype object"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": _ext(b"zz9", (1,), b"a")}), "malformed array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": msgpack.ExtType(1, b"\x05ab")}), "malformed array"),
    (_body("ctroad/DemoSample", 1, {**GOOD, "payload": msgpack.ExtType(7, b"")}), "unknown msgpack extension"),
    (_body("ctroad/DemoConfig", 1, {"gain": 1.0, "label": "x"}), "expected message type 'ctroad/DemoSample'"),
])
def test_bad_frames_raise_one_named_error(body, reason):
    with pytest.raises(DecodeError) as e:
        decode(body, "/demo/data", DemoSample)
    assert e.value.topic == "/demo/data"
    assert reason in e.value.reason
    assert "/demo/data" in str(e.value)
    assert e.value.kind and e.value.kind in e.value.reason


def test_the_wire_form_is_plain_msgpack():
    """No extension types: a generic msgpack decoder sees maps, lists and bytes."""
    m = Rich(1, 2.5, None, np.arange(6, dtype="<i4").reshape(2, 3), inner=DemoConfig(2.0, "g"))
    plain = msgpack.unpackb(encode(m))
    assert plain[:2] == ["test/Rich", 3]
    assert plain[2]["arr"] == {"dtype": "<i4", "shape": [2, 3], "data": m.arr.tobytes()}
    assert plain[2]["inner"] == ["ctroad/DemoConfig", 1, {"gain": 2.0, "label": "g"}]


def test_older_builds_extension_types_still_decode():
    """Logs recorded before the plain wire form (arrays as extension 1, nested messages
    as extension 2) read as they did."""
    raw = np.arange(3, dtype="<f8")
    inner = msgpack.ExtType(2, _body("ctroad/DemoConfig", 1, {"gain": 2.0, "label": "g"}))
    body = _body("test/Rich", 3, {"a": 1, "b": 2.5, "c": None, "arr": _ext(b"<f8", (3,), raw.tobytes()),
                                  "items": [], "table": {}, "pair": [0, ""], "inner": inner})
    out = decode(body, "/t", Rich)
    np.testing.assert_array_equal(out.arr, raw)
    assert out.inner == DemoConfig(2.0, "g")


def test_oversized_frame_is_refused_unread():
    with pytest.raises(DecodeError, match="exceeds the 100-byte limit"):
        decode(b"\x00" * 101, "/demo/data", DemoSample, max_bytes=100)


def test_int_is_accepted_for_float_but_not_the_reverse():
    ok = _body("ctroad/DemoConfig", 1, {"gain": 2, "label": "x"})
    assert decode(ok, "/t", DemoConfig).gain == 2.0 and type(decode(ok, "/t").gain) is float
    with pytest.raises(DecodeError, match="expected int, got float"):
        decode(_body("ctroad/DemoSample", 1, {**GOOD, "seq": 1.0}), "/t")


def test_unencodable_value_is_a_type_error():
    with pytest.raises(TypeError, match="object"):
        encode(DemoSample(1, 2, 0.5, np.array([object()])))
    with pytest.raises(TypeError):
        encode({"not": "a message"})


def test_type_names_and_topics_cannot_be_spelled_twice():
    with pytest.raises(TypeError, match="already used"):
        @dataclass
        class Clash(Message, type_name="ctroad/Heartbeat"):
            x: int
    with pytest.raises(TopicError, match="already registered"):
        topic("/demo/data", Heartbeat)
    with pytest.raises(TopicError, match="bad topic name"):
        topic("no_slash", Heartbeat)
    assert lookup("/demo/data") is not None and lookup("/demo/data").msg_type is DemoSample
    with pytest.raises(TopicError, match="unknown topic"):
        lookup("/nope")
    assert DEMO_DATA.name == "/demo/data"


_plain = st.recursive(
    st.none() | st.booleans() | st.integers(-2**63, 2**64 - 1) | st.floats() | st.text(max_size=8)
    | st.binary(max_size=8),
    lambda kids: st.lists(kids, max_size=4) | st.dictionaries(st.text(max_size=4), kids, max_size=4),
    max_leaves=12)


@settings(max_examples=300, deadline=None)
@given(st.one_of(
    st.binary(max_size=64),
    st.builds(lambda f: _body("ctroad/DemoSample", 1, f), st.dictionaries(
        st.sampled_from(["seq", "stamp_ns", "value", "payload", "x"]), _plain, max_size=5)),
    st.builds(lambda t, v, f: msgpack.packb([t, v, f]), st.sampled_from(
        ["ctroad/DemoSample", "ctroad/Heartbeat", "test/Rich", "x"]), st.integers(0, 3), _plain),
    st.builds(lambda code, data: _body("ctroad/DemoSample", 1, {**GOOD, "payload": msgpack.ExtType(code, data)}),
              st.integers(0, 3), st.binary(max_size=40)),
    st.builds(lambda d, shape, data: _body("ctroad/DemoSample", 1, {**GOOD, "payload": _arr(d, shape, data)}),
              st.sampled_from(["<f8", "|u1", "<i8", ">f4", "|O", "x", "V3"]),
              st.lists(st.integers(-2, 2**64 - 1), max_size=4), st.binary(max_size=40)),
))
def test_any_bytes_give_a_message_or_decode_error(data):
    """Whatever arrives, decode never raises anything but DecodeError."""
    try:
        msg = decode(data, "/fuzz")
    except DecodeError as exc:
        assert exc.topic == "/fuzz"
    else:
        assert isinstance(msg, Message)


def test_plan_answers_of_older_builds_decode_without_their_timing():
    """Logs hold /plan/root and /plan/<group> messages from before the hop timing: a
    version 3 RootPlan decodes with no elapsed time, a version 2 GroupPlan with no start
    time."""
    from ctroad.messages.avatar import GroupPlan, RootPlan

    root = RootPlan(4, True, np.zeros(3), np.array([0, 200_000_000], np.int64), np.zeros((2, 3)), np.zeros(2), 9,
                    "", 123, [], 0.25)
    fields = msgpack.unpackb(encode(root), raw=False)[2]
    assert fields.pop("elapsed_s") == 0.25
    old = decode(_body("ctroad/RootPlan", 3, fields), "/plan/root", RootPlan)
    assert old.elapsed_s == 0.0 and old.deadline_ns == 123 and old.checks == 9
    group = GroupPlan(4, "hl", "ctroadmap", True, np.zeros((2, 4)), 3, 40, 0, 0.01, False, "", 0, 2, False, 77)
    fields = msgpack.unpackb(encode(group), raw=False)[2]
    assert fields.pop("started_ns") == 77
    old = decode(_body("ctroad/GroupPlan", 2, fields), "/plan/hl", GroupPlan)
    assert old.started_ns == 0 and old.checks == 40
