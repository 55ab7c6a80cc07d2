"""The one default Rerun layout: field view, per-robot time series, state timeline, text log.

  +--------------------------------+----------------------------------+
  |                                | tabs, one per robot (goalie      |
  |  Field (2D, y up, green)       | first): w + threshold, distance, |
  |                                | speed, variances                 |
  |                                +----------------------------------+
  |                                | States (mode, stance, state, ...)|
  +--------------------------------+----------------------------------+
  |  Decision (current, markdown)  | Decisions (text log, diff runs)  |
  +--------------------------------+----------------------------------+

The field view starts at `bounds` (view.py: a penalty's goal end, a followed robot, else
the whole field). The time series hide their legends; their titles name each series by its
colour (plots.py). With `whatif`, the state panel is taller (the logged lanes beside).
"""

from __future__ import annotations

from typing import Iterable, Mapping, Optional

import rerun.blueprint as rrb

from offnao.sinks import shapes as draw
from offnao.sinks.rerun.plots import PLOTS, title
from offnao.sinks.rerun.view import Bounds
from replay.core.field import SPL2011, FieldGeometry


def _order(robots: Iterable[int], roles: Optional[Mapping[int, str]]) -> list[int]:
    roles = roles or {}
    return sorted(set(int(r) for r in robots), key=lambda r: (roles.get(r) != "goalie", r))


def robot_tab(robot: int, role: Optional[str] = None) -> rrb.Container:
    p = f"/plots/robots/{robot}"
    name = f"Robot {robot}" + (f" ({role})" if role else "")
    views = [rrb.TimeSeriesView(origin=f"{p}/{view}", name=title(robot, view),
                                plot_legend=rrb.PlotLegend(visible=False)) for view in PLOTS]
    return rrb.Vertical(*views, name=name)


def camera_tab(robot: int, cameras: Iterable[str]) -> rrb.Container:
    """The robot's images with the detections drawn over them, one view per camera."""
    views = [rrb.Spatial2DView(origin=f"/camera/robots/{robot}/{cam}", name=f"{robot}: {cam} camera")
             for cam in ("top", "bottom") if cam in set(cameras)]
    return rrb.Horizontal(*views, name=f"Camera {robot}")


def default_blueprint(robots: Iterable[int], *, field: FieldGeometry = SPL2011,
                      roles: Optional[Mapping[int, str]] = None, timeline: str = "time",
                      cameras: Optional[Mapping[int, Iterable[str]]] = None, bounds: Optional[Bounds] = None,
                      whatif: bool = False) -> rrb.Blueprint:
    """The default layout for a recording of `robots` (roles, if given, put the goalie's
    tab first and its decision under the field; robots with images get a camera tab). The
    field view starts at `bounds` (field frame; default the whole field)."""
    order = _order(robots, roles)
    roles = roles or {}
    if bounds is None:
        bounds = Bounds(*draw.field_extent(field), "field")
    x_range, y_range = bounds.view_range()
    field_view = rrb.Spatial2DView(
        origin="/", contents=["+ /field/**"], name="Field",
        background=list(draw.FIELD_GREEN),
        visual_bounds=rrb.VisualBounds2D(x_range=x_range, y_range=y_range),
    )
    goalies = [r for r in order if roles.get(r) == "goalie"] or order[:1]
    decision = rrb.TextDocumentView(origin=f"/text/robots/{goalies[0]}", name="Decision") if goalies else None
    states = rrb.StateTimelineView(origin="/states", name="States")
    tabs = [robot_tab(r, roles.get(r)) for r in order]
    cams = cameras or {}
    tabs += [camera_tab(r, cams[r]) for r in order if cams.get(r)]
    right_top = rrb.Tabs(*tabs, active_tab=0) if tabs else rrb.TimeSeriesView(origin="/plots", name="Plots")
    left = rrb.Vertical(field_view, decision, row_shares=[3, 1]) if decision else field_view
    log = rrb.TextLogView(origin="/", contents=["+ /log/**", "+ /diff/**"],
                          name="Decisions and what-if runs" if whatif else "Decisions")
    right = rrb.Vertical(right_top, states, log,    # room for four state lanes, or seven
                         row_shares=[2.6, 3.2, 0.9] if whatif else [3, 1.6, 1.0])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline=timeline, expanded=True),
        # the views get the width: the blueprint tree and the selection panel start
        # collapsed (the buttons at the top right open them)
        rrb.BlueprintPanel(expanded=False),
        rrb.SelectionPanel(expanded=False),
        collapse_panels=False,
    )
