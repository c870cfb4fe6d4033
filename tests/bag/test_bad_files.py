"""Bad, truncated and damaged files: clear errors, or every complete record read."""
from __future__ import annotations

import pytest
from mcap.reader import make_reader

from ctroad.bag import BagError
from ctroad.bag.info import bag_info
from ctroad.bag.reader import BagReader
from ctroad.bag.rewrite import recover
from ctroad.bag.writer import BagWriter
from ctroad.messages import encode
from ctroad.messages.demo import DemoSample

import numpy as np

from .support import ctroad


def write_samples(path, n=300, chunk_size=2048, compression="zstd", finish=True):
    w = BagWriter(path, compression=compression, chunk_size=chunk_size).open()
    cid = w.channel("/demo/data", DemoSample.TYPE_NAME, DemoSample.VERSION, DemoSample)
    for i in range(n):
        w.write(cid, 10_000 + i, 5_000 + i, encode(DemoSample(i, i, i / 3, np.arange(16, dtype=np.uint8))), i)
    if finish:
        w.close()
    else:
        w.flush()
    return w


def seqs(path):
    with BagReader(path) as bag:
        return [m.decode().seq for m in bag.messages()], bag.tail


def test_missing_empty_and_not_mcap_files_say_so(tmp_path):
    with pytest.raises(BagError, match="cannot open .*nope.mcap"):
        BagReader(tmp_path / "nope.mcap").open()
    (tmp_path / "empty.mcap").write_bytes(b"")
    with pytest.raises(BagError, match="not an MCAP file.*empty"):
        bag_info(tmp_path / "empty.mcap")
    (tmp_path / "text.mcap").write_text("hello, this is not a log\n" * 10)
    with pytest.raises(BagError, match="not an MCAP file"):
        bag_info(tmp_path / "text.mcap")
    r = ctroad("bag", "info", str(tmp_path / "text.mcap"))
    assert r.returncode == 2 and "ctroad bag: error:" in r.stderr and "not an MCAP file" in r.stderr
    assert "Traceback" not in r.stderr


def test_every_cut_of_a_file_reads_a_prefix_of_its_messages(tmp_path):
    full = tmp_path / "full.mcap"
    write_samples(full)
    want, tail = seqs(full)
    assert want == list(range(300)) and tail.finished
    data = full.read_bytes()
    counts = []
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[:30])                         # inside the header record
    with pytest.raises(BagError, match="without a header record"):
        seqs(p)
    for cut in range(43, len(data), max(1, len(data) // 97)):
        p.write_bytes(data[:cut])
        got, tail = seqs(p)
        assert got == want[:len(got)], cut
        assert not tail.finished and tail.good_bytes <= cut == tail.file_bytes
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] >= 250   # nothing but the cut-off chunk lost


def test_a_damaged_chunk_is_reported_naming_where_and_the_rest_counted(tmp_path):
    p = tmp_path / "bad.mcap"
    write_samples(p, compression="none")
    data = bytearray(p.read_bytes())
    at = data.find(b"ctroad/DemoSample", len(data) // 2)   # a message body in a middle chunk
    data[at:at + 6] = b"XXXXXX"
    p.write_bytes(bytes(data))
    with pytest.raises(BagError, match=r"damaged chunk at byte \d+ \(log time \d+ .. \d+ ns\)"):
        list(BagReader(p).open().messages())         # a reader asked for everything says where
    info = bag_info(p)                               # info reports what the other chunks hold
    assert len(info.damage) == 1 and "damaged chunk at byte" in info.damage[0]
    assert 250 < info.topics["/demo/data"].count < 300 and info.tail.finished
    r = ctroad("bag", "info", str(p))
    assert r.returncode == 3, r.stderr                # "damaged", distinct from 0 and from 2
    assert "DAMAGED: 1 record(s) skipped" in r.stdout and "Traceback" not in r.stderr
    out = tmp_path / "rec.mcap"
    rep = recover(p, out)                           # skips that chunk, keeps the others
    assert len(rep.damage) == 1 and 250 < rep.messages < 300
    got = seqs(out)[0]
    lost = sorted(set(range(300)) - set(got))
    assert got == sorted(got) and lost == list(range(lost[0], lost[-1] + 1))  # one run: one chunk
    assert "skipped: " in rep.format()


def test_an_unfinished_file_opens_with_the_mcap_reader_and_recover_completes_it(tmp_path):
    p = tmp_path / "open.mcap"
    w = write_samples(p, n=200, finish=False)       # flushed, never finished: like kill -9
    with open(p, "rb") as f:                        # the mcap package's own reader, no repair
        reader = make_reader(f)
        assert reader.get_summary() is None         # summary-less: it reads front to back
        assert [m.sequence for _, _, m in reader.iter_messages()] == list(range(200))
        assert reader.get_header().profile == "ctroad"
    info = bag_info(p)
    assert not info.tail.finished and info.topics["/demo/data"].count == 200
    out = tmp_path / "fixed.mcap"
    r = ctroad("bag", "recover", str(p), "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "200 messages" in r.stdout and "unfinished" in r.stdout
    with open(out, "rb") as f:
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == 200
        assert [m.sequence for _, _, m in reader.iter_messages()] == list(range(200))
    assert bag_info(out).tail.finished
    w._file.close()
    with pytest.raises(BagError, match="onto itself"):
        recover(out, out)
