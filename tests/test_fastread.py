"""The reader's lean message path (``LogReader(fast=True)``, replay/io/fastmcap.py): it reads
what was written, keeps what the filters keep, hands every layout it does not take to mcap's
path, skips unread only the chunks it can prove hold nothing kept, and reports damage and
cuts as mcap's path does. Expected values come from what the test wrote, from mcap's own
parser, or from byte positions worked out here."""

from __future__ import annotations

import io
import json
import random
import struct

import pytest
from mcap.reader import FOOTER_SIZE, SeekingReader
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from replay.core import records as r
from replay.core.errors import LogError
from replay.io.reader import LogMessage, LogReader
from replay.io.writer import LogWriter

from test_records import SAMPLES, topic_for

TYPES = (r.VisionBall, r.Odometry, r.RobotPose, r.GoalieDecision, r.GameState, r.TruthRobot)


def _write(path, records, **opts) -> list[tuple[str, int, r.Record]]:
    with LogWriter(path, **opts) as w:
        for topic, t, rec in records:
            w.write(topic, rec, t)
    return records


def _mixed(n: int = 40) -> list[tuple[str, int, r.Record]]:
    """Several robots and robot-less topics, in log-time order."""
    out = []
    for i in range(n):
        for k, rtype in enumerate(TYPES):
            robot = 1 + (i + k) % 3
            recs = SAMPLES[rtype]
            out.append((topic_for(rtype, robot), i * 1_000_000, recs[(i + k) % len(recs)]))
    return out


def _triples(msgs):
    return [(m.topic, m.log_time_ns, m.record) for m in msgs]


def _chunk_ends(path) -> list[tuple[int, int]]:
    """(end offset of each chunk record, messages in it), by mcap's own parser."""
    data = open(path, "rb").read()
    buf = io.BytesIO(data)
    out = []
    for rec in StreamReader(buf, emit_chunks=True).records:
        if isinstance(rec, Chunk):
            out.append((buf.tell(), sum(isinstance(x, Message) for x in breakup_chunk(rec))))
    return out


# ------------------------------------------------------------------ reading


LAYOUTS = {
    "zstd": dict(chunk_size=2000),
    "lz4": dict(chunk_size=2000, compression=CompressionType.LZ4),
    "uncompressed": dict(chunk_size=2000, compression=CompressionType.NONE),
    "one-message-chunks": dict(chunk_size=1),
    "one-chunk": dict(chunk_size=10 ** 7),
}


@pytest.mark.parametrize("layout", LAYOUTS)
def test_every_message_of_every_chunk_comes_back(tmp_path, layout):
    path = tmp_path / "log.mcap"
    written = _write(path, _mixed(), **LAYOUTS[layout])
    reader = LogReader(path, fast=True)
    msgs = list(reader)
    assert _triples(msgs) == written
    assert all(m.status == "ok" for m in msgs) and reader.stats.messages == len(written)
    # the lean walk took every chunk itself
    assert reader.chunks == {"fast": len(_chunk_ends(path)), "mcap": 0, "skipped": 0}
    assert reader.chunks["fast"] >= 1


def test_robot_and_topic_filters_keep_exactly_theirs(tmp_path):
    path = tmp_path / "log.mcap"
    written = _write(path, _mixed(), chunk_size=3000)
    msgs = list(LogReader(path, robots=[2], fast=True))
    # robot 2's topics, its truth record, and the robot-less /game
    want = [x for x in written if x[0] == "/game" or x[0].startswith(("/robot/2/", "/truth/robot/2"))]
    assert _triples(msgs) == want and len(want) < len(written) / 2
    msgs = list(LogReader(path, topics=["/robot/3/odometry", "/game"], end_ns=20_000_000, fast=True))
    assert _triples(msgs) == [x for x in written if x[0] in ("/robot/3/odometry", "/game") and x[1] < 20_000_000]
    msgs = list(LogReader(path, start_ns=30_000_000, robots=[1], fast=True))
    assert _triples(msgs) == [x for x in written if x[1] >= 30_000_000
                              and (x[0] == "/game" or x[0].startswith(("/robot/1/", "/truth/robot/1")))]


