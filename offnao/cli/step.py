"""``offnao step LOG --robot N``: step through one robot's ticks (commands on stdin)."""

from __future__ import annotations

import argparse
import sys
from typing import TextIO

from offnao.cli.args import bag_args, config_args, finite, replayer_from_args, robot_number
from offnao.errors import printable, warn

STEP_HELP = """commands, one per line on stdin:
  n / p      next / previous tick         N / P   next / previous decision change
  g F        go to frame F                b EXPR  break when EXPR holds, e.g.
  c          continue to the break                state == "defend", mode != prev.mode,
  d          delete the break                     ball.distance_mm < 1000
  s          show everything about the tick
  h          help                         q       quit
For a robot without goalie decisions, N / P move between ball-mode changes."""


def add_parser(sub) -> None:
    p = sub.add_parser("step", help="step through one robot's ticks interactively (commands on stdin)",
                       epilog=STEP_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", help="an offnao log, or a ROS 2 bag (imported on the fly)")
    p.add_argument("--robot", type=robot_number, required=True, metavar="N", help="the robot to follow")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--frame", type=int, help="start at this frame")
    g.add_argument("--time", type=finite, help="start at this log time (seconds from the first tick)")
    config_args(p)
    bag_args(p)
    p.set_defaults(run=run)


def run(args, stdin: TextIO = sys.stdin, stdout: TextIO = sys.stdout) -> int:
    from offnao.inspect.stepper import Stepper
    rp = replayer_from_args(args)
    st = Stepper(rp, args.robot)
    for line in rp.warnings.lines(args.log):
        warn(line)
    if args.frame is not None:
        st.goto(st.find_frame(args.frame))
    elif args.time is not None:
        st.goto(st.find_time(args.time))
    else:
        st.goto(0)
    interactive = stdin.isatty()
    print(printable(st.line()), file=stdout)
    while True:
        if interactive:
            print("(offnao) ", end="", file=stdout, flush=True)
        text = stdin.readline()
        if not text:
            break
        out = st.command(text)
        if out is None:
            break
        print("\n".join(printable(x) for x in out.split("\n")), file=stdout, flush=True)
    return 0
