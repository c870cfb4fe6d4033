"""Every registered message type through a real MCAP file, read back three ways:
our BagReader, the mcap package's own reader, and after `export --json`."""
from __future__ import annotations

import json

import random

import jsonschema
import msgpack
import pytest
from mcap.decoder import DecoderFactory
from mcap.reader import make_reader

from ctroad.bag.reader import BagReader
from ctroad.bag.rewrite import export_json
from ctroad.bag.schema import json_schema, schema_bytes, to_jsonable
from ctroad.bag.writer import BagWriter
from ctroad.messages import all_topics, decode, encode, message_types
from ctroad.messages.samples import bad_values, valid_message
from ctroad.runtime.introspect import load_all_message_types

from .support import sample_message

load_all_message_types()
import ctroad.messages.avatar  # noqa: E402,F401  (the pipeline's types must be among them)


def every_type_on_a_topic() -> list[tuple[str, type]]:
    """(topic, type) for every registered type: its registered topic, else a test one."""
    by_type = {t.msg_type.TYPE_NAME: t.name for t in all_topics()}
    return [(by_type.get(name, "/test/" + name.replace("/", "_")), cls)
            for name, cls in sorted(message_types().items())]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    path = tmp_path_factory.mktemp("rt") / "all.mcap"
    sent = []
    with BagWriter(path, chunk_size=4096) as w:    # small chunks: several per file
        for i, (topic, cls) in enumerate(every_type_on_a_topic()):
            msg = sample_message(cls)
            body = encode(msg)
            cid = w.channel(topic, cls.TYPE_NAME, cls.VERSION, cls)
            for k in range(3):
                w.write(cid, 1_000_000_000 + 10 * (3 * i + k), 500 + i, body, sequence=k + 1)
                sent.append((topic, 1_000_000_000 + 10 * (3 * i + k), body))
    return path, sent


def test_the_pipeline_types_are_covered():
    names = {cls.TYPE_NAME for _, cls in every_type_on_a_topic()}
    assert {"ctroad/SceneInfo", "ctroad/PlanRequest", "ctroad/GroupPlan", "ctroad/AvatarState",
            "ctroad/RunSummary", "ctroad/Heartbeat", "ctroad/DemoSample"} <= names


def test_our_reader_gives_back_every_message_and_time(written):
    path, sent = written
    with BagReader(path) as bag:
        got = [(m.topic, m.log_time_ns, m.data, m.decode()) for m in bag.messages()]
        assert bag.tail.finished
    assert [(t, ts, d) for t, ts, d, _ in got] == sent
    for topic, _, data, msg in got:
        assert encode(msg) == data            # arrays, bytes, nested messages all equal


def test_topic_and_time_filters(written):
    path, sent = written
    t0, t1 = sent[3][1], sent[9][1]
    with BagReader(path) as bag:
        got = [(m.topic, m.log_time_ns) for m in bag.messages(start_ns=t0, end_ns=t1)]
        one = [m.topic for m in bag.messages(topics=[sent[5][0]])]
    assert got == [(t, ts) for t, ts, _ in sent if t0 <= ts < t1]
    assert one == [sent[5][0]] * 3


class MsgpackDecoders(DecoderFactory):
    """Plugs our codec into the mcap package's reader by encoding name."""

    def decoder_for(self, message_encoding, schema):
        if message_encoding != "msgpack" or schema is None:
            return None
        return lambda data: decode(data, "?", message_types()[schema.name])


def test_the_mcap_package_reads_the_file_with_its_index(written):
    path, sent = written
    with open(path, "rb") as f:
        r = make_reader(f, decoder_factories=[MsgpackDecoders()])
        summary = r.get_summary()
        assert summary.statistics.message_count == len(sent)
        assert summary.statistics.chunk_count > 1 and summary.chunk_indexes
        for ch in summary.channels.values():
            assert ch.message_encoding == "msgpack"
            schema = summary.schemas[ch.schema_id]
            assert schema.encoding == "jsonschema" and schema.name == ch.metadata["type"]
            assert json.loads(schema.data)["title"] == schema.name
        got = [(c.topic, m.log_time, m.data) for _, c, m in r.iter_messages(log_time_order=True)]
        assert got == sent
        for _, c, m, msg in r.iter_decoded_messages(topics=["/plan/request"]):
            assert encode(msg) == m.data and msg.TYPE_NAME == "ctroad/PlanRequest"


def test_json_export_is_plain_json_with_json_schemas(written, tmp_path):
    path, sent = written
    out = tmp_path / "all.json.mcap"
    rep = export_json(path, out)
    assert rep.messages == len(sent) and not rep.skipped
    with open(out, "rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        for schema, ch, m in r.iter_messages():
            assert ch.message_encoding == "json" and schema.encoding == "jsonschema"
            value = json.loads(m.data)
            assert value == to_jsonable(decode(dict((t, d) for t, _, d in sent)[ch.topic], ch.topic))
            assert set(value) == set(json.loads(schema.data)["properties"])
        assert summary.statistics.message_count == len(sent)
    # numpy arrays as nested lists, bytes as base64
    req = next(json.loads(m.data) for _, c, m in make_reader(open(out, "rb")).iter_messages(topics=["/plan/request"]))
    assert isinstance(req["times_ns"], list)


def test_schema_describes_fields_with_types():
    from ctroad.messages.avatar import GroupPlan
    s = json_schema(GroupPlan)
    assert s["properties"]["segment"] == {"type": "integer", "minimum": 0, "maximum": 2**63 - 1}
    assert s["properties"]["keyframes"]["type"] == "array"
    assert s["properties"]["group"]["enum"] == ["waist", "hl", "hr"]
    assert "segment" in s["required"] and s["additionalProperties"] is False


@pytest.mark.parametrize("topic, cls", every_type_on_a_topic(), ids=lambda x: getattr(x, "TYPE_NAME", x))
def test_every_body_validates_against_its_wire_schema_after_plain_msgpack(topic, cls):
    """What a generic tool does with a recorded channel: msgpack.unpackb, then the
    channel's JSON Schema, with no knowledge of ctroad."""
    rng = random.Random(cls.TYPE_NAME)
    validator = jsonschema.Draft202012Validator(json.loads(schema_bytes(cls)))
    for extreme in (False, True):
        for _ in range(10):
            body = msgpack.unpackb(encode(valid_message(cls, rng, extreme)))
            validator.validate(body)
    for bad in bad_values(cls):          # what JSON Schema can say about values, it says
        body = msgpack.unpackb(encode(bad.apply(valid_message(cls, rng), rng)), strict_map_key=False)
        if bad.what in ("out of range", "not one of the choices", "wrong dtype") and "bytes" not in bad.what:
            assert not validator.is_valid(body), (bad.field, bad.what)
