"""The time series of each robot: one view per entry, its series, their names and colours.

robot.py styles the series from this table and blueprint.py titles the views from it. The
views hide their legends (a legend box inside a plot this small covers the data; Rerun 0.41
places it only in a corner of the plot): the title above the plot names each series with
its colour instead, e.g. "1: ball distance (mm) · estimate orange, vision pink, truth white".
"""

from __future__ import annotations

from typing import Optional

from offnao.sinks import shapes as draw

# view -> (title, ((series, short name, legend name, colour; None: the robot's colour), ...))
PLOTS: dict[str, tuple[str, tuple[tuple[str, str, str, Optional[tuple[int, int, int]]], ...]]] = {
    "w": ("mode weight w", (("value", "w", "w", None),
                            ("threshold", "threshold", "threshold", draw.THRESHOLD))),
    "distance": ("ball distance (mm)", (("estimate", "estimate", "distance (mm)", draw.MOVING),
                                        ("vision", "vision", "vision distance (mm)", draw.VISION),
                                        ("truth", "truth", "true distance (mm)", draw.TRUTH_BALL))),
    "speed": ("ball speed (mm/s)", (("estimate", "estimate", "speed (mm/s)", draw.MOVING),
                                    ("truth", "truth", "true speed (mm/s)", draw.TRUTH_BALL))),
    "variance": ("variances (mm²)", (("ball", "ball", "ball position var (mm²)", draw.MOVING),
                                     ("team", "team ball", "team ball var (mm²)", draw.TEAM),
                                     ("pose", "pose", "pose position var (mm²)", None))),
}


def series_style(robot: int, view: str, series: str) -> tuple[str, tuple[int, int, int]]:
    """(legend name, colour) of one series."""
    for key, _, name, colour in PLOTS[view][1]:
        if key == series:
            return name, colour if colour is not None else draw.robot_colour(robot)
    raise KeyError(f"{view}/{series}")


def title(robot: int, view: str) -> str:
    """The view's title: what it plots and each series by its colour."""
    head, series = PLOTS[view]
    return f"{robot}: {head} · " + ", ".join(f"{short} {draw.colour_name(c, robot)}" for _, short, _, c in series)
