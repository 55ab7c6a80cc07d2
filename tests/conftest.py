"""What every test module shares: where the shared test data lives.

``../shared`` (the MCAP conformance suite, the report, the real rUNSWift bag) is a peer's
data, read in place, never copied. It is found at ``$OFFNAO_SHARED``, beside the checkout or
any ancestor, or beside the repository a clone was made from (a fresh clone in /tmp still
finds it through its ``origin`` remote). Tests that need it call ``need_shared(...)``: where
it is missing they skip, saying what is missing (``-rs`` prints it), except in CI (``CI``
set), which lays shared/ beside its clone: there a missing folder is a failure.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Optional

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _candidates() -> list[Path]:
    out = []
    if os.environ.get("OFFNAO_SHARED"):
        out.append(Path(os.environ["OFFNAO_SHARED"]))
    out += [p / "shared" for p in ROOT.parents]
    try:
        url = subprocess.run(["git", "-C", str(ROOT), "config", "--get", "remote.origin.url"],
                             capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        url = ""
    if url and not url.startswith(("http:", "https:", "git@", "ssh:")):
        origin = Path(url.removeprefix("file://")).resolve()
        out += [origin / "shared"] + [p / "shared" for p in origin.parents]
    return out


def find_shared() -> Optional[Path]:
    for c in _candidates():
        if (c / "seed").is_dir() or (c / "mcap-conformance").is_dir():
            return c
    return None


SHARED = find_shared()


def need_shared(*parts: str) -> Path:
    """The path under shared/, or skip (fail in CI) naming what is missing."""
    where = SHARED.joinpath(*parts) if SHARED is not None else None
    if where is not None and where.exists():
        return where
    what = "/".join(("shared",) + parts)
    msg = f"{what} not found (set OFFNAO_SHARED, or keep shared/ beside the checkout)"
    if os.environ.get("CI"):
        pytest.fail(msg + "; CI lays it beside its clone", pytrace=False)
    pytest.skip(msg)
