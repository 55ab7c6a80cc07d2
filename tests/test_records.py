"""Record types and their JSON Schemas: round trips through LogWriter -> LogReader, a
write-then-read identity property (hypothesis), and the shipped schemas kept in step
with the msgspec definitions.

The helpers at the top (SAMPLES, topic_for, record_strategy, float_bits) are imported by
the other log tests of this suite (test_log.py, test_log_layouts.py, test_info_cli.py).
"""

from __future__ import annotations

import json
import math
import os
import struct
import tempfile
from typing import Any

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from replay.core import records as r
from replay.core import schemas
from replay.core import topics as tp
from replay.io.reader import LogReader
from replay.io.writer import LogWriter

# ----------------------------------------------------------------------- helpers

EXTREME_FLOATS = (0.0, -0.0, 1e-300, -1e-300, 1e300, -1e300, 5e-324, -5e-324,
                  1.7976931348623157e308, -1.7976931348623157e308, 2.2250738585072014e-308,
                  0.1, 1 / 3, math.pi, 123456789.123456789, 2.0 ** 53 + 2)

_COV3 = [[1e-300, -0.0, 0.5], [0.1, 1e300, -2.5], [3.0, 4.0, 5e-324]]


def _mode(n: int) -> r.ModeEstimate:
    return r.ModeEstimate(x=[float(i) * 1.5 - 0.0 for i in range(n)],
                          cov=[[1.0 if i == j else 0.1 for j in range(n)] for i in range(n)])


SAMPLES: dict[type, list[r.Record]] = {
    r.VisionBall: [
        r.VisionBall(frame=0, seen=False),
        r.VisionBall(frame=17, seen=True, distance_mm=1234.5, heading_rad=-0.25, camera="top"),
        r.VisionBall(frame=2 ** 40, seen=True, distance_mm=1e-300, heading_rad=-0.0, camera="bottom"),
        r.VisionBall(frame=3, seen=True, distance_mm=800.0, heading_rad=0.1, camera="top", pixel_x=640.5,
                     pixel_y=700.25, pixel_radius=31.0),
    ],
    r.Odometry: [r.Odometry(forward_mm=1e300, left_mm=-0.0, turn_rad=-3.141592653589793)],
    r.HeadAngles: [r.HeadAngles(yaw_rad=0.5, pitch_rad=-0.1)],
    r.RobotPose: [r.RobotPose(x_mm=-3000.0, y_mm=700.0, theta_rad=math.pi, cov=_COV3)],
    r.MotionState: [r.MotionState(stance=s) for s in ("stand", "dive_left", "getup", "kick")],
    r.TeamPacket: [r.TeamPacket(sender=3, ball_x_mm=-1.5, ball_y_mm=2.25, ball_var_mm2=1e6,
                                sent_ns=2 ** 62 + 1)],
    r.RobotInfo: [r.RobotInfo(player=1, team=18, role="goalie"),
                  r.RobotInfo(player=4, team=18, role="defender")],
    r.GameState: [r.GameState(state="playing"),
                  r.GameState(state="set", phase="penalty_shootout"),
                  r.GameState(state="standby", phase="overtime", secondary_time_s=-3.0)],
    r.PenaltyState: [r.PenaltyState(penalised=False),
                     r.PenaltyState(penalised=True, reason="player_pushing", secs_remaining=45.0)],
    r.CameraImage: [r.CameraImage(camera="bottom", width=2, height=1, encoding="jpeg", data=b"\xff\xd8\x00\xff")],
    r.VisionRobots: [r.VisionRobots(),
                     r.VisionRobots(robots=[r.RobotSighting(distance_mm=2100.5, heading_rad=-0.3),
                                                      r.RobotSighting(distance_mm=640.0, heading_rad=1.25)])],
    r.TheirBall: [r.TheirBall(x_mm=-4000.0, y_mm=12.5, vx_mm_s=-300.0, vy_mm_s=0.0, confidence=180.0, hypotheses=3)],
    r.TheirMotion: [r.TheirMotion(action_type="goalie_dive_left", action="dive_left"),
                    r.TheirMotion(action_type="ukemi_front")],
    r.TruthBall: [r.TruthBall(x_mm=0.1, y_mm=0.2, vx_mm_s=-1e-300, vy_mm_s=5e-324)],
    r.TruthRobot: [r.TruthRobot(x_mm=-2900.0, y_mm=0.0, theta_rad=0.0),
                   r.TruthRobot(x_mm=1.0, y_mm=2.0, theta_rad=3.0, stance="dive_right")],
    r.BallEstimate: [r.BallEstimate(
        frame=5, mode="moving", weight=0.75, x_mm=1000.0, y_mm=-20.5, vx_mm_s=-300.0,
        vy_mm_s=0.0, cov=[[1.0, 0.0], [0.0, 1.0]], moving=_mode(4), stationary=_mode(2),
        seen=True, frames_since_seen=0, field_x_mm=-2000.0, field_y_mm=-20.5, valid=False)],
    r.TeamBall: [r.TeamBall(frame=9, x_mm=1.0, y_mm=2.0, var_mm2=3.0, contributors=[1, 2, 5]),
                 r.TeamBall(frame=10, x_mm=0.0, y_mm=0.0, var_mm2=1e300, contributors=[],
                            valid=False)],
    r.GoalieDecision: [
        r.GoalieDecision(frame=1, state="patrol", action="none", reason="no ball: 0 < 1",
                         head=r.HeadCommand(mode="scan")),
        r.GoalieDecision(frame=2, state="save", action="dive_left",
                         reason="intercept y=312.5 mm > post 700? no; \u00e9\u00df \U0001f600",
                         head=r.HeadCommand(mode="fixed", camera="bottom", yaw_rad=0.1,
                                            pitch_rad=-0.0),
                         walk=r.WalkCommand(forward_mm=-0.0, left_mm=1e-300, turn_rad=0.5),
                         target_x_mm=-2800.0, target_y_mm=1.0, target_theta_rad=0.0,
                         region="left", rel_intercept_y_mm=312.5, confirm_frames=3,
                         kick="kick_side"),
    ],
}


