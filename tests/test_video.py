"""The video sink: write an .mp4 from synthetic TickResults and decode it back with PyAV."""

from __future__ import annotations

import sys
from pathlib import Path

import av
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from offnao.sinks import shapes as draw  # noqa: E402
from offnao.sinks.video import NothingToDraw, write_mp4  # noqa: E402

import synthetic  # noqa: E402

N = 40


def decode(path):
    with av.open(str(path)) as c:
        st = c.streams.video[0]
        name, w, h, fmt = st.codec_context.name, st.width, st.height, st.codec_context.pix_fmt
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(st)]
        rate = st.average_rate
    return name, w, h, fmt, frames, rate


def test_goalie_by_default(tmp_path):
    s = write_mp4(iter(synthetic.make_results(N)), tmp_path / "g.mp4")
    assert (s.frames, s.width, s.height, s.robot) == (N, 960, 640, 1)
    name, w, h, fmt, frames, rate = decode(tmp_path / "g.mp4")
    assert name == "h264" and fmt == "yuv420p"
    assert (w, h) == (960, 640) and len(frames) == N and rate == 30
    mid = frames[N // 2]
    # field green dominates; the caption band is dark with white text
    g = np.array(draw.FIELD_GREEN)
    green = (np.abs(mid[:500].astype(int) - g).sum(-1) < 40).mean()
    assert green > 0.5
    band = mid[-40:]
    assert band.mean() < 80 and band.max() > 200


def test_other_robot_and_odd_size(tmp_path):
    s = write_mp4(synthetic.make_results(N), tmp_path / "r2.mp4", robot=2, size=(641, 479), fps=25)
    assert (s.frames, s.width, s.height, s.robot) == (N, 640, 478, 2)
    name, w, h, _, frames, rate = decode(tmp_path / "r2.mp4")
    assert (name, w, h, len(frames), rate) == ("h264", 640, 478, N, 25)


def test_lowest_robot_without_goalie(tmp_path):
    res = synthetic.make_results(10, robots=(3, 2), roles={3: None, 2: None})
    s = write_mp4(res, tmp_path / "low.mp4")
    assert s.robot == 2 and s.frames == 10


def test_nothing_to_draw_writes_no_video(tmp_path):
    with pytest.raises(NothingToDraw):
        write_mp4([], tmp_path / "e.mp4")
    assert list(tmp_path.iterdir()) == []
