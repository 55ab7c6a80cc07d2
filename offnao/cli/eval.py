"""``offnao eval``: re-stage the report's experiments (issue 7; see docs/eval.md)."""

from __future__ import annotations

from offnao.cli.args import config_args, finite, positive_int

EXPERIMENTS = ("penalty", "patrol", "squat", "teamball", "modes", "filters", "all", "sweep")


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="re-stage the report's experiments and measure",
                       description="Re-stage chapter 5 of the report in sim2d and measure (docs/eval.md).")
    p.add_argument("experiment", choices=EXPERIMENTS)
    p.add_argument("--seed", type=int, default=0, help="base seed; trial k uses trial_seed(seed, k)")
    p.add_argument("--shots", type=positive_int, default=40, help="penalty: shots (default 40)")
    p.add_argument("--trials", type=positive_int, default=36, help="patrol: trials (default 36)")
    p.add_argument("--runs", type=positive_int, default=3, help="teamball: runs (default 3)")
    p.add_argument("--seconds", type=finite, default=20.0, help="teamball: seconds per run (default 20)")
    p.add_argument("--logs", type=positive_int, default=6,
                   help="modes/filters: penalty shots and patrol trials simulated (each, default 6)")
    p.add_argument("--chain", action="store_true",
                   help="penalty/patrol: all shots in one sim2d run (state carried over; no parallelism)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--report", metavar="DIR", help="all: write DIR/report.md, report.html and PNG plots")
    p.add_argument("--experiment", dest="sweep_experiment", choices=("penalty", "patrol", "modes"),
                   default="penalty", help="sweep: the experiment run per setting")
    p.add_argument("--workers", type=positive_int, default=1, help="local processes (default 1)")
    p.add_argument("--dask", metavar="ADDRESS", help="run trials on this Dask distributed scheduler")
    p.add_argument("--keep-logs", metavar="DIR", help="keep every trial's log in DIR")
    config_args(p)
    p.set_defaults(run=run)


def run(args) -> int:
    from offnao.eval.run import run
    return run(args)
