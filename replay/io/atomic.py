"""Writing a file so that it appears whole or not at all.

    out = AtomicPath("out/match.rrd")
    write_everything_to(out.tmp)          # a hidden temporary file beside the target
    out.commit()                          # renamed over the target in one step

``abort()`` (or leaving ``with AtomicPath(...) as out:`` by an exception) deletes the
temporary file, so a failed or interrupted export leaves the previous file untouched and no
stray temporary file. The temporary file is in the target's directory (a rename never
crosses file systems) and named ``.NAME.offnao-PID-RANDOM.tmp``.
"""

from __future__ import annotations

import os
import secrets
from pathlib import Path
from typing import Optional

from replay.io.formats import PathLike


class AtomicPath:
    def __init__(self, path: PathLike) -> None:
        self.path = Path(path)
        if self.path.name in ("", ".", ".."):
            raise IsADirectoryError(21, "is a directory, not a file", str(self.path))
        self.tmp = self.path.with_name(f".{self.path.name}.offnao-{os.getpid()}-{secrets.token_hex(4)}.tmp")
        self.done = False

    def commit(self) -> None:
        """Rename the finished temporary file over the target."""
        if self.done:
            return
        os.replace(self.tmp, self.path)
        self.done = True

    def abort(self) -> None:
        """Delete the temporary file (if any); the target is left as it was."""
        if self.done:
            return
        self.done = True
        try:
            os.unlink(self.tmp)
        except FileNotFoundError:
            pass

    def __enter__(self) -> "AtomicPath":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


def stray_temporaries(directory: PathLike, name: Optional[str] = None) -> list[Path]:
    """Temporary files an AtomicPath left in ``directory`` (for ``name`` only, if given)."""
    pattern = f".{name}.offnao-*.tmp" if name else ".*.offnao-*.tmp"
    return sorted(Path(directory).glob(pattern))
