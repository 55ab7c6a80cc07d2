"""The ``offnao`` console script: as little as possible runs before the error handling, so
that even a Ctrl-C while Python imports offnao ends with one line, not a traceback."""

from __future__ import annotations

import sys


def run() -> None:
    try:
        from offnao.cli.main import main
        code = main()
    except KeyboardInterrupt:
        print("offnao: interrupted", file=sys.stderr)
        code = 130
    sys.exit(code)