def test_an_unchunked_log_is_read_by_mcaps_path(tmp_path):
    path = tmp_path / "log.mcap"
    written = _write(path, _mixed(10), use_chunking=False)
    reader = LogReader(path, fast=True)
    assert _triples(reader) == written
    assert reader.chunks == {"fast": 0, "mcap": 0, "skipped": 0}


def _foreign(path, chunk_size=100_000) -> None:
    """A chunked log by another tool: good, extra-field, bad, NaN, null, unknown, mismatched
    and undeclared-channel messages, in that order at times 1..8."""
    buf = io.BytesIO()
    w = Writer(buf, chunk_size=chunk_size)
    w.start(profile="", library="foreign")
    odo = w.register_schema("offnao.Odometry", "jsonschema", b"{}")
    head = w.register_schema("offnao.HeadAngles", "jsonschema", b"{}")
    c_odo = w.register_channel("/robot/1/odometry", "json", odo)
    c_head_on_odo = w.register_channel("/robot/1/head", "json", odo)
    c_unknown = w.register_channel("/their/thing", "cbor", head)
    good = {"forward_mm": 1.0, "left_mm": 2.0, "turn_rad": 0.5}
    for t, cid, data in [(1, c_odo, json.dumps(good)), (2, c_odo, json.dumps({**good, "extra": [1]})),
                         (3, c_odo, '{"forward_mm": 1.0}'), (4, c_odo, '{"forward_mm": NaN, "left_mm": 1, "turn_rad": 0}'),
                         (5, c_odo, json.dumps({**good, "left_mm": None})), (6, c_unknown, "\x00\x01"),
                         (7, c_head_on_odo, json.dumps(good)), (8, 77, "{}")]:
        w.add_message(cid, log_time=t, data=data.encode(), publish_time=t)
    w.finish()
    path.write_bytes(buf.getvalue())


def test_foreign_messages_get_the_statuses_and_counts_of_the_format(tmp_path):
    path = tmp_path / "foreign.mcap"
    _foreign(path)
    reader = LogReader(path, fast=True)
    msgs = list(reader)
    assert reader.chunks == {"fast": 1, "mcap": 0, "skipped": 0}
    assert [(m.log_time_ns, m.status) for m in msgs] == [
        (1, "ok"), (2, "ok"), (3, "invalid"), (4, "invalid"), (5, "invalid"), (6, "unknown"), (7, "invalid")]
    assert msgs[0].record == msgs[1].record == r.Odometry(forward_mm=1.0, left_mm=2.0, turn_rad=0.5)
    unknown = msgs[5]
    assert (unknown.topic, unknown.data, unknown.schema_name, unknown.schema_data, unknown.schema_encoding,
            unknown.message_encoding, unknown.robot) == ("/their/thing", b"\x00\x01", "offnao.HeadAngles", b"{}",
                                                         "jsonschema", "cbor", None)
    st = reader.stats
    assert st.invalid == 5 and st.null_numbers == 2 and st.unknown_topics == {"/their/thing": 1}
    assert st.invalid_examples == [
        "/robot/1/odometry@3: Object missing required field `left_mm`",
        "/robot/1/odometry@4: JSON is malformed: invalid character (byte 15) (NaN or Infinity is not a JSON number)",
        "/robot/1/odometry@5: Expected `float`, got `null` - at `$.left_mm`",
        "/robot/1/head: schema offnao.Odometry, expected offnao.HeadAngles",
        "message on undeclared channel 77",
    ]
    assert msgs[6].problem == st.invalid_examples[3] and msgs[6].robot == 1


