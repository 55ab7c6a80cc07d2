"""Logged outputs handed over undecoded (``LogReader(deferred=...)``) and matched by their bytes
(``Replayer._logged``): the check, the read statistics and the results are those of a replay
that decodes every message (docs/performance.md, "Eighth pass")."""

from __future__ import annotations

import math

import msgspec
import pytest
from mcap.reader import make_reader

from offnao.pipeline import open_replay
from offnao.pipeline.config import load_config
from replay.core import records as r
from replay.core.outputs import Outputs
from replay.io.reader import LogMessage, LogReader
from replay.io.writer import LogWriter
from replay.loop.compare import check, encodes_as
from replay.loop.replayer import Replayer

from minilog import write_minilog

BALL1 = "/robot/1/ball"


@pytest.fixture(scope="module")
def minilog(tmp_path_factory):
    return write_minilog(tmp_path_factory.mktemp("deferred") / "mini.mcap", frames=60)


def _rewrite(src, dst, change):
    """A copy of ``src`` whose message bytes go through ``change(topic, index, data)``, the
    index counting that topic's messages."""
    seen: dict[str, int] = {}
    with open(src, "rb") as f, LogWriter(dst) as w:
        for schema, channel, msg in make_reader(f).iter_messages():
            k = seen[channel.topic] = seen.get(channel.topic, -1) + 1
            w.write_raw(channel.topic, schema.name, schema.data, change(channel.topic, k, bytes(msg.data)),
                        msg.log_time)
    return dst


def _all(path, **kw):
    return list(LogReader(path, **kw))


def test_deferred_messages_come_undecoded_and_decode_to_what_a_plain_read_gives(minilog):
    plain = _all(minilog)
    # the lean path defers (mcap's fallback decodes every message, deferred or not)
    reader = LogReader(minilog, fast=True, deferred=lambda t: t.endswith("/ball") and t.startswith("/robot/"))
    lazy = list(reader)
    assert [(m.topic, m.log_time_ns) for m in lazy] == [(m.topic, m.log_time_ns) for m in plain]
    held = [m for m in lazy if m.topic == BALL1]
    assert held and all(m.record is None and m.status == "ok" and m.data for m in held)
    for a, b in zip(lazy, plain):
        if a.topic.endswith("/ball") and a.topic.startswith("/robot/"):
            assert reader.decoded(a) == b.record
            assert msgspec.json.encode(b.record) == a.data       # the message's bytes, as logged
        else:
            assert a.record == b.record and reader.decoded(a) is a.record
    assert reader.stats.invalid == 0


def test_a_deferred_message_that_does_not_decode_is_counted_as_a_plain_read_counts_it(minilog, tmp_path):
    bad = _rewrite(minilog, tmp_path / "bad.mcap", lambda t, k, d: b'{"frame": [' if (t, k) == (BALL1, 7) else d)
    plain = LogReader(bad)
    msgs = list(plain)
    assert plain.stats.invalid == 1 and [m.status for m in msgs if m.topic == BALL1].count("invalid") == 1
    lazy = LogReader(bad, fast=True, deferred=lambda t: t == BALL1)
    held = [m for m in lazy if m.topic == BALL1]
    assert lazy.stats.invalid == 0                              # not yet decoded
    assert [lazy.decoded(m) is None for m in held].count(True) == 1
    assert lazy.stats.invalid == 1
    assert lazy.stats.invalid_examples == plain.stats.invalid_examples


def test_a_replay_takes_the_recomputed_output_for_a_logged_one_with_its_bytes(minilog):
    results = list(open_replay(minilog, load_config(None)))
    assert results and all(res.logged_ball is res.outputs.ball for res in results)
    assert all(res.logged_team_ball is res.outputs.team_ball for res in results)
    # a decision holds nulls (no walk, no target): decoded, and equal
    goalie = [res for res in results if res.outputs.decision is not None]
    assert goalie and all(res.logged_decision == res.outputs.decision for res in goalie)
    assert all(res.logged_decision is not res.outputs.decision for res in goalie)
    assert check(results).passed


def _shifted(t, k, d):
    if (t, k) != (BALL1, 20):
        return d
    ball = msgspec.json.decode(d, type=r.BallEstimate)
    return msgspec.json.encode(msgspec.structs.replace(ball, x_mm=ball.x_mm + 1.0))


@pytest.mark.parametrize("deferred", [True, False])
def test_a_changed_logged_output_is_decoded_and_named_by_the_check(minilog, tmp_path, deferred):
    changed = _rewrite(minilog, tmp_path / "changed.mcap", _shifted)
    rp = open_replay(changed, load_config(None))
    # a tap sees every message decoded, so the reader defers nothing: the plain path
    results = list(rp.run(tap=None if deferred else (lambda group: None)))
    rep = check(results)
    assert rep.mismatches == 1 and rep.first.topic == "ball" and rep.first.field == "x_mm"
    assert rep.first.robot == 1 and rep.first.logged == rep.first.recomputed + 1.0
    odd = [res for res in results if res.robot == 1 and res.logged_ball is not res.outputs.ball]
    assert len(odd) == (1 if deferred else 60)       # the plain path decodes every logged ball
    if deferred:
        ours = odd[0].outputs.ball
        assert odd[0].logged_ball == msgspec.structs.replace(ours, x_mm=ours.x_mm + 1.0)