def topic_for(record_type: type, robot: int = 1) -> str:
    """A topic of the log format that carries ``record_type``."""
    if record_type is r.GameState:
        return tp.GAME
    if record_type is r.TruthBall:
        return tp.TRUTH_BALL
    if record_type is r.TruthRobot:
        return tp.truth_robot_topic(robot)
    for suffix, t in tp.ROBOT_TOPICS.items():
        if t is record_type:
            return tp.robot_topic(robot, suffix)
    raise KeyError(record_type)


def float_bits(value: Any) -> Any:
    """A structure equal only if every float is bit-identical (tells -0.0 from 0.0)."""
    if isinstance(value, msgspec.Struct):
        return (type(value).__name__,
                tuple((f, float_bits(getattr(value, f))) for f in value.__struct_fields__))
    if isinstance(value, float):
        return ("f", struct.pack("<d", value))
    if isinstance(value, (list, tuple)):
        return tuple(float_bits(v) for v in value)
    return value


_finite = st.one_of(st.floats(allow_nan=False, allow_infinity=False),
                    st.sampled_from(EXTREME_FLOATS))


def _strategy(t: msgspec.inspect.Type) -> st.SearchStrategy:
    mi = msgspec.inspect
    if isinstance(t, mi.FloatType):
        return _finite
    if isinstance(t, mi.BoolType):
        return st.booleans()
    if isinstance(t, mi.IntType):
        lo = -2 ** 63 if t.ge is None else t.ge
        hi = 2 ** 64 - 1 if t.le is None else t.le
        return st.one_of(st.integers(lo, hi), st.sampled_from([v for v in (0, -1, lo, hi) if lo <= v <= hi]))
    if isinstance(t, mi.StrType):
        return st.text(max_size=20)
    if isinstance(t, mi.BytesType):
        return st.binary(max_size=64)
    if isinstance(t, mi.NoneType):
        return st.none()
    if isinstance(t, mi.LiteralType):
        return st.sampled_from(t.values)
    if isinstance(t, mi.ListType):
        return st.lists(_strategy(t.item_type), max_size=4)
    if isinstance(t, mi.UnionType):
        return st.one_of(*[_strategy(x) for x in t.types])
    if isinstance(t, mi.StructType):
        return record_strategy(t.cls)
    raise TypeError(f"no strategy for {t!r}: extend tests/test_records.py")


