"""Every MCAP layout mcap's own writer can make reads the same records, with and without
start_ns seeking; plus files written by mcap's Writer directly (a foreign tool)."""

from __future__ import annotations

import io
import random

import pytest
from mcap.reader import SeekingReader
from mcap.writer import CompressionType, IndexType, Writer

from replay.core import records as r
from replay.io.reader import LogReader
from replay.io.writer import LogWriter

from test_records import SAMPLES, float_bits, topic_for

NO_SUMMARY = dict(use_statistics=False, use_summary_offsets=False, index_types=IndexType.NONE,
                  repeat_channels=False, repeat_schemas=False)

VARIANTS: dict[str, dict] = {
    "default": {},
    "unchunked": dict(use_chunking=False),
    "unchunked-no-summary": dict(use_chunking=False, **NO_SUMMARY),
    "no-summary": NO_SUMMARY,
    "no-statistics": dict(use_statistics=False),
    "no-summary-offsets": dict(use_summary_offsets=False),
    "no-indexes": dict(index_types=IndexType.NONE),
    "chunk-index-only": dict(index_types=IndexType.CHUNK),
    "message-index-only": dict(index_types=IndexType.MESSAGE),
    "no-repeat": dict(repeat_channels=False, repeat_schemas=False),
    "no-repeat-channels": dict(repeat_channels=False),
    "no-repeat-schemas": dict(repeat_schemas=False),
    "no-repeat-tiny-chunks": dict(repeat_channels=False, repeat_schemas=False, chunk_size=1),
    "uncompressed": dict(compression=CompressionType.NONE),
    "lz4": dict(compression=CompressionType.LZ4),
    "zstd": dict(compression=CompressionType.ZSTD),
    "lz4-small-chunks": dict(compression=CompressionType.LZ4, chunk_size=300),
    "tiny-chunks": dict(chunk_size=1),
    "small-chunks": dict(chunk_size=200),
    "no-crcs": dict(enable_crcs=False, chunk_size=500),
    "data-crcs": dict(enable_data_crcs=True, chunk_size=500),
}


def _records() -> list[tuple[str, int, r.Record]]:
    rng = random.Random(7)
    out = []
    for i in range(60):
        t = 1_000_000_000 + i * 33_000_000
        for rtype in r.ALL_TYPES:
            if rng.random() < 0.5:
                recs = SAMPLES[rtype]
                out.append((topic_for(rtype, 1 + i % 3), t, recs[i % len(recs)]))
    return out


RECORDS = _records()
TIMES = sorted({t for _, t, _ in RECORDS})


def _write(path, records, **opts):
    chunk_size = opts.pop("chunk_size", 4096)
    compression = opts.pop("compression", CompressionType.ZSTD)
    with LogWriter(path, chunk_size=chunk_size, compression=compression, **opts) as w:
        for topic, t, rec in records:
            w.write(topic, rec, t)


@pytest.fixture(scope="module")
def variant_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("layouts")
    files = {}
    for name, opts in VARIANTS.items():
        files[name] = d / f"{name}.mcap"
        _write(files[name], RECORDS, **dict(opts))
    return files


def _triples(msgs):
    return [(m.topic, m.log_time_ns, m.record) for m in msgs]


@pytest.mark.parametrize("name", VARIANTS)
def test_variant_reads_every_record(variant_files, name):
    reader = LogReader(variant_files[name])
    msgs = list(reader)
    assert _triples(msgs) == RECORDS
    assert [float_bits(m.record) for m in msgs] == [float_bits(x[2]) for x in RECORDS]
    assert all(m.status == "ok" for m in msgs)
    st = reader.stats
    assert st.messages == len(RECORDS) and st.invalid == 0 and not st.truncated
    assert st.metadata["offnao"] == {"format_version": r.FORMAT_VERSION}
    assert set(st.schemas) == {r.schema_name(type(x[2])) for x in RECORDS}


