"""The ``offnao`` command line: one module per sub-command (``offnao/cli/<command>.py``),
each with ``add_parser(sub)`` and ``run(args) -> int``; this module parses and maps errors
to exit codes.

Exit status: 0 success (warnings go to stderr, one line each), 1 a ``--check`` mismatch
(and nothing else), 2 a user's mistake, unreadable input or an output that cannot be written
(one line naming the file and the problem), 3 an internal error (a bug in offnao: one line and
a hint to report it), 130 / 143 interrupted by SIGINT / SIGTERM (every output left as it was).
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import sys
from typing import Optional, Sequence

from offnao.cli import bag_import, bench, demo, info, replay, sim, step
from offnao.cli import eval as eval_cmd
from offnao.cli.args import cleanup_imported
from offnao.errors import UserError, error_line
from replay.core.errors import ConfigError, LogError

COMMANDS = (info, bag_import, sim, replay, step, eval_cmd, demo, bench)


class OneLineParser(argparse.ArgumentParser):
    """A mistake on the command line is one line on stderr (and exit 2), as every other
    mistake is: the usage block is for ``--help``."""

    def error(self, message: str):  # type: ignore[override]
        command = self.prog.removeprefix("offnao").strip()
        self.exit(2, error_line(f"{command}: {message}" if command else message) + f" (see {self.prog} --help)\n")


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version
    try:
        return version("offnao")
    except PackageNotFoundError:
        return "(not installed)"


class _VersionAction(argparse.Action):
    """``--version``, its number looked up only when asked: importlib.metadata and the lookup
    were ~13 ms of every command's start-up (docs/performance.md, "Tenth pass")."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show offnao's version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"offnao {_version()}")
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    ap = OneLineParser(prog="offnao", description=(
        "Replay robot-soccer logs: re-run the ball model and the goalie frame by frame, "
        "explain every decision, render and export."))
    ap.add_argument("--version", action=_VersionAction)
    sub = ap.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for cmd in COMMANDS:
        cmd.add_parser(sub)
    return ap


EXIT_OK, EXIT_MISMATCH, EXIT_USER, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_SIGINT, EXIT_SIGTERM = 130, 143


class Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP), raised where the program is so that every ``finally`` and every
    atomic writer's abort runs, as for Ctrl-C."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


def _terminate(signum, _frame) -> None:
    raise Terminated(signum)


def install_signal_handlers() -> None:
    """SIGTERM and SIGHUP unwind like SIGINT (the main thread only: a library's thread keeps
    the default)."""
    for sig in (signal.SIGTERM, signal.SIGHUP):
        try:
            signal.signal(sig, _terminate)
        except (ValueError, OSError):          # not the main thread, or not this platform
            pass


def _os_error_line(e: OSError) -> str:
    where = e.filename or "output"
    if e.errno in (errno.ENOSPC, errno.EDQUOT):
        why = "no space left on the device"
    elif e.errno == errno.EFBIG:
        why = "file too large (a file-size limit)"
    else:
        why = e.strerror or str(e)
    return error_line(f"{where}: {why}")


def main(argv: Optional[Sequence[str]] = None) -> int:
    install_signal_handlers()
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as e:  # --help (0) or a bad option (2): the parser has said why
            return e.code if isinstance(e.code, int) else EXIT_USER
        return args.run(args)
    except (LogError, ConfigError, UserError) as e:
        print(error_line(e), file=sys.stderr)
        return EXIT_USER
    except Terminated:
        print("offnao: terminated", file=sys.stderr)
        return EXIT_SIGTERM
    except KeyboardInterrupt:
        print("offnao: interrupted", file=sys.stderr)
        return EXIT_SIGINT
    except BrokenPipeError:                     # the reader of a pipe went away: nothing to say
        return EXIT_OK
    except OSError as e:                        # an output that cannot be written, an input that cannot be read
        print(_os_error_line(e), file=sys.stderr)
        return EXIT_USER
    except RecursionError:
        print(error_line("input nested too deeply to process"), file=sys.stderr)
        return EXIT_USER
    except Exception as e:                      # a bug in offnao: never a traceback, never exit 1
        signalled = e.__cause__ if isinstance(e, SystemError) else None
        if isinstance(signalled, KeyboardInterrupt):
            # a signal handled while C code ran Python (compiled code boxing a result, say): that
            # C code returns "a result with an exception set" and the interrupt is the cause
            terminated = isinstance(signalled, Terminated)
            print("offnao: terminated" if terminated else "offnao: interrupted", file=sys.stderr)
            return EXIT_SIGTERM if terminated else EXIT_SIGINT
        if os.environ.get("OFFNAO_DEBUG"):      # a developer asked for the traceback
            raise
        print(error_line(f"internal error: {type(e).__name__}: {e} (this is a bug in offnao; please report "
                         f"it with the command line and the log)"), file=sys.stderr)
        return EXIT_INTERNAL
    finally:
        cleanup_imported()


if __name__ == "__main__":
    sys.exit(main())