# fields whose type alone admits values the record refuses (RobotPose.__post_init__: cov is 3x3)
_FIELDS = {(r.RobotPose, "cov"): st.lists(st.lists(_finite, min_size=3, max_size=3), min_size=3, max_size=3)}


def record_strategy(cls: type) -> st.SearchStrategy:
    """Any valid instance of a record type; fields with a default are sometimes omitted."""
    info = msgspec.inspect.type_info(cls)

    @st.composite
    def build(draw):
        kwargs = {}
        for f in info.fields:
            if not f.required and draw(st.booleans()):
                continue  # let the default apply
            kwargs[f.name] = draw(_FIELDS.get((cls, f.name)) or _strategy(f.type))
        return cls(**kwargs)

    return build()


def read_all(path, **kw) -> tuple[list, LogReader]:
    reader = LogReader(path, **kw)
    return list(reader), reader


# ------------------------------------------------------------- the samples themselves


def test_samples_cover_every_record_type():
    assert set(SAMPLES) == set(r.ALL_TYPES), "add a sample for each new record type"
    for t, recs in SAMPLES.items():
        assert recs and all(type(x) is t for x in recs)


@pytest.mark.parametrize("rtype", r.ALL_TYPES, ids=lambda t: t.__name__)
def test_each_type_has_a_topic_that_parses_back(rtype):
    topic = topic_for(rtype, robot=3)
    info = tp.parse(topic)
    assert info is not None and info.record_type is rtype
    if rtype not in (r.GameState, r.TruthBall):
        assert info.robot == 3
    else:
        assert info.robot is None


def test_float_bits_tells_signed_zero_apart():
    assert float_bits(r.HeadAngles(yaw_rad=0.0, pitch_rad=1.0)) != \
        float_bits(r.HeadAngles(yaw_rad=-0.0, pitch_rad=1.0))


# ------------------------------------------------------------------- round trips


@pytest.mark.parametrize("rtype", r.ALL_TYPES, ids=lambda t: t.__name__)
def test_round_trip_every_type(tmp_path, rtype):
    path = tmp_path / "one.mcap"
    topic = topic_for(rtype, robot=2)
    recs = SAMPLES[rtype]
    with LogWriter(path) as w:
        for i, rec in enumerate(recs):
            w.write(topic, rec, 1_000_000_000 + 33_000_000 * i)
    msgs, reader = read_all(path)
    assert len(msgs) == len(recs)
    for i, (m, rec) in enumerate(zip(msgs, recs)):
        assert m.status == "ok", m.problem
        assert type(m.record) is rtype
        assert m.record == rec
        assert float_bits(m.record) == float_bits(rec)
        assert m.topic == topic
        assert m.log_time_ns == 1_000_000_000 + 33_000_000 * i
        assert m.schema_name == r.schema_name(rtype)
        assert m.robot == (None if rtype in (r.GameState, r.TruthBall) else 2)
    st_ = reader.stats
    assert st_.messages == len(recs) and st_.invalid == 0 and not st_.unknown_topics
    assert not st_.truncated and st_.out_of_order == 0
    assert st_.schemas == {r.schema_name(rtype): "jsonschema"}
    assert st_.metadata["offnao"]["format_version"] == r.FORMAT_VERSION