def _last_message(path) -> tuple[int, int]:
    """The offset of the last message record of a one-chunk uncompressed log, and the end of
    its chunk's data, found by walking the chunk's records."""
    data = path.read_bytes()
    (ci,) = SeekingReader(io.BytesIO(data)).get_summary().chunk_indexes
    pos = ci.chunk_start_offset + 9 + 8 + 8 + 8 + 4 + 4 + 8  # "" compression: an empty string
    end, last = ci.chunk_start_offset + ci.chunk_length, None
    while pos < end:
        op, length = struct.unpack_from("<BQ", data, pos)
        if op == 0x05:
            last = pos
        pos += 9 + length
    assert pos == end and last is not None
    return last, end


def test_a_message_shorter_than_its_fields_is_left_to_mcap(tmp_path):
    """mcap reads a message's fixed fields whatever its length says, then the data to the
    end of the chunk: the last message of a chunk with a length of 5 still reads whole. A
    walk that trusted the length would find the next record 14 bytes in, at the sequence's
    top byte (opcode 0, unknown) with the log time as its length: the time is chosen so that
    this record ends exactly at the chunk's end, and nothing but the length check tells."""
    path = tmp_path / "short.mcap"
    head = [(topic_for(r.Odometry, 1), t, SAMPLES[r.Odometry][0]) for t in range(4)]
    last = (topic_for(r.VisionBall, 2), 0, SAMPLES[r.VisionBall][3])
    opts = dict(chunk_size=10 ** 7, compression=CompressionType.NONE)
    _write(path, head + [last], **opts)
    pos, end = _last_message(path)
    t = end - (pos + 14) - 9
    written = _write(path, head + [(last[0], t, last[2])], **opts)
    assert _last_message(path) == (pos, end) and t > 3
    data = bytearray(path.read_bytes())
    assert data[pos + 14] == 0 and struct.unpack_from("<Q", data, pos + 15)[0] == t
    struct.pack_into("<Q", data, pos + 1, 5)
    path.write_bytes(bytes(data))
    reader = LogReader(path, fast=True)
    assert _triples(reader) == written and reader.stats.invalid == 0
    assert reader.chunks == {"fast": 0, "mcap": 1, "skipped": 0}


# ------------------------------------------------------------------ skipping chunks


def _image(robot: int, i: int) -> r.CameraImage:
    return r.CameraImage(camera="top", width=1000 * robot + i, height=480, encoding="jpeg", data=bytes(range(256)) * 80)


def _skip_log(path, n=30, **opts) -> list[tuple[str, int, r.Record]]:
    """Camera images of robots 1 and 3 (20 kB each: worth skipping), odometry of robot 2 and
    /game, one message a chunk; every 4th robot-1 image 2.5 steps late."""
    out = []
    for i in range(n):
        t = i * 1000
        out += [("/robot/1/camera/top", t - 2500 if i % 4 == 3 else t, _image(1, i)),
                ("/robot/2/odometry", t, r.Odometry(forward_mm=float(i), left_mm=0.0, turn_rad=0.0)),
                ("/robot/3/camera/top", t, _image(3, i)),
                ("/game", t, r.GameState(state="playing"))]
    opts.setdefault("chunk_size", 1)
    opts.setdefault("enable_data_crcs", True)
    return _write(path, out, **opts)


def _late(times) -> int:
    """Messages whose time is below an earlier one (file order)."""
    latest, n = -1, 0
    for t in times:
        if t < latest:
            n += 1
        latest = max(latest, t)
    return n


def _robot2(written):
    return sorted((x for x in written if x[0] in ("/robot/2/odometry", "/game")), key=lambda x: x[1])


def test_chunks_of_unkept_robots_are_skipped_with_the_same_statistics(tmp_path):
    path = tmp_path / "skip.mcap"
    written = _skip_log(path)
    reader = LogReader(path, robots=[2], fast=True)
    msgs = list(reader)
    assert _triples(msgs) == _robot2(written)
    # robots 1 and 3 are skipped from the second step on: all four channels are declared by then
    assert reader.chunks == {"fast": 2 + 2 * 30, "mcap": 0, "skipped": 2 * 29}
    late = _late([x[1] for x in written])
    assert late == 7  # the robot-1 stragglers at i = 3, 7, ..., 27; they sit in skipped chunks
    assert reader.stats.out_of_order == late and reader.stats.messages == 2 * 30
    assert reader.stats.schemas == {s: "jsonschema" for s in ("offnao.CameraImage", "offnao.Odometry", "offnao.GameState")}
    # robot 1's images are kept, robot 3's skipped
    reader = LogReader(path, robots=[1], fast=True)
    assert _triples(reader) == sorted((x for x in written if x[0] in ("/robot/1/camera/top", "/game")),
                                      key=lambda x: x[1])
    assert reader.chunks["skipped"] == 29 and reader.stats.out_of_order == late


