"""replay.log's reader: validation of foreign messages, the topic / robot / time filters,
log-time ordering, truncated and corrupt files, and bounded memory."""

from __future__ import annotations

import io
import json
import random
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import msgspec
import pytest
from mcap.writer import CompressionType, IndexType, Writer

from replay.core import records as r
from replay.core.errors import LogError
from replay.io.reader import MCAP_MAGIC, LogMessage, LogReader
from replay.io.writer import LogWriter

from test_records import SAMPLES, float_bits, topic_for

ODO = r.Odometry(forward_mm=1.0, left_mm=2.0, turn_rad=0.5)
HEAD = r.HeadAngles(yaw_rad=0.25, pitch_rad=-0.5)


def foreign_log(path, messages, *, schema_text=b'{"type": "object"}', metadata=None,
                **writer_options) -> Path:
    """A log written by another tool with mcap's own writer: ``messages`` are
    (topic, schema_name or None, data bytes, log_time)."""
    with open(path, "wb") as f:
        w = Writer(f, **writer_options)
        w.start(profile="", library="foreign-logger 0.1")
        if metadata is not None:
            w.add_metadata("offnao", metadata)
        schema_ids: dict = {}
        channel_ids: dict = {}
        for topic, schema_name, data, t in messages:
            key = (topic, schema_name)
            if key not in channel_ids:
                sid = 0
                if schema_name is not None:
                    if schema_name not in schema_ids:
                        schema_ids[schema_name] = w.register_schema(
                            schema_name, "jsonschema", schema_text)
                    sid = schema_ids[schema_name]
                channel_ids[key] = w.register_channel(topic, "json", sid)
            w.add_message(channel_ids[key], log_time=t, data=data, publish_time=t)
        w.finish()
    return Path(path)


def odo_json(**over) -> bytes:
    d = {"forward_mm": 1.0, "left_mm": 2.0, "turn_rad": 0.5}
    d.update(over)
    return json.dumps(d).encode()


def read(path, **kw) -> tuple[list[LogMessage], LogReader]:
    reader = LogReader(path, **kw)
    return list(reader), reader


# ------------------------------------------------------------------ validation


def test_extra_fields_are_ignored(tmp_path):
    data = json.dumps({"forward_mm": 1, "left_mm": 2.0, "turn_rad": 0.5,
                       "covariance": [[1, 2], [3, 4]], "source": "c++ logger"}).encode()
    path = foreign_log(tmp_path / "x.mcap", [("/robot/3/odometry", "offnao.Odometry", data, 7)],
                       schema_text=b'{"title": "worded differently", "properties": {}}')
    (m,), reader = read(path)
    assert m.status == "ok" and m.record == ODO and type(m.record) is r.Odometry
    assert m.robot == 3 and m.log_time_ns == 7
    assert reader.stats.invalid == 0 and reader.stats.warnings("x") == []


@pytest.mark.parametrize("bad, needle", [
    ({"turn_rad": None, "drop": "turn_rad"}, "turn_rad"),   # missing
    ({"forward_mm": "1.0"}, "forward_mm"),                 # string
    ({"left_mm": [1.0]}, "left_mm"),                       # list
    ({"turn_rad": True}, "turn_rad"),                      # bool
    ({"turn_rad": {"v": 1}}, "turn_rad"),                  # object
])
def test_missing_or_mistyped_field_invalidates_only_that_message(tmp_path, bad, needle):
    bad = dict(bad)
    d = {"forward_mm": 1.0, "left_mm": 2.0, "turn_rad": 0.5}
    if "drop" in bad:
        del d[bad.pop("drop")]
        bad.pop("turn_rad")
    d.update(bad)
    msgs = [("/robot/1/odometry", "offnao.Odometry", odo_json(), 1),
            ("/robot/1/odometry", "offnao.Odometry", json.dumps(d).encode(), 2),
            ("/robot/1/odometry", "offnao.Odometry", odo_json(turn_rad=0.75), 3)]
    path = foreign_log(tmp_path / "x.mcap", msgs)
    out, reader = read(path)
    assert [m.status for m in out] == ["ok", "invalid", "ok"]
    assert out[0].record == ODO and out[2].record.turn_rad == 0.75
    assert out[1].record is None and needle in out[1].problem
    assert out[1].topic == "/robot/1/odometry" and out[1].log_time_ns == 2
    st = reader.stats
    assert st.invalid == 1 and st.messages == 3 and not st.truncated
    (w,) = st.warnings("LOG")
    assert w.startswith("LOG: 1 invalid messages") and needle in w


