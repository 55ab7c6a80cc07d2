"""How offnao talks to a terminal when something is wrong: one line, never a traceback.

``UserError`` is a mistake on the command line (exit 2); ``LogError`` and ``ConfigError``
(from ``replay.core.errors``) name a file or a key. ``warn`` prints one warning line;
``printable`` makes any text that may come from a log safe to print: control characters,
bidirectional overrides and other invisible characters are escaped, and a line is cut to
``MAX_LINE`` characters.
"""

from __future__ import annotations

import sys
import unicodedata

MAX_LINE = 2000


class UserError(Exception):
    """A mistake on the command line: printed as one line, exit status 2."""


def printable(text: object, limit: int = MAX_LINE) -> str:
    """``text`` with every character a terminal would act on escaped (``\\x1b``, ``\\u202e``,
    ``\\n``), cut to ``limit`` characters with a note of how much was cut."""
    s = str(text)
    cut = len(s) - limit if len(s) > limit else 0
    if cut:
        s = s[:limit]
    out = []
    for ch in s:
        cat = unicodedata.category(ch)
        if cat[0] == "C" or cat in ("Zl", "Zp"):   # control, format (bidi), unassigned, separators
            o = ord(ch)
            out.append(f"\\x{o:02x}" if o < 0x100 else f"\\u{o:04x}" if o < 0x10000 else f"\\U{o:08x}")
        else:
            out.append(ch)
    return "".join(out) + (f"... ({cut} more characters)" if cut else "")


def warn(text: str) -> None:
    print(f"offnao: warning: {printable(text)}", file=sys.stderr)


def error_line(text: object) -> str:
    return f"offnao: error: {printable(text)}"