def test_chunks_after_end_ns_are_skipped(tmp_path):
    path = tmp_path / "skip.mcap"
    written = _skip_log(path)
    reader = LogReader(path, end_ns=10_000, fast=True)
    assert _triples(reader) == sorted((x for x in written if x[1] < 10_000), key=lambda x: x[1])
    # the images at or after 10 000 are skipped (the small chunks are cheaper read than skipped)
    skipped = sum(1 for x in written if x[1] >= 10_000 and x[0].endswith("camera/top"))
    assert skipped == 2 * 20 - 1  # robot 1's image at i = 11 is at 8 500
    assert reader.chunks == {"fast": len(written) - skipped, "mcap": 0, "skipped": skipped}
    assert reader.stats.out_of_order == _late([x[1] for x in written])


def test_without_a_data_crc_no_chunk_is_skipped(tmp_path):
    path = tmp_path / "nocrc.mcap"
    written = _skip_log(path, enable_data_crcs=False)
    reader = LogReader(path, robots=[2], fast=True)
    assert _triples(reader) == _robot2(written)
    assert reader.chunks == {"fast": len(written), "mcap": 0, "skipped": 0}


def test_small_chunks_are_read_not_skipped(tmp_path):
    """Holding a chunk and parsing its index costs more than reading a chunk of one small
    message: only the large chunks of the unkept robots are skipped."""
    path = tmp_path / "small.mcap"
    written = _write(path, [(f"/robot/{1 + i % 3}/odometry", i, r.Odometry(forward_mm=float(i), left_mm=0.0, turn_rad=0.0))
                            for i in range(60)], chunk_size=1, enable_data_crcs=True)
    reader = LogReader(path, robots=[2], fast=True)
    assert _triples(reader) == [x for x in written if x[0] == "/robot/2/odometry"]
    assert reader.chunks == {"fast": 60, "mcap": 0, "skipped": 0}


def test_damage_in_an_unkept_chunk_is_still_reported(tmp_path):
    """A robot-1 image's channel id changed to 99 after writing: the data CRC no longer
    matches, nothing is skipped, and the message is reported as on an undeclared channel."""
    path = tmp_path / "bad.mcap"
    written = _skip_log(path, compression=CompressionType.NONE)
    data = bytearray(path.read_bytes())
    marker = b'{"camera":"top","width":1005,'
    at = data.find(marker)
    assert at > 0 and data.find(marker, at + 1) == -1
    struct.pack_into("<H", data, at - 22, 99)  # the channel id sits 22 bytes before the data
    path.write_bytes(bytes(data))
    reader = LogReader(path, robots=[2], fast=True)
    assert _triples(reader) == _robot2(written)
    assert reader.chunks["skipped"] == 0
    assert reader.stats.invalid == 1 and reader.stats.invalid_examples == ["message on undeclared channel 99"]


# ------------------------------------------------------------------ cuts, order, records


@pytest.mark.parametrize("layout", ["zstd", "uncompressed"])
def test_a_cut_log_recovers_every_complete_chunk(tmp_path, layout):
    src = tmp_path / "full.mcap"
    written = _write(src, _mixed(30), **LAYOUTS[layout])
    ends = _chunk_ends(src)
    assert len(ends) > 5
    data = src.read_bytes()
    cut_path = tmp_path / "cut.mcap"
    for cut in sorted({*range(9, len(data) - 1, 97), *(e for e, _ in ends), *(e - 1 for e, _ in ends)}):
        cut_path.write_bytes(data[:cut])
        reader = LogReader(cut_path, fast=True)
        msgs = list(reader)
        n = sum(k for end, k in ends if end <= cut)
        assert _triples(msgs) == written[:n], cut
        assert reader.stats.truncated and reader.stats.invalid == 0, cut
        assert reader.stats.warnings(str(cut_path))[0].endswith(f"recovered {n} messages before the cut")