def test_invalid_messages_are_counted_not_fatal_across_many(tmp_path):
    msgs = []
    for i in range(200):
        data = odo_json() if i % 3 else b'{"forward_mm": 1.0}'
        msgs.append(("/robot/2/odometry", "offnao.Odometry", data, i))
    path = foreign_log(tmp_path / "x.mcap", msgs, chunk_size=300)
    out, reader = read(path)
    assert len(out) == 200
    assert reader.stats.invalid == sum(1 for i in range(200) if i % 3 == 0)
    assert len(reader.stats.invalid_examples) <= 5
    assert [m.status == "ok" for m in out] == [bool(i % 3) for i in range(200)]


def test_not_json_at_all_is_invalid(tmp_path):
    path = foreign_log(tmp_path / "x.mcap", [
        ("/robot/1/head", "offnao.HeadAngles", b"\x00\xff\x10garbage", 1),
        ("/robot/1/head", "offnao.HeadAngles", b"", 2),
        ("/robot/1/head", "offnao.HeadAngles", msgspec.json.encode(HEAD), 3)])
    out, reader = read(path)
    assert [m.status for m in out] == ["invalid", "invalid", "ok"]
    assert reader.stats.invalid == 2 and out[2].record == HEAD


def test_foreign_schema_name_is_kept_as_unknown(tmp_path):
    raw = odo_json(extra=1)
    path = foreign_log(tmp_path / "x.mcap", [
        ("/robot/1/odometry", "px4.VehicleOdometry", raw, 1),
        ("/robot/1/odometry", "offnao.Odometry", odo_json(), 2)],
        schema_text=b'{"foreign": true}')
    out, reader = read(path)
    assert [m.status for m in out] == ["unknown", "ok"]
    u = out[0]
    assert u.record is None and u.data == raw and u.schema_name == "px4.VehicleOdometry"
    assert u.schema_data == b'{"foreign": true}' and u.schema_encoding == "jsonschema"
    st = reader.stats
    assert st.invalid == 0 and st.unknown_topics == {"/robot/1/odometry": 1}
    assert any("1 unknown topics kept (/robot/1/odometry)" in w for w in st.warnings("p"))


def test_unknown_topics_are_kept_and_reported(tmp_path):
    msgs = [("/camera/top/jpeg", "sensor_msgs.Image", b"\x01\x02", 1),
            ("/robot/1/lidar", "offnao.Odometry", odo_json(), 2),      # our schema, not our topic
            ("/robot/1/odometry", None, odo_json(), 3),               # schemaless
            ("/robot/1/odometry", "offnao.Odometry", odo_json(), 4)]
    msgs += [(f"/extra/{i}", "x.Y", b"{}", 10 + i) for i in range(7)]
    path = foreign_log(tmp_path / "x.mcap", msgs)
    out, reader = read(path)
    assert len(out) == len(msgs)
    assert [m.status for m in out[:4]] == ["unknown", "unknown", "unknown", "ok"]
    assert out[0].data == b"\x01\x02"
    st = reader.stats
    assert set(st.unknown_topics) == {"/camera/top/jpeg", "/robot/1/lidar", "/robot/1/odometry",
                                      *(f"/extra/{i}" for i in range(7))}
    (w,) = [w for w in st.warnings("p") if "unknown topics" in w]
    assert "10 unknown topics kept" in w and "and 5 more" in w