@pytest.mark.parametrize("deferred", [True, False])
def test_a_logged_output_that_does_not_decode_is_missing_and_counted_either_way(minilog, tmp_path, deferred):
    bad = _rewrite(minilog, tmp_path / "bad.mcap", lambda t, k, d: b"[1, 2" if (t, k) == (BALL1, 9) else d)
    rp = open_replay(bad, load_config(None))
    results = list(rp.run(tap=None if deferred else (lambda group: None)))
    rep = check(results)
    assert rep.ok and rep.missing_logged["ball"] == 1
    assert rp.warnings.read.invalid == 1 and "/robot/1/ball" in rp.warnings.read.invalid_examples[0]
    # that tick has no logged ball; the ticks around it have theirs
    r1 = [res for res in results if res.robot == 1]
    assert r1[9].logged_ball is None and r1[10].logged_ball == r1[10].outputs.ball


def test_encodes_as_compares_with_the_logged_bytes():
    rec = r.TeamBall(frame=3, x_mm=1.5, y_mm=-2.0, var_mm2=4.0, contributors=[1], valid=True)
    data = msgspec.json.encode(rec)
    assert encodes_as(rec, data)
    assert not encodes_as(msgspec.structs.replace(rec, x_mm=1.5000000000000002), data)
    assert not encodes_as(msgspec.structs.replace(rec, y_mm=-0.0), msgspec.json.encode(
        msgspec.structs.replace(rec, y_mm=0.0)))                    # -0.0 and 0.0 are logged apart
    assert not encodes_as(object(), data)                            # not encodable: not equal


@pytest.mark.parametrize("deferred", [True, False])
def test_a_dropped_logged_output_that_does_not_decode_still_counts(minilog, tmp_path, deferred):
    """A message older than an earlier tick is dropped (``backwards``); an undecodable logged
    output among them is an invalid message whether it was deferred or not."""
    src = write_minilog(tmp_path / "long.mcap", frames=400)    # more messages than the reader's reorder window
    late = tmp_path / "late.mcap"
    with open(src, "rb") as f, LogWriter(late) as w:
        ball_schema = None
        for schema, channel, msg in make_reader(f).iter_messages():
            w.write_raw(channel.topic, schema.name, schema.data, bytes(msg.data), msg.log_time)
            if channel.topic == BALL1:
                ball_schema = schema
                last = msg.log_time
        w.write_raw(BALL1, ball_schema.name, ball_schema.data, b"[1, 2", last + 10 ** 9)   # a time group of its own ...
        w.write_raw(BALL1, ball_schema.name, ball_schema.data, b"[1, 2", 5)                # ... and one gone back in time
    rp = open_replay(late, load_config(None))
    results = list(rp.run(tap=None if deferred else (lambda group: None)))
    assert results and rp.warnings.backwards == 1
    assert rp.warnings.read.invalid == 2


def _message(record, topic="/robot/1/team_ball"):
    return LogMessage(topic=topic, log_time_ns=1, record=None, status="ok", robot=1,
                      schema_name=r.schema_name(type(record)), data=msgspec.json.encode(record))


def _outputs(team_ball):
    ball = r.BallEstimate(frame=1, mode="stationary", weight=0.0, x_mm=0.0, y_mm=0.0, vx_mm_s=0.0, vy_mm_s=0.0,
                          cov=[[1.0, 0.0], [0.0, 1.0]], moving=r.ModeEstimate(x=[0.0] * 4, cov=[[0.0] * 4] * 4),
                          stationary=r.ModeEstimate(x=[0.0, 0.0], cov=[[0.0] * 2] * 2), seen=False,
                          frames_since_seen=1, field_x_mm=0.0, field_y_mm=0.0)
    pkt = r.TeamPacket(sender=1, ball_x_mm=0.0, ball_y_mm=0.0, ball_var_mm2=1.0, sent_ns=1)
    return Outputs(ball=ball, team_ball=team_ball, packet=pkt)


def test_a_recomputed_nan_is_not_taken_for_the_logged_null(minilog):
    """ours with a NaN encodes as null, like the logged message: that message is still decoded
    (and, a null in a number field, invalid), not found equal."""
    reader = LogReader(minilog, fast=True, deferred=lambda t: True)
    list(reader)                                   # the plans: which decoder each topic has
    nan_ball = r.TeamBall(frame=1, x_mm=math.nan, y_mm=0.0, var_mm2=1.0, contributors=[1], valid=True)
    msg = _message(nan_ball)
    assert encodes_as(nan_ball, msg.data)          # the bytes alone cannot tell them apart
    assert Replayer._logged(msg, "logged_team_ball", _outputs(nan_ball), reader) is None
    assert reader.stats.invalid == 1 and reader.stats.null_numbers == 1
    good = r.TeamBall(frame=1, x_mm=2.0, y_mm=0.0, var_mm2=1.0, contributors=[1], valid=True)
    out = _outputs(good)
    assert Replayer._logged(_message(good), "logged_team_ball", out, reader) is out.team_ball


def test_an_output_of_another_type_is_not_taken_for_the_logged_one(minilog):
    class LookAlike(r.Record, frozen=True):        # a step's own struct with the same fields
        frame: int
        x_mm: float
        y_mm: float
        var_mm2: float
        contributors: list[int]
        valid: bool = True

    reader = LogReader(minilog, fast=True, deferred=lambda t: True)
    list(reader)
    good = r.TeamBall(frame=1, x_mm=2.0, y_mm=0.0, var_mm2=1.0, contributors=[1], valid=True)
    fake = LookAlike(frame=1, x_mm=2.0, y_mm=0.0, var_mm2=1.0, contributors=[1])
    msg = _message(good)
    assert encodes_as(fake, msg.data)
    got = Replayer._logged(msg, "logged_team_ball", _outputs(fake), reader)
    assert got == good and type(got) is r.TeamBall
