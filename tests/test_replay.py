"""The replayer: the tick rule, bit-exact re-execution, checkpoints, what-if and exports."""

from __future__ import annotations

import msgspec
import pytest

from offnao.pipeline import open_replay as Replayer
from offnao.pipeline import replay_all as replay_file
from offnao.pipeline.config import load_config
from replay.core import records as r
from replay.core import topics as tp
from replay.io.writer import LogWriter
from replay.loop.compare import check, decision_diffs, first_difference

from minilog import export_annotated, topic_counts, write_minilog


@pytest.fixture(scope="module")
def minilog(tmp_path_factory):
    return write_minilog(tmp_path_factory.mktemp("mini") / "mini.mcap")


def test_replay_reproduces_online_outputs_exactly(minilog):
    results = replay_file(minilog)
    assert len(results) == 300  # 150 frames x 2 robots
    rep = check(results)
    assert rep.ok, rep.summary()
    assert rep.compared == {"ball": 300, "team_ball": 300, "behaviour": 150}


def test_check_reports_first_mismatch_when_config_differs(minilog):
    cfg = load_config(overrides=["filters.imm_kick_rate_per_s=50"])
    rep = check(Replayer(minilog, cfg))
    assert not rep.ok
    assert rep.first is not None and rep.first.topic in ("ball", "behaviour", "team_ball")
    assert "mismatch at robot" in rep.first.line()


def test_results_are_in_log_time_order_and_cover_both_robots(minilog):
    res = replay_file(minilog)
    times = [x.time_ns for x in res]
    assert times == sorted(times)
    assert {x.robot for x in res} == {1, 2}
    assert all(x.truth_ball is not None for x in res)


def test_tick_rule_input_after_vision_at_same_time_counts(tmp_path):
    """Inputs at the vision message's log time count, whatever their order in the file."""
    p = tmp_path / "order.mcap"
    with LogWriter(p) as w:
        w.write(tp.robot_topic(1, "info"), r.RobotInfo(player=1, team=0, role="striker"), 0)
        w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=0, seen=False), 10)
        w.write(tp.robot_topic(1, "odometry"), r.Odometry(forward_mm=5.0, left_mm=0.0, turn_rad=0.0), 10)
        w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=1, seen=False), 20)
        w.write(tp.robot_topic(1, "odometry"), r.Odometry(forward_mm=9.0, left_mm=0.0, turn_rad=0.0), 25)
        w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=2, seen=False), 30)
    res = replay_file(p)
    assert [x.tick.odometry.forward_mm for x in res] == [5.0, 5.0, 9.0]  # held between ticks


def test_team_packets_are_collected_since_previous_tick(tmp_path):
    p = tmp_path / "team.mcap"
    pk = lambda s: r.TeamPacket(sender=2, ball_x_mm=1.0, ball_y_mm=2.0, ball_var_mm2=100.0, sent_ns=s)
    with LogWriter(p) as w:
        w.write(tp.robot_topic(1, "info"), r.RobotInfo(player=1, team=0, role="striker"), 0)
        w.write(tp.robot_topic(1, "team/rx"), pk(1), 5)
        w.write(tp.robot_topic(1, "team/rx"), pk(2), 7)
        w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=0, seen=False), 10)
        w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=1, seen=False), 20)
        w.write(tp.robot_topic(1, "team/rx"), pk(3), 30)
        w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=2, seen=False), 30)
    res = replay_file(p)
    assert [[q.sent_ns for q in x.tick.team_rx] for x in res] == [[1, 2], [], [3]]


def test_seek_from_checkpoint_equals_full_run(minilog):
    rp = Replayer(minilog, checkpoint_every=20)
    full = list(rp.run())
    assert len(rp.checkpoints) >= 5
    t = full[200].time_ns
    resumed = list(rp.from_time(t))
    tail = [x for x in full if x.time_ns >= t]
    assert len(resumed) == len(tail)
    for a, b in zip(resumed, tail):
        assert first_difference(a.outputs.ball, b.outputs.ball) is None
        assert a.outputs.decision == b.outputs.decision


def test_what_if_diff_lists_changed_decisions(minilog):
    base = replay_file(minilog)
    assert list(decision_diffs(base)) == []
    cfg = load_config(overrides=["behaviour.dive_distance_mm=1"])
    diffs = list(decision_diffs(Replayer(minilog, cfg)))
    logged_dives = [x for x in base if x.outputs.decision and x.outputs.decision.action.startswith("dive")]
    assert logged_dives, "the mini log's ball must make the goalie dive"
    assert diffs and all(d.logged_action != d.action or d.logged_state != d.state for d in diffs)


def test_team_recomputed_mode_uses_sender_recomputed_packets(minilog):
    logged = replay_file(minilog)
    recomputed = replay_file(minilog, team="recomputed")
    # same config: recomputed packets equal the logged ones, so outputs agree exactly
    assert check(recomputed).ok
    assert [x.outputs.team_ball for x in logged] == [x.outputs.team_ball for x in recomputed]
    # a changed filter config changes what teammates would have sent
    cfg = load_config(overrides=["filters.team_max_age_s=100"])
    a = [x.tick.team_rx for x in Replayer(minilog, cfg, team="logged") if x.tick.team_rx]
    assert a