def test_schema_name_not_matching_the_topic_is_invalid(tmp_path):
    path = foreign_log(tmp_path / "x.mcap", [
        ("/robot/1/odometry", "offnao.HeadAngles", msgspec.json.encode(HEAD), 1),
        ("/game", "offnao.Odometry", odo_json(), 2),
        ("/robot/1/head", "offnao.HeadAngles", msgspec.json.encode(HEAD), 3)])
    out, reader = read(path)
    assert [m.status for m in out] == ["invalid", "invalid", "ok"]
    assert "expected offnao.Odometry" in out[0].problem
    assert "expected offnao.GameState" in out[1].problem
    assert reader.stats.invalid == 2 and not reader.stats.unknown_topics


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_nan_from_a_foreign_writer_is_invalid_and_counted(tmp_path, token):
    nan = json.dumps({"forward_mm": float(token.replace("Infinity", "inf")), "left_mm": 1.0,
                      "turn_rad": 0.0}).encode()
    assert token.encode() in nan  # Python's json writes the non-standard token
    path = foreign_log(tmp_path / "x.mcap", [
        ("/robot/1/odometry", "offnao.Odometry", odo_json(), 1),
        ("/robot/1/odometry", "offnao.Odometry", nan, 2),
        ("/robot/1/odometry", "offnao.Odometry", odo_json(), 3)])
    out, reader = read(path)
    assert [m.status for m in out] == ["ok", "invalid", "ok"]
    st = reader.stats
    assert st.invalid == 1 and st.null_numbers == 1
    ws = st.warnings("p")
    assert any("1 messages had NaN" in w for w in ws)
    assert any("1 invalid messages" in w for w in ws)


def test_null_for_a_float_is_invalid_and_counted(tmp_path):
    path = foreign_log(tmp_path / "x.mcap", [
        ("/robot/1/odometry", "offnao.Odometry", odo_json(left_mm=None), 1),
        # null is fine where the field is optional
        ("/robot/1/vision/ball", "offnao.VisionBall",
         b'{"frame": 3, "seen": false, "distance_mm": null, "camera": null}', 2)])
    out, reader = read(path)
    assert [m.status for m in out] == ["invalid", "ok"]
    assert "left_mm" in out[0].problem
    assert out[1].record == r.VisionBall(frame=3, seen=False)
    assert reader.stats.null_numbers == 1 and reader.stats.invalid == 1


@pytest.mark.parametrize("record, where", [
    (r.Odometry(forward_mm=float("nan"), left_mm=0.0, turn_rad=0.0), "forward_mm"),
    (r.VisionBall(frame=1, seen=True, distance_mm=float("inf"), heading_rad=0.0, camera="top"), "distance_mm"),
    (r.RobotPose(x_mm=0.0, y_mm=0.0, theta_rad=0.0, cov=[[1.0, 0.0, 0.0], [0.0, float("nan"), 0.0],
                                                          [0.0, 0.0, 1.0]]), "cov[1][1]"),
])
def test_our_writer_refuses_non_finite_numbers(tmp_path, record, where):
    """JSON has no NaN: written, it would read back as null (an optional field silently None)."""
    path = tmp_path / "n.mcap"
    with LogWriter(path) as w:
        with pytest.raises(ValueError, match=re.escape(where)):
            w.write("/robot/1/x", record, 1)
        w.write("/robot/1/odometry", ODO, 2)
        w.write("/robot/1/vision/ball", r.VisionBall(frame=2, seen=False), 3)  # nulls that are None
    out, reader = read(path)
    assert [m.status for m in out] == ["ok", "ok"] and reader.stats.null_numbers == 0


