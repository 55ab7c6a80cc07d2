"""The stepper, driven through stdin, and its break expressions."""

from __future__ import annotations

import io
import subprocess
import sys
from argparse import Namespace
from pathlib import Path

import pytest

from offnao.cli.step import run as run_step
from offnao.inspect.expr import Expr, ExprError

from minilog import write_minilog


@pytest.fixture(scope="module")
def log(tmp_path_factory):
    return write_minilog(tmp_path_factory.mktemp("step") / "mini.mcap")


def _run(log, commands: str, **kw) -> list[str]:
    args = Namespace(log=str(log), robot=kw.get("robot", 1), frame=kw.get("frame"), time=kw.get("time"),
                     preset=None, config=None, overrides=[], team="logged")
    out = io.StringIO()
    assert run_step(args, stdin=io.StringIO(commands), stdout=out) == 0
    return out.getvalue().splitlines()


def test_next_previous_and_goto(log):
    lines = _run(log, "n\nn\np\ng 100\nq\n")
    frames = [int(l.split(" frame ")[1].split()[0]) for l in lines]
    assert frames == [0, 1, 2, 1, 100]


def test_start_at_frame_and_bounds(log):
    lines = _run(log, "p\n", frame=0)
    assert lines[1] == "at the first tick"
    lines = _run(log, "n\n", frame=149)
    assert lines[1] == "at the last tick"


def test_next_decision_change_moves_to_a_different_decision(log):
    lines = _run(log, "N\nN\nP\n")
    def key(l):
        return l.split("state=")[1].split(" |")[0]
    assert key(lines[0]) != key(lines[1])
    assert key(lines[1]) != key(lines[2])
    assert lines[3] == lines[1]  # P from the second change lands on the first change's start


def test_break_and_continue(log):
    lines = _run(log, 'b ball.distance_mm < 1200 and seen\nc\ns\nq\n')
    assert lines[1] == "break when ball.distance_mm < 1200 and seen"
    assert lines[2].startswith("break: ")
    frame = int(lines[2].split(" frame ")[1].split()[0])
    assert frame > 0
    shown = "\n".join(lines[3:])
    assert "inputs:" in shown and "moving:" in shown and "team ball:" in shown and "decision:" in shown


def test_break_on_mode_change_uses_prev(log):
    lines = _run(log, "b mode != prev.mode\nc\n")
    assert lines[2].startswith(("break: ", "break never held"))


def test_bad_expression_is_refused(log):
    lines = _run(log, "b __import__('os')\nb ball.__class__\nb 1 +\n")
    assert all(l.startswith("bad break expression") for l in lines[1:4])


def test_expr_is_safe_and_evaluates():
    assert Expr("abs(-3) == 3 and 2 < 3 <= 3")({})
    with pytest.raises(ExprError):
        Expr("open('x')")
    with pytest.raises(ExprError):
        Expr("[x for x in y]")
    with pytest.raises(ExprError):
        Expr("a")({})


def test_step_cli_reads_stdin(log):
    exe = Path(sys.executable).with_name("offnao")
    p = subprocess.run([str(exe), "step", str(log), "--robot", "2"], input="n\ns\nq\n",
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "robot 2 frame 1" in p.stdout


def test_previous_change_is_the_start_of_the_current_run(log):
    lines = _run(log, "N\nn\nn\nP\nP\n")
    first_change = lines[1]
    assert lines[4] == first_change      # from inside the run, P goes to where it began
    assert lines[5] == "no earlier decision change"


def test_goto_missing_frame_says_so_and_break_that_never_holds_stays(log):
    lines = _run(log, "g 99999\ng 5\nb frame < 0\nc\n")
    assert lines[1].startswith("no frame 99999 for robot 1; nearest earlier: ")
    assert " frame 5 " in lines[2]
    assert lines[4].startswith("break never held; still at ") and " frame 5 " in lines[4]
