"""The one default Rerun layout: field view, per-robot time series, state timeline, text log.

  +--------------------------------+----------------------------------+
  |                                | tabs, one per robot (goalie      |
  |  Field (2D, y up, green)       | first): w + threshold, distance, |
  |                                | speed, variances                 |
  |                                +----------------------------------+
  |                                | States (mode, stance, state, ...)|
  +--------------------------------+----------------------------------+
  |  Decision (current, markdown)  | Decisions (text log)             |
  +--------------------------------+----------------------------------+
"""

from __future__ import annotations

from typing import Iterable, Mapping, Optional

import rerun.blueprint as rrb

from offnao.sinks import shapes as draw
from replay.core.field import SPL2011, FieldGeometry


def _order(robots: Iterable[int], roles: Optional[Mapping[int, str]]) -> list[int]:
    roles = roles or {}
    return sorted(set(int(r) for r in robots), key=lambda r: (roles.get(r) != "goalie", r))


def robot_tab(robot: int, role: Optional[str] = None) -> rrb.Container:
    p = f"/plots/robots/{robot}"
    title = f"Robot {robot}" + (f" ({role})" if role else "")
    return rrb.Vertical(
        rrb.TimeSeriesView(origin=f"{p}/w", name=f"{robot}: mode weight w"),
        rrb.TimeSeriesView(origin=f"{p}/distance", name=f"{robot}: ball distance"),
        rrb.TimeSeriesView(origin=f"{p}/speed", name=f"{robot}: ball speed"),
        rrb.TimeSeriesView(origin=f"{p}/variance", name=f"{robot}: variances"),
        name=title,
    )


def camera_tab(robot: int, cameras: Iterable[str]) -> rrb.Container:
    """The robot's images with the detections drawn over them, one view per camera."""
    views = [rrb.Spatial2DView(origin=f"/camera/robots/{robot}/{cam}", name=f"{robot}: {cam} camera")
             for cam in ("top", "bottom") if cam in set(cameras)]
    return rrb.Horizontal(*views, name=f"Camera {robot}")


def default_blueprint(robots: Iterable[int], *, field: FieldGeometry = SPL2011,
                      roles: Optional[Mapping[int, str]] = None, timeline: str = "time",
                      cameras: Optional[Mapping[int, Iterable[str]]] = None) -> rrb.Blueprint:
    """The default layout for a recording of `robots` (roles, if given, put the goalie's
    tab first and its decision under the field; robots with images get a camera tab)."""
    order = _order(robots, roles)
    roles = roles or {}
    xmin, xmax, ymin, ymax = draw.field_extent(field)
    field_view = rrb.Spatial2DView(
        origin="/", contents=["+ /field/**"], name="Field",
        background=list(draw.FIELD_GREEN),
        visual_bounds=rrb.VisualBounds2D(x_range=[xmin, xmax], y_range=[ymin, ymax]),
    )
    goalies = [r for r in order if roles.get(r) == "goalie"] or order[:1]
    decision = rrb.TextDocumentView(origin=f"/text/robots/{goalies[0]}", name="Decision") if goalies else None
    states = rrb.StateTimelineView(origin="/states", name="States")
    tabs = [robot_tab(r, roles.get(r)) for r in order]
    cams = cameras or {}
    tabs += [camera_tab(r, cams[r]) for r in order if cams.get(r)]
    right_top = rrb.Tabs(*tabs, active_tab=0) if tabs else rrb.TimeSeriesView(origin="/plots", name="Plots")
    left = rrb.Vertical(field_view, decision, row_shares=[3, 1]) if decision else field_view
    right = rrb.Vertical(right_top, states, rrb.TextLogView(origin="/log", name="Decisions"),
                         row_shares=[3, 1.6, 1.0])  # room for four state lanes
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline=timeline, expanded=True),
        # the views get the width: the blueprint tree and the selection panel start
        # collapsed (the buttons at the top right open them)
        rrb.BlueprintPanel(expanded=False),
        rrb.SelectionPanel(expanded=False),
        collapse_panels=False,
    )