def test_message_on_an_undeclared_channel_is_invalid(tmp_path):
    # mcap's writer does not check channel ids: a message on channel 9, never declared
    buf = io.BytesIO()
    w = Writer(buf, use_chunking=False)
    w.start()
    sid = w.register_schema("offnao.Odometry", "jsonschema", b"{}")
    cid = w.register_channel("/robot/1/odometry", "json", sid)
    w.add_message(cid, log_time=1, data=odo_json(), publish_time=1)
    w.add_message(9, log_time=2, data=b"{}", publish_time=2)
    w.add_message(cid, log_time=3, data=odo_json(), publish_time=3)
    w.finish()
    path = tmp_path / "u.mcap"
    path.write_bytes(buf.getvalue())
    out, reader = read(path)
    assert [m.log_time_ns for m in out] == [1, 3]
    assert reader.stats.invalid == 1 and "undeclared channel 9" in reader.stats.invalid_examples[0]


# ------------------------------------------------------------------ filters


def _filter_log(path) -> list[tuple[str, int]]:
    written = []
    with LogWriter(path, chunk_size=400) as w:
        for i in range(40):
            t = i * 1_000_000
            for topic, rec in (("/robot/1/odometry", ODO), ("/robot/2/odometry", ODO),
                               ("/robot/2/head", HEAD), ("/game", r.GameState(state="playing")),
                               ("/truth/ball", SAMPLES[r.TruthBall][0]),
                               ("/truth/robot/1", SAMPLES[r.TruthRobot][0]),
                               ("/logged/robot/1/ball", SAMPLES[r.BallEstimate][0])):
                w.write(topic, rec, t)
                written.append((topic, t))
            w.write_raw("/camera/top", "x.Image", b"", b"\x00", t)
            written.append(("/camera/top", t))
    return written


@pytest.fixture(scope="module")
def filter_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("filters") / "f.mcap"
    return path, _filter_log(path)


def _tt(msgs):
    return [(m.topic, m.log_time_ns) for m in msgs]


def test_no_filter_reads_everything(filter_log):
    path, written = filter_log
    out, _ = read(path)
    assert _tt(out) == written


@pytest.mark.parametrize("start, end", [(5_000_000, 12_000_000), (5_000_001, 12_000_001),
                                        (0, 1), (39_000_000, None), (None, 3_000_000),
                                        (10**12, None), (7_000_000, 7_000_000)])
def test_time_range_is_half_open(filter_log, start, end):
    path, written = filter_log
    out, reader = read(path, start_ns=start, end_ns=end)
    assert not reader.stats.truncated and reader.stats.invalid == 0
    lo = -1 if start is None else start
    hi = float("inf") if end is None else end
    assert _tt(out) == [(tp, t) for tp, t in written if lo <= t < hi]


def test_topic_filter(filter_log):
    path, written = filter_log
    keep = {"/game", "/robot/2/head", "/no/such/topic"}
    out, reader = read(path, topics=keep)
    assert _tt(out) == [(tp, t) for tp, t in written if tp in keep]
    assert reader.stats.messages == len(out) == 80


def test_robot_filter_keeps_robotless_topics(filter_log):
    path, written = filter_log
    out, _ = read(path, robots=[2])
    topics = {m.topic for m in out}
    assert topics == {"/robot/2/odometry", "/robot/2/head", "/game", "/truth/ball", "/camera/top"}
    assert len(out) == 5 * 40
    out1, _ = read(path, robots={1})
    assert {m.topic for m in out1} == {"/robot/1/odometry", "/truth/robot/1", "/logged/robot/1/ball",
                                       "/game", "/truth/ball", "/camera/top"}
    assert all(m.robot in (None, 1) for m in out1)


def test_filters_combine(filter_log):
    path, written = filter_log
    out, _ = read(path, robots=[1], topics={"/robot/1/odometry", "/robot/2/odometry", "/game"},
                  start_ns=10_000_000, end_ns=20_000_000)
    assert _tt(out) == [(tp, t) for tp, t in written
                        if tp in ("/robot/1/odometry", "/game") and 10_000_000 <= t < 20_000_000]


