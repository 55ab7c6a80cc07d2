"""replay.io.reader parses an MCAP summary once per file per process (a replay asks for it
three to four times), and parses it afresh when the file changed, even in place with the
same size and modification time."""

from __future__ import annotations

import io
import os

import pytest
from mcap.reader import SeekingReader
from mcap.writer import Writer

from replay.io import mcapfile as rd


def _log(topic: str, n: int = 5) -> bytes:
    buf = io.BytesIO()
    w = Writer(buf)
    w.start()
    sid = w.register_schema("offnao.VisionBall", "jsonschema", b"{}")
    cid = w.register_channel(topic, "json", sid)
    for i in range(n):
        w.add_message(cid, log_time=i * 1000, publish_time=i * 1000, data=b'{"frame": %d}' % i)
    w.add_metadata("offnao", {"scenario": topic[:9]})
    w.finish()
    return buf.getvalue()


@pytest.fixture
def parses(monkeypatch):
    """The number of summaries mcap's reader parsed."""
    calls = []
    real = SeekingReader.get_summary

    def counted(self):
        calls.append(1)
        return real(self)

    monkeypatch.setattr(SeekingReader, "get_summary", counted)
    monkeypatch.setattr(rd, "SUMMARIES", {})
    return calls


def test_a_summary_is_parsed_once_for_every_reader_of_the_file(tmp_path, parses):
    p = tmp_path / "a.mcap"
    p.write_bytes(_log("/robot/1/vision/ball"))
    assert rd.summary_counts(p) == {"/robot/1/vision/ball": 5}
    assert rd.read_metadata(p) == {"offnao": {"scenario": "/robot/1/"}}
    assert rd.summary_counts(p) == {"/robot/1/vision/ball": 5}
    assert len(parses) == 1


def test_a_file_rewritten_in_place_with_the_same_size_and_time_is_read_afresh(tmp_path, parses):
    a, b = _log("/robot/1/vision/ball"), _log("/robot/2/vision/ball")
    assert len(a) == len(b) and a != b
    p = tmp_path / "log.mcap"
    p.write_bytes(a)
    st = os.stat(p)
    assert rd.summary_counts(p) == {"/robot/1/vision/ball": 5}
    with open(p, "r+b") as f:                           # the same inode, the same size
        f.write(b)
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns))    # and the same modification time
    assert (os.stat(p).st_ino, os.stat(p).st_size, os.stat(p).st_mtime_ns) == (st.st_ino, st.st_size, st.st_mtime_ns)
    assert rd.summary_counts(p) == {"/robot/2/vision/ball": 5}
    assert rd.read_metadata(p) == {"offnao": {"scenario": "/robot/2/"}}
    assert len(parses) == 2


def test_the_cache_keeps_a_few_files_only(tmp_path, parses):
    for i in range(rd.SUMMARIES_KEPT + 3):
        p = tmp_path / f"{i}.mcap"
        p.write_bytes(_log(f"/robot/{i % 10}/vision/ball"))
        assert rd.summary_counts(p) == {f"/robot/{i % 10}/vision/ball": 5}
    assert len(rd.SUMMARIES) == rd.SUMMARIES_KEPT
