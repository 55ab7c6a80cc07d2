"""Goalie step cost (target: well under 100 us per call)."""

from __future__ import annotations

import sys
import time
from pathlib import Path


def run() -> list[str]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from behaviour.config import behaviour_preset
    from behaviour.goalie import goalie_step

    import goalie_kit as k  # the tests' input builders

    cfg = behaviour_preset("physical")
    p = k.pose()
    cases = {
        "defend, ball rolling in": (k.tick(5, at=p, stance="sit"), k.ball(1300.0, 300.0, -900.0, -100.0, at=p)),
        "patrol, ball in our half": (k.tick(5, at=p), k.ball_at_field(-1500.0, 1500.0, p, mode="moving")),
        "find ball": (k.tick(5, at=p), k.lost_ball()),
    }
    team = k.team()
    out = []
    for name, (tick, ball) in cases.items():
        m, _ = goalie_step(None, tick, ball, team, cfg)
        best = float("inf")
        for _ in range(7):
            t0 = time.perf_counter()
            for _ in range(500):
                goalie_step(m, tick, ball, team, cfg)
            best = min(best, (time.perf_counter() - t0) / 500)
        out.append(f"goalie_step {name:26s} {best * 1e6:6.1f} us/call")
    return out