def test_all_types_interleaved_in_one_log(tmp_path):
    path = tmp_path / "all.mcap"
    written = []
    t = 0
    with LogWriter(path, chunk_size=512) as w:
        for robot in (1, 2, 6):
            for rtype in r.ALL_TYPES:
                for rec in SAMPLES[rtype]:
                    t += 1_000
                    w.write(topic_for(rtype, robot), rec, t)
                    written.append((topic_for(rtype, robot), t, rec))
    msgs, reader = read_all(path)
    assert [(m.topic, m.log_time_ns, m.record) for m in msgs] == written
    assert [float_bits(m.record) for m in msgs] == [float_bits(w[2]) for w in written]
    assert set(reader.stats.schemas) == {r.schema_name(t) for t in r.ALL_TYPES}


def test_writer_embeds_the_shipped_schema_text(tmp_path):
    from mcap.reader import make_reader
    path = tmp_path / "s.mcap"
    with LogWriter(path) as w:
        for rtype in r.ALL_TYPES:
            w.write(topic_for(rtype), SAMPLES[rtype][0], 5)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    by_name = {s.name: s for s in summary.schemas.values()}
    assert set(by_name) == {r.schema_name(t) for t in r.ALL_TYPES}
    for rtype in r.ALL_TYPES:
        s = by_name[r.schema_name(rtype)]
        assert s.encoding == "jsonschema"
        shipped = (schemas.SCHEMA_DIR / f"{r.schema_name(rtype)}.json").read_bytes()
        assert json.loads(s.data) == json.loads(shipped)
    assert {c.message_encoding for c in summary.channels.values()} == {"json"}


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.tuples(st.sampled_from(r.ALL_TYPES).flatmap(
    lambda t: st.tuples(st.just(t), record_strategy(t), st.integers(1, 6))),
    st.integers(0, 2 ** 63 - 1)), min_size=0, max_size=30),
    st.sampled_from([64, 1024, 256 * 1024]))
def test_property_write_then_read_is_identity(items, chunk_size):
    fd, name = tempfile.mkstemp(suffix=".mcap")
    os.close(fd)
    try:
        written = []
        with LogWriter(name, chunk_size=chunk_size) as w:
            for (rtype, rec, robot), t in items:
                topic = topic_for(rtype, robot)
                w.write(topic, rec, t)
                written.append((topic, t, rec))
        msgs, reader = read_all(name)
        # the reader yields log-time order; equal times keep their file order
        expected = sorted(written, key=lambda x: x[1])
        assert [(m.topic, m.log_time_ns) for m in msgs] == [(e[0], e[1]) for e in expected]
        assert [m.record for m in msgs] == [e[2] for e in expected]
        assert [float_bits(m.record) for m in msgs] == [float_bits(e[2]) for e in expected]
        assert all(m.status == "ok" for m in msgs)
        assert reader.stats.invalid == 0 and reader.stats.non_monotonic == 0
    finally:
        os.unlink(name)


def test_a_log_time_beyond_int64_is_an_invalid_message(tmp_path):
    """MCAP's log time is unsigned; offnao's times (ticks, Rerun, video) are signed 64-bit."""
    name = tmp_path / "late.mcap"
    rec = r.MotionState(stance="sit")
    with LogWriter(name) as w:
        w.write("/robot/1/motion", rec, 2 ** 63 - 1)
        w.write("/robot/1/motion", rec, 2 ** 63)
    msgs, reader = read_all(str(name))
    assert [(m.log_time_ns, m.status) for m in msgs] == [(2 ** 63 - 1, "ok"), (2 ** 63, "invalid")]
    assert reader.stats.invalid == 1 and "beyond 2^63 - 1 ns" in reader.stats.invalid_examples[0]


@given(st.sampled_from(r.ALL_TYPES).flatmap(record_strategy))
@settings(max_examples=300, deadline=None)
def test_property_json_round_trip_is_exact(rec):
    from replay.io.reader import decode
    data = msgspec.json.encode(rec)
    back = decode(type(rec), data)
    assert back == rec and float_bits(back) == float_bits(rec)


