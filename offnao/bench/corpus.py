"""The benchmark's logs, made with ``offnao sim`` at fixed seeds (same seed, same log):

* ``match2``: the performance issue's reference, a 2-minute 3-robot match, seed 3;
* ``match10``: a 10-minute 5-robot match, seed 3 (its simulation is the sim-speed figure);
* ``match60``: ``match10`` six times over, each copy's log times shifted by the length of the
  log (a 60-minute log without an hour of simulation: the replay restarts the ball model at
  each seam, which is what a long log with gaps does too).

``--quick`` makes tiny versions (seconds, not minutes) so that a test can run the whole bench.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from offnao.bench import timing


@dataclass(frozen=True)
class Corpus:
    match2: Path
    match10: Path
    match60: Path
    match10_sim_wall_s: float      # the simulator's own wall time (its summary line), no process start
    match10_sim_s: float           # simulated seconds


def repeat_log(src: Path, dst: Path, times: int) -> None:
    """Write ``src``'s messages ``times`` times into ``dst``, each copy later by the span of
    ``src`` (plus one frame), with its schemas, channels and metadata (the mcap library's
    reader and writer; no record is parsed here)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with open(src, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        stats = summary.statistics if summary is not None else None
        first = stats.message_start_time if stats else 0
        span = (stats.message_end_time - first if stats else 0) + 33_333_334
        metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
    with open(dst, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start(profile="", library="offnao bench")
        schemas: dict[int, int] = {}
        channels: dict[int, int] = {}
        for k in range(times):
            with open(src, "rb") as f:
                for schema, channel, msg in make_reader(f).iter_messages(log_time_order=False):
                    if schema is not None and schema.id not in schemas:
                        schemas[schema.id] = w.register_schema(schema.name, schema.encoding, schema.data)
                    if channel.id not in channels:
                        channels[channel.id] = w.register_channel(channel.topic, channel.message_encoding,
                                                                  schemas.get(channel.schema_id, 0),
                                                                  dict(channel.metadata))
                    t = msg.log_time + k * span
                    w.add_message(channels[channel.id], t, msg.data, msg.publish_time + k * span, msg.sequence)
        for name, data in metadata:
            w.add_metadata(name, data)
        w.finish()


def build(directory: Path, quick: bool) -> Corpus:
    """Simulate the logs into ``directory`` (the sim command a user would run)."""
    m2, m10, m60 = directory / "match2.mcap", directory / "match10.mcap", directory / "match60.mcap"
    minutes2, minutes10 = (0.1, 0.15) if quick else (2.0, 10.0)
    timing.offnao("sim", "match", "--minutes", minutes2, "--seed", 3, "--out", m2)
    run = timing.offnao("sim", "match", "--minutes", minutes10, "--players", 5, "--seed", 3, "--out", m10)
    repeat_log(m10, m60, 6)
    found = _SIM_LINE.search(run.stdout)
    if found is None:
        raise RuntimeError(f"bench: the simulation's summary line is missing: {run.stdout.strip()[-200:]!r}")
    return Corpus(m2, m10, m60, float(found.group(2)), float(found.group(1)))


_SIM_LINE = re.compile(r"(\d+(?:\.\d+)?) s simulated in (\d+(?:\.\d+)?) s")