# ------------------------------------------------------------------ ordering


def _times_log(path, times, **kw):
    with LogWriter(path, **kw) as w:
        for i, t in enumerate(times):
            w.write("/robot/1/vision/ball", r.VisionBall(frame=i, seen=False), t)


def test_out_of_order_messages_come_back_in_log_time_order(tmp_path):
    times = [0, 3000, 1000, 2000, 5000, 4000, 4000, 6000]
    _times_log(tmp_path / "o.mcap", times, chunk_size=64)
    out, reader = read(tmp_path / "o.mcap")
    assert [m.log_time_ns for m in out] == sorted(times)
    # equal times keep file order
    assert [m.record.frame for m in out] == [0, 2, 3, 1, 5, 6, 4, 7]
    st = reader.stats
    assert st.out_of_order == 4 and st.non_monotonic == 0
    (w,) = st.warnings("p")
    assert "4 messages out of log-time order" in w and "4 put back in order" in w


def test_stragglers_beyond_the_window_are_yielded_and_counted(tmp_path):
    times = [10, 20, 30, 40, 5, 50]
    _times_log(tmp_path / "o.mcap", times)
    out, reader = read(tmp_path / "o.mcap", reorder_window=2)
    assert [m.log_time_ns for m in out] == [10, 20, 5, 30, 40, 50]
    st = reader.stats
    assert st.out_of_order == 1 and st.non_monotonic == 1
    assert "1 too late to reorder" in st.warnings("p")[0]
    out, reader = read(tmp_path / "o.mcap", reorder_window=4)
    assert [m.log_time_ns for m in out] == sorted(times)
    assert reader.stats.non_monotonic == 0 and reader.stats.out_of_order == 1


def test_in_order_log_has_no_ordering_warning(tmp_path):
    _times_log(tmp_path / "o.mcap", [0, 0, 1, 2, 2, 3])
    out, reader = read(tmp_path / "o.mcap")
    assert reader.stats.out_of_order == 0 and reader.stats.warnings("p") == []


# ------------------------------------------------------------------ bad files


def test_missing_file_is_a_log_error(tmp_path):
    with pytest.raises(LogError, match="nope.mcap"):
        LogReader(tmp_path / "nope.mcap")


@pytest.mark.parametrize("content", [b"", b"hello world\n" * 10, MCAP_MAGIC[:5],
                                     b"\x89MCAP1\r\n" + b"\x00" * 40])
def test_not_mcap_is_a_log_error_naming_the_file(tmp_path, content):
    p = tmp_path / "bad.mcap"
    p.write_bytes(content)
    with pytest.raises(LogError) as e:
        list(LogReader(p))
    assert str(p) in str(e.value) and "\n" not in str(e.value)


LAYOUTS = {
    "zstd": dict(chunk_size=700),
    "lz4": dict(chunk_size=700, compression=CompressionType.LZ4),
    "unchunked": dict(use_chunking=False),
    "nosummary": dict(chunk_size=900, compression=CompressionType.NONE, use_statistics=False,
                      use_summary_offsets=False, index_types=IndexType.NONE,
                      repeat_channels=False, repeat_schemas=False),
}


def _sample_log(path, n=60, **kw) -> list[tuple]:
    written = []
    with LogWriter(path, **kw) as w:
        for i in range(n):
            t = i * 10_000_000
            for rtype in (r.VisionBall, r.Odometry, r.RobotPose, r.GoalieDecision):
                rec = SAMPLES[rtype][i % len(SAMPLES[rtype])]
                w.write(topic_for(rtype, 1 + i % 2), rec, t)
                written.append((topic_for(rtype, 1 + i % 2), t, rec))
    return written


