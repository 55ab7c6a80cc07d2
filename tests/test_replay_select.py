"""`--robot`: the replayer asks the reader for only what the selected robots need, and the
results are those of a full replay, filtered."""

from __future__ import annotations

import math

import pytest

import replay.loop.replayer as replayer_mod
from offnao.pipeline import open_replay as Replayer
from replay.core import records as r
from replay.core import topics as tp
from replay.io.reader import LogReader
from replay.io.writer import LogWriter

FRAME_NS = 33_333_333


@pytest.fixture(scope="module")
def three_robots(tmp_path_factory):
    """Three robots seeing a rolling ball, with odometry, truth for each robot, a game state
    and logged outputs on robot 3's topics."""
    p = tmp_path_factory.mktemp("select") / "three.mcap"
    with LogWriter(p) as w:
        w.write(tp.GAME, r.GameState(state="playing", phase="normal"), 0)
        for n, role in ((1, "goalie"), (2, "striker"), (3, "striker")):
            w.write(tp.robot_topic(n, "info"), r.RobotInfo(player=n, team=0, role=role), 0)
        for f in range(60):
            t = f * FRAME_NS + 1
            w.write(tp.TRUTH_BALL, r.TruthBall(x_mm=-1000.0 + 20 * f, y_mm=300.0, vx_mm_s=600.0, vy_mm_s=0.0), t)
            for n in (1, 2, 3):
                w.write(tp.truth_robot_topic(n), r.TruthRobot(x_mm=-2000.0 + 900 * n, y_mm=100.0 * n,
                                                              theta_rad=0.1 * n), t)
                w.write(tp.robot_topic(n, "odometry"), r.Odometry(forward_mm=3.0 * f * n, left_mm=0.0,
                                                                  turn_rad=0.001 * f), t)
                d = 1500.0 + 10 * f + 100 * n
                w.write(tp.robot_topic(n, "vision/ball"),
                        r.VisionBall(frame=f, seen=f % 7 != 3, distance_mm=d if f % 7 != 3 else None,
                                     heading_rad=math.sin(0.1 * f + n) if f % 7 != 3 else None), t)
    return p


class _Counting(LogReader):
    """A reader that notes the robots whose (non-truth) messages it yields, and the truth
    topics."""
    made: list["_Counting"] = []

    def __init__(self, *a, **kw):
        super().__init__(*a, **kw)
        self.robots_read: set = set()
        self.truth_topics: set = set()
        _Counting.made.append(self)

    def __iter__(self):
        for msg in super().__iter__():
            if tp.parse(msg.topic).kind != "truth":
                self.robots_read.add(msg.robot)
            else:
                self.truth_topics.add(msg.topic)
            yield msg


def test_one_robot_gives_the_full_replays_results_for_it(three_robots):
    full = [res for res in Replayer(three_robots) if res.robot == 2]
    only = list(Replayer(three_robots, robots={2}))
    assert len(only) == 60 and only == full
    # every robot's ground truth is still held with each tick (the renderers draw it)
    assert set(only[-1].truth_robots) == {1, 2, 3}


def test_the_reader_drops_the_other_robots_messages(three_robots, monkeypatch):
    monkeypatch.setattr(replayer_mod, "LogReader", _Counting)
    _Counting.made = []
    rp = Replayer(three_robots, robots={2})
    assert len(list(rp)) == 60
    assert _Counting.made[-1].robots_read == {None, 2}       # /game, and robot 2's topics
    assert rp.seen_robots == {1, 2, 3}                       # still named when a robot is missing


def test_a_tap_and_team_recomputed_still_read_every_robot(three_robots, monkeypatch):
    monkeypatch.setattr(replayer_mod, "LogReader", _Counting)
    _Counting.made = []
    topics: set[str] = set()
    rp = Replayer(three_robots, robots={2})
    assert len(list(rp.run(tap=lambda group: topics.update(m.topic for m in group)))) == 60
    assert _Counting.made[-1].robots_read == {None, 1, 2, 3}
    assert {"/robot/1/odometry", "/robot/3/vision/ball"} <= topics
    assert len(list(Replayer(three_robots, robots={2}, team="recomputed"))) == 60
    assert _Counting.made[-1].robots_read == {None, 1, 2, 3}


@pytest.mark.parametrize("fast", [True, False])
def test_reader_select_drops_channels_and_still_sees_their_topics(three_robots, fast):
    reader = LogReader(three_robots, select=lambda topic: "odometry" not in topic, fast=fast)
    topics = {m.topic for m in reader}
    assert "/robot/1/odometry" not in topics and "/robot/1/vision/ball" in topics
    assert {"/robot/1/odometry", "/robot/3/odometry", "/game"} <= reader.topics_seen


def test_truth_own_reads_only_the_selected_robots_truth(three_robots, monkeypatch):
    """A replay that draws nothing needs only its robots' ground truth (the summary's error
    against truth is in the robot's own true frame): the same results, the others' truth not
    read."""
    monkeypatch.setattr(replayer_mod, "LogReader", _Counting)
    _Counting.made = []
    full = list(Replayer(three_robots, robots={2}))
    assert _Counting.made[-1].truth_topics == {tp.TRUTH_BALL, *(tp.truth_robot_topic(n) for n in (1, 2, 3))}
    own = list(Replayer(three_robots, robots={2}, truth="own"))
    assert _Counting.made[-1].truth_topics == {tp.TRUTH_BALL, tp.truth_robot_topic(2)}
    assert len(own) == len(full) == 60
    for a, b in zip(own, full):
        assert set(a.truth_robots) == {2} and a.truth_robots[2] == b.truth_robots[2]
        assert (a.tick, a.outputs, a.truth_ball) == (b.tick, b.outputs, b.truth_ball)
    # without a robot selection every robot is replayed, and so every truth is read
    list(Replayer(three_robots, truth="own"))
    assert len(_Counting.made[-1].truth_topics) == 4
    with pytest.raises(ValueError, match="truth must be one of"):
        Replayer(three_robots, truth="some")


@pytest.mark.parametrize("export, truth", [({}, "own"), ({"rrd": "x.rrd"}, "all"), ({"video": "x.mp4"}, "all"),
                                           ({"spawn": True}, "all"), ({"serve": True}, "all")])
def test_the_cli_reads_every_truth_only_to_draw_it(three_robots, export, truth):
    import argparse

    from offnao.cli.args import replayer_from_args
    args = argparse.Namespace(log=str(three_robots), preset=None, config=None, overrides=[], robot=[2],
                              team="logged", profile=None, player=None, **export)
    assert replayer_from_args(args).truth == truth
