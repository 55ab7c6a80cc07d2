"""The ``offnao`` command line: one module per sub-command (``offnao/cli/<command>.py``),
each with ``add_parser(sub)`` and ``run(args) -> int``; this module parses and maps errors
to exit codes.

Exit status: 0 success (warnings go to stderr, one line each), 1 a ``--check`` mismatch,
2 a user's mistake or unreadable input (one line naming the file and the problem).
"""

from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from offnao.cli import bag_import, demo, info, replay, sim, step
from offnao.cli import eval as eval_cmd
from offnao.cli.args import cleanup_imported
from offnao.errors import UserError, error_line
from replay.core.errors import ConfigError, LogError

COMMANDS = (info, bag_import, sim, replay, step, eval_cmd, demo)


class OneLineParser(argparse.ArgumentParser):
    """A mistake on the command line is one line on stderr (and exit 2), as every other
    mistake is: the usage block is for ``--help``."""

    def error(self, message: str):  # type: ignore[override]
        command = self.prog.removeprefix("offnao").strip()
        self.exit(2, error_line(f"{command}: {message}" if command else message) + f" (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="offnao", description=(
        "Replay robot-soccer logs: re-run the ball model and the goalie frame by frame, "
        "explain every decision, render and export."))
    sub = ap.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for cmd in COMMANDS:
        cmd.add_parser(sub)
    return ap


def main(argv: Optional[Sequence[str]] = None) -> int:
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as e:  # --help (0) or a bad option (2): argparse has said why
        return e.code if isinstance(e.code, int) else 2
    try:
        return args.run(args)
    except (LogError, ConfigError, UserError) as e:
        print(error_line(e), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("offnao: interrupted", file=sys.stderr)
        return 130
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError, PermissionError, FileExistsError) as e:
        where = e.filename or "output"
        print(error_line(f"{where}: {e.strerror or e}"), file=sys.stderr)
        return 2
    except BrokenPipeError:
        return 0
    finally:
        cleanup_imported()


if __name__ == "__main__":
    sys.exit(main())