def _reordered(times, window):
    """What a reorder window of ``window`` messages yields, worked out with a sorted list."""
    pending, out, late, last = [], [], 0, None
    def pop():
        nonlocal late, last
        t, i = min(pending)
        pending.remove((t, i))
        if last is not None and t < last:
            late += 1
        last = t if last is None else max(last, t)
        out.append(i)
    for i, t in enumerate(times):
        pending.append((t, i))
        if len(pending) > window:
            pop()
    while pending:
        pop()
    return out, late


@pytest.mark.parametrize("window", [0, 1, 3, 8, 4096])
def test_out_of_order_messages_are_put_back_within_the_window(tmp_path, window):
    rng = random.Random(window)
    times = sorted(rng.randrange(0, 400) * 1000 for _ in range(120))
    for k in (20, 21, 50, 90, 91, 92, 110):  # stragglers, some of them far back
        times[k] -= rng.choice([1000, 5000, 60_000])
    times = [max(0, t) for t in times]
    path = tmp_path / "o.mcap"
    _write(path, [("/robot/1/vision/ball", t, r.VisionBall(frame=i, seen=False)) for i, t in enumerate(times)],
           chunk_size=500)
    reader = LogReader(path, reorder_window=window, fast=True)
    msgs = list(reader)
    order, late = _reordered(times, window)
    assert [m.record.frame for m in msgs] == order
    assert reader.stats.non_monotonic == late and reader.stats.out_of_order == _late(times)
    assert (late > 0) == (window < 8)


def test_a_log_message_is_immutable_and_compares_by_value():
    a = LogMessage("/game", 5, r.GameState(state="playing"), "ok", None, "offnao.GameState")
    b = LogMessage(topic="/game", log_time_ns=5, record=r.GameState(state="playing"), status="ok",
                   schema_name="offnao.GameState")
    assert a == b and hash(a) == hash(b) and a.data == b"" and a.problem == ""
    with pytest.raises(AttributeError):
        a.status = "invalid"


@pytest.mark.parametrize("fast", [False, True], ids=["mcap", "fast"])
def test_chunk_crcs_are_not_verified_on_either_path(tmp_path, fast):
    """The stated policy (both paths, as mcap's default): a wrong chunk CRC over good data
    reads, unreported."""
    path = tmp_path / "crc.mcap"
    written = _write(path, _mixed(10), chunk_size=10 ** 7)
    data = bytearray(path.read_bytes())
    (ci,) = SeekingReader(io.BytesIO(bytes(data))).get_summary().chunk_indexes
    crc_at = ci.chunk_start_offset + 9 + 8 + 8 + 8  # opcode, length, start, end, size, then the crc
    struct.pack_into("<I", data, crc_at, struct.unpack_from("<I", data, crc_at)[0] ^ 0xFFFF)
    path.write_bytes(bytes(data))
    reader = LogReader(path, fast=fast)
    assert _triples(reader) == written and reader.stats.warnings("p") == []


# ------------------------------------------------------------------ both paths on damage


def _outcome(path, fast, **kw):
    try:
        reader = LogReader(path, fast=fast, **kw)
        msgs = list(reader)
    except LogError as e:
        return str(e)
    return [(m.topic, m.log_time_ns, m.status, m.record, m.data, m.problem) for m in msgs], reader.stats


DAMAGE_LAYOUTS = {
    "zstd": dict(chunk_size=700),
    "lz4": dict(chunk_size=700, compression=CompressionType.LZ4),
    "uncompressed": dict(chunk_size=900, compression=CompressionType.NONE),
    "skippable": dict(compression=CompressionType.NONE),  # _skip_log's: a damaged summary still lets it skip
}
FILTERS = [{}, {"robots": [2]}, {"topics": ["/robot/1/odometry", "/game"]}, {"end_ns": 10_000}]