# ------------------------------------------------------------------ decoding rules


def test_decode_ignores_extra_fields():
    from replay.io.reader import decode
    data = b'{"yaw_rad": 0.5, "pitch_rad": -1, "extra": [1, {"deep": null}], "z": "s"}'
    assert decode(r.HeadAngles, data) == r.HeadAngles(yaw_rad=0.5, pitch_rad=-1.0)


@pytest.mark.parametrize("data", [
    b'{"yaw_rad": 0.5}',                       # missing
    b'{"yaw_rad": "0.5", "pitch_rad": 1}',     # string for a float
    b'{"yaw_rad": true, "pitch_rad": 1}',      # bool for a float
    b'{"yaw_rad": null, "pitch_rad": 1}',      # null for a float
    b'{"yaw_rad": NaN, "pitch_rad": 1}',       # Python json.dumps's NaN
    b'[0.5, 1]',                               # not an object
])
def test_decode_rejects_bad_required_fields(data):
    from replay.io.reader import decode
    with pytest.raises((msgspec.ValidationError, msgspec.DecodeError)):
        decode(r.HeadAngles, data)


def test_decode_rejects_a_literal_outside_its_choices():
    from replay.io.reader import decode
    with pytest.raises(msgspec.ValidationError):
        decode(r.MotionState, b'{"stance": "moonwalk"}')
    with pytest.raises(msgspec.ValidationError):
        decode(r.VisionBall, b'{"frame": 1.5, "seen": true}')


# ------------------------------------------------------------------ the schemas

SHIPPED = sorted(schemas.SCHEMA_DIR.glob("*.json"))


def test_one_shipped_schema_per_record_type():
    assert {p.name for p in SHIPPED} == {f"{r.schema_name(t)}.json" for t in r.ALL_TYPES}


@pytest.mark.parametrize("rtype", r.ALL_TYPES, ids=lambda t: t.__name__)
def test_shipped_schema_is_what_the_generator_makes(rtype):
    path = schemas.SCHEMA_DIR / f"{r.schema_name(rtype)}.json"
    assert path.read_bytes() == schemas.schema_bytes(rtype) + b"\n", (
        f"{path} is stale: run `python -m replay.schemas`")


def test_write_schema_files_reproduces_the_shipped_ones(tmp_path):
    paths = schemas.write_schema_files(tmp_path)
    assert len(paths) == len(r.ALL_TYPES)
    for p in paths:
        assert p.read_bytes() == (schemas.SCHEMA_DIR / p.name).read_bytes()


def _required_fields(rtype) -> list[str]:
    return [f.name for f in msgspec.inspect.type_info(rtype).fields if f.required]


# a validator for the subset of draft 2020-12 these schemas use; it refuses any other
# keyword so a schema that starts using one is noticed
_KNOWN = {"$schema", "$defs", "$ref", "title", "description", "default", "type", "properties",
          "required", "items", "enum", "anyOf", "contentEncoding",  # contentEncoding: bytes as base64
          "minimum", "maximum"}
_TYPES = {"object": dict, "array": list, "string": str, "boolean": bool, "null": type(None)}


