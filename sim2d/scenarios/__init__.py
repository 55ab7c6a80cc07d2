"""Scenarios are data (a seed and a few parameters) plus a function that stages them.

Each module has ``stage(sim, **params, progress=None) -> list[dict]`` (per-trial outcomes),
``summarise(trials) -> dict`` and ``line(summary) -> str``.
"""

from __future__ import annotations

from sim2d.scenarios import match, patrol, penalty, squat, teamball

SCENARIOS = {"penalty": penalty, "patrol": patrol, "squat": squat, "teamball": teamball, "match": match}
# parameters each accepts, with defaults (the CLI's options)
PARAMS = {"penalty": {"shots": 10}, "patrol": {"trials": 12}, "squat": {"variant": "both"},
          "teamball": {"seconds": 20.0}, "match": {"minutes": 1.0, "players": 3}}
# frames each run takes (for the progress bar)
def expected_frames(name: str, params: dict) -> int:
    if name == "penalty":
        return int(params.get("shots", 10)) * 255
    if name == "patrol":
        return int(params.get("trials", 12)) * 360
    if name == "squat":
        return (66 if params.get("variant", "both") == "both" else 33) * 213
    if name == "teamball":
        return round(float(params.get("seconds", 20.0)) * 30)
    return round(float(params.get("minutes", 1.0)) * 1800) + 91
