"""``offnao eval``: re-stage the report's experiments (issue 7; see docs/eval.md)."""

from __future__ import annotations


def add_eval_parser(sub, config_args) -> None:
    p = sub.add_parser("eval", help="re-stage the report's experiments and measure")
    p.add_argument("experiment", choices=("penalty", "patrol", "squat", "teamball", "modes", "filters", "all", "sweep"))
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--shots", type=int, default=40)
    p.add_argument("--trials", type=int, default=36)
    p.add_argument("--json", action="store_true")
    p.add_argument("--report", metavar="DIR")
    p.add_argument("--workers", type=int, default=1)
    config_args(p)


def run_eval(args) -> int:
    from .evaluate import run
    return run(args)
