"""offnao.sinks.heap: the replay results kept out of the cyclic collector's scans while the
Rerun file sink renders them, and given back after, also on an error."""

from __future__ import annotations

import gc

import pytest

from offnao.sinks import heap
from offnao.sinks.rerun import rrd


def test_frozen_heap_freezes_what_is_alive_and_gives_it_back():
    assert gc.get_freeze_count() == 0
    alive = [[i] for i in range(1000)]
    with heap.frozen_heap():
        n = gc.get_freeze_count()
        assert n >= len(alive)
        with heap.frozen_heap():                        # re-entrant: the inner exit keeps it frozen
            pass
        assert gc.get_freeze_count() == n
    assert gc.get_freeze_count() == 0
    with pytest.raises(KeyError):
        with heap.frozen_heap():
            raise KeyError("x")
    assert gc.get_freeze_count() == 0


def test_write_rrd_renders_inside_a_frozen_heap(monkeypatch, tmp_path):
    seen = []

    def fake_write(results, path, *args):
        seen.append(gc.get_freeze_count())
        path.write_bytes(b"")
        return rrd.RrdSummary(path=None, ticks=0, robots=())

    monkeypatch.setattr(rrd, "_write", fake_write)
    rrd.write_rrd([], tmp_path / "x.rrd")
    assert seen and seen[0] > 0
    assert gc.get_freeze_count() == 0