@pytest.mark.parametrize("layout", DAMAGE_LAYOUTS)
def test_damaged_and_cut_logs_read_the_same_on_both_paths(tmp_path, layout):
    """mcap's path is the reference for what a damaged log reads as (the messages, every
    statistic, or the error): the lean path must agree on every trial."""
    src = tmp_path / "full.mcap"
    if layout == "skippable":
        _skip_log(src, n=12, **DAMAGE_LAYOUTS[layout])
    else:
        _write(src, [(topic, t // 1000, rec) for topic, t, rec in _mixed(15)], **DAMAGE_LAYOUTS[layout])
    data = src.read_bytes()
    bad = tmp_path / "bad.mcap"
    rng = random.Random(f"damage-{layout}")
    intact = [_outcome(src, False, **kw) for kw in FILTERS]
    # every fourth trial damages the summary only: the data CRC still holds, so chunks may be skipped
    summary = next(StreamReader(io.BytesIO(data[-(FOOTER_SIZE + 8):]), skip_magic=True).records).summary_start
    errors = changed = 0
    for trial in range(60):
        b = bytearray(data)
        if trial % 3 == 0:
            b = b[:rng.randrange(9, len(b))]
        else:
            lo = summary if trial % 4 == 1 else 8
            for _ in range(rng.randint(1, 3)):
                b[rng.randrange(lo, len(b) - 8)] = rng.choice([0x00, 0xFF, 0x7F, 0x80, rng.randrange(256)])
        bad.write_bytes(bytes(b))
        kw = FILTERS[trial % len(FILTERS)]
        want = _outcome(bad, False, **kw)
        assert _outcome(bad, True, **kw) == want, (trial, kw)
        errors += isinstance(want, str)
        changed += want != intact[trial % len(FILTERS)]
    assert errors < 60 and changed >= 20  # damage that reads, and damage that shows
    assert errors > 0 or layout == "skippable"  # (there, most bytes are image data)


def test_the_environment_variable_picks_the_path(tmp_path, monkeypatch):
    path = tmp_path / "log.mcap"
    _write(path, _mixed(3), chunk_size=10 ** 7)
    monkeypatch.setenv("OFFNAO_FAST_READ", "0")
    off = LogReader(path)
    list(off)
    monkeypatch.setenv("OFFNAO_FAST_READ", "1")
    on = LogReader(path)
    list(on)
    monkeypatch.delenv("OFFNAO_FAST_READ")
    default = LogReader(path)
    list(default)
    assert (off.fast, on.fast, default.fast) == (False, True, True)
    assert off.chunks["fast"] == 0 and on.chunks["fast"] == default.chunks["fast"] == 1



def test_the_bounded_file_keeps_its_own_position_and_never_reads_past_the_end(tmp_path):
    """``mcapfile.BoundedFile`` counts the position itself (a buffered file's ``tell`` is a system
    call): it must agree with the file's after every read and seek, from wherever it starts,
    and a read never asks for more than is left."""
    from replay.io.mcapfile import BoundedFile
    p = tmp_path / "f.bin"
    p.write_bytes(bytes(range(100)))
    with open(p, "rb") as raw:
        raw.seek(10)
        f = BoundedFile(raw)
        assert f.tell() == 10 and f.size == 100
        assert f.read(5) == bytes(range(10, 15)) and f.tell() == raw.tell() == 15
        assert f.seek(-3, 2) == 97 and f.tell() == 97
        assert f.read(2 ** 62) == bytes([97, 98, 99]) and f.tell() == raw.tell() == 100
        assert f.read(1) == b"" and f.tell() == 100
        assert f.seek(-90, 1) == 10 and f.read() == bytes(range(10, 100)) and f.tell() == 100
        assert f.seek(4) == 4 and f.read(None) == bytes(range(4, 100))
