"""Writing an annotated log: the inputs, the recomputed outputs, and the logged outputs
under ``/logged/...`` where they differ. Readable by offnao and by Foxglove (JSON schemas)."""

from __future__ import annotations

from typing import Iterable, Optional

from replay.core import topics as tp
from replay.core.outputs import OUTPUT_PAIRS, TickResult, first_difference
from replay.io.reader import LogMessage, PathLike, read_metadata
from replay.io.writer import LogWriter


class AnnotatedWriter:
    """Use as ``Replayer.run(tap=w.group)`` and call ``w.results(...)`` for each tick."""

    def __init__(self, path: PathLike, replayed: Optional[set[int]] = None, *, source_log: Optional[PathLike] = None,
                 **metadata: str) -> None:
        """``replayed``: the robots being re-run (None: all); other robots' logged outputs
        are copied as they were, since nothing replaces them. ``source_log``: the log being
        replayed, whose ``offnao`` metadata (its field, source, profile) the export keeps."""
        kept = {}
        if source_log is not None:
            kept = dict(read_metadata(source_log).get("offnao", {}))
            kept.pop("format_version", None)
        self.writer = LogWriter(path, metadata={**kept, "annotated": "true", **metadata})
        self.replayed = replayed
        self.differing = 0

    def group(self, msgs: list[LogMessage]) -> None:
        """Copy one time group's messages, except logged outputs (they are written beside
        the recomputed ones by ``results``)."""
        for m in msgs:
            info = tp.parse(m.topic)
            if m.status == "ok":
                if info is not None and info.kind in ("output", "logged") and (
                        self.replayed is None or m.robot in self.replayed):
                    continue
                self.writer.write(m.topic, m.record, m.log_time_ns)
            elif m.status == "unknown":
                self.writer.write_raw(m.topic, m.schema_name, m.schema_data, m.data, m.log_time_ns,
                                      schema_encoding=m.schema_encoding,
                                      message_encoding=m.message_encoding or "json")

    def results(self, results: Iterable[TickResult]) -> None:
        for res in results:
            for suffix, out_name, logged_name in OUTPUT_PAIRS:
                ours = getattr(res.outputs, out_name)
                logged = getattr(res, logged_name)
                if ours is not None:
                    self.writer.write(tp.robot_topic(res.robot, suffix), ours, res.time_ns)
                if logged is not None and (ours is None or first_difference(logged, ours)):
                    self.differing += 1
                    self.writer.write(tp.LOGGED_PREFIX + tp.robot_topic(res.robot, suffix), logged,
                                      res.time_ns)

    def close(self) -> None:
        """Finish the export and put it in place."""
        self.writer.close()

    def abort(self) -> None:
        """Throw the partial export away (the file at the path is left as it was)."""
        self.writer.abort()
