"""Rendering sinks: 10,000 synthetic ticks (2 robots) to .rrd and to .mp4 (960x640).

Targets: the .rrd in a few seconds; the .mp4 at >= 100 frames per second (one frame per
goalie tick, so 5,000 frames here).
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

TICKS = 10_000


def run() -> list[str]:
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from offnao.sinks.rerun.rrd import write_rrd
    from offnao.sinks.video import write_mp4

    import synthetic

    results = synthetic.make_results(TICKS // 2)
    lines = []
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        s = write_rrd(iter(results), Path(d) / "bench.rrd")
        dt = time.perf_counter() - t0
        lines.append(f"render .rrd: {s.ticks} ticks in {dt:.2f} s ({s.ticks / dt:,.0f} ticks/s), "
                     f"{len(s.rows)} temporal entities, {s.bytes / 1e6:.1f} MB")
        t0 = time.perf_counter()
        v = write_mp4(iter(results), Path(d) / "bench.mp4", size=(960, 640))
        dt = time.perf_counter() - t0
        size = (Path(d) / "bench.mp4").stat().st_size
        lines.append(f"render .mp4: {v.frames} frames {v.width}x{v.height} in {dt:.2f} s "
                     f"({v.frames / dt:.0f} fps, target >= 100), {size / 1e6:.1f} MB")
    return lines


if __name__ == "__main__":
    for line in run():
        print(line)