def _validate(inst, sch, root) -> bool:
    unknown = set(sch) - _KNOWN
    assert not unknown, f"validator does not know {unknown}"
    if "$ref" in sch:
        ref = sch["$ref"]
        assert ref.startswith("#/$defs/")
        if not _validate(inst, root["$defs"][ref[len("#/$defs/"):]], root):
            return False
    if "anyOf" in sch and not any(_validate(inst, s, root) for s in sch["anyOf"]):
        return False
    if "enum" in sch and not any(type(inst) is type(e) and inst == e for e in sch["enum"]):
        return False
    t = sch.get("type")
    if t == "number":
        if not (isinstance(inst, (int, float)) and not isinstance(inst, bool)):
            return False
    elif t == "integer":
        if not (isinstance(inst, int) and not isinstance(inst, bool)):
            return False
    if t in ("number", "integer"):
        if ("minimum" in sch and inst < sch["minimum"]) or ("maximum" in sch and inst > sch["maximum"]):
            return False
    elif t is not None and not isinstance(inst, _TYPES[t]):
        return False
    if t == "object":
        if any(k not in inst for k in sch.get("required", [])):
            return False
        for k, s in sch.get("properties", {}).items():
            if k in inst and not _validate(inst[k], s, root):
                return False
    if t == "array" and "items" in sch:
        if not all(_validate(x, sch["items"], root) for x in inst):
            return False
    return True


def _check_meta(sch, root, top=False):
    """The structural rules of draft 2020-12 for the keywords used."""
    assert isinstance(sch, dict)
    if "type" in sch:
        assert sch["type"] in ("object", "array", "string", "boolean", "null", "number", "integer")
    if "required" in sch:
        req = sch["required"]
        assert isinstance(req, list) and len(set(req)) == len(req)
        assert all(isinstance(x, str) for x in req)
        assert set(req) <= set(sch.get("properties", {}))
    for s in sch.get("properties", {}).values():
        _check_meta(s, root)
    for s in sch.get("anyOf", []):
        _check_meta(s, root)
    if "anyOf" in sch:
        assert isinstance(sch["anyOf"], list) and sch["anyOf"]
    if "items" in sch:
        _check_meta(sch["items"], root)
    if "enum" in sch:
        assert isinstance(sch["enum"], list) and sch["enum"]
    if "$ref" in sch:
        name = sch["$ref"].removeprefix("#/$defs/")
        assert name in root.get("$defs", {}), sch["$ref"]
    if top:
        for s in sch.get("$defs", {}).values():
            _check_meta(s, root)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_schema_is_a_draft_2020_12_object(path):
    sch = json.loads(path.read_text())
    rtype = r.BY_SCHEMA_NAME[path.stem]
    assert sch["$schema"] == "https://json-schema.org/draft/2020-12/schema"
    assert sch["type"] == "object"
    assert sch["title"] == r.schema_name(rtype)
    assert set(sch["properties"]) == set(rtype.__struct_fields__)
    assert sorted(sch["required"]) == sorted(_required_fields(rtype))
    _check_meta(sch, sch, top=True)


@pytest.mark.parametrize("rtype", r.ALL_TYPES, ids=lambda t: t.__name__)
def test_schema_accepts_records_and_rejects_broken_ones(rtype):
    sch = schemas.schema_dict(rtype)
    for rec in SAMPLES[rtype]:
        inst = json.loads(msgspec.json.encode(rec))
        assert _validate(inst, sch, sch), rec
        for name in _required_fields(rtype):
            missing = {k: v for k, v in inst.items() if k != name}
            assert not _validate(missing, sch, sch), f"missing {name} accepted"
            wrong = dict(inst, **{name: {"not": "this"}})
            assert not _validate(wrong, sch, sch), f"object for {name} accepted"


def test_the_schema_validator_can_fail():
    sch = schemas.schema_dict(r.GoalieDecision)
    inst = json.loads(msgspec.json.encode(SAMPLES[r.GoalieDecision][1]))
    assert _validate(inst, sch, sch)
    assert not _validate(dict(inst, head={"mode": "dance"}), sch, sch)
    assert not _validate(dict(inst, walk={"forward_mm": 1.0}), sch, sch)
    assert not _validate(dict(inst, confirm_frames=1.5), sch, sch)
    assert not _validate(dict(inst, frame=True), sch, sch)
    pose = json.loads(msgspec.json.encode(SAMPLES[r.RobotPose][0]))
    s2 = schemas.schema_dict(r.RobotPose)
    assert not _validate(dict(pose, cov=[[1.0, "x"]]), s2, s2)