@pytest.mark.parametrize("layout", LAYOUTS)
def test_every_cut_reads_a_prefix_or_is_a_log_error(tmp_path, layout):
    src = tmp_path / "full.mcap"
    written = _sample_log(src, n=20, **LAYOUTS[layout])
    data = src.read_bytes()
    full, _ = read(src)
    assert [(m.topic, m.log_time_ns, m.record) for m in full] == written
    cut_path = tmp_path / "cut.mcap"
    rng = random.Random(layout)
    cuts = sorted(set(range(0, len(data), 50)) | set(range(8)) | {len(data) - 1}
                  | {rng.randrange(len(data)) for _ in range(40)})
    recovered = []
    for cut in cuts:
        cut_path.write_bytes(data[:cut])
        try:
            reader = LogReader(cut_path)
            out = list(reader)
        except LogError as e:
            assert cut < len(MCAP_MAGIC), f"cut at {cut}: {e}"
            assert str(cut_path) in str(e)
            continue
        assert cut >= len(MCAP_MAGIC)
        assert reader.stats.truncated, f"cut at {cut} not reported as truncated"
        assert reader.stats.invalid == 0
        got = [(m.topic, m.log_time_ns, m.record) for m in out]
        assert got == written[:len(got)], f"cut at {cut}: not a prefix"
        assert [float_bits(m.record) for m in out] == [float_bits(w[2]) for w in written[:len(got)]]
        w = reader.stats.warnings(str(cut_path))
        assert f"recovered {len(got)} messages before the cut" in w[0]
        recovered.append(len(got))
    assert recovered == sorted(recovered)  # a longer file never recovers less
    assert recovered[-1] > len(written) * 0.8  # and a late cut recovers nearly everything


def test_crashed_writer_leaves_its_finished_chunks_readable(tmp_path):
    buf = io.BytesIO()
    w = LogWriter(buf, chunk_size=2000)
    written = []
    for i in range(500):
        w.write("/robot/1/odometry", r.Odometry(forward_mm=float(i), left_mm=0.0, turn_rad=0.0), i)
        written.append(i)
    # the robot dies here: no close(), no summary, the open chunk is lost
    path = tmp_path / "crash.mcap"
    path.write_bytes(buf.getvalue())
    out, reader = read(path)
    assert reader.stats.truncated
    assert 0 < len(out) < 500
    assert [m.record.forward_mm for m in out] == [float(i) for i in range(len(out))]
    assert reader.stats.metadata["offnao"]["format_version"] == r.FORMAT_VERSION


TRIALS = int(__import__("os").environ.get("OFFNAO_CORRUPT_TRIALS", "300"))


@pytest.mark.parametrize("layout", LAYOUTS)
def test_corrupt_bytes_read_or_raise_log_error_only(tmp_path, layout):
    src = tmp_path / "full.mcap"
    _sample_log(src, n=30, **LAYOUTS[layout])
    data = src.read_bytes()
    bad = tmp_path / "bad.mcap"
    rng = random.Random(f"corrupt-{layout}")
    outcomes = {"read": 0, "error": 0}
    for trial in range(TRIALS):
        b = bytearray(data)
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(MCAP_MAGIC), len(b) - len(MCAP_MAGIC))
            b[i] = rng.choice([0x00, 0xFF, 0x7F, 0x80, rng.randrange(256)])
        bad.write_bytes(bytes(b))
        try:
            # every other trial seeks, through the (possibly damaged) summary's chunk index
            reader = LogReader(bad, start_ns=None if trial % 2 else 150_000_000)
            out = list(reader)
        except LogError as e:
            msg = str(e)
            assert msg.startswith(str(bad)) and "\n" not in msg
            outcomes["error"] += 1
            continue
        outcomes["read"] += 1
        for m in out:
            assert m.status in ("ok", "invalid", "unknown")
            if m.status == "ok":
                assert isinstance(m.record, r.Record)
    assert outcomes["read"] and outcomes["error"]