def test_annotated_export_round_trips(minilog, tmp_path):
    out = tmp_path / "ann.mcap"
    cfg = load_config(overrides=["behaviour.dive_distance_mm=1"])
    export_annotated(Replayer(minilog, cfg), out)
    topics = topic_counts(out)
    assert topics["/robot/1/behaviour"] == 150
    assert topics["/robot/1/vision/ball"] == 150
    assert topics.get("/logged/robot/1/behaviour", 0) > 0  # the logged decisions that differ
    assert "/truth/ball" in topics
    # the export replays to the same recomputed outputs
    assert check(Replayer(out, cfg)).ok


def test_annotated_export_keeps_unknown_topics_as_they_were(tmp_path):
    """Unknown channels are copied with their schema (or none) and message encoding."""
    from mcap.reader import make_reader

    src, out = tmp_path / "src.mcap", tmp_path / "out.mcap"
    with LogWriter(src) as w:
        w.write(tp.robot_topic(1, "info"), r.RobotInfo(player=1, team=0, role="striker"), 0)
        w.write_raw("/camera/raw", "", b"", b"\x01\x02\x03", 5, schema_encoding="",
                    message_encoding="cdr")
        w.write_raw("/foreign", "acme.Thing", b"syntax", b"\x09", 6, schema_encoding="protobuf",
                    message_encoding="protobuf")
        w.write(tp.robot_topic(1, "vision/ball"), r.VisionBall(frame=0, seen=False), 10)
    export_annotated(Replayer(src), out)
    with open(out, "rb") as f:
        got = {c.topic: (s, c, m) for s, c, m in make_reader(f).iter_messages()}
    s, c, m = got["/camera/raw"]
    assert s is None and c.message_encoding == "cdr" and m.data == b"\x01\x02\x03"
    s, c, m = got["/foreign"]
    assert (s.name, s.encoding, s.data) == ("acme.Thing", "protobuf", b"syntax")
    assert c.message_encoding == "protobuf" and m.data == b"\x09"
    assert "/robot/1/ball" in got


def test_summary_reports_covariance_health(minilog):
    from offnao.inspect.summary import ReplaySummary

    s = ReplaySummary()
    for res in replay_file(minilog):
        s.add(res)
    cov = s.to_dict()["covariance"]
    assert cov["not_positive"] == 0 and cov["min_eigenvalue_mm2"] > 0 and cov["min_team_var_mm2"] > 0
    assert "covariances positive definite on every tick" in s.line()


def test_summary_finds_the_one_non_positive_covariance_across_batches(minilog, monkeypatch):
    """The eigenvalue check runs in batches: a bad matrix in any batch, and the smallest
    eigenvalue of all of them, must be found (here diag(5, 3, 2, 1) has 1, [[1, 2], [2, 1]] has -1)."""

    from offnao.inspect.summary import ReplaySummary

    monkeypatch.setattr(ReplaySummary, "_BATCH", 3)
    results = [res for res in replay_file(minilog) if res.outputs.ball.valid][:10]
    assert len(results) == 10

    def with_covs(res, mov, sta):
        b = res.outputs.ball
        ball = msgspec.structs.replace(b, moving=msgspec.structs.replace(b.moving, cov=mov),
                                       stationary=msgspec.structs.replace(b.stationary, cov=sta))
        return msgspec.structs.replace(res, outputs=msgspec.structs.replace(res.outputs, ball=ball))

    good = [[5.0, 0, 0, 0], [0, 3.0, 0, 0], [0, 0, 2.0, 0], [0, 0, 0, 1.0]]
    s = ReplaySummary()
    for i, res in enumerate(results):
        sta = [[1.0, 2.0], [2.0, 1.0]] if i == 9 else [[4.0, 0.0], [0.0, 4.0]]
        s.add(with_covs(res, good, sta))
    cov = s.to_dict()["covariance"]
    assert cov["not_positive"] == 1
    assert cov["min_eigenvalue_mm2"] == pytest.approx(-1.0)
    assert "1 ticks with a non-positive variance" in s.line()


def test_the_summary_stacks_square_matrices_as_numpy_reads_them():
    """``_stacked`` (np.fromiter over the rows) gives the array np.asarray gives, for 4 x 4 and
    2 x 2 matrices; anything not square goes np.asarray's way (ragged rows: its ValueError)."""
    import numpy as np

    from offnao.inspect.summary import _stacked
    rng = np.random.default_rng(5)
    for k in (4, 2):
        mats = rng.normal(size=(7, k, k)).tolist()
        got = _stacked(mats)
        assert got.shape == (7, k, k) and got.dtype == np.float64
        assert np.array_equal(got, np.asarray(mats, dtype=float))
    assert _stacked([[[1.0, 2.0, 3.0]], [[4.0, 5.0, 6.0]]]).shape == (2, 1, 3)     # 1 x 3: not square
    with pytest.raises(ValueError):
        _stacked([[[1.0, 2.0], [3.0, 4.0]], [[1.0, 2.0, 3.0], [4.0]]])
