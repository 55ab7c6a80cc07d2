"""The Rerun sink: TickResults -> a RecordingStream (an .rrd file or a live viewer).

Bulk data goes through ``send_columns`` (one call per entity per flush); only the static
field geometry and styling use ``log``. Timelines: ``frame`` (the robot's camera frame,
a sequence) and ``time`` (the tick's log time, a duration in seconds). Entity paths are
listed in docs/rendering.md; geometry comes from offnao/sinks/shapes.py, shared with the video.
`whatif=True` adds the logged outputs beside the recomputed ones (whatif.py); `field_view()`
says where the field view starts (view.py), from the positions collected while flushing.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dc_field
from typing import Any, Iterable, Optional

import numpy as np
import rerun as rr

from offnao.sinks import shapes as draw
from offnao.sinks.rerun.columns import RobotArrays, RobotColumns
from offnao.sinks.rerun.robot import send_robot, send_state_styles
from offnao.sinks.rerun.view import Bounds, Positions, field_view
from offnao.sinks.rerun.whatif import Run, send_runs
from replay.core.field import SPL2011, FieldGeometry

FLUSH_EVERY = 4096  # ticks collected before the columns are sent (bounds memory)


@dataclass
class RrdSummary:
    path: Optional[str]
    ticks: int
    robots: tuple[int, ...]
    rows: dict[str, int] = dc_field(default_factory=dict)   # temporal rows per entity
    static: tuple[str, ...] = ()                            # entities logged statically
    seconds: float = 0.0
    bytes: int = 0
    view: Optional[str] = None                              # where the field view starts (Bounds.kind)
    whatif_runs: Optional[int] = None                       # what-if: runs of differing decisions

    @property
    def entities(self) -> tuple[str, ...]:
        return tuple(sorted(set(self.rows) | set(self.static)))

    def __str__(self) -> str:
        robots = ", ".join(str(r) for r in self.robots)
        return (f"{self.ticks} ticks, robots {robots or '-'}, {len(self.entities)} entities, "
                f"{sum(self.rows.values())} rows, {self.bytes / 1e6:.1f} MB, {self.seconds:.2f} s"
                + (f", field view: {self.view}" if self.view else "")
                + (f", what-if: {self.whatif_runs} runs of differing decisions" if self.whatif_runs is not None else ""))


def _u32(c, a: int = 255) -> int:
    return draw.rgba32(c, a)


# the true robots' colours (shapes.truth_robot_colour), packed once
_TRUTH_U32 = {c: _u32(c) for c in (draw.TRUTH_ROBOT, draw.TRUTH_OPPONENT)}


class RerunSink:
    """Collects TickResults per robot and sends them to a RecordingStream in columns."""

    def __init__(self, rec: rr.RecordingStream, field: FieldGeometry = SPL2011, *,
                 robots: Optional[Iterable[int]] = None, threshold: Optional[float] = None,
                 config: Any = None, flush_every: int = FLUSH_EVERY, whatif: bool = False):
        self.rec = rec
        self.whatif = whatif
        self.runs: list[Run] = []                  # what-if: the runs of differing decisions
        self.positions = Positions()               # for the field view's start
        self.field = field
        self.only = set(robots) if robots is not None else None
        self.threshold = draw.w_threshold(config, threshold)
        self.flush_every = flush_every
        self.cols: dict[int, RobotColumns] = {}
        self.summary = RrdSummary(None, 0, ())
        self._pending = 0
        self._last: dict[tuple, Any] = {}          # last logged value per (robot, series)
        self._values: dict[str, list[str]] = {}    # state values seen per series kind
        self._styled: set[str] = set()
        self._sighting_robots: set[int] = set()  # robots with robots_seen sent: every later batch clears its empties
        self._truth: dict[str, list] = {"frame": [], "t": [], "ball": [], "rob": [], "n": [], "lab": [],
                                        "col": []}
        self._truth_t = -1
        self.cameras: dict[int, set[str]] = {}   # robot -> cameras with images in the recording
        self._log_static_field()

    # ------------------------------------------------------------ plumbing

    def _static(self, path: str, arch) -> None:
        self.rec.log(path, arch, static=True)
        if path not in self.summary.static:
            self.summary.static += (path,)

    def _send(self, path: str, frame: np.ndarray, t_ns: np.ndarray, columns, mask=None) -> None:
        if mask is not None:
            frame, t_ns = frame[mask], t_ns[mask]
        if len(frame) == 0:
            return
        idx = [rr.TimeColumn("frame", sequence=frame),
               rr.TimeColumn("time", duration=np.asarray(t_ns, dtype="timedelta64[ns]"))]
        self.rec.send_columns(path, indexes=idx, columns=columns)
        self.summary.rows[path] = self.summary.rows.get(path, 0) + len(frame)

    def _style_series(self, path: str, name: str, colour, points: bool = False) -> None:
        if path in self._styled:
            return
        self._styled.add(path)
        if points:
            self._static(path, rr.SeriesPoints(names=name, colors=_u32(colour), marker_sizes=2.0))
        else:
            self._static(path, rr.SeriesLines(names=name, colors=_u32(colour), widths=1.5))

    # ------------------------------------------------------------ static geometry

    def _log_static_field(self) -> None:
        f = self.field
        lay = draw.field_layers(f)
        # the field space has y up (field frame); Rerun's 2D views draw y down, so flip once
        self._static("field", rr.Transform3D(mat3x3=[[1, 0, 0], [0, -1, 0], [0, 0, 1]]))
        white, lw = _u32(draw.LINE_WHITE), 25.0
        self._static("field/markings", rr.LineStrips2D(lay.markings, colors=white, radii=lw, draw_order=1))
        self._static("field/box", rr.LineStrips2D(lay.boxes, colors=white, radii=lw, draw_order=1))
        self._static("field/centre_circle", rr.LineStrips2D(lay.circle, colors=white, radii=lw, draw_order=1))
        self._static("field/goals", rr.LineStrips2D(lay.goals, colors=_u32(draw.GOAL_YELLOW), radii=30.0,
                                                     draw_order=2))
        self._static("field/goals/posts", rr.Points2D(lay.posts, colors=_u32(draw.GOAL_YELLOW),
                                                       radii=f.post_radius_mm, draw_order=2))
        self._static("field/spots", rr.Points2D(lay.spots, colors=white, radii=30.0, draw_order=1))

    # ------------------------------------------------------------ ingest

    def add(self, res: Any) -> None:
        rid = res.robot
        if self.only is not None and rid not in self.only:
            return
        col = self.cols.get(rid)
        if col is None:
            col = self.cols[rid] = RobotColumns(rid)
        col.add(res)
        self.summary.ticks += 1
        if res.truth_ball is not None and res.time_ns > self._truth_t:
            self._truth_t = res.time_ns
            tb = res.truth_ball
            tr = self._truth
            tr["frame"].append(res.frame)
            tr["t"].append(res.time_ns)
            tr["ball"].append((tb.x_mm, tb.y_mm, tb.vx_mm_s, tb.vy_mm_s))
            robs = sorted((res.truth_robots or {}).items())
            tr["n"].append(len(robs))
            rob, lab, col = tr["rob"], tr["lab"], tr["col"]
            for k, v in robs:
                rob += (v.x_mm, v.y_mm, v.theta_rad)
                opp = getattr(v, "team", None) == 1
                lab.append(f"{'opp ' if opp else ''}{k}" + (f" {v.stance}" if v.stance else ""))
                col.append(_TRUTH_U32[draw.truth_robot_colour(v)])
        self._pending += 1
        if self._pending >= self.flush_every:
            self.flush()

    def flush(self) -> None:
        for rid in sorted(self.cols):
            col = self.cols[rid]
            if len(col):
                self._send_robot(col.arrays())
                col.clear()
        self._send_truth()
        self._pending = 0

    def finish(self) -> RrdSummary:
        self.flush()
        if self.whatif:
            send_runs(self)
            self.summary.whatif_runs = len(self.runs)
        self._send_state_styles()
        self.summary.robots = tuple(sorted(self.cols))
        return self.summary

    def field_view(self, scenario: Optional[str] = None, follow: Optional[int] = None) -> Bounds:
        """Where the field view starts, from what was drawn (view.py); noted in the summary."""
        b = field_view(self.field, self.positions, scenario, follow)
        self.summary.view = b.kind
        return b

    # ------------------------------------------------------------ truth

    def _send_truth(self) -> None:
        tr = self._truth
        if not tr["t"]:
            return
        fr, t = np.asarray(tr["frame"], np.int64), np.asarray(tr["t"], np.int64)
        ball = np.asarray(tr["ball"], np.float64).reshape(-1, 4)
        ok = np.isfinite(ball[:, 0])
        self.positions.point(ball[ok, :2])
        self._send("field/truth/ball", fr, t, rr.Points2D.columns(
            positions=ball[ok, :2], colors=np.full(ok.sum(), _u32(draw.TRUTH_BALL), np.uint32),
            radii=np.full(ok.sum(), self.field.ball_radius_mm, np.float32)).partition(ok.astype(np.int32)))
        self._send("field/truth/ball/velocity", fr, t, rr.Arrows2D.columns(
            origins=ball[ok, :2], vectors=ball[ok, 2:4] * draw.VELOCITY_HORIZON_S).partition(ok.astype(np.int32)))
        n = np.asarray(tr["n"], np.int32)
        if n.sum():
            rob = np.asarray(tr["rob"], np.float64).reshape(-1, 3)
            self.positions.point(rob[:, :2])
            self._send("field/truth/robots", fr, t, rr.Points2D.columns(
                positions=rob[:, :2], labels=tr["lab"], colors=np.asarray(tr["col"], np.uint32)).partition(n))
            self._send("field/truth/robots/heading", fr, t, rr.Arrows2D.columns(
                origins=rob[:, :2], vectors=draw.heading_arrows(rob, 200.0),
                colors=np.asarray(tr["col"], np.uint32)).partition(n))
            if "field/truth/robots" not in self._styled:
                self._styled.add("field/truth/robots")
                # under the estimated poses (draw order 5): truth is the reference, not the subject
                self._static("field/truth/robots", rr.Points2D.from_fields(radii=120.0, show_labels=False,
                                                                           draw_order=4.5))
                self._static("field/truth/robots/heading", rr.Arrows2D.from_fields(radii=15.0, draw_order=4.5))
        if "field/truth/ball/velocity" not in self._styled:
            self._styled.add("field/truth/ball/velocity")
            self._static("field/truth/ball", rr.Points2D.from_fields(draw_order=11.0))
            self._static("field/truth/ball/velocity", rr.Arrows2D.from_fields(
                colors=_u32(draw.TRUTH_BALL, 160), radii=8.0, draw_order=11.0))
        for v in tr.values():
            v.clear()

    # ------------------------------------------------------------ per robot

    def _send_robot(self, a: RobotArrays) -> None:
        self.positions.robot(a.robot, a.pose[a.has_pose, :2])
        self.positions.point(a.est_field[a.ball_valid])
        send_robot(self, a)

    def _changes(self, key: tuple, values: list) -> np.ndarray:
        """Mask of rows where `values` differs from the previous row (across flushes)."""
        mask = np.zeros(len(values), dtype=bool)
        last = self._last.get(key, object())
        for i, v in enumerate(values):
            if v != last:
                mask[i] = True
                last = v
        self._last[key] = last
        return mask

    def _note_values(self, kind: str, values: Iterable) -> None:
        seen = self._values.setdefault(kind, [])
        for v in values:
            if v is not None and v not in seen:
                seen.append(v)

    def _send_state_styles(self) -> None:
        send_state_styles(self)


def make_sink(rec, results, field, robots, threshold, config, flush_every, whatif: bool = False) -> RerunSink:
    sink = RerunSink(rec, field, robots=robots, threshold=threshold, config=config,
                     flush_every=flush_every, whatif=whatif)
    for res in results:
        sink.add(res)
    return sink


def peek_robots(results, robots, n: int = 256):
    """Robots and roles for the blueprint, from `robots` or the first results (kept)."""
    import itertools
    it = iter(results)
    head = list(itertools.islice(it, n))
    roles: dict[int, str] = {}
    for res in head:
        if res.tick.role:
            roles.setdefault(res.robot, res.tick.role)
    found = sorted({res.robot for res in head})
    return (sorted(robots) if robots is not None else found), roles, itertools.chain(head, it)