def test_huge_length_field_is_not_a_memory_error(tmp_path):
    """A corrupt record length of 2**63 must not be allocated; a length past the end of a
    complete file (it ends with the footer magic) is corruption, not a truncation."""
    src = tmp_path / "full.mcap"
    _sample_log(src, n=5, use_chunking=False)
    data = bytearray(src.read_bytes())
    # the first record after the magic is the header: opcode, then a u64 length
    for value in (2 ** 63 - 1, 2 ** 64 - 1, 2 ** 40, 10 ** 6, len(data)):
        b = bytearray(data)
        b[9:17] = value.to_bytes(8, "little")
        (tmp_path / "huge.mcap").write_bytes(bytes(b))
        with pytest.raises(LogError, match="corrupt"):
            list(LogReader(tmp_path / "huge.mcap"))


# ------------------------------------------------------------------ memory


_MEMORY_CHILD = textwrap.dedent("""
    import sys
    from replay.io.reader import LogReader
    def rss():
        # peak RSS of this process image, KiB (ru_maxrss would carry the parent's peak over
        # the exec and hide growth below it)
        with open("/proc/self/status") as f:
            return next(int(x.split()[1]) for x in f if x.startswith("VmHWM:"))
    reader = LogReader(sys.argv[1])
    base = rss()
    if sys.argv[2] == "hold":
        n = len(list(reader))
    else:
        n = 0
        for m in reader:
            n += 1
    print(n, rss() - base)
""")


@pytest.fixture(scope="module")
def big_log(tmp_path_factory):
    path = tmp_path_factory.mktemp("big") / "big.mcap"
    rec = r.Odometry(forward_mm=1.5, left_mm=2.5, turn_rad=0.25)
    with LogWriter(path) as w:
        for i in range(200_000):
            w.write("/robot/1/odometry", rec, i * 1000)
    return path


def test_reader_is_lazy(big_log):
    reader = LogReader(big_log, reorder_window=4096)
    it = iter(reader)
    first = next(it)
    assert first.log_time_ns == 0
    # only the reorder window (plus the one yielded) has been decoded so far
    assert reader.stats.messages == 4097
    for _ in range(10_000):
        next(it)
    assert reader.stats.messages == 4096 + 10_001


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="needs Linux /proc")
def test_memory_stays_bounded_while_streaming(big_log):
    # two fresh processes (peak RSS only grows): one streams, the control holds everything
    procs = {mode: subprocess.Popen([sys.executable, "-c", _MEMORY_CHILD, str(big_log), mode],
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                    cwd=Path(__file__).resolve().parents[1])
             for mode in ("stream", "hold")}
    grown = {}
    for mode, p in procs.items():
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        n, grown[mode] = map(int, out.split())
        assert n == 200_000
    # holding every message costs tens of MB; streaming them must cost a fraction of that
    assert grown["hold"] > 30_000, f"control: holding 200k messages only grew {grown['hold']} KiB"
    assert grown["stream"] < grown["hold"] / 4, grown


# ------------------------------------------------------------------ writer


def test_a_second_type_on_a_topic_gets_its_own_channel(tmp_path):
    path = tmp_path / "two.mcap"
    with LogWriter(path) as w:
        w.write("/robot/1/odometry", ODO, 1)
        w.write("/robot/1/odometry", HEAD, 2)          # a caller's mistake
        w.write_raw("/x/y", "a.A", b"{}", b"1", 3)
        w.write_raw("/x/y", "b.B", b"{}", b"2", 4)
        w.write("/robot/1/odometry", ODO, 5)
    out, reader = read(path)
    assert [m.status for m in out] == ["ok", "invalid", "unknown", "unknown", "ok"]
    assert out[1].schema_name == "offnao.HeadAngles" and "expected offnao.Odometry" in out[1].problem
    assert [(m.schema_name, m.data) for m in out[2:4]] == [("a.A", b"1"), ("b.B", b"2")]
