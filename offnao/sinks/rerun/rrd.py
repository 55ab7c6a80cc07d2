"""Rerun recordings to files: ``write_rrd(results, path)`` with the default blueprint."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any, Iterable, Optional

import rerun as rr

from offnao.sinks.heap import frozen_heap
from offnao.sinks.rerun.blueprint import default_blueprint
from offnao.sinks.rerun.sink import FLUSH_EVERY, RrdSummary, make_sink, peek_robots
from replay.core.field import SPL2011, FieldGeometry
from replay.io.atomic import AtomicPath


def _blueprint_for(robot_list, roles, summary, field, cameras=None, bounds=None, whatif=False):
    robots = sorted(set(robot_list) | set(summary.robots)) if robot_list is not None else summary.robots
    return default_blueprint(robots, field=field, roles=roles, cameras=cameras, bounds=bounds, whatif=whatif)


def write_rrd(results: Iterable[Any], path, *, field: FieldGeometry = SPL2011,
              application_id: str = "offnao", recording_name: Optional[str] = None,
              robots: Optional[Iterable[int]] = None, threshold: Optional[float] = None,
              config: Any = None, flush_every: int = FLUSH_EVERY, whatif: bool = False,
              scenario: Optional[str] = None, follow: Optional[int] = None) -> RrdSummary:
    """Render `results` (any iterable, e.g. a replayer generator) into an .rrd file with
    the default blueprint saved in it. `robots` limits the robots drawn (default: all);
    `threshold` (or `config`, a PipelineConfig/FilterConfig) sets the w threshold line.
    `whatif` draws the logged outputs beside the recomputed ones (whatif.py); `scenario`
    (the log's metadata) and `follow` (a robot) choose where the field view starts (view.py)."""
    t0 = time.perf_counter()
    path = Path(path)
    out = AtomicPath(path)
    try:
        with frozen_heap():
            summary = _write(results, out.tmp, field, application_id, recording_name, robots, threshold,
                             config, flush_every, whatif, scenario, follow)
        out.commit()
    except BaseException:
        out.abort()
        raise
    summary.path = str(path)
    summary.seconds = time.perf_counter() - t0
    summary.bytes = path.stat().st_size if path.exists() else 0
    return summary


def _write(results, path, field, application_id, recording_name, robots, threshold, config,
           flush_every, whatif, scenario, follow) -> RrdSummary:
    robot_list, roles, results = peek_robots(results, robots)
    rec = rr.RecordingStream(application_id)
    rec.save(str(path))
    if recording_name:
        rec.send_recording_name(str(recording_name))
    sink = make_sink(rec, results, field, robots, threshold, config, flush_every, whatif)
    summary = sink.finish()
    bounds = sink.field_view(scenario, follow)
    for rid, col in sink.cols.items():
        if col.role:
            roles.setdefault(rid, col.role)
    rec.send_blueprint(_blueprint_for(robot_list, roles, summary, field, sink.cameras, bounds, whatif),
                       make_active=True, make_default=True)
    rec.flush()
    rec.disconnect()
    return summary