@pytest.mark.parametrize("name", VARIANTS)
@pytest.mark.parametrize("at", [0, 1, 17, len(TIMES) // 2, len(TIMES) - 1])
def test_variant_seeks_to_start_ns(variant_files, name, at):
    start = TIMES[at]
    for s in (start, start + 1, start - 1):
        reader = LogReader(variant_files[name], start_ns=s)
        msgs = list(reader)
        assert _triples(msgs) == [x for x in RECORDS if x[1] >= s], (name, s)
        assert not reader.stats.truncated and reader.stats.invalid == 0


@pytest.mark.parametrize("name", ["default", "no-repeat", "unchunked", "no-summary", "tiny-chunks"])
def test_variant_time_range_and_filters(variant_files, name):
    start, end = TIMES[10], TIMES[40]
    msgs = list(LogReader(variant_files[name], start_ns=start, end_ns=end, robots=[2],
                          topics={"/robot/2/odometry", "/game", "/robot/1/odometry"}))
    assert _triples(msgs) == [x for x in RECORDS if start <= x[1] < end
                              and x[0] in ("/robot/2/odometry", "/game")]
    assert msgs, "the filter kept nothing: the test data is too thin"


@pytest.mark.parametrize("name", VARIANTS)
def test_seek_past_the_end_is_empty_not_truncated(variant_files, name):
    reader = LogReader(variant_files[name], start_ns=TIMES[-1] + 1)
    assert list(reader) == []
    assert not reader.stats.truncated and reader.stats.invalid == 0


def test_the_variants_really_differ(variant_files):
    """Guard the fixtures: the layouts are what their names say."""
    def summary(name):
        with open(variant_files[name], "rb") as f:
            return SeekingReader(f).get_summary()

    assert summary("no-summary") is None
    assert summary("default").chunk_indexes and summary("default").statistics
    assert not summary("unchunked").chunk_indexes
    assert summary("no-statistics").statistics is None
    assert summary("no-repeat").channels == {} and summary("no-repeat").schemas == {}
    assert summary("no-repeat-channels").channels == {} and summary("no-repeat-channels").schemas
    assert len(summary("tiny-chunks").chunk_indexes) == len(RECORDS)
    assert {ci.compression for ci in summary("lz4").chunk_indexes} == {"lz4"}
    assert {ci.compression for ci in summary("uncompressed").chunk_indexes} == {""}
    sizes = {n: variant_files[n].stat().st_size for n in ("default", "uncompressed", "lz4")}
    assert sizes["default"] < sizes["uncompressed"] and sizes["lz4"] < sizes["uncompressed"]
    # the reason the reader must not rely on mcap's SeekingReader
    with open(variant_files["no-repeat"], "rb") as f:
        with pytest.raises(KeyError):
            list(SeekingReader(f).iter_messages())


def test_seeking_with_chunks_out_of_time_order(tmp_path):
    """Chunks whose time ranges overlap or run backwards must not hide messages."""
    rng = random.Random(3)
    records = []
    for i in range(300):
        t = rng.randrange(0, 10_000) * 1000
        records.append(("/robot/1/vision/ball", t, r.VisionBall(frame=i, seen=False)))
    for name, opts in [("idx", dict(chunk_size=150)),
                       ("norep", dict(chunk_size=150, repeat_channels=False, repeat_schemas=False)),
                       ("nosum", dict(chunk_size=150, **NO_SUMMARY))]:
        path = tmp_path / f"{name}.mcap"
        _write(path, records, **opts)
        expected_all = sorted(records, key=lambda x: x[1])
        for start in [0, 1000, 2_500_000, 5_000_000, 9_999_000, 10**10]:
            reader = LogReader(path, start_ns=start)
            got = _triples(reader)
            assert got == [x for x in expected_all if x[1] >= start], (name, start)
            assert reader.stats.non_monotonic == 0


def _foreign(path, chunked: bool, **opts):
    """What another tool might write: mcap's Writer, channels declared late and twice
    over, offnao schema names with different schema text, no offnao metadata."""
    with open(path, "wb") as f:
        w = Writer(f, use_chunking=chunked, **opts)
        w.start(profile="ros3", library="cpp-logger")
        sid = w.register_schema("offnao.Odometry", "jsonschema", b'{"type":"object"}')
        s2 = w.register_schema("offnao.GameState", "jsonschema", b"")
        c_game = w.register_channel("/game", "json", s2, metadata={"k": "v"})
        w.add_message(c_game, log_time=5, data=b'{"state":"ready","extra":1}', publish_time=0)
        c1 = w.register_channel("/robot/4/odometry", "json", sid)
        for i in range(50):
            w.add_message(c1, log_time=10 + i, publish_time=0, sequence=i,
                          data=b'{"turn_rad":0,"left_mm":-1,"forward_mm":%d}' % i)
        w.add_attachment(log_time=3, create_time=3, name="calib.json", media_type="application/json",
                         data=b"{}")
        w.finish()


@pytest.mark.parametrize("chunked", [True, False])
@pytest.mark.parametrize("opts", [{}, NO_SUMMARY, dict(repeat_channels=False),
                                  dict(compression=CompressionType.LZ4, chunk_size=64)],
                         ids=["summary", "no-summary", "no-repeat-channels", "lz4"])
def test_foreign_mcap_writer_files(tmp_path, chunked, opts):
    path = tmp_path / "f.mcap"
    _foreign(path, chunked, **opts)
    reader = LogReader(path)
    msgs = list(reader)
    assert [m.status for m in msgs] == ["ok"] * 51
    assert msgs[0].record == r.GameState(state="ready")
    assert [m.record.forward_mm for m in msgs[1:]] == [float(i) for i in range(50)]
    assert all(m.robot == 4 for m in msgs[1:])
    assert reader.stats.attachments == 1 and "offnao" not in reader.stats.metadata
    seek = list(LogReader(path, start_ns=30))
    assert [m.log_time_ns for m in seek] == list(range(30, 60))


def test_writer_to_a_stream(tmp_path):
    buf = io.BytesIO()
    with LogWriter(buf) as w:
        w.write("/game", r.GameState(state="finished"), 1)
    path = tmp_path / "s.mcap"
    path.write_bytes(buf.getvalue())
    (m,) = LogReader(path)
    assert m.record == r.GameState(state="finished")
