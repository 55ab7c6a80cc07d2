"""The report's floors, as the acceptance check runs them: at least 39 of 40 penalty saves
(Table 5.1) and 27 of 36 correct patrol positions (Table 5.2), and no ball held in the
foot-forward squat (§5.2). These run the real simulator, closed loop, through the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

OFFNAO = str(Path(sys.executable).with_name("offnao"))


def _eval(*args) -> dict:
    p = subprocess.run([OFFNAO, "eval", *args, "--json", "--workers", "2"], capture_output=True,
                       text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    return json.loads(p.stdout)


def test_penalty_floor_39_of_40():
    d = _eval("penalty", "--shots", "40", "--seed", "2")
    assert d["shots"] == 40 and d["saved"] >= 39


def test_patrol_floor_27_of_36():
    d = _eval("patrol", "--trials", "36", "--seed", "2")
    assert d["trials"] == 36 and d["correct"] >= 27


def test_foot_forward_squat_holds_no_ball_and_naive_does():
    d = _eval("squat", "--seed", "2")
    assert d["variants"]["foot_forward"]["tests"] == 33 and d["variants"]["foot_forward"]["held"] == 0
    assert d["variants"]["naive"]["held"] > 0  # the report's Figure 4.4 problem is reproduced
